//! The robot's side of the link in C (`hil/firmware/harpoon_link.c`, the code a firmware port
//! compiles), called from Rust: the emulator's C robot side ([`crate::emu::RobotSide::C`]) and
//! the differential tests of the two decoders.
//!
//! This is the crate's one FFI module and holds all of its `unsafe`. The C library is built by
//! `hil/build.rs`; its `harpoon_link` struct stays opaque here (storage of at least
//! `harpoon_link_sizeof()` bytes), and its callbacks only append to a [`RobotAction`] list that
//! the caller drains with [`CRobotLink::take_actions`] after each call, so no Rust state is
//! touched from inside C except that list.

use crate::link::{
    FilterCounts, LinkFrame, Message, RobotState, RobotStatus, StopReason, MAX_FRAME,
};
use std::ffi::c_void;
use std::time::Duration;

/// The watchdog's own stop reason in [`RobotAction::Stopped`] (not on the wire).
pub const STOP_WATCHDOG: u8 = 255;

/// What the C robot asked its port to do, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotAction {
    /// Send this frame (a status or a pong) to the host.
    Send(Vec<u8>),
    /// Set the joint-rate command (zeros on a motor stop).
    Motor([f32; 3]),
    /// Arm accepted.
    Arm,
    /// Release accepted: the releaser opens.
    Release,
    /// Fire accepted: the gear fires.
    Fire,
    /// The motor stopped: a stop frame's reason (0..4) or [`STOP_WATCHDOG`].
    Stopped(u8),
}

/// The C receive filter's verdict on a datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Accepted and acted on.
    Accepted,
    /// Dropped: CRC mismatch.
    BadCrc,
    /// Dropped: otherwise undecodable.
    Malformed,
    /// Dropped: the last accepted sequence number again.
    Duplicate,
    /// Dropped: older than the last accepted frame.
    OutOfOrder,
}

mod ffi {
    use std::ffi::c_void;

    /// `harpoon_link_callbacks`.
    #[repr(C)]
    pub struct Callbacks {
        pub send: Option<extern "C" fn(*mut c_void, *const u8, usize)>,
        pub motor: Option<extern "C" fn(*mut c_void, *const f32)>,
        pub arm: Option<extern "C" fn(*mut c_void)>,
        pub release: Option<extern "C" fn(*mut c_void)>,
        pub fire: Option<extern "C" fn(*mut c_void)>,
        pub stopped: Option<extern "C" fn(*mut c_void, u8)>,
        pub measure: Option<extern "C" fn(*mut c_void, *mut Joint)>,
    }

    /// `harpoon_link_config`.
    #[repr(C)]
    pub struct Config {
        pub watchdog_us: u32,
        pub status_period_us: u32,
    }

    /// `harpoon_link_joint`.
    #[repr(C)]
    pub struct Joint {
        pub theta: f32,
        pub theta_dot: f32,
        pub tau: f32,
    }

    /// `harpoon_link_counts`.
    #[repr(C)]
    #[derive(Clone, Copy, Default)]
    pub struct Counts {
        pub received: u32,
        pub accepted: u32,
        pub bad_crc: u32,
        pub malformed: u32,
        pub duplicate: u32,
        pub out_of_order: u32,
    }

    /// `harpoon_link_status`.
    #[repr(C)]
    #[derive(Clone, Copy, Default)]
    pub struct Status {
        pub state: u8,
        pub flags: u8,
        pub last_accepted_seq: u32,
        pub theta: f32,
        pub theta_dot: f32,
        pub tau: f32,
        pub rx_accepted: u32,
        pub rx_rejected: u32,
    }

    /// `harpoon_link_frame`.
    #[repr(C)]
    #[derive(Clone, Copy, Default)]
    pub struct Frame {
        pub seq: u32,
        pub timestamp_us: u64,
        pub kind: u8,
        pub omega_cmd: [f32; 3],
        pub stop_reason: u8,
        pub status: Status,
        pub ping_seq: u32,
        pub ping_timestamp_us: u64,
    }

