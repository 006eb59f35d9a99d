//! The hardware-in-the-loop unit: the plant slot of a system filled by the real robot (or its
//! emulator) through `harpoon_hil`'s session: OptiTrack NatNet poses in, robot command frames
//! out. It exposes the plant FMU's variable names (DESIGN section 7) so a system swaps
//! `fmu = "harpoon_plant.fmu"` for `kind = "hil"` and nothing else changes.
//!
//! The loop is paced by the motion capture: `do_step` sends the command and waits for the next
//! pose (the step size should be the mocap period). The unit's time is the motion capture's:
//! the NatNet frame timestamp of the pose it holds minus the release frame's, plus the start
//! time ([`SimulationUnit::paced_time`]); the master ends every other unit's step there, and the
//! times of `results.csv` and `summary.json` are those of the session log's `t_hil_s` column.
//! A lost frame (`[unit.hil] lost_frames`): with `"hold"` (the default) the step ends at the lost
//! frame's instant on the mocap grid, 7.5 ms after the last pose arrived at 200 Hz (`hold_margin`,
//! default half a period past the frame's due time), with that
//! pose held (its values repeated bit for bit, `mocap_age` growing, `frame_number` the held
//! pose's), so the controller decides at every mocap period; a frame later than its held slot
//! is dropped. With `"wait"` the step waits for the next frame: a lost frame makes a step of two
//! periods for the controller. `summary.json` counts the held slots and the late frames
//! (`counts.held_slots`, `counts.mocap_late`).
//!
//! Before the release the pose must be the expected release attitude (`release_attitude_deg`,
//! within `release_tolerance_deg`), else the robot is neither armed nor released. A stale or
//! missing pose (> 50 ms), a lost link, a stopped robot or an operator stop (Ctrl-C) aborts the
//! session: the motor stop is commanded, the gear is never fired on stale data, and the run ends
//! early with the reason, its log complete; the results are written, and the unit's
//! [`SimulationUnit::failure`] gives the CLI its error ([`HilFailure`], exit codes 8 to 11;
//! signals keep 130 / 143).
//!
//! With `emulate = true` the unit starts `harpoon-emu`'s emulator in-process on loopback; the
//! gear and momentum outputs (`gear_hit`, `gear_hit_angle`, `t_hit`, `L_x/y/z`) are then the
//! emulator's ground truth (`t_hit` on the HIL time axis). A real robot has no such sensors: they
//! read false / NaN, and summaries report them as null ([`SimulationUnit::measures`]).

