//! The host side of a HIL session: a NatNet client and the robot-link sender, driven by a
//! state machine with a safety watchdog, measuring its own timing and logging every datagram.
//!
//! States: `Connected` (after the NatNet handshake) -> `Armed` -> `Control` (after the release)
//! -> `Fired` -> `Done`; any state -> `Aborted`. The loop is paced by mocap frames: each
//! [`HilSession::step`] sends the command computed from the previous pose, then returns the next
//! pose. What it does when the next frame does not come is [`SessionConfig::lost_frames`]:
//!
//! - [`LostFrames::Hold`] (default) keeps the motion capture's schedule: with no fresh pose by
//!   `last fresh pose's arrival + (k + hold_margin) / mocap_rate_hz` (k = 1, 2, ...; the margin
//!   half a period by default, 7.5 ms after the arrival at 200 Hz for the first), `step` returns
//!   the last fresh pose held at the k-th instant of the mocap grid after it: the same values,
//!   [`MocapPose::time`] = its time + k / `mocap_rate_hz`, [`MocapPose::held`] = k. A lost frame
//!   thus makes two steps of one period, the second with a repeated pose, instead of one long step.
//!   A frame that comes after its slot was held (late, not lost) is dropped (counted as
//!   `mocap_late`): a pose is fresh only if its time is more than half a period after the
//!   loop's current time, so HIL time never stands still or goes back.
//! - [`LostFrames::Wait`] waits for the next fresh pose: a lost frame makes a step of two periods.
//!
//! Either way the next fresh pose is awaited no longer than `last fresh pose + mocap_timeout`
//! (50 ms).
//!
//! Safety: a stale or missing pose (no fresh, tracked frame of the rigid body within the
//! timeout, measured from the last *fresh* pose: held slots do not feed the watchdog), a lost
//! robot link, a robot that reports its motor stopped, or an operator stop abort the session:
//! motor stop is commanded at once (sent several times with new sequence numbers), and the gear
//! is never fired on stale data ([`HilSession::fire`] checks the age of the last fresh pose
//! first).
//!
//! Time: a session's time (HIL time) is the motion capture's. Each fresh pose carries the
//! NatNet frame `timestamp` (Motive's clock, the time the frame was taken) minus that of the
//! release frame, the first fresh pose after the robot acknowledged the release
//! ([`MocapPose::time`]); a held slot is a whole number of nominal periods after the last fresh
//! pose. Lost frames make held slots (or longer intervals), never a wrong time. Events between
//! poses (commands, fire, stop, abort) are timed on the same axis: the last fresh pose's time
//! plus the receive clock's time since it arrived. HIL time 0 is a frame time (the release frame
//! is taken a few ms after the release command), so sample instants stay on the mocap's grid.
//!
//! The session log is CSV, one line per datagram in or out (plus `event` lines: aborts, held
//! slots), written as it goes and flushed every step:
//! `t_s,dir,channel,kind,number,bytes,result,v0,...,v6,t_hil_s` (see `hil/PROTOCOL.md`).

use crate::link::{
    status_flags, FilterCounts, LinkFrame, Message, ReceiveFilter, RobotState, RobotStatus,
    StopReason, MAX_FRAME,
};
use crate::natnet::{self, FrameOfData, NatNetError, NatNetVersion, ServerInfo, UpAxis};
use crate::stats::{Series, Summary};
use harpoon_dynamics::So3;
use std::fmt;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Session settings.
#[derive(Debug, Clone)]
pub struct SessionConfig {
    /// The NatNet server's command address (Motive: port 1510).
    pub natnet_server: SocketAddr,
    /// The robot's link address.
    pub robot: SocketAddr,
    /// Local address to bind (127.0.0.1 on loopback).
    pub local: Ipv4Addr,
    /// Streaming id of the robot's rigid body (replaced by the id Motive describes for
    /// [`SessionConfig::rigid_body_name`] when that is set).
    pub rigid_body_id: i32,
    /// The robot's rigid body by its name in Motive: the session asks for the data
    /// descriptions (`NAT_REQUEST_MODELDEF`) after the handshake and takes its id from them.
    pub rigid_body_name: Option<String>,
    /// Up axis of the stream.
    pub up_axis: UpAxis,
    /// Stream version asked for in `NAT_CONNECT` (the server's answer decides).
    pub requested_version: NatNetVersion,
    /// Nominal mocap rate (Hz): the jitter statistics' period and, with
    /// [`LostFrames::Hold`], the grid of held slots.
    pub mocap_rate_hz: f64,
    /// A pose older than this aborts the session (stale or missing mocap).
    pub mocap_timeout: Duration,
    /// No status from the robot for this long (once armed) aborts the session.
    pub status_timeout: Duration,
    /// Time allowed for the handshake and for each of arm and release to be acknowledged.
    pub connect_timeout: Duration,
    /// A step whose frame-to-command latency exceeds this counts as an overrun.
    pub overrun_budget: Duration,
    /// How many stop frames an abort or finish sends (each with its own sequence number).
    pub stop_repeats: u32,
    /// CSV session log path (none: no log).
    pub log_path: Option<PathBuf>,
    /// Receive the frames from this multicast group and port (Motive's default transmission,
    /// 239.255.42.99:1511), joined on the `local` interface; none: unicast to this client.
    pub multicast: Option<SocketAddrV4>,
    /// The attitude the robot must show before [`HilSession::arm`] (none: not checked).
    pub release_check: Option<ReleaseCheck>,
    /// What [`HilSession::step`] does when the next frame is lost (module docs).
    pub lost_frames: LostFrames,
    /// With [`LostFrames::Hold`]: how long after a frame was due (in mocap periods, in (0, 1))
    /// a step waits for it before holding the last pose; default 0.5 (the first held slot 7.5
    /// ms after the last fresh pose arrived, at 200 Hz).
    pub hold_margin: f64,
}

/// What [`HilSession::step`] does when the next motion-capture frame does not come (lost).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LostFrames {
    /// Keep the mocap's schedule: step at the lost frame's instant with the last pose held
    /// ([`MocapPose::held`]); late frames are dropped.
    #[default]
    Hold,
    /// Wait for the next fresh pose: a lost frame makes a step of two periods.
    Wait,
}

impl LostFrames {
    /// The name in a system file (`lost_frames = "hold"`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Wait => "wait",
        }
    }
}

impl fmt::Display for LostFrames {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LostFrames {
    type Err = String;

    /// `"hold"` or `"wait"`; the error names both.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "hold" => Ok(Self::Hold),
            "wait" => Ok(Self::Wait),
            _ => Err(
                "use \"hold\" (the default: at a lost frame's instant the loop steps with the \
                 last pose held) or \"wait\" (the loop waits for the next frame: a longer step)"
                    .into(),
            ),
        }
    }
}

/// The expected release attitude: [`HilSession::arm`] refuses (abort, motor never enabled)
/// when the last pose is further from it than the tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReleaseCheck {
    /// Expected attitude `(roll, pitch, yaw)` (rad, ZYX, world Z up).
    pub attitude: [f64; 3],
    /// Largest rotation angle between the measured and the expected attitude (rad).
    pub tolerance: f64,
}

impl ReleaseCheck {
    /// The attitude `q` (`w, x, y, z`) as `(roll, pitch, yaw)` (rad, ZYX) and its rotation
    /// angle from the expected attitude (rad); NaN for a quaternion that is no rotation.
    pub fn measure(&self, q: [f64; 4]) -> ([f64; 3], f64) {
        let [r, p, y] = self.attitude;
        let expected = So3::from_euler_zyx(r, p, y);
        match So3::from_quaternion(q) {
            Ok(m) => {
                let (mr, mp, my) = m.to_euler_zyx();
                ([mr, mp, my], expected.angle_to(&m))
            }
            Err(_) => ([f64::NAN; 3], f64::NAN),
        }
    }

    /// `None` if the attitude `q` (`w, x, y, z`) is within the tolerance, else the refusal.
    pub fn verify(&self, q: [f64; 4]) -> Option<AbortReason> {
        let (measured, angle) = self.measure(q);
        (angle.is_nan() || angle > self.tolerance).then_some(AbortReason::PoseRefused {
            measured,
            expected: self.attitude,
            angle,
            tolerance: self.tolerance,
        })
    }
}

impl SessionConfig {
    /// The default [`SessionConfig::rigid_body_id`] (Motive numbers rigid bodies from 1).
    pub const DEFAULT_RIGID_BODY_ID: i32 = 1;
    /// The default [`SessionConfig::hold_margin`] (mocap periods).
    pub const DEFAULT_HOLD_MARGIN: f64 = 0.5;
    /// The motion-capture rates a session runs at (Hz): Motive's camera rates.
    pub const MOCAP_RATES_HZ: std::ops::RangeInclusive<f64> = 1.0..=10_000.0;