    extern "C" {
        pub fn harpoon_link_sizeof() -> usize;
        pub fn harpoon_link_init(
            link: *mut c_void,
            config: *const Config,
            callbacks: *const Callbacks,
            user: *mut c_void,
            now_us: u64,
        );
        pub fn harpoon_link_receive(
            link: *mut c_void,
            bytes: *const u8,
            len: usize,
            now_us: u64,
        ) -> i32;
        pub fn harpoon_link_poll(link: *mut c_void, now_us: u64);
        pub fn harpoon_link_next_deadline_us(link: *const c_void) -> u64;
        pub fn harpoon_link_get_state(link: *const c_void) -> u8;
        pub fn harpoon_link_get_flags(link: *const c_void) -> u8;
        pub fn harpoon_link_get_counts(link: *const c_void) -> Counts;
        pub fn harpoon_link_get_ignored(link: *const c_void) -> u32;
        pub fn harpoon_link_get_watchdog_trips(link: *const c_void) -> u32;
        pub fn harpoon_link_get_commands(link: *const c_void) -> u32;
        pub fn harpoon_link_get_pongs(link: *const c_void) -> u32;
        pub fn harpoon_link_decode(bytes: *const u8, len: usize, out: *mut Frame) -> i32;
        pub fn harpoon_link_encode(
            frame: *const Frame,
            buf: *mut u8,
            cap: usize,
            len: *mut usize,
        ) -> i32;
    }
}

/// What the callbacks write to: the actions in order, and the joint for status frames.
#[derive(Default)]
struct Sink {
    actions: Vec<RobotAction>,
    joint: [f32; 3],
}

/// The sink behind a callback's `user` pointer.
fn sink<'a>(user: *mut c_void) -> &'a mut Sink {
    // SAFETY: every callback gets back the `user` pointer `CRobotLink::new` registered, a live
    // `Box<Sink>` leaked into a raw pointer and freed only in `CRobotLink`'s drop; callbacks run
    // only inside the C calls of `CRobotLink` methods, which take `&mut self`, so this is the
    // only reference to the sink while it lives (the C code does not call back re-entrantly).
    unsafe { &mut *user.cast::<Sink>() }
}

extern "C" fn on_send(user: *mut c_void, bytes: *const u8, len: usize) {
    if bytes.is_null() || len > MAX_FRAME {
        return;
    }
    // SAFETY: the C library passes its own buffer of `len` (<= MAX_FRAME) initialised bytes,
    // valid for the duration of the call.
    let frame = unsafe { std::slice::from_raw_parts(bytes, len) }.to_vec();
    sink(user).actions.push(RobotAction::Send(frame));
}

extern "C" fn on_motor(user: *mut c_void, omega: *const f32) {
    if omega.is_null() {
        return;
    }
    // SAFETY: the C library passes a pointer to three floats (`const float omega_cmd[3]`).
    let w = unsafe { [*omega, *omega.add(1), *omega.add(2)] };
    sink(user).actions.push(RobotAction::Motor(w));
}

extern "C" fn on_arm(user: *mut c_void) {
    sink(user).actions.push(RobotAction::Arm);
}

extern "C" fn on_release(user: *mut c_void) {
    sink(user).actions.push(RobotAction::Release);
}

extern "C" fn on_fire(user: *mut c_void) {
    sink(user).actions.push(RobotAction::Fire);
}

extern "C" fn on_stopped(user: *mut c_void, reason: u8) {
    sink(user).actions.push(RobotAction::Stopped(reason));
}

extern "C" fn on_measure(user: *mut c_void, joint: *mut ffi::Joint) {
    if joint.is_null() {
        return;
    }
    let [theta, theta_dot, tau] = sink(user).joint;
    // SAFETY: the C library passes its own `harpoon_link_joint`, valid and writable.
    unsafe {
        *joint = ffi::Joint {
            theta,
            theta_dot,
            tau,
        }
    };
}

/// Opaque storage for the C `harpoon_link` (8-byte aligned; its size is checked against
/// `harpoon_link_sizeof()`).
const STORAGE_WORDS: usize = 64;

/// The C robot side: one `harpoon_link` with callbacks collecting [`RobotAction`]s.
pub struct CRobotLink {
    link: Box<[u64; STORAGE_WORDS]>,
    sink: *mut Sink,
}

// SAFETY: a `CRobotLink` exclusively owns its C struct and its sink (no other pointer to either
// leaves it), and the C library keeps no global or thread-local state, so moving the whole to
// another thread is sound; it is not `Sync` (every method needing the C state takes `&mut`).
unsafe impl Send for CRobotLink {}