use crate::error::{Error, HilFailure, Result};
use crate::fmi2::model_description::{Causality, VariableType};
use crate::fmi2::StepStatus;
use crate::unit::{SimulationUnit, UnitVariable};
use harpoon_hil::emu::{self, EmulatorConfig, EmulatorHandle, RobotSide};
use harpoon_hil::faults::{FaultSettings, Faults};
use harpoon_hil::natnet::UpAxis;
use harpoon_hil::plant_unit::{HilPlant, INPUTS, OUTPUTS};
use harpoon_hil::preflight::{CheckKind, PreflightLimits, PreflightReport};
use harpoon_hil::session::{
    AbortReason, LostFrames, ReleaseCheck, SessionConfig, SessionError, SessionReport, SessionState,
};
use harpoon_interface::plant;
use serde::Deserialize;
use std::net::{Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Outputs only the emulator can provide (its plant's ground truth), after the session's own.
const GROUND_TRUTH: [&str; 6] = [
    plant::GEAR_HIT,
    plant::GEAR_HIT_ANGLE,
    plant::T_HIT,
    plant::L[0],
    plant::L[1],
    plant::L[2],
];

/// Boolean variables among the inputs and outputs.
const BOOLEANS: [&str; 3] = [plant::FIRE, plant::GEAR_FIRED, plant::GEAR_HIT];

/// The `[unit.hil]` table of a system file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HilSpec {
    /// NatNet server command address, `host:port` (Motive: port 1510). Not used with `emulate`.
    #[serde(default)]
    pub natnet_server: Option<String>,
    /// The robot's link address, `host:port`. Not used with `emulate`.
    #[serde(default)]
    pub robot: Option<String>,
    /// Local IPv4 address to bind (default 127.0.0.1; the host's address on the robot's network
    /// for a real session).
    #[serde(default)]
    pub local: Option<String>,
    /// Receive the frames from this multicast group, `group:port` (Motive's default
    /// transmission: `"239.255.42.99:1511"`); absent: Motive set to unicast.
    #[serde(default)]
    pub multicast: Option<String>,
    /// Streaming id of the robot's rigid body in Motive.
    #[serde(default = "default_rigid_body")]
    pub rigid_body_id: i32,
    /// The robot's rigid body by its name in Motive (case-sensitive): the session asks for the
    /// data descriptions and takes the id from them; with `rigid_body_id` too, both must agree.
    #[serde(default)]
    pub rigid_body: Option<String>,
    /// Up axis of the stream: `"y"` (Motive's default) or `"z"`.
    #[serde(default = "default_up")]
    pub up_axis: String,
    /// Nominal motion-capture rate (Hz).
    #[serde(default = "default_rate")]
    pub mocap_rate_hz: f64,
    /// Session log (CSV of every frame in and out), relative to the output directory
    /// (default `session.csv`).
    #[serde(default)]
    pub log: Option<String>,
    /// Start the robot emulator in-process on loopback instead of talking to a robot.
    #[serde(default)]
    pub emulate: bool,
    /// Fault injection of the emulator.
    #[serde(default)]
    pub emulator: EmulatorSpec,
    /// The attitude expected before the release, `[roll, pitch, yaw]` (deg, ZYX, world Z up).
    /// Default upright, `[0, 0, 0]`: the harpoon-v2 release (DESIGN section 6). With `emulate`
    /// the emulator's robot starts there.
    #[serde(default)]
    pub release_attitude_deg: [f64; 3],
    /// Largest angle (deg) between the pose before the release and `release_attitude_deg`;
    /// beyond it the robot is neither armed nor released (default 30).
    #[serde(default = "default_release_tolerance")]
    pub release_tolerance_deg: f64,
    /// The pre-flight check (`[unit.hil.preflight]`), which `run` does before it arms.
    #[serde(default)]
    pub preflight: PreflightSpec,
    /// What the loop does at a lost motion-capture frame: `"hold"` (default: it steps at the
    /// lost frame's instant with the last pose held, on the mocap's schedule) or `"wait"` (it
    /// waits for the next frame: a step of two periods).
    #[serde(default = "default_lost_frames")]
    pub lost_frames: String,
    /// With `lost_frames = "hold"`: how long past a frame's due time (mocap periods, in (0, 1))
    /// the loop waits for it before it holds the slot; default 0.5. A shorter wait sends the
    /// held command sooner after its slot (the controller predicts from the slot's instant);
    /// a frame that comes after its slot was held is dropped as late, so a stream whose
    /// arrivals jitter by more than the margin loses more frames.
    #[serde(default = "default_hold_margin")]
    pub hold_margin: f64,
}

impl HilSpec {
    /// Checks every field of `[unit.hil]`, `[unit.hil.preflight]`, `[unit.hil.emulator]` and
    /// `[unit.hil.emulator.plant]` (what `harpoon-emu` checks for the same settings); the error
    /// names the table, the field, the value and what it should be. The system file runs it,
    /// so that the error also names the file.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if parse_up_axis(&self.up_axis).is_none() {
            return Err(format!(
                "[unit.hil] up_axis = \"{}\": use \"y\" (Motive's default) or \"z\"",
                self.up_axis
            ));
        }
        if let Some(a) = self.emulator.up_axis.as_deref() {
            if parse_up_axis(a).is_none() {
                return Err(format!(
                    "[unit.hil.emulator] up_axis = \"{a}\": use \"y\" or \"z\""
                ));
            }
        }
        self.preflight.checked()?;
        self.lost_frames()?;
        self.hold_margin()?;
        if !SessionConfig::MOCAP_RATES_HZ.contains(&self.mocap_rate_hz) {
            return Err(format!(
                "[unit.hil] mocap_rate_hz = {} must be a rate from 1 to 10000 Hz (Motive's camera \
                 rate)",
                self.mocap_rate_hz
            ));
        }
        if self.release_attitude_deg.iter().any(|a| !a.is_finite()) {
            return Err(format!(
                "[unit.hil] release_attitude_deg = {:?} must be finite [roll, pitch, yaw] in deg",
                self.release_attitude_deg
            ));
        }
        if !(self.release_tolerance_deg > 0.0 && self.release_tolerance_deg <= 180.0) {
            return Err(format!(
                "[unit.hil] release_tolerance_deg = {} must be in (0, 180] deg",
                self.release_tolerance_deg
            ));
        }
        let emu = &self.emulator;
        emu.settings()
            .validate()
            .map_err(|e| format!("[unit.hil.emulator] {e}"))?;
        emu.robot_side.parse::<RobotSide>().map_err(|e| {
            format!(
                "[unit.hil.emulator] robot_side = \"{}\": {e}",
                emu.robot_side
            )
        })?;
        harpoon_hil::faults::check_probability("frame_loss", emu.frame_loss)
            .map_err(|e| format!("[unit.hil.emulator] {e}"))?;
        if !(emu.noise_deg.is_finite() && emu.noise_deg >= 0.0) {
            return Err(format!(
                "[unit.hil.emulator] noise_deg = {}: must be an angle >= 0 deg",
                emu.noise_deg
            ));
        }
        emu::plant_with(emu.plant.iter().map(|(n, v)| (n.as_str(), *v)))
            .map_err(|e| format!("[unit.hil.emulator.plant] {e}"))?;
        Ok(())
    }

    /// The `lost_frames` setting; an unknown value is an error naming the field, the value and
    /// the values allowed.
    pub fn lost_frames(&self) -> std::result::Result<LostFrames, String> {
        self.lost_frames
            .parse()
            .map_err(|e| format!("[unit.hil] lost_frames = \"{}\": {e}", self.lost_frames))
    }

    /// The `hold_margin` setting; outside (0, 1) an error naming the field, the value and the
    /// range.
    pub fn hold_margin(&self) -> std::result::Result<f64, String> {
        let m = self.hold_margin;
        if SessionConfig::valid_hold_margin(m) {
            Ok(m)
        } else {
            Err(format!(
                "[unit.hil] hold_margin = {m} must be a fraction of a mocap period in (0, 1): a \
                 lost frame's slot is held after the frame was due and before the next one is \
                 (default {})",
                SessionConfig::DEFAULT_HOLD_MARGIN
            ))
        }
    }
}