    /// Whether `m` is a [`SessionConfig::hold_margin`] a session accepts: a fraction of a
    /// mocap period in (0, 1), so that a lost frame is held after it was due and before the
    /// next one is.
    pub fn valid_hold_margin(m: f64) -> bool {
        m > 0.0 && m < 1.0
    }

    /// Defaults for a server and robot at these addresses.
    pub fn new(natnet_server: SocketAddr, robot: SocketAddr) -> Self {
        Self {
            natnet_server,
            robot,
            local: Ipv4Addr::LOCALHOST,
            rigid_body_id: Self::DEFAULT_RIGID_BODY_ID,
            rigid_body_name: None,
            up_axis: UpAxis::Y,
            requested_version: NatNetVersion::V4_1,
            mocap_rate_hz: 200.0,
            mocap_timeout: Duration::from_millis(50),
            status_timeout: Duration::from_millis(250),
            connect_timeout: Duration::from_secs(1),
            overrun_budget: Duration::from_millis(1),
            stop_repeats: 3,
            log_path: None,
            multicast: None,
            release_check: None,
            lost_frames: LostFrames::Hold,
            hold_margin: Self::DEFAULT_HOLD_MARGIN,
        }
    }

    /// Checks the values the session computes with: a positive, finite mocap rate and
    /// timeout, and a hold margin in (0, 1) of a period.
    pub fn validate(&self) -> Result<(), SessionError> {
        let bad =
            |field: &'static str, detail: String| Err(SessionError::BadConfig { field, detail });
        if !Self::MOCAP_RATES_HZ.contains(&self.mocap_rate_hz) {
            return bad(
                "mocap_rate_hz",
                format!(
                    "{} must be a rate from 1 to 10000 Hz (Motive's camera rate)",
                    self.mocap_rate_hz
                ),
            );
        }
        if self.mocap_timeout.is_zero() {
            return bad("mocap_timeout", "must be longer than 0".into());
        }
        if !Self::valid_hold_margin(self.hold_margin) {
            return bad(
                "hold_margin",
                format!(
                    "{} must be a fraction of a mocap period in (0, 1): a lost frame is held \
                     after it was due and before the next one is",
                    self.hold_margin
                ),
            );
        }
        Ok(())
    }
}

/// Where the session is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionState {
    /// Handshake done, streaming.
    Connected,
    /// The robot acknowledged arming.
    Armed,
    /// Released; the control loop runs.
    Control,
    /// The gear was fired (the loop may go on).
    Fired,
    /// Ended normally (motor stop sent).
    Done,
    /// Ended by an abort (motor stop sent).
    Aborted,
}

/// Why a session aborted.
#[derive(Debug, Clone, PartialEq)]
pub enum AbortReason {
    /// No fresh tracked pose of the rigid body for longer than the timeout.
    MocapStale {
        /// Age of the last fresh pose when the abort was decided.
        age: Duration,
    },
    /// No status from the robot for longer than the status timeout.
    LinkLost {
        /// Age of the last status.
        age: Duration,
    },
    /// The robot reports its motor stopped (its watchdog or a stop) while flying.
    RobotStopped {
        /// The status flags it sent.
        flags: u8,
    },
    /// The operator asked to stop.
    Operator,
    /// A socket failed.
    Io(String),
    /// The pose before the release is not the expected release attitude (not armed).
    PoseRefused {
        /// Measured `(roll, pitch, yaw)` (rad).
        measured: [f64; 3],
        /// Expected `(roll, pitch, yaw)` (rad).
        expected: [f64; 3],
        /// Rotation angle between the two (rad).
        angle: f64,
        /// The tolerance (rad).
        tolerance: f64,
    },
}

impl AbortReason {
    /// The stop reason sent to the robot.
    pub fn stop_reason(&self) -> StopReason {
        match self {
            Self::MocapStale { .. } => StopReason::MocapStale,
            Self::LinkLost { .. } => StopReason::LinkLost,
            Self::Operator => StopReason::Operator,
            _ => StopReason::Abort,
        }
    }
}

impl fmt::Display for AbortReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MocapStale { age } => write!(
                f,
                "motion capture stale: no fresh tracked pose for {:.1} ms",
                age.as_secs_f64() * 1e3
            ),
            Self::LinkLost { age } => write!(
                f,
                "robot link lost: no status for {:.1} ms",
                age.as_secs_f64() * 1e3
            ),
            Self::RobotStopped { flags } => {
                write!(f, "robot reports its motor stopped (flags {flags:#04x})")
            }
            Self::Operator => write!(f, "operator stop"),
            Self::Io(e) => write!(f, "socket error: {e}"),
            Self::PoseRefused {
                measured,
                expected,
                angle,
                tolerance,
            } => {
                // Degrees, with -0.0 (and what rounds to it) shown as 0.0.
                let deg = |a: &[f64; 3]| {
                    a.map(|x| match x.to_degrees() {
                        d if d.abs() < 0.05 => 0.0,
                        d => d,
                    })
                };
                let [mr, mp, my] = deg(measured);
                let [er, ep, ey] = deg(expected);
                write!(
                    f,
                    "pose before the release is roll {mr:.1} / pitch {mp:.1} / yaw {my:.1} deg \
                     but the release attitude is roll {er:.1} / pitch {ep:.1} / yaw {ey:.1} deg \
                     ({:.1} deg apart; tolerance {:.1} deg): not armed and not released. Check \
                     the up axis (up_axis \"y\" for Motive's default Y-up stream or \"z\" for \
                     Z-up) and the rigid body's local axes in Motive",
                    angle.to_degrees(),
                    tolerance.to_degrees()
                )
            }
        }
    }
}