impl CRobotLink {
    /// A robot link started at `now_us` (the clock the caller passes to every call), with
    /// this watchdog and status period (whole microseconds, at least 1).
    pub fn new(watchdog: Duration, status_period: Duration, now_us: u64) -> Self {
        let us = |d: Duration| d.as_micros().clamp(1, u128::from(u32::MAX)) as u32;
        let config = ffi::Config {
            watchdog_us: us(watchdog),
            status_period_us: us(status_period),
        };
        let callbacks = ffi::Callbacks {
            send: Some(on_send),
            motor: Some(on_motor),
            arm: Some(on_arm),
            release: Some(on_release),
            fire: Some(on_fire),
            stopped: Some(on_stopped),
            measure: Some(on_measure),
        };
        let mut link = Box::new([0u64; STORAGE_WORDS]);
        let sink: *mut Sink = Box::into_raw(Box::default());
        // SAFETY: `harpoon_link_sizeof` has no preconditions. `harpoon_link_init` gets storage
        // of at least that size (asserted), 8-byte aligned (enough for its u64 and pointer
        // fields), and copies `config` and `callbacks` (both live for the call); `sink` stays
        // valid until drop.
        unsafe {
            assert!(ffi::harpoon_link_sizeof() <= STORAGE_WORDS * 8);
            ffi::harpoon_link_init(
                link.as_mut_ptr().cast(),
                &config,
                &callbacks,
                sink.cast(),
                now_us,
            );
        }
        Self { link, sink }
    }

    fn ptr(&mut self) -> *mut c_void {
        self.link.as_mut_ptr().cast()
    }

    fn cptr(&self) -> *const c_void {
        self.link.as_ptr().cast()
    }

    /// The joint values the next status frames report.
    pub fn set_joint(&mut self, theta: f32, theta_dot: f32, tau: f32) {
        sink(self.sink.cast()).joint = [theta, theta_dot, tau];
    }

    /// One datagram from the host at `now_us` (`harpoon_link_receive`).
    pub fn receive(&mut self, datagram: &[u8], now_us: u64) -> Verdict {
        let link = self.ptr();
        // SAFETY: `link` is the initialised C struct; the bytes are valid for `len` reads; the
        // callbacks only touch the sink (see `sink`).
        let v =
            unsafe { ffi::harpoon_link_receive(link, datagram.as_ptr(), datagram.len(), now_us) };
        match v {
            0 => Verdict::Accepted,
            1 => Verdict::BadCrc,
            3 => Verdict::Duplicate,
            4 => Verdict::OutOfOrder,
            _ => Verdict::Malformed,
        }
    }

    /// The timers at `now_us`: watchdog, due and periodic status (`harpoon_link_poll`).
    pub fn poll(&mut self, now_us: u64) {
        let link = self.ptr();
        // SAFETY: as in `receive`.
        unsafe { ffi::harpoon_link_poll(link, now_us) }
    }

    /// The actions requested since the last call, in order.
    pub fn take_actions(&mut self) -> Vec<RobotAction> {
        std::mem::take(&mut sink(self.sink.cast()).actions)
    }

    /// When `poll` next has something to do (µs on the caller's clock; 0: now).
    pub fn next_deadline_us(&self) -> u64 {
        // SAFETY: reads the initialised C struct.
        unsafe { ffi::harpoon_link_next_deadline_us(self.cptr()) }
    }

    /// The robot state.
    pub fn state(&self) -> RobotState {
        // SAFETY: reads the initialised C struct.
        match unsafe { ffi::harpoon_link_get_state(self.cptr()) } {
            1 => RobotState::Armed,
            2 => RobotState::Flying,
            3 => RobotState::Stopped,
            _ => RobotState::Idle,
        }
    }

    /// The status flags.
    pub fn flags(&self) -> u8 {
        // SAFETY: reads the initialised C struct.
        unsafe { ffi::harpoon_link_get_flags(self.cptr()) }
    }

    /// The C filter's counters, in the Rust filter's type.
    pub fn counts(&self) -> FilterCounts {
        // SAFETY: reads the initialised C struct.
        let c = unsafe { ffi::harpoon_link_get_counts(self.cptr()) };
        FilterCounts {
            received: c.received.into(),
            accepted: c.accepted.into(),
            bad_crc: c.bad_crc.into(),
            malformed: c.malformed.into(),
            duplicate: c.duplicate.into(),
            out_of_order: c.out_of_order.into(),
        }
    }

    /// (accepted frames without effect, watchdog trips, commands passed to the motor).
    pub fn activity(&self) -> (u32, u32, u32) {
        // SAFETY: reads the initialised C struct.
        unsafe {
            (
                ffi::harpoon_link_get_ignored(self.cptr()),
                ffi::harpoon_link_get_watchdog_trips(self.cptr()),
                ffi::harpoon_link_get_commands(self.cptr()),
            )
        }
    }
}