fn default_lost_frames() -> String {
    LostFrames::default().name().into()
}

fn default_hold_margin() -> f64 {
    SessionConfig::DEFAULT_HOLD_MARGIN
}

/// The pre-flight check's settings (`[unit.hil.preflight]`; [`harpoon_hil::preflight`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PreflightSpec {
    /// Whether `run` checks before it arms (default true; `run --skip-preflight` turns it
    /// off for one run).
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// How long the check listens and pings (s, default 1).
    #[serde(default = "default_preflight_window")]
    pub window_s: f64,
    /// Largest link round trip p99 (ms, default 10).
    #[serde(default = "default_max_round_trip")]
    pub max_round_trip_ms: f64,
}

impl Default for PreflightSpec {
    fn default() -> Self {
        Self {
            enabled: true,
            window_s: default_preflight_window(),
            max_round_trip_ms: default_max_round_trip(),
        }
    }
}

impl PreflightSpec {
    /// The limits of unit `unit`, after checking the values.
    pub fn limits(&self, unit: &str) -> Result<PreflightLimits> {
        self.checked().map_err(|e| bad(unit, e))
    }

    /// The limits; an error names the field and the value.
    fn checked(&self) -> std::result::Result<PreflightLimits, String> {
        if !(self.window_s.is_finite() && (0.05..=60.0).contains(&self.window_s)) {
            return Err(format!(
                "[unit.hil.preflight] window_s = {} must be between 0.05 and 60 s",
                self.window_s
            ));
        }
        if !(self.max_round_trip_ms.is_finite() && self.max_round_trip_ms > 0.0) {
            return Err(format!(
                "[unit.hil.preflight] max_round_trip_ms = {} must be a positive time",
                self.max_round_trip_ms
            ));
        }
        Ok(PreflightLimits {
            window: Duration::from_secs_f64(self.window_s),
            max_round_trip: Duration::from_secs_f64(self.max_round_trip_ms * 1e-3),
            ..PreflightLimits::default()
        })
    }
}

fn default_true() -> bool {
    true
}
fn default_preflight_window() -> f64 {
    1.0
}
fn default_max_round_trip() -> f64 {
    10.0
}

/// Fault injection of the in-process emulator (`[unit.hil.emulator]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmulatorSpec {
    /// Probability of losing a datagram, on every channel.
    #[serde(default)]
    pub loss: f64,
    /// Probability of corrupting a datagram, on every channel.
    #[serde(default)]
    pub corrupt: f64,
    /// Uniform random delay in [0, jitter] (ms) on the mocap frames.
    #[serde(default)]
    pub jitter_ms: f64,
    /// Mocap dropout windows `[start, end]` in seconds after the release.
    #[serde(default)]
    pub dropouts: Vec<[f64; 2]>,
    /// Robot-link dropout windows `[start, end]` in seconds after the release: the host's
    /// frames are lost and no status is sent (the robot's watchdog then stops the motor).
    #[serde(default)]
    pub link_dropouts: Vec<[f64; 2]>,
    /// Fault generator seed.
    #[serde(default)]
    pub seed: u64,
    /// Which code runs the emulated robot's side of the link: `"rust"` (default, the
    /// emulator's own) or `"c"` (the firmware's `hil/firmware/harpoon_link.c`).
    #[serde(default = "default_robot_side")]
    pub robot_side: String,
    /// Extra command-to-motion delay of the emulated robot (ms): every host frame reaches it
    /// this much later.
    #[serde(default)]
    pub delay_ms: f64,
    /// Motion-capture attitude noise, standard deviation per body axis (deg).
    #[serde(default)]
    pub noise_deg: f64,
    /// Probability of losing a motion-capture frame (on top of `loss`, which acts on every
    /// channel).
    #[serde(default)]
    pub frame_loss: f64,
    /// `[unit.hil.emulator.plant]`: the emulated robot's parameters where they differ from
    /// harpoon-v2 (the plant FMU's names, e.g. `servo_kv = 4e-4`).
    #[serde(default)]
    pub plant: std::collections::BTreeMap<String, f64>,
    /// The up axis the emulator streams, `"y"` or `"z"` (default: the unit's `up_axis`);
    /// another one than the unit's emulates Motive set up differently from the system file.
    #[serde(default)]
    pub up_axis: Option<String>,
    /// The streaming id the emulator gives the robot's rigid body (default: the unit's
    /// `rigid_body_id`); another one emulates a wrong id in the system file.
    #[serde(default)]
    pub rigid_body_id: Option<i32>,
}