/// What went wrong in a session call.
#[derive(Debug, Error)]
pub enum SessionError {
    /// The session aborted (motor stop was sent).
    #[error("HIL session aborted: {0}; motor stop commanded")]
    Aborted(AbortReason),
    /// A socket operation failed.
    #[error("HIL session socket error: {0}")]
    Io(#[from] std::io::Error),
    /// The server or the robot did not answer in time.
    #[error("HIL session: no {what} within {timeout:?}; check that the server/robot runs at the configured address")]
    Timeout {
        /// What was awaited.
        what: &'static str,
        /// How long.
        timeout: Duration,
    },
    /// A NatNet packet of the handshake was bad.
    #[error("HIL session: bad NatNet server answer: {0}")]
    NatNet(#[from] NatNetError),
    /// The server streams a version this client does not read.
    #[error("HIL session: server streams NatNet {0}, only 3.x and 4.x are supported; change Motive's streaming version")]
    UnsupportedVersion(NatNetVersion),
    /// Frames arrive but none holds the configured rigid body.
    #[error("HIL session: rigid body {id} is not in the stream; ids seen: {} (in {frames} frames); set rigid_body_id to the robot's streaming id in Motive", ids_text(seen))]
    RigidBodyNotStreamed {
        /// The configured streaming id.
        id: i32,
        /// The ids the frames held (ascending, at most [`MAX_IDS_SEEN`]).
        seen: Vec<i32>,
        /// Frames parsed.
        frames: u64,
    },
    /// No rigid body of the configured name is described by the server.
    #[error("HIL session: Motive describes no rigid body named {name:?}; rigid bodies described: {}; set rigid_body to one of these names (they are case-sensitive) or give rigid_body_id", names_text(seen))]
    RigidBodyNameUnknown {
        /// The configured name.
        name: String,
        /// The `(name, id)` of every rigid body described.
        seen: Vec<(String, i32)>,
    },
    /// The configured name and id name different rigid bodies.
    #[error("HIL session: rigid body {name:?} has streaming id {described} in Motive, but rigid_body_id = {configured}; give only one of them, or make them agree")]
    RigidBodyIdMismatch {
        /// The configured name.
        name: String,
        /// Its id in the descriptions.
        described: i32,
        /// The configured id.
        configured: i32,
    },
    /// The rigid body is streamed but never tracked.
    #[error("HIL session: rigid body {id} is streamed but not tracked (tracking invalid in {frames} frames); check its markers and the cameras in Motive")]
    RigidBodyNotTracked {
        /// The configured streaming id.
        id: i32,
        /// Frames with the body untracked.
        frames: u64,
    },
    /// A call in the wrong state.
    #[error("HIL session: cannot {op} in state {state:?}")]
    WrongState {
        /// The call.
        op: &'static str,
        /// The current state.
        state: SessionState,
    },
    /// The pre-flight check failed (the first failed check, with its message): nothing was
    /// armed or released.
    #[error("HIL session: pre-flight check failed, the robot was neither armed nor released: {0}")]
    PreflightRefused(String),
    /// A [`SessionConfig`] value the session cannot work with.
    #[error("HIL session: bad setting {field}: {detail}")]
    BadConfig {
        /// The [`SessionConfig`] field.
        field: &'static str,
        /// What is wrong with its value.
        detail: String,
    },
    /// The log could not be written.
    #[error("HIL session log {path}: {source}")]
    Log {
        /// The log path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Largest number of distinct rigid-body ids remembered for [`SessionError::RigidBodyNotStreamed`].
pub const MAX_IDS_SEEN: usize = 32;

fn names_text(seen: &[(String, i32)]) -> String {
    if seen.is_empty() {
        "none (enable rigid-body streaming in Motive)".into()
    } else {
        seen.iter()
            .map(|(n, id)| format!("{n:?} (id {id})"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

fn ids_text(ids: &[i32]) -> String {
    if ids.is_empty() {
        "none (the frames hold no rigid body: enable rigid-body streaming in Motive)".into()
    } else {
        ids.iter()
            .map(i32::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl SessionReport {
    /// The report as JSON for a run's `summary.json`: state, abort reason and HIL time, stop
    /// latency after the last fresh pose (ms), timing (µs), counters and the robot's last status.
    pub fn to_json(&self) -> serde_json::Value {
        let stop_after_last_pose_ms = match (self.stop_sent_at, self.last_fresh_pose_at) {
            (Some(s), Some(p)) => Some(s.saturating_duration_since(p).as_secs_f64() * 1e3),
            _ => None,
        };
        serde_json::json!({
            "state": format!("{:?}", self.state),
            "abort_reason": self.abort_reason.as_ref().map(|r| r.to_string()),
            "abort_time_s": self.abort_time,
            "release_timestamp_s": self.release_timestamp,
            "stop_after_last_pose_ms": stop_after_last_pose_ms,
            "natnet_version": self.natnet_version.to_string(),
            "lost_frames": self.lost_frames.name(),
            "hold_margin": self.hold_margin,
            "timing": self.timing,
            "counts": self.counts,
            "status_filter": self.status_filter,
            "robot_flags": self.robot.map(|r| r.flags),
            "log_lines": self.log_lines,
        })
    }
}

/// A pose of the robot's rigid body, in the project's Z-up world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapPose {
    /// Motive's frame number.
    pub frame_number: i32,
    /// Body position (m, world).
    pub position: [f64; 3],
    /// Attitude `(w, x, y, z)` (body to world).
    pub q: [f64; 4],
    /// Mean marker error (m).
    pub mean_error: f32,
    /// Motive's frame timestamp (s).
    pub mocap_timestamp: f64,
    /// HIL time (s): the timestamp minus the release frame's (module docs), and for a held
    /// slot that plus `held` nominal periods (the slot's instant on the mocap grid); `None`
    /// before the release.
    pub time: Option<f64>,
    /// When the frame arrived here (a held slot: when its fresh pose arrived).
    pub received_at: Instant,
    /// 0 for a fresh pose; `k` for the k-th held slot after it ([`LostFrames::Hold`]): the
    /// frame due then was lost (or late), and every field but `time` is the fresh pose's.
    pub held: u32,
}

impl MocapPose {
    /// Whether this is a held slot, not a fresh pose ([`MocapPose::held`]).
    pub fn is_held(&self) -> bool {
        self.held > 0
    }
}

/// Datagram counters of a session (they equal the session log's line counts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct SessionCounts {
    /// NatNet datagrams sent (connect, keepalive).
    pub natnet_sent: u64,
    /// NatNet datagrams received that were not frames (server info, ...).
    pub natnet_other_received: u64,
    /// Frame datagrams received.
    pub mocap_received: u64,
    /// Frames rejected by the parser (short, inconsistent).
    pub mocap_rejected: u64,
    /// Frames without a fresh tracked pose (body missing, not tracked, old frame number).
    pub mocap_not_fresh: u64,
    /// Fresh frames superseded by a newer one already queued.
    pub mocap_superseded: u64,
    /// Fresh poses delivered to the caller.
    pub poses: u64,
    /// Held slots delivered to the caller ([`LostFrames::Hold`]): frames lost or late, each
    /// bridged by the last fresh pose at its instant.
    pub held_slots: u64,
    /// Fresh frames dropped because their time was not more than half a period after the
    /// loop's ([`LostFrames::Hold`]): frames that came after their slot was held.
    pub mocap_late: u64,
    /// Fresh poses whose timestamp was not after the previous one's (or not finite): timed one
    /// nominal period after it instead.
    pub mocap_clock_fallbacks: u64,
    /// Link frames sent to the robot.
    pub link_sent: u64,
    /// Rate commands among them.
    pub commands_sent: u64,
    /// Status datagrams received (every robot-to-host datagram: statuses and pongs).
    pub status_received: u64,
    /// Pongs among them (answers to [`HilSession::probe`]'s pings).
    pub pongs_received: u64,
}

/// One answered ping of [`HilSession::probe`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PongSample {
    /// When the ping was sent (s on the session's clock, since it connected).
    pub sent_s: f64,
    /// Ping sent to pong received (µs).
    pub round_trip_us: f64,
    /// The robot's clock minus the host's (µs), assuming the two legs of the round trip are
    /// equally long: the pong's timestamp minus (the ping's + half the round trip).
    pub clock_offset_us: f64,
}

/// What [`HilSession::probe`] saw over its window: the motion-capture stream, the rigid body
/// and the robot's answers, as counted (the pre-flight check judges them).
#[derive(Debug, Clone, Default)]
pub struct ProbeReport {
    /// How long it listened.
    pub window: Duration,
    /// Frames of data parsed.
    pub frames: u64,
    /// Frame datagrams the parser rejected.
    pub frames_rejected: u64,
    /// Frames that held the configured rigid body.
    pub frames_with_body: u64,
    /// ... with tracking valid.
    pub frames_tracked: u64,
    /// First and last frame (number, NatNet timestamp in s) parsed.
    pub frame_span: Option<((i32, f64), (i32, f64))>,
    /// Rigid-body ids in the frames (ascending, at most [`MAX_IDS_SEEN`]).
    pub ids_seen: Vec<i32>,
    /// The last fresh pose.
    pub last_pose: Option<MocapPose>,
    /// Pings sent.
    pub pings: u64,
    /// Pongs received (in arrival order).
    pub pongs: Vec<PongSample>,
    /// Status frames received.
    pub statuses: u64,
    /// The first and the last status received.
    pub first_status: Option<RobotStatus>,
    /// The last status received.
    pub last_status: Option<RobotStatus>,
    /// The NatNet server's application name and stream version.
    pub server: Option<(String, NatNetVersion)>,
}

/// Most pongs one probe keeps (a ping every ms for 100 s).
const MAX_PONGS: usize = 100_000;

/// Timing of the control loop.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct TimingReport {
    /// Period between successive commands (µs).
    pub period: Summary,
    /// `|period - nominal|` (µs).
    pub jitter: Summary,
    /// Frame arrival (a held slot: the instant it was held) to command sent (µs).
    pub latency: Summary,
    /// Steps whose latency exceeded the budget.
    pub overruns: u64,
}

/// What a finished session reports.
#[derive(Debug, Clone)]
pub struct SessionReport {
    /// Final state.
    pub state: SessionState,
    /// Why it aborted, if it did.
    pub abort_reason: Option<AbortReason>,
    /// HIL time of the abort (s), if it aborted after the release.
    pub abort_time: Option<f64>,
    /// NatNet timestamp of the release frame (s), once released.
    pub release_timestamp: Option<f64>,
    /// When the (first) motor stop was sent.
    pub stop_sent_at: Option<Instant>,
    /// When the last fresh pose arrived.
    pub last_fresh_pose_at: Option<Instant>,
    /// Loop timing.
    pub timing: TimingReport,
    /// Datagram counters.
    pub counts: SessionCounts,
    /// The status filter's counters (CRC, duplicates, order).
    pub status_filter: FilterCounts,
    /// The robot's last status.
    pub robot: Option<RobotStatus>,
    /// The stream version in use.
    pub natnet_version: NatNetVersion,
    /// What the loop did at lost frames.
    pub lost_frames: LostFrames,
    /// With [`LostFrames::Hold`]: the wait past a frame's due time before its slot was held
    /// (mocap periods, [`SessionConfig::hold_margin`]).
    pub hold_margin: f64,
    /// Lines written to the log.
    pub log_lines: u64,
}

struct Log {
    out: Option<BufWriter<File>>,
    path: PathBuf,
    lines: u64,
    start: Instant,
    /// The last fresh pose's HIL time and arrival: the origin of the `t_hil_s` of other lines.
    anchor: Option<(f64, Instant)>,
}

impl Log {
    /// HIL time at `now`: the last fresh pose's plus the receive clock's time since it arrived.
    fn hil_time(&self, now: Instant) -> Option<f64> {
        self.anchor
            .map(|(t, at)| t + now.saturating_duration_since(at).as_secs_f64())
    }

    /// One CSV line; the arguments are the columns (`t_hil_s` from the last fresh pose).
    #[allow(clippy::too_many_arguments)]
    fn line(
        &mut self,
        dir: &str,
        channel: &str,
        kind: &str,
        number: i64,
        bytes: usize,
        result: &str,
        v: &[f64],
    ) {
        let now = Instant::now();
        let t_hil = self.hil_time(now);
        self.line_at(now, t_hil, dir, channel, kind, number, bytes, result, v);
    }

    /// One CSV line at `now` with HIL time `t_hil`.
    #[allow(clippy::too_many_arguments)]
    fn line_at(
        &mut self,
        now: Instant,
        t_hil: Option<f64>,
        dir: &str,
        channel: &str,
        kind: &str,
        number: i64,
        bytes: usize,
        result: &str,
        v: &[f64],
    ) {
        let Some(out) = &mut self.out else {
            self.lines += 1;
            return;
        };
        let t = now.saturating_duration_since(self.start).as_secs_f64();
        let _ = write!(
            out,
            "{t:.6},{dir},{channel},{kind},{number},{bytes},{result}"
        );
        for i in 0..7 {
            match v.get(i) {
                Some(x) => {
                    let _ = write!(out, ",{x}");
                }
                None => {
                    let _ = write!(out, ",");
                }
            }
        }
        match t_hil {
            Some(h) => {
                let _ = writeln!(out, ",{h:.6}");
            }
            None => {
                let _ = writeln!(out, ",");
            }
        }
        self.lines += 1;
    }

    fn flush(&mut self) {
        if let Some(out) = &mut self.out {
            let _ = out.flush();
        }
    }
}

/// A host-side HIL session. See the module documentation.
pub struct HilSession {
    cfg: SessionConfig,
    data: UdpSocket,
    data_blocking: bool,
    robot: UdpSocket,
    state: SessionState,
    version: NatNetVersion,
    start: Instant,
    seq: u32,
    buf: Vec<u8>,
    log: Log,
    counts: SessionCounts,
    filter: ReceiveFilter,
    robot_status: Option<RobotStatus>,
    last_status_at: Option<Instant>,
    last_frame_number: Option<i32>,
    last_pose: Option<MocapPose>,
    /// Held slots returned since the last fresh pose ([`LostFrames::Hold`]).
    held: u32,
    /// When the pose the caller holds was handed over: a fresh pose's arrival, or the instant a
    /// slot was held (the start of the frame-to-command latency).
    slot_at: Option<Instant>,
    last_command_at: Option<Instant>,
    fire_pending: bool,
    abort_reason: Option<AbortReason>,
    abort_time: Option<f64>,
    stop_sent_at: Option<Instant>,
    operator_stop: Arc<AtomicBool>,
    release_timestamp: Option<f64>,
    ids_seen: Vec<i32>,
    descriptions: Option<Vec<natnet::RigidBodyDescription>>,
    body_untracked: u64,
    period: Series,
    jitter: Series,
    latency: Series,
    overruns: u64,
    /// The probe under way ([`HilSession::probe`]).
    probe: Option<ProbeReport>,
    server: Option<(String, NatNetVersion)>,
}

/// The first sequence number of a session: the wall clock in units of 100 µs (mod 2^32). A
/// robot that is not restarted between sessions keeps its last accepted number; a session
/// sends fewer than 10,000 frames a second, so the next one starts ahead of it (for gaps of
/// up to 59 hours, half the 2^32 window).
fn initial_sequence() -> u32 {
    let since_epoch = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    (since_epoch.as_micros() / 100) as u32
}

/// A bind to the configured local address failed: the error says which setting to fix.
fn not_local(local: Ipv4Addr, e: std::io::Error) -> std::io::Error {
    std::io::Error::new(
        e.kind(),
        format!(
            "cannot bind {local} ({e}): `local` in [unit.hil] must be an address of this host \
             (on the robot's and the motion capture's network)"
        ),
    )
}

/// `t` (s) to whole nanoseconds: the difference of two timestamps, or a time plus whole
/// periods, without its rounding noise (0.005, not 0.005000000000000001).
fn whole_ns(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

fn remaining(deadline: Instant) -> Option<Duration> {
    let now = Instant::now();
    (deadline > now).then(|| (deadline - now).max(Duration::from_micros(50)))
}

impl HilSession {
    /// Binds the sockets, opens the log, and does the NatNet handshake (`NAT_CONNECT`, then
    /// `NAT_SERVERINFO` within the connect timeout; retried every 100 ms).
    pub fn connect(cfg: SessionConfig) -> Result<Self, SessionError> {
        cfg.validate()?;
        let local = SocketAddr::V4(SocketAddrV4::new(cfg.local, 0));
        let data = match cfg.multicast {
            None => UdpSocket::bind(local).map_err(|e| not_local(cfg.local, e))?,
            Some(group) => {
                if !group.ip().is_multicast() {
                    return Err(SessionError::Io(std::io::Error::new(
                        std::io::ErrorKind::InvalidInput,
                        format!("{group} is not a multicast group (Motive: 239.255.42.99:1511)"),
                    )));
                }
                let s = UdpSocket::bind(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, group.port()))?;
                s.join_multicast_v4(group.ip(), &cfg.local).map_err(|e| {
                    std::io::Error::new(
                        e.kind(),
                        format!(
                            "cannot join the multicast group {group} on the interface {} ({e}); \
                             set `local` in [unit.hil] to this host's address on the motion \
                             capture's network",
                            cfg.local
                        ),
                    )
                })?;
                s
            }
        };
        let robot = UdpSocket::bind(local).map_err(|e| not_local(cfg.local, e))?;
        robot.set_nonblocking(true)?;
        let start = Instant::now();
        let out = match &cfg.log_path {
            Some(p) => {
                let f = File::create(p).map_err(|source| SessionError::Log {
                    path: p.clone(),
                    source,
                })?;
                let mut w = BufWriter::new(f);
                writeln!(
                    w,
                    "t_s,dir,channel,kind,number,bytes,result,v0,v1,v2,v3,v4,v5,v6,t_hil_s"
                )
                .map_err(|source| SessionError::Log {
                    path: p.clone(),
                    source,
                })?;
                Some(w)
            }
            None => None,
        };
        let log = Log {
            out,
            path: cfg.log_path.clone().unwrap_or_default(),
            lines: 0,
            start,
            anchor: None,
        };
        let mut s = Self {
            version: cfg.requested_version,
            cfg,
            data,
            data_blocking: true,
            robot,
            state: SessionState::Connected,
            start,
            seq: initial_sequence(),
            buf: vec![0u8; natnet::MAX_PACKET_SIZE],
            log,
            counts: SessionCounts::default(),
            filter: ReceiveFilter::new(),
            robot_status: None,
            last_status_at: None,
            last_frame_number: None,
            last_pose: None,
            held: 0,
            slot_at: None,
            last_command_at: None,
            fire_pending: false,
            abort_reason: None,
            abort_time: None,
            stop_sent_at: None,
            operator_stop: Arc::new(AtomicBool::new(false)),
            release_timestamp: None,
            ids_seen: Vec::new(),
            descriptions: None,
            body_untracked: 0,
            period: Series::with_capacity(1 << 16),
            jitter: Series::with_capacity(1 << 16),
            latency: Series::with_capacity(1 << 16),
            overruns: 0,
            probe: None,
            server: None,
        };
        s.handshake()?;
        if let Some(name) = s.cfg.rigid_body_name.clone() {
            s.cfg.rigid_body_id = s.rigid_body_by_name(&name)?;
        }
        Ok(s)
    }

    /// The streaming id of the rigid body Motive describes as `name`: asks for the data
    /// descriptions (`NAT_REQUEST_MODELDEF`, retried every 100 ms) and waits for the answer
    /// within the connect timeout. A configured id other than the default 1 must agree.
    fn rigid_body_by_name(&mut self, name: &str) -> Result<i32, SessionError> {
        self.natnet_request(
            "NAT_MODELDEF answer (data descriptions)",
            "request_modeldef",
            |b| natnet::write_empty(b, natnet::NAT_REQUEST_MODELDEF),
            |s, _| s.descriptions.is_some(),
        )?;
        let bodies = self.descriptions.as_deref().unwrap_or_default();
        let Some(body) = bodies.iter().find(|b| b.name == name) else {
            return Err(SessionError::RigidBodyNameUnknown {
                name: name.to_string(),
                seen: bodies.iter().map(|b| (b.name.clone(), b.id)).collect(),
            });
        };
        let configured = self.cfg.rigid_body_id;
        if configured != SessionConfig::DEFAULT_RIGID_BODY_ID && configured != body.id {
            return Err(SessionError::RigidBodyIdMismatch {
                name: name.to_string(),
                described: body.id,
                configured,
            });
        }
        Ok(body.id)
    }

    /// The rigid bodies the server described (after [`SessionConfig::rigid_body_name`] was
    /// resolved), as `(name, id)`.
    pub fn described_rigid_bodies(&self) -> Vec<(String, i32)> {
        self.descriptions
            .iter()
            .flatten()
            .map(|b| (b.name.clone(), b.id))
            .collect()
    }

    fn handshake(&mut self) -> Result<(), SessionError> {
        let requested = self.cfg.requested_version;
        self.natnet_request(
            "NAT_SERVERINFO answer",
            "connect",
            |b| natnet::write_connect(b, requested),
            |s, version| match version {
                Some(v) => {
                    s.version = v;
                    true
                }
                None => false,
            },
        )
    }

    /// Sends a request to the NatNet server's command port (written by `write`, logged as
    /// `kind`), again every 100 ms, and handles what the data socket receives until `done`
    /// (given the server version of a server info just received) says the answer is in;
    /// a timeout after the connect timeout names `what` was awaited.
    fn natnet_request(
        &mut self,
        what: &'static str,
        kind: &'static str,
        write: impl Fn(&mut [u8]) -> Result<usize, NatNetError>,
        mut done: impl FnMut(&mut Self, Option<NatNetVersion>) -> bool,
    ) -> Result<(), SessionError> {
        let deadline = Instant::now() + self.cfg.connect_timeout;
        let mut next_try = Instant::now();
        loop {
            let now = Instant::now();
            if now >= deadline {
                self.log.flush();
                return Err(SessionError::Timeout {
                    what,
                    timeout: self.cfg.connect_timeout,
                });
            }
            if now >= next_try {
                let mut b = [0u8; 512];
                let n = write(&mut b)?;
                self.data.send_to(&b[..n], self.cfg.natnet_server)?;
                self.counts.natnet_sent += 1;
                self.log.line("out", "natnet", kind, 0, n, "sent", &[]);
                next_try = now + Duration::from_millis(100);
            }
            let wait = (deadline.min(next_try) - Instant::now().min(next_try))
                .max(Duration::from_micros(50));
            self.data.set_read_timeout(Some(wait))?;
            match self.data.recv_from(&mut self.buf) {
                Ok((n, _)) => {
                    let version = self.take_datagram(n)?;
                    if done(self, version) {
                        self.log.flush();
                        return Ok(());
                    }
                }
                Err(e) if is_timeout(&e) => {}
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// Handles one datagram of the data socket (in `self.buf[..n]`): logs it, and returns the
    /// server's version if it was a server info. Frames update `last_pose` when fresh.
    fn take_datagram(&mut self, n: usize) -> Result<Option<NatNetVersion>, SessionError> {
        let now = Instant::now();
        let d = &self.buf[..n];
        let (id, payload) = match natnet::parse_header(d) {
            Ok(x) => x,
            Err(_) => {
                self.counts.mocap_received += 1;
                self.counts.mocap_rejected += 1;
                self.log
                    .line("in", "mocap", "frame", -1, n, "rejected", &[]);
                return Ok(None);
            }
        };
        if id == natnet::NAT_SERVERINFO {
            self.counts.natnet_other_received += 1;
            let info = ServerInfo::parse_payload(payload)?;
            let v = info.natnet_version;
            self.log.line(
                "in",
                "natnet",
                "serverinfo",
                0,
                n,
                "ok",
                &[v.major as f64, v.minor as f64],
            );
            if !v.is_supported() {
                return Err(SessionError::UnsupportedVersion(v));
            }
            self.server = Some((info.app_name.to_string(), v));
            return Ok(Some(v));
        }
        if id == natnet::NAT_MODELDEF {
            self.counts.natnet_other_received += 1;
            let bodies = natnet::parse_model_def(payload, self.version)?;
            self.log.line(
                "in",
                "natnet",
                "modeldef",
                0,
                n,
                "ok",
                &[bodies.len() as f64],
            );
            self.descriptions = Some(bodies);
            return Ok(None);
        }
        if id != natnet::NAT_FRAMEOFDATA {
            self.counts.natnet_other_received += 1;
            self.log
                .line("in", "natnet", "other", id as i64, n, "ignored", &[]);
            return Ok(None);
        }
        self.counts.mocap_received += 1;
        let frame = match FrameOfData::parse_payload(payload, self.version) {
            Ok(f) => f,
            Err(_) => {
                if let Some(p) = &mut self.probe {
                    p.frames_rejected += 1;
                }
                self.counts.mocap_rejected += 1;
                self.log
                    .line("in", "mocap", "frame", -1, n, "rejected", &[]);
                return Ok(None);
            }
        };
        for rb in frame.rigid_bodies() {
            if !self.ids_seen.contains(&rb.id) && self.ids_seen.len() < MAX_IDS_SEEN {
                self.ids_seen.push(rb.id);
            }
        }
        let body = frame.rigid_body(self.cfg.rigid_body_id);
        if body.is_some_and(|b| !b.tracking_valid()) {
            self.body_untracked += 1;
        }
        if let Some(p) = &mut self.probe {
            p.frames += 1;
            p.frames_with_body += u64::from(body.is_some());
            p.frames_tracked += u64::from(body.is_some_and(|b| b.tracking_valid()));
            let here = (frame.frame_number, frame.suffix.timestamp);
            p.frame_span = Some(match p.frame_span {
                None => (here, here),
                Some((first, _)) => (first, here),
            });
        }
        let newer = self
            .last_frame_number
            .is_none_or(|last| frame.frame_number.wrapping_sub(last) > 0);
        if matches!(self.state, SessionState::Done | SessionState::Aborted) {
            self.log.line(
                "in",
                "mocap",
                "frame",
                frame.frame_number as i64,
                n,
                "after_end",
                &[],
            );
            return Ok(None);
        }
        match body {
            Some(b) if b.tracking_valid() && newer => {
                let (p, q) = self.cfg.up_axis.to_world(b.position, b.orientation_xyzw);
                let in_loop = matches!(self.state, SessionState::Control | SessionState::Fired);
                let ts = frame.suffix.timestamp;
                let period = 1.0 / self.cfg.mocap_rate_hz;
                let time = if !in_loop {
                    None
                } else if let Some(t0) = self.release_timestamp {
                    let last = self.last_pose.and_then(|lp| lp.time).unwrap_or(0.0);
                    // The loop's time now: the last fresh pose's, or the last held slot's.
                    let current = self.slot_time(self.held);
                    let t = whole_ns(ts - t0);
                    if t.is_finite() && t > last {
                        if self.cfg.lost_frames == LostFrames::Hold && t <= current + 0.5 * period {
                            // Its slot was held already (or it is no new slot): dropped, so
                            // HIL time neither stands still nor goes back.
                            self.last_frame_number = Some(frame.frame_number);
                            self.counts.mocap_late += 1;
                            let at = Instant::now();
                            self.log.line_at(
                                at,
                                Some(t),
                                "in",
                                "mocap",
                                "frame",
                                frame.frame_number as i64,
                                n,
                                "late",
                                &[p[0], p[1], p[2], q[0], q[1], q[2], q[3]],
                            );
                            return Ok(None);
                        }
                        Some(t)
                    } else {
                        self.counts.mocap_clock_fallbacks += 1;
                        Some(if self.held == 0 {
                            last + period
                        } else {
                            self.slot_time(self.held + 1)
                        })
                    }
                } else {
                    // The release frame: the first fresh pose after the release.
                    self.release_timestamp = Some(ts);
                    Some(0.0)
                };
                if in_loop
                    && self
                        .last_command_at
                        .is_some_and(|c| self.last_pose.is_some_and(|lp| lp.received_at > c))
                {
                    // A fresh pose the caller has not consumed yet is replaced by this one.
                    self.counts.mocap_superseded += 1;
                }
                self.last_frame_number = Some(frame.frame_number);
                self.last_pose = Some(MocapPose {
                    frame_number: frame.frame_number,
                    position: p,
                    q,
                    mean_error: b.mean_error,
                    mocap_timestamp: ts,
                    time,
                    received_at: now,
                    held: 0,
                });
                self.held = 0;
                if let Some(t) = time {
                    self.log.anchor = Some((t, now));
                }
                let at = Instant::now();
                let t_line = time.or_else(|| self.log.hil_time(at));
                self.log.line_at(
                    at,
                    t_line,
                    "in",
                    "mocap",
                    "frame",
                    frame.frame_number as i64,
                    n,
                    "fresh",
                    &[p[0], p[1], p[2], q[0], q[1], q[2], q[3]],
                );
            }
            _ => {
                self.counts.mocap_not_fresh += 1;
                let why = match body {
                    None => "no_body",
                    Some(b) if !b.tracking_valid() => "untracked",
                    _ => "old",
                };
                self.log.line(
                    "in",
                    "mocap",
                    "frame",
                    frame.frame_number as i64,
                    n,
                    why,
                    &[],
                );
            }
        }
        Ok(None)
    }

    /// Drains the status socket (non-blocking).
    fn drain_status(&mut self) {
        let mut b = [0u8; 256];
        loop {
            match self.robot.recv_from(&mut b) {
                Ok((n, _)) => {
                    self.counts.status_received += 1;
                    match self.filter.accept(&b[..n]) {
                        Ok(LinkFrame {
                            seq,
                            timestamp_us,
                            message: Message::Status(s),
                        }) => {
                            self.robot_status = Some(s);
                            self.last_status_at = Some(Instant::now());
                            if let Some(p) = &mut self.probe {
                                p.statuses += 1;
                                p.first_status.get_or_insert(s);
                                p.last_status = Some(s);
                            }
                            self.log.line(
                                "in",
                                "link",
                                "status",
                                seq as i64,
                                n,
                                "ok",
                                &[
                                    s.state as u8 as f64,
                                    s.flags as f64,
                                    s.theta as f64,
                                    s.theta_dot as f64,
                                    s.tau as f64,
                                    // The robot's clock when it sent the status (µs): when
                                    // the joint was read, unlike this line's receive time.
                                    timestamp_us as f64,
                                ],
                            );
                        }
                        Ok(LinkFrame {
                            seq,
                            timestamp_us,
                            message:
                                Message::Pong {
                                    ping_seq,
                                    ping_timestamp_us,
                                },
                        }) => self.take_pong(seq, n, timestamp_us, ping_seq, ping_timestamp_us),
                        Ok(f) => self.log.line(
                            "in",
                            "link",
                            f.message.name(),
                            f.seq as i64,
                            n,
                            "unexpected",
                            &[],
                        ),
                        Err(e) => {
                            let why = match e {
                                crate::link::Rejection::Malformed(
                                    crate::link::LinkError::BadCrc { .. },
                                ) => "bad_crc",
                                crate::link::Rejection::Malformed(_) => "malformed",
                                crate::link::Rejection::Duplicate { .. } => "duplicate",
                                crate::link::Rejection::OutOfOrder { .. } => "out_of_order",
                            };
                            self.log.line("in", "link", "status", -1, n, why, &[]);
                        }
                    }
                }
                Err(_) => return,
            }
        }
    }

    /// A pong (sequence `seq`, `n` bytes, stamped `robot_us` by the robot) answering the ping
    /// `ping_seq` sent at `ping_us` on this session's clock: one [`PongSample`] for the probe.
    /// A pong that answers no ping of this session (a timestamp in the future, a sequence
    /// number not sent yet) is logged as unexpected.
    fn take_pong(&mut self, seq: u32, n: usize, robot_us: u64, ping_seq: u32, ping_us: u64) {
        let now_us = (Instant::now() - self.start).as_secs_f64() * 1e6;
        let ours = (ping_us as f64) <= now_us && self.seq.wrapping_sub(ping_seq) < 1 << 31;
        if !ours {
            self.log
                .line("in", "link", "pong", seq as i64, n, "unexpected", &[]);
            return;
        }
        self.counts.pongs_received += 1;
        let round_trip_us = now_us - ping_us as f64;
        let clock_offset_us = robot_us as f64 - (ping_us as f64 + round_trip_us / 2.0);
        self.log.line(
            "in",
            "link",
            "pong",
            seq as i64,
            n,
            "ok",
            &[ping_seq as f64, round_trip_us, clock_offset_us],
        );
        if let Some(p) = &mut self.probe {
            if p.pongs.len() < MAX_PONGS {
                p.pongs.push(PongSample {
                    sent_s: ping_us as f64 * 1e-6,
                    round_trip_us,
                    clock_offset_us,
                });
            }
        }
    }

    fn send(&mut self, message: Message) -> Result<Instant, SessionError> {
        self.seq = self.seq.wrapping_add(1);
        let now = Instant::now();
        let frame = LinkFrame {
            seq: self.seq,
            timestamp_us: (now - self.start).as_micros() as u64,
            message,
        };
        let mut b = [0u8; MAX_FRAME];
        let n = frame
            .encode(&mut b)
            .map_err(|e| std::io::Error::other(e.to_string()))?;
        self.robot.send_to(&b[..n], self.cfg.robot)?;
        let sent = Instant::now();
        self.counts.link_sent += 1;
        let v: &[f64] = match message {
            Message::Command { omega_cmd } => &[
                omega_cmd[0] as f64,
                omega_cmd[1] as f64,
                omega_cmd[2] as f64,
            ],
            Message::Stop { reason } => &[reason as u8 as f64],
            _ => &[],
        };
        // Logged at the frame's own stamp, when it was sent (not after the send returned: a
        // thread preempted in between would log it late).
        let t_hil = self.log.hil_time(now);
        self.log.line_at(
            now,
            t_hil,
            "out",
            "link",
            message.name(),
            self.seq as i64,
            n,
            "sent",
            v,
        );
        Ok(sent)
    }

    /// Receives data-socket datagrams until `deadline` or until `until` holds; drains status.
    fn pump(
        &mut self,
        deadline: Instant,
        until: impl Fn(&Self) -> bool,
    ) -> Result<bool, SessionError> {
        loop {
            self.drain_status();
            if until(self) {
                return Ok(true);
            }
            let Some(left) = remaining(deadline) else {
                return Ok(false);
            };
            // Socket timeouts are rounded up to the kernel tick (several ms): block only while
            // the deadline is far, then wait by poll(2) so the deadline is kept to a fraction
            // of a ms.
            let r = if left > Duration::from_millis(12) {
                self.set_data_blocking(true)?;
                self.data.set_read_timeout(Some(
                    (left - Duration::from_millis(11)).min(Duration::from_millis(20)),
                ))?;
                self.data.recv_from(&mut self.buf)
            } else {
                self.set_data_blocking(false)?;
                self.data.recv_from(&mut self.buf)
            };
            match r {
                Ok((n, _)) => {
                    self.take_datagram(n)?;
                }
                Err(e) if is_timeout(&e) => {
                    if !self.data_blocking {
                        wait_readable(&self.data, &self.robot, left);
                    }
                }
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// Receives the datagrams already queued on the data socket (without waiting, at most
    /// 64) until `until` holds; drains status.
    fn take_queued(&mut self, until: impl Fn(&Self) -> bool) -> Result<bool, SessionError> {
        self.set_data_blocking(false)?;
        for _ in 0..64 {
            self.drain_status();
            if until(self) {
                return Ok(true);
            }
            match self.data.recv_from(&mut self.buf) {
                Ok((n, _)) => {
                    self.take_datagram(n)?;
                }
                Err(e) if is_timeout(&e) => break,
                Err(e) => return Err(e.into()),
            }
        }
        Ok(until(self))
    }

    fn set_data_blocking(&mut self, blocking: bool) -> Result<(), SessionError> {
        if self.data_blocking != blocking {
            self.data.set_nonblocking(!blocking)?;
            self.data_blocking = blocking;
        }
        Ok(())
    }

    /// Sends `message` every 20 ms until the robot's status satisfies `ok` (or the connect
    /// timeout passes).
    fn request(
        &mut self,
        message: Message,
        what: &'static str,
        ok: fn(&RobotStatus) -> bool,
    ) -> Result<(), SessionError> {
        let deadline = Instant::now() + self.cfg.connect_timeout;
        while Instant::now() < deadline {
            self.check_operator()?;
            self.send(message)?;
            let retry = (Instant::now() + Duration::from_millis(20)).min(deadline);
            if self.pump(retry, |s| s.robot_status.as_ref().is_some_and(ok))? {
                self.log.flush();
                return Ok(());
            }
        }
        self.log.flush();
        Err(SessionError::Timeout {
            what,
            timeout: self.cfg.connect_timeout,
        })
    }

    fn check_operator(&mut self) -> Result<(), SessionError> {
        if self.operator_stop.load(Ordering::Relaxed) {
            return Err(self.abort(AbortReason::Operator));
        }
        Ok(())
    }

    /// The flag an operator stop (e.g. a Ctrl-C handler) sets; the next call aborts.
    pub fn operator_stop_flag(&self) -> Arc<AtomicBool> {
        self.operator_stop.clone()
    }

    /// The configuration, with the rigid body's id as resolved from its name.
    pub fn config(&self) -> &SessionConfig {
        &self.cfg
    }

    /// The current state.
    pub fn state(&self) -> SessionState {
        self.state
    }

    /// The stream version in use (the server's answer).
    pub fn natnet_version(&self) -> NatNetVersion {
        self.version
    }

    /// The last fresh pose.
    pub fn last_pose(&self) -> Option<MocapPose> {
        self.last_pose
    }

    /// The NatNet timestamp of the release frame (s), once released: HIL time 0.
    pub fn release_timestamp(&self) -> Option<f64> {
        self.release_timestamp
    }

    /// The HIL time now (module docs), once released.
    pub fn hil_time_now(&self) -> Option<f64> {
        self.log.hil_time(Instant::now())
    }

    /// The HIL time of the abort, if the session aborted after the release.
    pub fn abort_time(&self) -> Option<f64> {
        self.abort_time
    }

    /// The robot's last status.
    pub fn robot_status(&self) -> Option<RobotStatus> {
        self.robot_status
    }

    /// Datagram counters so far.
    pub fn counts(&self) -> SessionCounts {
        self.counts
    }

    /// Waits for the next fresh pose (within the connect timeout). When none comes, the error
    /// says why: no frames at all, frames without the configured rigid body (naming the ids
    /// seen), or the body never tracked.
    pub fn wait_pose(&mut self) -> Result<MocapPose, SessionError> {
        let deadline = Instant::now() + self.cfg.connect_timeout;
        let since = Instant::now();
        if self.pump(deadline, |s| {
            s.last_pose.is_some_and(|p| p.received_at >= since)
        })? {
            self.log.flush();
            self.counts.poses += 1;
            return Ok(self.last_pose.expect("checked above"));
        }
        self.log.flush();
        let id = self.cfg.rigid_body_id;
        let parsed = self.counts.mocap_received - self.counts.mocap_rejected;
        if parsed > 0 && !self.ids_seen.contains(&id) {
            let mut seen = self.ids_seen.clone();
            seen.sort_unstable();
            return Err(SessionError::RigidBodyNotStreamed {
                id,
                seen,
                frames: parsed,
            });
        }
        if self.body_untracked > 0 {
            return Err(SessionError::RigidBodyNotTracked {
                id,
                frames: self.body_untracked,
            });
        }
        Err(SessionError::Timeout {
            what: "mocap frame with a tracked rigid body",
            timeout: self.cfg.connect_timeout,
        })
    }

    /// Listens for `window` before the robot is armed (state `Connected`) and pings the robot
    /// every `ping_period`: counts the frames, the rigid body's presence and tracking, the
    /// pongs (round trip and clock offset) and the statuses, for the pre-flight check. Waits
    /// up to `grace` after the window for the last pongs. Nothing is armed or commanded; pings
    /// are answered by the robot in any state (PROTOCOL.md). The sockets are polled without
    /// blocking (100 µs sleeps while idle), so round trips are measured to about 0.1 ms.
    pub fn probe(
        &mut self,
        window: Duration,
        ping_period: Duration,
        grace: Duration,
    ) -> Result<ProbeReport, SessionError> {
        if self.state != SessionState::Connected {
            return Err(SessionError::WrongState {
                op: "probe",
                state: self.state,
            });
        }
        self.probe = Some(ProbeReport {
            window,
            server: self.server.clone(),
            ..ProbeReport::default()
        });
        let result = self.probe_loop(window, ping_period.max(Duration::from_micros(100)), grace);
        self.log.flush();
        let mut report = self.probe.take().unwrap_or_default();
        result?;
        let mut ids = self.ids_seen.clone();
        ids.sort_unstable();
        report.ids_seen = ids;
        report.last_pose = self.last_pose;
        Ok(report)
    }

    fn probe_loop(
        &mut self,
        window: Duration,
        ping_period: Duration,
        grace: Duration,
    ) -> Result<(), SessionError> {
        self.set_data_blocking(false)?;
        let start = Instant::now();
        let end = start + window;
        let mut next_ping = start;
        let mut last_ping_seq = None;
        loop {
            self.check_operator()?;
            let now = Instant::now();
            if now < end && now >= next_ping {
                self.send(Message::Ping)?;
                last_ping_seq = Some(self.seq);
                if let Some(p) = &mut self.probe {
                    p.pings += 1;
                }
                next_ping += ping_period;
            }
            let answered_last = self
                .probe
                .as_ref()
                .is_some_and(|p| p.pongs.len() as u64 == p.pings && last_ping_seq.is_some());
            if now >= end && (answered_last || now >= end + grace) {
                return Ok(());
            }
            let mut busy = false;
            match self.data.recv_from(&mut self.buf) {
                Ok((n, _)) => {
                    self.take_datagram(n)?;
                    busy = true;
                }
                Err(e) if is_timeout(&e) => {}
                Err(e) => return Err(e.into()),
            }
            let before = self.counts.status_received;
            self.drain_status();
            busy |= self.counts.status_received != before;
            if !busy {
                std::thread::sleep(Duration::from_micros(100));
            }
        }
    }

    /// Arms the robot (motor enabled, still held); waits for its acknowledgement. With
    /// [`SessionConfig::release_check`], the last pose (or the next, if none came yet) must be
    /// the expected release attitude: otherwise the session aborts
    /// ([`AbortReason::PoseRefused`]) and the robot is never armed.
    pub fn arm(&mut self) -> Result<(), SessionError> {
        if self.state != SessionState::Connected {
            return Err(SessionError::WrongState {
                op: "arm",
                state: self.state,
            });
        }
        if let Some(check) = self.cfg.release_check {
            let pose = match self.last_pose {
                Some(p) => p,
                None => self.wait_pose()?,
            };
            if let Some(reason) = check.verify(pose.q) {
                return Err(self.abort(reason));
            }
        }
        self.request(Message::Arm, "arm acknowledgement", |s| {
            s.state == RobotState::Armed
        })?;
        self.state = SessionState::Armed;
        Ok(())
    }

    /// Keeps the session alive for `duration` without control (e.g. armed, before the release):
    /// a heartbeat every 20 ms feeds the robot's watchdog, frames and status are received and
    /// logged. Returns early with an abort on an operator stop.
    pub fn idle(&mut self, duration: Duration) -> Result<(), SessionError> {
        if matches!(self.state, SessionState::Done | SessionState::Aborted) {
            return Err(SessionError::WrongState {
                op: "idle",
                state: self.state,
            });
        }
        let end = Instant::now() + duration;
        while Instant::now() < end {
            self.check_operator()?;
            if self.state != SessionState::Connected {
                self.send(Message::Heartbeat)?;
            }
            let next = (Instant::now() + Duration::from_millis(20)).min(end);
            self.pump(next, |_| false)?;
            self.log.flush();
        }
        Ok(())
    }

    /// Releases the robot; waits for the acknowledgement and the next fresh pose, which it
    /// returns. The control loop starts: call [`HilSession::step`] once per pose.
    pub fn release(&mut self) -> Result<MocapPose, SessionError> {
        if self.state != SessionState::Armed {
            return Err(SessionError::WrongState {
                op: "release",
                state: self.state,
            });
        }
        self.request(Message::Release, "release acknowledgement", |s| {
            s.flags & status_flags::RELEASED != 0
        })?;
        self.state = SessionState::Control;
        let since = Instant::now();
        let deadline = since + self.cfg.mocap_timeout;
        if !self.pump(deadline, |s| {
            s.last_pose.is_some_and(|p| p.received_at >= since)
        })? {
            let age = self.pose_age(Instant::now());
            return Err(self.abort(AbortReason::MocapStale { age }));
        }
        self.last_command_at = None;
        self.held = 0;
        self.slot_at = self.last_pose.map(|p| p.received_at);
        self.counts.poses += 1;
        Ok(self.last_pose.expect("checked above"))
    }

    /// The HIL time of the `k`-th slot after the last fresh pose (k = 0: its own time): that
    /// plus `k` nominal periods, in whole ns; 0 before any pose has a time.
    fn slot_time(&self, k: u32) -> f64 {
        let last = self.last_pose.and_then(|p| p.time).unwrap_or(0.0);
        if k == 0 {
            last
        } else {
            whole_ns(last + f64::from(k) / self.cfg.mocap_rate_hz)
        }
    }

    /// How long after the last fresh pose's arrival the `k`-th held slot is due:
    /// `(k + hold_margin) / mocap_rate_hz`.
    fn hold_wait(&self, k: u32) -> Duration {
        Duration::from_secs_f64((f64::from(k) + self.cfg.hold_margin) / self.cfg.mocap_rate_hz)
    }

    fn pose_age(&self, now: Instant) -> Duration {
        self.last_pose
            .map(|p| now.saturating_duration_since(p.received_at))
            .unwrap_or_else(|| now - self.start)
    }

    /// One control step: sends `omega_cmd` (computed from the last pose), then returns the next
    /// pose: the next fresh one, or with [`LostFrames::Hold`], when none came by the k-th held
    /// slot's instant (`last fresh pose's arrival + (k + hold_margin) / mocap_rate_hz`), the
    /// last fresh pose held at the k-th instant of the mocap grid after it
    /// ([`MocapPose::held`]). A fresh pose is awaited until `last fresh pose + mocap_timeout`;
    /// aborts (motor stop sent) on stale mocap, a lost link, a stopped robot or an operator stop.
    pub fn step(&mut self, omega_cmd: [f64; 3]) -> Result<MocapPose, SessionError> {
        if !matches!(self.state, SessionState::Control | SessionState::Fired) {
            return Err(SessionError::WrongState {
                op: "step",
                state: self.state,
            });
        }
        self.check_operator()?;
        let now = Instant::now();
        let age = self.pose_age(now);
        if age > self.cfg.mocap_timeout {
            return Err(self.abort(AbortReason::MocapStale { age }));
        }
        let cmd = omega_cmd.map(|v| if v.is_finite() { v as f32 } else { 0.0 });
        let sent = match self.send(Message::Command { omega_cmd: cmd }) {
            Ok(t) => t,
            Err(e) => return Err(self.abort(AbortReason::Io(e.to_string()))),
        };
        self.counts.commands_sent += 1;
        if let Some(at) = self.slot_at {
            let lat = sent.saturating_duration_since(at);
            self.latency.push(lat);
            if lat > self.cfg.overrun_budget {
                self.overruns += 1;
            }
        }
        if let Some(prev) = self.last_command_at {
            let period = sent - prev;
            self.period.push(period);
            let nominal = 1e6 / self.cfg.mocap_rate_hz;
            self.jitter
                .push_us((period.as_secs_f64() * 1e6 - nominal).abs());
        }
        self.last_command_at = Some(sent);
        if self.fire_pending {
            if self
                .robot_status
                .is_some_and(|s| s.flags & status_flags::GEAR_FIRED != 0)
            {
                self.fire_pending = false;
            } else if let Err(e) = self.send(Message::Fire) {
                return Err(self.abort(AbortReason::Io(e.to_string())));
            }
        }
        self.log.flush();

        let fresh_at = self.last_pose.map(|p| p.received_at).unwrap_or(now);
        let stale_at = fresh_at + self.cfg.mocap_timeout;
        // The instant the next slot is held, if it comes before the staleness limit.
        let hold_at = (self.cfg.lost_frames == LostFrames::Hold)
            .then(|| fresh_at + self.hold_wait(self.held + 1))
            .filter(|&h| h < stale_at);
        let fresh = |s: &Self| s.last_pose.is_some_and(|p| p.received_at > sent);
        let mut got = self.pump(hold_at.unwrap_or(stale_at), fresh);
        if matches!(got, Ok(false)) && hold_at.is_some() {
            // What is already queued still counts (the wait may have overslept its deadline).
            got = self.take_queued(fresh);
        }
        let got = match got {
            Ok(g) => g,
            Err(e) => return Err(self.abort(AbortReason::Io(e.to_string()))),
        };
        let now = Instant::now();
        let fresh = match self.last_pose {
            Some(p) if got || hold_at.is_some() => p,
            _ => {
                let age = self.pose_age(now);
                return Err(self.abort(AbortReason::MocapStale { age }));
            }
        };
        if let Some(s) = self.robot_status {
            if s.state == RobotState::Stopped {
                return Err(self.abort(AbortReason::RobotStopped { flags: s.flags }));
            }
        }
        let status_age = self
            .last_status_at
            .map(|t| now - t)
            .unwrap_or_else(|| now - self.start);
        if status_age > self.cfg.status_timeout {
            return Err(self.abort(AbortReason::LinkLost { age: status_age }));
        }
        if got {
            self.counts.poses += 1;
            self.slot_at = Some(fresh.received_at);
            return Ok(fresh);
        }
        self.held += 1;
        self.counts.held_slots += 1;
        self.slot_at = Some(now);
        let time = self.slot_time(self.held);
        self.log.line_at(
            now,
            Some(time),
            "event",
            "session",
            "held",
            fresh.frame_number as i64,
            0,
            "held",
            &[f64::from(self.held)],
        );
        Ok(MocapPose {
            time: Some(time),
            held: self.held,
            ..fresh
        })
    }

    /// Fires the landing gear, only on a fresh pose (the last fresh pose's age within the mocap
    /// timeout, at a held slot too; otherwise the session aborts and nothing is fired). The fire
    /// frame is repeated with each step until the robot reports the gear fired.
    pub fn fire(&mut self) -> Result<(), SessionError> {
        if self.state != SessionState::Control {
            return Err(SessionError::WrongState {
                op: "fire",
                state: self.state,
            });
        }
        let age = self.pose_age(Instant::now());
        if age > self.cfg.mocap_timeout {
            return Err(self.abort(AbortReason::MocapStale { age }));
        }
        if let Err(e) = self.send(Message::Fire) {
            return Err(self.abort(AbortReason::Io(e.to_string())));
        }
        self.log.flush();
        self.fire_pending = true;
        self.state = SessionState::Fired;
        Ok(())
    }

    fn send_stop(&mut self, reason: StopReason) {
        for _ in 0..self.cfg.stop_repeats.max(1) {
            if let Ok(t) = self.send(Message::Stop { reason }) {
                self.stop_sent_at.get_or_insert(t);
            }
        }
        self.log.flush();
    }

    /// Aborts: motor stop is sent at once; returns the error to hand to the caller. The abort
    /// is logged with its HIL time, which [`HilSession::abort_time`] reports.
    pub fn abort(&mut self, reason: AbortReason) -> SessionError {
        if !matches!(self.state, SessionState::Done | SessionState::Aborted) {
            self.send_stop(reason.stop_reason());
            let now = Instant::now();
            let t_hil = self.log.hil_time(now);
            self.abort_time = t_hil;
            self.state = SessionState::Aborted;
            self.abort_reason = Some(reason.clone());
            self.log.line_at(
                now,
                t_hil,
                "event",
                "session",
                "abort",
                0,
                0,
                &reason.to_string().replace(',', ";"),
                &[],
            );
            self.log.flush();
        }
        SessionError::Aborted(self.abort_reason.clone().unwrap_or(reason))
    }

    /// Ends the session normally: motor stop is sent.
    pub fn finish(&mut self) {
        if !matches!(self.state, SessionState::Done | SessionState::Aborted) {
            self.send_stop(StopReason::Done);
            self.state = SessionState::Done;
        }
    }

    /// Closes the session: stops it if still running, receives what is still in flight until
    /// nothing arrived for `quiet` (at most `quiet` + 100 ms: a server that keeps streaming is
    /// not waited for), flushes the log and reports.
    pub fn close(mut self, quiet: Duration) -> Result<SessionReport, SessionError> {
        self.finish();
        let bound = Instant::now() + quiet + Duration::from_millis(100);
        let mut last = Instant::now();
        while Instant::now() < bound && last.elapsed() < quiet {
            let before = self.counts.mocap_received
                + self.counts.status_received
                + self.counts.natnet_other_received;
            let until = (Instant::now() + Duration::from_millis(2)).min(bound);
            self.pump(until, |_| false)?;
            let after = self.counts.mocap_received
                + self.counts.status_received
                + self.counts.natnet_other_received;
            if after != before {
                last = Instant::now();
            }
        }
        self.log.flush();
        if let Some(out) = self.log.out.take() {
            out.into_inner()
                .map_err(|e| SessionError::Log {
                    path: self.log.path.clone(),
                    source: e.into_error(),
                })?
                .sync_all()
                .map_err(|source| SessionError::Log {
                    path: self.log.path.clone(),
                    source,
                })?;
        }
        Ok(SessionReport {
            state: self.state,
            abort_reason: self.abort_reason.clone(),
            abort_time: self.abort_time,
            release_timestamp: self.release_timestamp,
            stop_sent_at: self.stop_sent_at,
            last_fresh_pose_at: self.last_pose.map(|p| p.received_at),
            timing: self.timing(),
            counts: self.counts,
            status_filter: self.filter.counts(),
            robot: self.robot_status,
            natnet_version: self.version,
            lost_frames: self.cfg.lost_frames,
            hold_margin: self.cfg.hold_margin,
            log_lines: self.log.lines,
        })
    }

    /// Loop timing so far.
    pub fn timing(&self) -> TimingReport {
        TimingReport {
            period: self.period.summary(),
            jitter: self.jitter.summary(),
            latency: self.latency.summary(),
            overruns: self.overruns,
        }
    }
}

/// Waits until a datagram is queued on either socket, or for `timeout`: poll(2), whose timeout
/// is kept to tens of µs (a socket's receive timeout is rounded up to the kernel tick, 10 ms and
/// more on some hosts), so a near deadline (a held slot's, a few ms away) is met without
/// sleeping in slices. A failed or interrupted poll returns early: the caller loops.
fn wait_readable(data: &UdpSocket, robot: &UdpSocket, timeout: Duration) {
    use rustix::event::{poll, PollFd, PollFlags, Timespec};
    let timeout = Timespec::try_from(timeout).unwrap_or(Timespec {
        tv_sec: 0,
        tv_nsec: 200_000,
    });
    let mut fds = [
        PollFd::new(data, PollFlags::IN),
        PollFd::new(robot, PollFlags::IN),
    ];
    let _ = poll(&mut fds, Some(&timeout));
}

/// Nothing arrived yet: a timeout, or a signal (Ctrl-C) interrupting the wait. Either way the
/// caller loops, re-checking its deadline and the operator-stop flag.
fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::Interrupted
    )
}