impl CRobotLink {
    /// Pongs sent (one per accepted ping).
    pub fn pongs(&self) -> u32 {
        // SAFETY: reads the initialised C struct.
        unsafe { ffi::harpoon_link_get_pongs(self.cptr()) }
    }
}

impl Drop for CRobotLink {
    fn drop(&mut self) {
        // SAFETY: `sink` came from `Box::into_raw` in `new` and is freed only here; the C
        // struct that refers to it is dropped with `self`.
        drop(unsafe { Box::from_raw(self.sink) });
    }
}

impl std::fmt::Debug for CRobotLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CRobotLink")
            .field("state", &self.state())
            .field("flags", &self.flags())
            .field("counts", &self.counts())
            .finish()
    }
}

/// Decodes a datagram with the C decoder (`harpoon_link_decode`): the frame, or the C error
/// code (1 short, 2 bad magic, 3 version, 4 length, 5 bad CRC, 6 unknown type, 7 bad payload).
pub fn c_decode(datagram: &[u8]) -> Result<LinkFrame, u8> {
    let mut f = ffi::Frame::default();
    // SAFETY: the bytes are valid for `len` reads; `f` is a valid, writable frame.
    let r = unsafe { ffi::harpoon_link_decode(datagram.as_ptr(), datagram.len(), &mut f) };
    if r != 0 {
        return Err(r.clamp(1, 255) as u8);
    }
    let message = match f.kind {
        0x01 => Message::Command {
            omega_cmd: f.omega_cmd,
        },
        0x02 => Message::Arm,
        0x03 => Message::Release,
        0x04 => Message::Fire,
        0x05 => Message::Stop {
            reason: match f.stop_reason {
                0 => StopReason::Done,
                1 => StopReason::Operator,
                2 => StopReason::MocapStale,
                3 => StopReason::LinkLost,
                _ => StopReason::Abort,
            },
        },
        0x06 => Message::Heartbeat,
        0x07 => Message::Ping,
        0x82 => Message::Pong {
            ping_seq: f.ping_seq,
            ping_timestamp_us: f.ping_timestamp_us,
        },
        _ => Message::Status(RobotStatus {
            state: match f.status.state {
                0 => RobotState::Idle,
                1 => RobotState::Armed,
                2 => RobotState::Flying,
                _ => RobotState::Stopped,
            },
            flags: f.status.flags,
            last_accepted_seq: f.status.last_accepted_seq,
            theta: f.status.theta,
            theta_dot: f.status.theta_dot,
            tau: f.status.tau,
            rx_accepted: f.status.rx_accepted,
            rx_rejected: f.status.rx_rejected,
        }),
    };
    Ok(LinkFrame {
        seq: f.seq,
        timestamp_us: f.timestamp_us,
        message,
    })
}

/// Encodes a frame with the C encoder (`harpoon_link_encode`); `None` if it refuses.
pub fn c_encode(frame: &LinkFrame) -> Option<Vec<u8>> {
    let mut f = ffi::Frame {
        seq: frame.seq,
        timestamp_us: frame.timestamp_us,
        kind: frame.message.type_byte(),
        ..ffi::Frame::default()
    };
    match frame.message {
        Message::Command { omega_cmd } => f.omega_cmd = omega_cmd,
        Message::Stop { reason } => f.stop_reason = reason as u8,
        Message::Status(s) => {
            f.status = ffi::Status {
                state: s.state as u8,
                flags: s.flags,
                last_accepted_seq: s.last_accepted_seq,
                theta: s.theta,
                theta_dot: s.theta_dot,
                tau: s.tau,
                rx_accepted: s.rx_accepted,
                rx_rejected: s.rx_rejected,
            }
        }
        Message::Pong {
            ping_seq,
            ping_timestamp_us,
        } => {
            f.ping_seq = ping_seq;
            f.ping_timestamp_us = ping_timestamp_us;
        }
        _ => {}
    }
    let mut buf = [0u8; MAX_FRAME];
    let mut n = 0usize;
    // SAFETY: `f` is a valid frame; `buf` is writable for `cap` bytes; `n` is writable.
    let r = unsafe { ffi::harpoon_link_encode(&f, buf.as_mut_ptr(), buf.len(), &mut n) };
    (r == 0 && n <= buf.len()).then(|| buf[..n].to_vec())
}