fn default_robot_side() -> String {
    RobotSide::Rust.name().into()
}

impl Default for EmulatorSpec {
    fn default() -> Self {
        Self {
            loss: 0.0,
            corrupt: 0.0,
            jitter_ms: 0.0,
            dropouts: Vec::new(),
            link_dropouts: Vec::new(),
            seed: 0,
            robot_side: default_robot_side(),
            delay_ms: 0.0,
            noise_deg: 0.0,
            frame_loss: 0.0,
            plant: Default::default(),
            up_axis: None,
            rigid_body_id: None,
        }
    }
}

impl EmulatorSpec {
    /// The settings in `harpoon_hil`'s form, for its one validation
    /// ([`FaultSettings::validate`], shared with `harpoon-emu`).
    pub fn settings(&self) -> FaultSettings {
        let windows = |w: &[[f64; 2]]| w.iter().map(|w| (w[0], w[1])).collect();
        FaultSettings {
            loss: self.loss,
            corrupt: self.corrupt,
            jitter_ms: self.jitter_ms,
            delay_ms: self.delay_ms,
            dropouts: windows(&self.dropouts),
            link_dropouts: windows(&self.link_dropouts),
            ..FaultSettings::default()
        }
    }
}

fn default_rigid_body() -> i32 {
    1
}
fn default_up() -> String {
    "y".into()
}
fn default_rate() -> f64 {
    200.0
}
fn default_release_tolerance() -> f64 {
    30.0
}

/// Why a session ended badly: the CLI's error (kind, reason) and the signal, if one stopped it.
#[derive(Debug, Clone)]
struct Failure {
    kind: HilFailure,
    detail: String,
    signal: Option<crate::stop::Signal>,
}

/// The name of a failure kind in `summary.json`.
fn kind_name(kind: HilFailure) -> &'static str {
    match kind {
        HilFailure::Connect => "connect",
        HilFailure::MocapLost => "mocap_lost",
        HilFailure::RobotLink => "robot_link",
        HilFailure::PoseRefused => "pose_refused",
        HilFailure::Operator => "operator",
    }
}

/// The failure kind of a session abort.
fn abort_kind(reason: &AbortReason) -> HilFailure {
    match reason {
        AbortReason::MocapStale { .. } => HilFailure::MocapLost,
        AbortReason::LinkLost { .. } | AbortReason::RobotStopped { .. } | AbortReason::Io(_) => {
            HilFailure::RobotLink
        }
        AbortReason::Operator => HilFailure::Operator,
        AbortReason::PoseRefused { .. } => HilFailure::PoseRefused,
    }
}

/// The reason of an abort at run time `at` (none: before the release), for the headline.
fn abort_detail(
    reason: &AbortReason,
    at: Option<f64>,
    signal: Option<crate::stop::Signal>,
) -> String {
    let at = at.map(|t| format!(" at t = {t:.3} s")).unwrap_or_default();
    let what = match reason {
        AbortReason::PoseRefused { .. } => return reason.to_string(),
        AbortReason::MocapStale { age } => format!(
            "no fresh tracked pose for {:.1} ms",
            age.as_secs_f64() * 1e3
        ),
        AbortReason::LinkLost { age } => {
            format!("no robot status for {:.1} ms", age.as_secs_f64() * 1e3)
        }
        AbortReason::RobotStopped { flags } => format!(
            "the robot reports its motor stopped (flags {flags:#04x}{})",
            if flags & harpoon_hil::link::status_flags::WATCHDOG_TRIPPED != 0 {
                ": its watchdog tripped, commands stopped reaching it"
            } else {
                ""
            }
        ),
        AbortReason::Operator => match signal {
            Some(s) => format!("operator stop by {}", s.name()),
            None => "operator stop".into(),
        },
        AbortReason::Io(e) => format!("socket error: {e}"),
    };
    format!("{what}{at}; motor stop commanded")
}

/// The HIL plant unit.
pub struct HilUnit {
    name: String,
    spec: HilSpec,
    log_path: PathBuf,
    vars: Vec<UnitVariable>,
    inputs: [f64; 4],
    emulator: Option<EmulatorHandle>,
    plant: Option<HilPlant>,
    failure: Option<Failure>,
    close_error: Option<String>,
    report: Option<SessionReport>,
    /// The run's start time: HIL time 0 (the release frame).
    start_time: f64,
    /// The time of the pose held: start time + HIL time.
    time: f64,
    /// NatNet timestamp of the release frame.
    release_timestamp: Option<f64>,
    /// The pre-flight check's report, once it ran.
    preflight: Option<PreflightReport>,
}

/// `"y"` or `"z"` (either case).
fn parse_up_axis(text: &str) -> Option<UpAxis> {
    match text {
        "y" | "Y" => Some(UpAxis::Y),
        "z" | "Z" => Some(UpAxis::Z),
        _ => None,
    }
}

/// The failure kind (exit code) of a pre-flight check that failed: what did not answer (the
/// server, the rigid body, the robot) is a connect failure as in a session (8), the release
/// attitude a refused pose (11), a robot that answers badly (slow, rejecting, released, a
/// wrong clock) a robot-link failure (10).
pub fn preflight_failure_kind(kind: CheckKind, report: &PreflightReport) -> HilFailure {
    match kind {
        CheckKind::MotionCapture | CheckKind::RigidBody => HilFailure::Connect,
        CheckKind::ReleaseAttitude => HilFailure::PoseRefused,
        CheckKind::RobotLink | CheckKind::RobotStatus | CheckKind::RobotClock
            if report.link.pongs == 0 && report.robot_status.is_none() =>
        {
            HilFailure::Connect
        }
        CheckKind::RobotLink | CheckKind::RobotStatus | CheckKind::RobotClock => {
            HilFailure::RobotLink
        }
    }
}

fn bad(unit: &str, detail: impl Into<String>) -> Error {
    Error::UnitUnavailable {
        unit: unit.into(),
        detail: detail.into(),
    }
}

fn addr(unit: &str, what: &str, text: Option<&str>) -> Result<SocketAddr> {
    let text = text.ok_or_else(|| {
        bad(
            unit,
            format!("[unit.hil] needs {what} = \"HOST:PORT\" (or emulate = true)"),
        )
    })?;
    text.parse().map_err(|e| {
        bad(
            unit,
            format!("[unit.hil] {what} = \"{text}\" is not HOST:PORT ({e})"),
        )
    })
}

impl HilUnit {
    /// A HIL unit named `name`; `out_dir` is where its session log goes.
    pub fn new(name: &str, spec: HilSpec, out_dir: &Path) -> Result<HilUnit> {
        spec.validate().map_err(|e| bad(name, e))?;
        let mut vars = Vec::new();
        let mut push = |n: &str, causality: Causality| {
            let kind = if BOOLEANS.contains(&n) {
                VariableType::Boolean
            } else {
                VariableType::Real
            };
            vars.push(UnitVariable {
                name: n.into(),
                vr: vars.len() as u32,
                kind,
                causality,
                feedthrough: Vec::new(),
                unit: None,
            });
        };
        for n in INPUTS {
            push(n, Causality::Input);
        }
        for n in OUTPUTS.iter().chain(GROUND_TRUTH.iter()) {
            push(n, Causality::Output);
        }
        let log_path = out_dir.join(spec.log.as_deref().unwrap_or("session.csv"));
        Ok(HilUnit {
            name: name.into(),
            spec,
            log_path,
            vars,
            inputs: [0.0; 4],
            emulator: None,
            plant: None,
            failure: None,
            close_error: None,
            report: None,
            start_time: 0.0,
            time: 0.0,
            release_timestamp: None,
            preflight: None,
        })
    }

    fn up_axis(&self) -> UpAxis {
        parse_up_axis(&self.spec.up_axis).unwrap_or(UpAxis::Y)
    }

    /// The up axis the emulator streams: `[unit.hil.emulator] up_axis`, else the unit's.
    fn emulator_up_axis(&self) -> UpAxis {
        match &self.spec.emulator.up_axis {
            Some(a) => parse_up_axis(a).unwrap_or(UpAxis::Y),
            None => self.up_axis(),
        }
    }

    /// The session's configuration from the spec ([`HilSpec::validate`]d by [`HilUnit::new`];
    /// the conversions below still return their errors rather than assume it).
    fn session_config(&mut self) -> Result<SessionConfig> {
        let release = self.spec.release_attitude_deg.map(f64::to_radians);
        let (server, robot) = if self.spec.emulate {
            let settings = self.spec.emulator.settings();
            let checked = settings
                .faults()
                .map_err(|e| bad(&self.name, format!("[unit.hil.emulator] {e}")))?;
            let faults = Faults {
                loss: checked.loss,
                corrupt: checked.corrupt,
                ..Faults::NONE
            };
            let mut plant = emu::plant_with(
                self.spec
                    .emulator
                    .plant
                    .iter()
                    .map(|(n, v)| (n.as_str(), *v)),
            )
            .map_err(|e| bad(&self.name, format!("[unit.hil.emulator.plant] {e}")))?;
            [plant.roll0, plant.pitch0, plant.yaw0] = release;
            let frame_loss =
                harpoon_hil::faults::check_probability("frame_loss", self.spec.emulator.frame_loss)
                    .map_err(|e| bad(&self.name, format!("[unit.hil.emulator] {e}")))?;
            let config = EmulatorConfig {
                mocap_rate_hz: self.spec.mocap_rate_hz,
                up_axis: self.emulator_up_axis(),
                rigid_body_id: self
                    .spec
                    .emulator
                    .rigid_body_id
                    .unwrap_or(self.spec.rigid_body_id),
                mocap_faults: Faults {
                    jitter: checked.jitter,
                    // Either loss drops a frame.
                    loss: 1.0 - (1.0 - checked.loss) * (1.0 - frame_loss),
                    ..faults
                },
                command_faults: Faults {
                    delay: checked.delay,
                    ..faults
                },
                status_faults: faults,
                mocap_noise: self.spec.emulator.noise_deg.to_radians(),
                dropouts: settings.dropouts,
                link_dropouts: settings.link_dropouts,
                plant,
                seed: self.spec.emulator.seed,
                robot_side: self
                    .spec
                    .emulator
                    .robot_side
                    .parse()
                    .map_err(|e| bad(&self.name, format!("[unit.hil.emulator] {e}")))?,
                ..EmulatorConfig::default()
            };
            let handle = emu::start(config)
                .map_err(|e| bad(&self.name, format!("cannot start the emulator: {e}")))?;
            let pair = (handle.natnet_command_addr(), handle.robot_addr());
            self.emulator = Some(handle);
            pair
        } else {
            (
                addr(
                    &self.name,
                    "natnet_server",
                    self.spec.natnet_server.as_deref(),
                )?,
                addr(&self.name, "robot", self.spec.robot.as_deref())?,
            )
        };
        let mut cfg = SessionConfig::new(server, robot);
        if let Some(local) = &self.spec.local {
            cfg.local = local.parse::<Ipv4Addr>().map_err(|e| {
                bad(
                    &self.name,
                    format!("[unit.hil] local = \"{local}\" is not an IPv4 address ({e})"),
                )
            })?;
        }
        if let Some(m) = &self.spec.multicast {
            cfg.multicast = Some(m.parse::<std::net::SocketAddrV4>().map_err(|e| {
                bad(
                    &self.name,
                    format!("[unit.hil] multicast = \"{m}\" is not GROUP:PORT ({e}); Motive: 239.255.42.99:1511"),
                )
            })?);
        }
        cfg.rigid_body_id = self.spec.rigid_body_id;
        if let Some(name) = &self.spec.rigid_body {
            if name.is_empty() || name.contains('\0') {
                return Err(bad(
                    &self.name,
                    format!("[unit.hil] rigid_body = {name:?}: give the rigid body's name as Motive shows it"),
                ));
            }
            cfg.rigid_body_name = Some(name.clone());
        }
        cfg.up_axis = self.up_axis();
        cfg.mocap_rate_hz = self.spec.mocap_rate_hz;
        cfg.lost_frames = self.spec.lost_frames().map_err(|e| bad(&self.name, e))?;
        cfg.hold_margin = self.spec.hold_margin().map_err(|e| bad(&self.name, e))?;
        cfg.release_check = Some(ReleaseCheck {
            attitude: release,
            tolerance: self.spec.release_tolerance_deg.to_radians(),
        });
        if let Some(dir) = self.log_path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| Error::output(dir, e))?;
        }
        cfg.log_path = Some(self.log_path.clone());
        Ok(cfg)
    }

    /// The [`GROUND_TRUTH`] outputs, in that order, from one emulator snapshot; `t_hit` on
    /// the run's time axis (the emulator's plant counts from the instant it was released, the
    /// run from the release frame).
    fn ground_truth(&self) -> [f64; GROUND_TRUTH.len()] {
        let Some(e) = &self.emulator else {
            return [0.0, f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN];
        };
        let snap = e.snapshot();
        let o = snap.outputs;
        let offset = match (snap.events.released_at_timestamp, self.release_timestamp) {
            (Some(released), Some(frame)) => released - frame,
            _ => 0.0,
        };
        [
            f64::from(u8::from(o.gear_hit)),
            o.gear_hit_angle,
            if o.gear_hit {
                self.start_time + o.t_hit + offset
            } else {
                o.t_hit
            },
            o.l[0],
            o.l[1],
            o.l[2],
        ]
    }

    /// The value of `vr`; `truth` caches one emulator snapshot for the whole get call.
    fn value(&self, vr: u32, truth: &mut Option<[f64; GROUND_TRUTH.len()]>) -> Result<f64> {
        let var = self
            .vars
            .get(vr as usize)
            .ok_or_else(|| bad(&self.name, format!("no variable with value reference {vr}")))?;
        if let Some(i) = INPUTS.iter().position(|n| *n == var.name) {
            return Ok(self.inputs[i]);
        }
        if let Some(i) = GROUND_TRUTH.iter().position(|n| *n == var.name) {
            return Ok(truth.get_or_insert_with(|| self.ground_truth())[i]);
        }
        Ok(self
            .plant
            .as_ref()
            .and_then(|p| p.output(&var.name))
            .unwrap_or(f64::NAN))
    }

    fn set(&mut self, vr: u32, x: f64) -> Result<()> {
        let var = self
            .vars
            .get(vr as usize)
            .ok_or_else(|| bad(&self.name, format!("no variable with value reference {vr}")))?;
        let i = INPUTS
            .iter()
            .position(|n| *n == var.name)
            .ok_or_else(|| bad(&self.name, format!("{} is not an input", var.name)))?;
        if !x.is_finite() {
            return Err(Error::NonFinite {
                unit: self.name.clone(),
                variable: var.name.clone(),
                value: x,
                time: self.time,
            });
        }
        self.inputs[i] = x;
        Ok(())
    }

    /// The session's report as JSON (timing, counts, abort reason and time, the failure), once
    /// the run has ended. Times are on the run's axis (start time + HIL time).
    pub fn report_json(&self) -> Option<serde_json::Value> {
        let mut v = self.report.as_ref()?.to_json();
        let obj = v.as_object_mut()?;
        obj.insert(
            "time".into(),
            "motion capture: NatNet frame timestamp minus the release frame's, plus the start \
             time (the session log's t_hil_s plus the start time)"
                .into(),
        );
        let abort_time = self
            .report
            .as_ref()
            .and_then(|r| r.abort_time)
            .map(|t| self.start_time + t);
        obj.insert("abort_time_s".into(), abort_time.into());
        if let Some(e) = &self.emulator {
            let snap = e.snapshot();
            let [mocap, command, status] = snap.fault_counts;
            obj.insert(
                "emulator_counts".into(),
                serde_json::to_value(snap.counts).unwrap_or_default(),
            );
            obj.insert(
                "emulator_fault_counts".into(),
                serde_json::json!({ "mocap": mocap, "command": command, "status": status }),
            );
        }
        let abort = self
            .failure()
            .map(|e| e.to_string())
            .or_else(|| self.close_error.clone());
        if let Some(a) = abort {
            obj.insert("abort".into(), a.into());
        }
        if let Some(f) = &self.failure {
            obj.insert(
                "failure".into(),
                serde_json::json!({
                    "kind": kind_name(f.kind),
                    "exit_code": match f.signal {
                        Some(s) => i32::from(s.exit_code()),
                        None => f.kind.exit_code(),
                    },
                    "detail": f.detail,
                    "signal": f.signal.map(|s| s.name()),
                }),
            );
        }
        obj.insert("log".into(), self.log_path.display().to_string().into());
        if let Some(p) = &self.preflight {
            obj.insert(
                "preflight".into(),
                serde_json::to_value(p).unwrap_or_default(),
            );
        }
        Some(v)
    }

    /// Records an abort of the running session (once).
    fn record_abort(&mut self, reason: &AbortReason) {
        if self.failure.is_some() {
            return;
        }
        let at = self
            .plant
            .as_mut()
            .and_then(|p| p.session().abort_time())
            .map(|t| self.start_time + t);
        let signal = crate::stop::requested().filter(|_| *reason == AbortReason::Operator);
        self.failure = Some(Failure {
            kind: abort_kind(reason),
            detail: abort_detail(reason, at, signal),
            signal,
        });
    }

    /// The stand-alone pre-flight check (`harpoon-bench preflight`): starts the emulator if
    /// the unit has one, connects, probes, judges and closes; the robot is never armed. The
    /// session log goes to `log` (none: no log). `Err` for a unit that cannot be set up or a
    /// socket error; a failed check is a report that did not pass.
    pub fn preflight(&mut self, log: Option<PathBuf>) -> Result<PreflightReport> {
        let limits = self.spec.preflight.limits(&self.name)?;
        let mut cfg = self.session_config()?;
        cfg.log_path = log;
        let report = harpoon_hil::preflight::run(cfg, &limits).map_err(|e| self.start_error(e))?;
        self.preflight = Some(report.clone());
        Ok(report)
    }

    /// The error of a failed pre-flight check: its first failure, with that check's exit code.
    pub fn preflight_error(&self, report: &PreflightReport) -> Option<Error> {
        let c = report.first_failure()?;
        Some(Error::Hil {
            unit: self.name.clone(),
            kind: preflight_failure_kind(c.kind, report),
            detail: format!(
                "pre-flight check failed, the robot was neither armed nor released: {}: {}",
                c.kind.name(),
                c.detail
            ),
        })
    }

    /// The error for a session that could not start (connect, first pose, arm, release).
    fn start_error(&mut self, e: SessionError) -> Error {
        if let SessionError::PreflightRefused(_) = e {
            if let Some(err) = self
                .preflight
                .as_ref()
                .and_then(|r| self.preflight_error(r))
            {
                return err;
            }
        }
        let (kind, detail) = match e {
            SessionError::Aborted(reason) => {
                let signal = crate::stop::requested().filter(|_| reason == AbortReason::Operator);
                let kind = abort_kind(&reason);
                (kind, abort_detail(&reason, None, signal))
            }
            SessionError::Log { path, source } => {
                return Error::Output {
                    path,
                    detail: source.to_string(),
                }
            }
            other => {
                let text = other.to_string();
                let text = text.strip_prefix("HIL session: ").unwrap_or(&text);
                (HilFailure::Connect, text.to_string())
            }
        };
        Error::Hil {
            unit: self.name.clone(),
            kind,
            detail,
        }
    }

    /// Ends the session: a SIGINT or SIGTERM ([`crate::stop`]) is an operator stop (motor stop
    /// sent, abort logged), otherwise it finishes normally.
    fn close(&mut self) {
        if crate::stop::requested().is_some() {
            let aborted = self.plant.as_mut().is_some_and(|p| {
                let session = p.session();
                if matches!(session.state(), SessionState::Done | SessionState::Aborted) {
                    false
                } else {
                    session.abort(AbortReason::Operator);
                    true
                }
            });
            if aborted {
                self.record_abort(&AbortReason::Operator);
            }
        }
        if let Some(plant) = self.plant.take() {
            match plant.finish() {
                Ok(r) => self.report = Some(r),
                Err(e) => self.close_error = Some(format!("closing the session failed: {e}")),
            }
        }
    }
}

impl SimulationUnit for HilUnit {
    fn name(&self) -> &str {
        &self.name
    }

    fn variables(&self) -> &[UnitVariable] {
        &self.vars
    }

    fn setup(&mut self, start_time: f64, _stop_time: Option<f64>) -> Result<()> {
        self.start_time = start_time;
        self.time = start_time;
        Ok(())
    }

    fn enter_initialization(&mut self) -> Result<()> {
        Ok(())
    }

    /// Connects, checks the release attitude, arms and releases the robot: the run starts at
    /// the release frame. Failures are [`Error::Hil`]: connect (8), pose refused (11), no pose
    /// after the release (9).
    fn exit_initialization(&mut self) -> Result<()> {
        let cfg = self.session_config()?;
        let limits = if self.spec.preflight.enabled {
            Some(self.spec.preflight.limits(&self.name)?)
        } else {
            None
        };
        let mut report = None;
        let started = HilPlant::start_checked(cfg, limits.as_ref(), |r| {
            eprintln!("pre-flight check of unit '{}':\n{r}", self.name);
            report = Some(r.clone());
            r.passed()
        });
        self.preflight = report;
        let mut plant = started.map_err(|e| self.start_error(e))?;
        self.release_timestamp = plant.session().release_timestamp();
        self.time = self.start_time + plant.time();
        self.plant = Some(plant);
        Ok(())
    }

    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepStatus> {
        let Some(plant) = self.plant.as_mut() else {
            return Err(bad(&self.name, "do_step before the session started"));
        };
        if crate::stop::requested().is_some() {
            // SIGINT / SIGTERM: the operator stop; the session aborts at this step.
            plant
                .session()
                .operator_stop_flag()
                .store(true, Ordering::SeqCst);
        }
        for (i, n) in INPUTS.iter().enumerate() {
            plant.set_input(n, self.inputs[i]);
        }
        match plant.do_step(dt) {
            Ok(()) => {
                self.time = self.start_time + plant.time();
                Ok(StepStatus::Completed)
            }
            Err(SessionError::Aborted(reason)) => {
                self.record_abort(&reason);
                self.close();
                Ok(StepStatus::Discarded {
                    terminated: true,
                    last_successful_time: Some(t),
                })
            }
            Err(e) => Err(bad(&self.name, e.to_string())),
        }
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        let mut truth = None;
        for (vr, v) in vrs.iter().zip(values.iter_mut()) {
            *v = self.value(*vr, &mut truth)?;
        }
        Ok(())
    }

    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        for (vr, v) in vrs.iter().zip(values) {
            self.set(*vr, *v)?;
        }
        Ok(())
    }

    fn get_integer(&mut self, vrs: &[u32], _values: &mut [i32]) -> Result<()> {
        Err(bad(
            &self.name,
            format!("has no Integer variables (asked for {vrs:?})"),
        ))
    }

    fn set_integer(&mut self, vrs: &[u32], _values: &[i32]) -> Result<()> {
        Err(bad(
            &self.name,
            format!("has no Integer variables (asked for {vrs:?})"),
        ))
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> Result<()> {
        let mut truth = None;
        for (vr, v) in vrs.iter().zip(values.iter_mut()) {
            *v = self.value(*vr, &mut truth)? != 0.0;
        }
        Ok(())
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        for (vr, v) in vrs.iter().zip(values) {
            self.set(*vr, f64::from(u8::from(*v)))?;
        }
        Ok(())
    }

    fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>> {
        Err(bad(
            &self.name,
            format!("has no String variables (asked for {vrs:?})"),
        ))
    }

    fn set_string(&mut self, vrs: &[u32], _values: &[&str]) -> Result<()> {
        Err(bad(
            &self.name,
            format!("has no String variables (asked for {vrs:?})"),
        ))
    }

    /// Ends the session (motor stop) and keeps its report; stops the emulator last.
    fn terminate(&mut self) -> Result<()> {
        self.close();
        Ok(())
    }

    fn run_report(&self) -> Option<serde_json::Value> {
        self.report_json()
    }

    /// The time of the pose held (module docs).
    fn paced_time(&self) -> Option<f64> {
        Some(self.time)
    }

    /// The session's failure as the CLI reports it, if it failed.
    fn failure(&self) -> Option<Error> {
        self.failure.as_ref().map(|f| Error::Hil {
            unit: self.name.clone(),
            kind: f.kind,
            detail: f.detail.clone(),
        })
    }

    /// Against a real robot the gear's ceiling contact and the momentum are not measured.
    fn measures(&self, name: &str) -> bool {
        self.emulator.is_some() || !GROUND_TRUTH.contains(&name)
    }
}

impl Drop for HilUnit {
    fn drop(&mut self) {
        self.close();
        if let Some(e) = self.emulator.take() {
            e.stop();
        }
    }
}
