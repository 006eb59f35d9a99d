//! The Harpoon emulator: the plant model in real time behind the two HIL protocols.
//!
//! It is a NatNet server (command port: `NAT_CONNECT` answered by `NAT_SERVERINFO`; frames of
//! data at the mocap rate from its data socket, unicast to every connected client and optionally
//! to a multicast group) and the robot's UDP endpoint (link frames in, status frames out). The
//! robot is held by the releaser until `Release`; `Fire` shoots the gear; a robot-side watchdog
//! stops the motor when neither commands nor heartbeats arrive for [`EmulatorConfig::watchdog`].
//! Faults: per-channel [`Faults`], mocap dropout windows, and robot-link dropout windows (the
//! radio link lost both ways: the robot's watchdog then stops the motor, and the host sees no
//! status).
//!
//! The robot's side of the link (receive filter, state machine, watchdog, status frames) runs in
//! Rust here, or, with [`RobotSide::C`], through the firmware's C code (`hil/firmware`, via
//! [`crate::firmware`]), so an emulated flight exercises the code a robot runs.
//!
//! Real time: the plant advances in fixed steps of `h_max` (1 ms by default) up to the wall
//! clock whenever something happens (a frame is due, a command arrives). All loops are bounded:
//! the emulator stops on [`EmulatorHandle::stop`], on drop of the handle, or after
//! [`EmulatorConfig::max_runtime`].

use crate::faults::{check_windows, FaultChannel, FaultCounts, Faults};
use crate::firmware::{CRobotLink, RobotAction, Verdict, STOP_WATCHDOG};
use crate::link::{
    status_flags, LinkFrame, Message, ReceiveFilter, RobotState, RobotStatus, StopReason, MAX_FRAME,
};
use crate::natnet::{
    self, FrameContent, FrameSuffix, NatNetVersion, RigidBody, RigidBodyDescription, ServerInfo,
    UpAxis,
};
use harpoon_dynamics::{Plant, PlantOutputs, PlantParams, So3};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use thiserror::Error;

/// Largest number of unicast NatNet clients served at once.
pub const MAX_CLIENTS: usize = 8;

/// harpoon-v2 with the given parameters (plant FMU names, [`PlantParams::named_mut`]) changed:
/// the robot an emulator flies when it differs from the nominal model. An unknown name or an
/// invalid set is an error naming it.
pub fn plant_with<'a>(
    overrides: impl IntoIterator<Item = (&'a str, f64)>,
) -> Result<PlantParams, String> {
    let mut p = PlantParams::harpoon_v2();
    for (name, value) in overrides {
        let Some(slot) = p.named_mut(name) else {
            return Err(format!(
                "unknown plant parameter `{name}`; the plant's real parameters are {}",
                harpoon_dynamics::params::NAMED_REALS.join(", ")
            ));
        };
        *slot = value;
    }
    p.validate().map_err(|e| e.to_string())?;
    Ok(p)
}

/// The emulated robot's rigid-body name in its data descriptions, unless configured.
pub const DEFAULT_RIGID_BODY_NAME: &str = "Harpoon";

/// The emulated robot's markers in its body frame (m), as its data descriptions list them:
/// three on the body's top and one on its nose, as a real Harpoon carries.
const MARKERS: [[f32; 3]; 4] = [
    [0.02, 0.0, 0.03],
    [-0.02, 0.015, 0.03],
    [-0.02, -0.015, 0.03],
    [0.04, 0.0, 0.0],
];

/// Which code runs the robot's side of the link inside the emulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobotSide {
    /// The emulator's own Rust implementation (`link::ReceiveFilter` and the state machine
    /// here).
    #[default]
    Rust,
    /// The firmware's C library `hil/firmware/harpoon_link.c` (through [`crate::firmware`]).
    C,
}

impl RobotSide {
    /// The name as options and system files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rust => "rust",
            Self::C => "c",
        }
    }
}

impl std::fmt::Display for RobotSide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for RobotSide {
    type Err = String;

    /// `rust` or `c` (any case); anything else is an error giving the choices (the caller
    /// names the option and the value, as clap and the bench's system file check do).
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "rust" => Ok(Self::Rust),
            "c" => Ok(Self::C),
            _ => Err(
                "use \"rust\" (the emulator's own robot side) or \"c\" (the firmware's \
                      hil/firmware/harpoon_link.c)"
                    .into(),
            ),
        }
    }
}

/// Emulator settings.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// Address every socket binds: a loopback address (127.0.0.1); others are refused.
    pub bind: Ipv4Addr,
    /// NatNet command port (0: ephemeral).
    pub command_port: u16,
    /// NatNet data port, the source of frames (0: ephemeral).
    pub data_port: u16,
    /// Robot link port (0: ephemeral).
    pub robot_port: u16,
    /// Motion capture frames per second.
    pub mocap_rate_hz: f64,
    /// Stream version served unless a client asks for another supported one.
    pub natnet_version: NatNetVersion,
    /// Up axis of the streamed data.
    pub up_axis: UpAxis,
    /// Streaming id of the robot's rigid body.
    pub rigid_body_id: i32,
    /// The robot's rigid-body name in the data descriptions (`NAT_MODELDEF`).
    pub rigid_body_name: String,
    /// Also send every frame to this multicast group and port.
    pub multicast: Option<SocketAddrV4>,
    /// Robot-side watchdog: motor stop when no command or heartbeat for this long (armed or
    /// flying).
    pub watchdog: Duration,
    /// Period of unsolicited status frames.
    pub status_period: Duration,
    /// The plant (its `h_max` is the real-time step).
    pub plant: PlantParams,
    /// Faults on outgoing mocap frames (corruption truncates the frame: NatNet has no CRC).
    pub mocap_faults: Faults,
    /// Motion-capture attitude noise: each streamed orientation turned by a random rotation of
    /// this standard deviation per body axis (rad).
    pub mocap_noise: f64,
    /// Faults on incoming robot-link frames (before the robot's filter).
    pub command_faults: Faults,
    /// Faults on outgoing status frames.
    pub status_faults: Faults,
    /// Mocap dropout windows `[start, end)` in seconds after release: no frames sent.
    pub dropouts: Vec<(f64, f64)>,
    /// Robot-link dropout windows `[start, end)` in seconds after release: link frames from the
    /// host are lost and no status is sent.
    pub link_dropouts: Vec<(f64, f64)>,
    /// Hard bound on the emulator's run time.
    pub max_runtime: Duration,
    /// Seed of the fault generators.
    pub seed: u64,
    /// Which code runs the robot's side of the link.
    pub robot_side: RobotSide,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            bind: Ipv4Addr::LOCALHOST,
            command_port: 0,
            data_port: 0,
            robot_port: 0,
            mocap_rate_hz: 200.0,
            natnet_version: NatNetVersion::V3_1,
            up_axis: UpAxis::Y,
            rigid_body_id: 1,
            rigid_body_name: DEFAULT_RIGID_BODY_NAME.into(),
            multicast: None,
            watchdog: Duration::from_millis(50),
            status_period: Duration::from_millis(10),
            plant: PlantParams::harpoon_v2(),
            mocap_faults: Faults::NONE,
            mocap_noise: 0.0,
            command_faults: Faults::NONE,
            status_faults: Faults::NONE,
            dropouts: Vec::new(),
            link_dropouts: Vec::new(),
            max_runtime: Duration::from_secs(30),
            seed: 1,
            robot_side: RobotSide::Rust,
        }
    }
}

/// Why the emulator could not start.
#[derive(Debug, Error)]
pub enum EmuError {
    /// A socket could not be bound.
    #[error("emulator cannot bind {what} on {addr}: {source}; pick another port or 0 for an ephemeral one")]
    Bind {
        /// Which socket.
        what: &'static str,
        /// The address.
        addr: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
    /// Another socket operation failed.
    #[error("emulator socket setup failed: {0}")]
    Io(#[from] std::io::Error),
    /// The plant parameters are invalid.
    #[error("emulator plant: {0}")]
    Plant(String),
    /// A bad setting.
    #[error("emulator configuration: {0}")]
    Config(String),
}

/// Everything the emulator counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct EmulatorCounts {
    /// NatNet command datagrams received.
    pub natnet_commands_received: u64,
    /// `NAT_REQUEST_MODELDEF` requests answered with the data descriptions.
    pub natnet_descriptions: u64,
    /// `NAT_CONNECT` requests answered.
    pub natnet_connects: u64,
    /// Mocap frames produced (one per period, dropouts included).
    pub mocap_frames_generated: u64,
    /// Mocap frames not sent because of a dropout window.
    pub mocap_frames_dropout: u64,
    /// Mocap datagrams actually sent (all destinations, after faults).
    pub mocap_datagrams_sent: u64,
    /// Mocap frames that could not be produced on time (the loop fell behind).
    pub mocap_overruns: u64,
    /// Robot-link datagrams received from the network.
    pub link_datagrams_received: u64,
    /// Of these, lost to a link dropout window.
    pub link_frames_dropout: u64,
    /// Robot-link frames accepted by the filter.
    pub link_accepted: u64,
    /// Dropped: bad CRC.
    pub link_bad_crc: u64,
    /// Dropped: otherwise malformed.
    pub link_malformed: u64,
    /// Dropped: duplicate.
    pub link_duplicate: u64,
    /// Dropped: out of order.
    pub link_out_of_order: u64,
    /// Accepted frames ignored in the current robot state (e.g. fire while held).
    pub link_ignored: u64,
    /// Rate commands applied.
    pub commands_applied: u64,
    /// Robot frames sent, statuses and pongs (after faults).
    pub status_sent: u64,
    /// Pongs made (one per accepted ping, before faults).
    pub pongs_sent: u64,
    /// Status frames not sent because of a link dropout window.
    pub status_frames_dropout: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Send errors of any socket.
    pub send_errors: u64,
}

/// Timed events of a run (instants on the emulator's clock).
#[derive(Debug, Clone, Copy, Default)]
pub struct EmulatorEvents {
    /// When the releaser let go.
    pub released_at: Option<Instant>,
    /// The same instant on the mocap clock (the frames' NatNet `timestamp`, s).
    pub released_at_timestamp: Option<f64>,
    /// Plant time (s after release) of the gear firing.
    pub fired_sim_time: Option<f64>,
    /// When the first stop frame was accepted.
    pub stop_received_at: Option<Instant>,
    /// Its reason.
    pub stop_reason: Option<StopReason>,
    /// When the watchdog tripped.
    pub watchdog_tripped_at: Option<Instant>,
    /// When the last mocap frame was sent.
    pub last_mocap_sent_at: Option<Instant>,
    /// When the first dropout window began (first frame withheld).
    pub dropout_started_at: Option<Instant>,
}

/// A consistent snapshot of the emulator.
#[derive(Debug, Clone)]
pub struct EmulatorSnapshot {
    /// Counters.
    pub counts: EmulatorCounts,
    /// Robot state.
    pub state: RobotState,
    /// Plant outputs at the last step.
    pub outputs: PlantOutputs,
    /// Timed events.
    pub events: EmulatorEvents,
    /// The fault channels' own counts: mocap (summed over clients), command, status.
    pub fault_counts: [FaultCounts; 3],
    /// Set if the plant failed (solver error); it stops integrating.
    pub plant_error: Option<String>,
    /// The code that ran the robot's side of the link.
    pub robot_side: RobotSide,
}

/// A running emulator; stops it on drop.
pub struct EmulatorHandle {
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<EmulatorSnapshot>>,
    threads: Vec<JoinHandle<()>>,
    command_addr: SocketAddr,
    data_addr: SocketAddr,
    robot_addr: SocketAddr,
}

impl EmulatorHandle {
    /// The NatNet command address (send `NAT_CONNECT` here).
    pub fn natnet_command_addr(&self) -> SocketAddr {
        self.command_addr
    }
    /// The address frames are sent from.
    pub fn natnet_data_addr(&self) -> SocketAddr {
        self.data_addr
    }
    /// The robot link address.
    pub fn robot_addr(&self) -> SocketAddr {
        self.robot_addr
    }
    /// A snapshot of counters, state and events.
    pub fn snapshot(&self) -> EmulatorSnapshot {
        self.shared
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
    /// Whether the emulator is still running.
    pub fn is_running(&self) -> bool {
        !self.stop.load(Ordering::Relaxed) && self.threads.iter().all(|t| !t.is_finished())
    }
    /// Stops the emulator abruptly (as if killed: nothing more is sent) and returns the final
    /// snapshot.
    pub fn stop(mut self) -> EmulatorSnapshot {
        self.shutdown();
        self.snapshot()
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for EmulatorHandle {
    fn drop(&mut self) {
        self.shutdown();
    }
}

enum Event {
    NatNet(Vec<u8>, SocketAddr),
    /// A host frame, with the instant it came off the socket.
    Link(Vec<u8>, SocketAddr, Instant),
}

fn bind(addr: Ipv4Addr, port: u16, what: &'static str) -> Result<UdpSocket, EmuError> {
    let a = SocketAddr::V4(SocketAddrV4::new(addr, port));
    UdpSocket::bind(a).map_err(|source| EmuError::Bind {
        what,
        addr: a,
        source,
    })
}

fn spawn_receiver(
    socket: UdpSocket,
    stop: Arc<AtomicBool>,
    tx: Sender<Event>,
    make: fn(Vec<u8>, SocketAddr, Instant) -> Event,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut buf = vec![0u8; natnet::MAX_PACKET_SIZE];
        while !stop.load(Ordering::Relaxed) {
            match socket.recv_from(&mut buf) {
                Ok((n, from)) => {
                    let at = Instant::now();
                    if tx.send(make(buf[..n].to_vec(), from, at)).is_err() {
                        return;
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(_) => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    })
}

/// Starts the emulator on its own threads.
pub fn start(config: EmulatorConfig) -> Result<EmulatorHandle, EmuError> {
    if !config.bind.is_loopback() {
        return Err(EmuError::Config(format!(
            "the emulator binds loopback addresses only (127.0.0.0/8), got {}",
            config.bind
        )));
    }
    if !(config.mocap_rate_hz.is_finite()
        && config.mocap_rate_hz > 0.0
        && config.mocap_rate_hz <= 10_000.0)
    {
        return Err(EmuError::Config(format!(
            "mocap rate must be in (0, 10000] Hz, got {}",
            config.mocap_rate_hz
        )));
    }
    for f in [
        &config.mocap_faults,
        &config.command_faults,
        &config.status_faults,
    ] {
        f.validate().map_err(|e| EmuError::Config(e.to_string()))?;
    }
    check_windows("dropouts", &config.dropouts).map_err(|e| EmuError::Config(e.to_string()))?;
    check_windows("link_dropouts", &config.link_dropouts)
        .map_err(|e| EmuError::Config(e.to_string()))?;
    let plant = Plant::new(config.plant.clone()).map_err(|e| EmuError::Plant(e.to_string()))?;
    let command = bind(config.bind, config.command_port, "NatNet command port")?;
    let data = bind(config.bind, config.data_port, "NatNet data port")?;
    let robot = bind(config.bind, config.robot_port, "robot link port")?;
    let poll = Some(Duration::from_millis(10));
    command.set_read_timeout(poll)?;
    robot.set_read_timeout(poll)?;
    let command_addr = command.local_addr()?;
    let data_addr = data.local_addr()?;
    let robot_addr = robot.local_addr()?;

    let stop = Arc::new(AtomicBool::new(false));
    let shared = Arc::new(Mutex::new(EmulatorSnapshot {
        counts: EmulatorCounts::default(),
        state: RobotState::Idle,
        outputs: plant.outputs(),
        events: EmulatorEvents::default(),
        fault_counts: [FaultCounts::default(); 3],
        plant_error: None,
        robot_side: config.robot_side,
    }));
    let (tx, rx) = mpsc::channel();
    let mut threads = vec![
        spawn_receiver(
            command.try_clone()?,
            stop.clone(),
            tx.clone(),
            |d, from, _| Event::NatNet(d, from),
        ),
        spawn_receiver(robot.try_clone()?, stop.clone(), tx, Event::Link),
    ];
    let mut core = Core::new(config, plant, command, data, robot, shared.clone());
    let stop2 = stop.clone();
    threads.push(std::thread::spawn(move || {
        core.run(&rx, &stop2);
        stop2.store(true, Ordering::Relaxed);
    }));
    Ok(EmulatorHandle {
        stop,
        shared,
        threads,
        command_addr,
        data_addr,
        robot_addr,
    })
}

struct Client {
    addr: SocketAddr,
    channel: FaultChannel,
}

/// The emulator's main loop state.
struct Core {
    cfg: EmulatorConfig,
    plant: Plant,
    plant_error: Option<String>,
    /// The plant's time at the (last) release.
    time_at_release: f64,
    command: UdpSocket,
    data: UdpSocket,
    robot: UdpSocket,
    shared: Arc<Mutex<EmulatorSnapshot>>,
    version: NatNetVersion,
    clients: Vec<Client>,
    multicast: Option<(SocketAddr, FaultChannel)>,
    link_in: FaultChannel,
    link_in_from: Option<SocketAddr>,
    status_out: FaultChannel,
    filter: ReceiveFilter,
    /// The C robot side, when [`RobotSide::C`] (created when the loop starts, on its clock).
    c_robot: Option<CRobotLink>,
    host: Option<SocketAddr>,
    state: RobotState,
    flags: u8,
    last_feed: Instant,
    /// The latest instant the robot's side has handled (host frames are delivered no earlier).
    robot_time: Instant,
    /// The host's clock, from its frames' stamps: (sender, the instant of its zero, the last
    /// stamp).
    host_clock: Option<(SocketAddr, Instant, u64)>,
    status_seq: u32,
    counts: EmulatorCounts,
    events: EmulatorEvents,
    start: Instant,
    frame_number: i32,
    mocap_rng: ChaCha8Rng,
    mocap_corrupted: u64,
}

impl Core {
    fn new(
        cfg: EmulatorConfig,
        plant: Plant,
        command: UdpSocket,
        data: UdpSocket,
        robot: UdpSocket,
        shared: Arc<Mutex<EmulatorSnapshot>>,
    ) -> Self {
        let seed = cfg.seed;
        let mocap_faults = Faults {
            corrupt: 0.0,
            ..cfg.mocap_faults
        };
        let multicast = cfg.multicast.map(|a| {
            (
                SocketAddr::V4(a),
                FaultChannel::new(mocap_faults, seed ^ 0x55),
            )
        });
        let now = Instant::now();
        Self {
            version: cfg.natnet_version,
            link_in: FaultChannel::new(cfg.command_faults, seed.wrapping_mul(3) ^ 0xc0),
            status_out: FaultChannel::new(cfg.status_faults, seed.wrapping_mul(5) ^ 0x5a),
            cfg,
            plant,
            plant_error: None,
            time_at_release: 0.0,
            command,
            data,
            robot,
            shared,
            clients: Vec::new(),
            multicast,
            link_in_from: None,
            filter: ReceiveFilter::new(),
            c_robot: None,
            host: None,
            state: RobotState::Idle,
            flags: 0,
            last_feed: now,
            robot_time: now,
            host_clock: None,
            status_seq: 0,
            counts: EmulatorCounts::default(),
            events: EmulatorEvents::default(),
            start: now,
            frame_number: 0,
            mocap_rng: ChaCha8Rng::seed_from_u64(seed ^ 0x3c3c),
            mocap_corrupted: 0,
        }
    }

    fn run(&mut self, rx: &Receiver<Event>, stop: &AtomicBool) {
        self.start = Instant::now();
        if self.cfg.robot_side == RobotSide::C {
            self.c_robot = Some(CRobotLink::new(
                self.cfg.watchdog,
                self.cfg.status_period,
                0,
            ));
        }
        let period = Duration::from_secs_f64(1.0 / self.cfg.mocap_rate_hz);
        let mut next_frame = self.start + period;
        let mut next_status = self.start + self.cfg.status_period;
        let mut buf = vec![0u8; natnet::MAX_PACKET_SIZE];
        while !stop.load(Ordering::Relaxed) && self.start.elapsed() < self.cfg.max_runtime {
            let now = Instant::now();
            if now >= next_frame {
                self.deliver_link(next_frame);
                self.advance_to(next_frame);
                self.publish_frame(next_frame, &mut buf);
                next_frame += period;
                if now >= next_frame {
                    // Fell behind by a whole period: skip ahead rather than bursting.
                    while now >= next_frame {
                        next_frame += period;
                        self.counts.mocap_overruns += 1;
                    }
                }
            }
            self.deliver_link(now);
            if self.c_robot.is_some() {
                // The C robot keeps its own watchdog and status timer.
                self.poll_c(now);
            } else {
                self.check_watchdog(now);
                if now >= next_status {
                    self.send_status(now);
                    next_status += self.cfg.status_period;
                    if now >= next_status {
                        next_status = now + self.cfg.status_period;
                    }
                }
            }
            self.flush(now);
            self.publish_snapshot();

            let mut wake = match &self.c_robot {
                Some(c) => next_frame.min(self.start + Duration::from_micros(c.next_deadline_us())),
                None => next_frame.min(next_status),
            };
            for d in [
                self.link_in.next_due(),
                self.status_out.next_due(),
                self.multicast.as_ref().and_then(|m| m.1.next_due()),
            ]
            .into_iter()
            .flatten()
            .chain(self.clients.iter().filter_map(|c| c.channel.next_due()))
            {
                wake = wake.min(d);
            }
            if matches!(self.state, RobotState::Armed | RobotState::Flying) {
                wake = wake.min(self.last_feed + self.cfg.watchdog);
            }
            let now = Instant::now();
            if wake > now {
                match rx.recv_timeout(wake - now) {
                    Ok(ev) => self.handle(ev),
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => break,
                }
            }
            while let Ok(ev) = rx.try_recv() {
                self.handle(ev);
            }
        }
        self.publish_snapshot();
    }

    fn handle(&mut self, ev: Event) {
        match ev {
            Event::NatNet(d, from) => self.handle_natnet(&d, from),
            Event::Link(d, from, at) => {
                self.counts.link_datagrams_received += 1;
                if self.in_window(&self.cfg.link_dropouts, at) {
                    self.counts.link_frames_dropout += 1;
                    return;
                }
                self.link_in_from = Some(from);
                let at = self.arrival(&d, from, at);
                self.link_in.push(&d, at);
                self.flush(Instant::now());
            }
        }
    }

    /// When a host frame arrived: when the receiver thread took it off the socket, or earlier
    /// by what the frame's own stamp (the host's clock when it sent it, the same monotonic
    /// clock on loopback) shows the thread to have been late: the host's clock zero is taken as
    /// the earliest `received - stamp` of its frames so far (the quickest delivery), and the
    /// frame as arrived at that zero plus its stamp. On a busy machine the thread can wake
    /// milliseconds late; the emulated robot's link should not be.
    fn arrival(&mut self, d: &[u8], from: SocketAddr, received: Instant) -> Instant {
        let Ok(frame) = LinkFrame::decode(d) else {
            return received;
        };
        let sent = Duration::from_micros(frame.timestamp_us);
        let Some(zero) = received.checked_sub(sent) else {
            return received;
        };
        // A new sender, or a clock that went back (a new session), starts a new estimate.
        let zero = match self.host_clock {
            Some((addr, z, last)) if addr == from && frame.timestamp_us >= last => z.min(zero),
            _ => zero,
        };
        self.host_clock = Some((from, zero, frame.timestamp_us));
        (zero + sent).min(received)
    }

    fn sim_time(&self) -> f64 {
        self.plant.time() - self.time_at_release
    }

    /// Advances the plant to wall-clock `t` exactly (only while released), in internal steps
    /// of at most `h_max`: a frame shows the state at its own time, a command acts from its
    /// arrival, as on the robot (not from the last whole `h_max` step before them).
    fn advance_to(&mut self, t: Instant) {
        let Some(released) = self.events.released_at else {
            return;
        };
        if self.plant_error.is_some() || t <= released {
            return;
        }
        let dt = (t - released).as_secs_f64() + self.time_at_release - self.plant.time();
        if dt > 0.0 {
            if let Err(e) = self.plant.do_step(dt) {
                self.plant_error = Some(e.to_string());
            }
        }
    }

    /// Whether `t` falls in one of `windows` (s after the release).
    fn in_window(&self, windows: &[(f64, f64)], t: Instant) -> bool {
        let Some(released) = self.events.released_at else {
            return false;
        };
        if t < released {
            return false;
        }
        let s = (t - released).as_secs_f64();
        windows.iter().any(|&(a, b)| s >= a && s < b)
    }

    fn in_dropout(&self, t: Instant) -> bool {
        self.in_window(&self.cfg.dropouts, t)
    }

    fn publish_frame(&mut self, t: Instant, buf: &mut [u8]) {
        self.frame_number = self.frame_number.wrapping_add(1);
        self.counts.mocap_frames_generated += 1;
        if self.in_dropout(t) {
            self.counts.mocap_frames_dropout += 1;
            if self.events.dropout_started_at.is_none() {
                self.events.dropout_started_at = Some(Instant::now());
            }
            return;
        }
        let out = self.plant.outputs();
        let q = if self.cfg.mocap_noise > 0.0 {
            let sigma = self.cfg.mocap_noise;
            let mut normal = || {
                // Box-Muller from the mocap fault generator.
                let u: f64 = self.mocap_rng.gen_range(f64::MIN_POSITIVE..1.0);
                let v: f64 = self.mocap_rng.gen();
                (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
            };
            let noise = nalgebra::Vector3::new(normal(), normal(), normal()) * sigma;
            So3::from_quaternion(out.q)
                .map(|r| (r * So3::exp(&noise)).to_quaternion())
                .unwrap_or(out.q)
        } else {
            out.q
        };
        let (position, orientation_xyzw) = self.cfg.up_axis.from_world(out.p, q);
        let body = RigidBody {
            id: self.cfg.rigid_body_id,
            position,
            orientation_xyzw,
            mean_error: 2e-4,
            params: if self.plant_error.is_none() { 1 } else { 0 },
        };
        let now = Instant::now();
        let ticks = (now - self.start).as_micros() as u64;
        let frame = FrameContent {
            frame_number: self.frame_number,
            rigid_bodies: std::slice::from_ref(&body),
            suffix: FrameSuffix {
                timestamp: (t - self.start).as_secs_f64(),
                stamp_camera_mid_exposure: (t - self.start).as_micros() as u64,
                stamp_data_received: ticks,
                stamp_transmit: ticks,
                ..FrameSuffix::default()
            },
            ..FrameContent::default()
        };
        let Ok(n) = natnet::write_frame_of_data(buf, self.version, &frame) else {
            return;
        };
        // NatNet has no CRC: a corrupted frame is modelled as a truncated datagram (its header
        // then disagrees with its length), which a client must reject.
        let corrupt = self.cfg.mocap_faults.corrupt;
        let n = if corrupt > 0.0 && self.mocap_rng.gen_bool(corrupt.clamp(0.0, 1.0)) {
            self.mocap_corrupted += 1;
            n / 2
        } else {
            n
        };
        let d = &buf[..n];
        // As Motive: with multicast transmission frames go to the group only; unicast clients
        // get them otherwise.
        if let Some((_, ch)) = &mut self.multicast {
            ch.push(d, now);
        } else {
            for c in &mut self.clients {
                c.channel.push(d, now);
            }
        }
        self.flush(now);
    }

    fn flush(&mut self, now: Instant) {
        for c in &mut self.clients {
            while let Some(d) = c.channel.pop_due(now) {
                match self.data.send_to(&d, c.addr) {
                    Ok(_) => {
                        self.counts.mocap_datagrams_sent += 1;
                        self.events.last_mocap_sent_at = Some(now);
                    }
                    Err(_) => self.counts.send_errors += 1,
                }
            }
        }
        if let Some((addr, ch)) = &mut self.multicast {
            while let Some(d) = ch.pop_due(now) {
                match self.data.send_to(&d, *addr) {
                    Ok(_) => {
                        self.counts.mocap_datagrams_sent += 1;
                        self.events.last_mocap_sent_at = Some(now);
                    }
                    Err(_) => self.counts.send_errors += 1,
                }
            }
        }
        while let Some(d) = self.status_out.pop_due(now) {
            if let Some(host) = self.host {
                match self.robot.send_to(&d, host) {
                    Ok(_) => self.counts.status_sent += 1,
                    Err(_) => self.counts.send_errors += 1,
                }
            }
        }
        self.deliver_link(now);
    }

    /// Hands the host frames due by `until` to the robot, each at its own delivery time: a
    /// frame takes effect when it arrives, as on the robot, not when this thread got to it
    /// (which, on a busy machine, can be milliseconds later).
    fn deliver_link(&mut self, until: Instant) {
        while let Some(at) = self.link_in.next_due().filter(|t| *t <= until) {
            let Some(d) = self.link_in.pop_due(until) else {
                break;
            };
            // Never before what the robot side has already seen (its clock is monotonic).
            self.handle_link(&d, at.max(self.robot_time));
        }
    }

    fn handle_natnet(&mut self, d: &[u8], from: SocketAddr) {
        self.counts.natnet_commands_received += 1;
        let Ok((id, payload)) = natnet::parse_header(d) else {
            return;
        };
        match id {
            natnet::NAT_CONNECT => {
                let req = natnet::ConnectRequest::parse_payload(payload);
                if let Some(v) = req.requested_version {
                    if v.is_supported() {
                        self.version = v;
                    }
                }
                self.subscribe(from);
                self.counts.natnet_connects += 1;
                let info = ServerInfo {
                    app_name: "harpoon-emu",
                    app_version: [0, 1, 0, 0],
                    natnet_version: self.version,
                    high_res_clock_frequency: 1_000_000,
                    data_port: self.data.local_addr().map(|a| a.port()).unwrap_or(0),
                    multicast: self.multicast.is_some(),
                    multicast_group: self
                        .cfg
                        .multicast
                        .map(|a| a.ip().octets())
                        .unwrap_or(natnet::DEFAULT_MULTICAST_GROUP),
                };
                let mut buf = [0u8; 512];
                if let Ok(n) = natnet::write_server_info(&mut buf, &info) {
                    if self.command.send_to(&buf[..n], from).is_err() {
                        self.counts.send_errors += 1;
                    }
                }
            }
            natnet::NAT_REQUEST_MODELDEF => {
                let body = RigidBodyDescription {
                    name: self.cfg.rigid_body_name.clone(),
                    id: self.cfg.rigid_body_id,
                    parent_id: -1,
                    offset: [0.0; 3],
                    markers: MARKERS.to_vec(),
                };
                let mut buf = vec![0u8; 1024];
                match natnet::write_model_def(&mut buf, self.version, &[body]) {
                    Ok(n) => {
                        self.counts.natnet_descriptions += 1;
                        if self.command.send_to(&buf[..n], from).is_err() {
                            self.counts.send_errors += 1;
                        }
                    }
                    Err(_) => self.counts.send_errors += 1,
                }
            }
            natnet::NAT_KEEPALIVE => self.subscribe(from),
            natnet::NAT_DISCONNECT => self.clients.retain(|c| c.addr != from),
            _ => {
                let mut buf = [0u8; 8];
                if let Ok(n) = natnet::write_empty(&mut buf, natnet::NAT_UNRECOGNIZED_REQUEST) {
                    let _ = self.command.send_to(&buf[..n], from);
                }
            }
        }
    }

    fn subscribe(&mut self, addr: SocketAddr) {
        if self.clients.iter().any(|c| c.addr == addr) {
            return;
        }
        if self.clients.len() >= MAX_CLIENTS {
            self.clients.remove(0);
        }
        let seed = self.cfg.seed ^ (self.counts.natnet_connects + 1).wrapping_mul(0x9e37_79b9);
        self.clients.push(Client {
            addr,
            channel: FaultChannel::new(
                Faults {
                    corrupt: 0.0,
                    ..self.cfg.mocap_faults
                },
                seed,
            ),
        });
    }

    fn handle_link(&mut self, d: &[u8], now: Instant) {
        self.robot_time = self.robot_time.max(now);
        if self.c_robot.is_some() {
            self.handle_link_c(d, now);
            return;
        }
        let frame = match self.filter.accept(d) {
            Ok(f) => f,
            Err(_) => {
                let c = self.filter.counts();
                self.counts.link_bad_crc = c.bad_crc;
                self.counts.link_malformed = c.malformed;
                self.counts.link_duplicate = c.duplicate;
                self.counts.link_out_of_order = c.out_of_order;
                return;
            }
        };
        self.counts.link_accepted = self.filter.counts().accepted;
        self.host = self.link_in_from;
        // Bring the plant to now before the command takes effect.
        self.advance_to(now);
        let before = (self.state, self.flags);
        if frame.message == Message::Arm && self.flags & status_flags::RELEASED == 0 {
            // Arming the held robot starts a new cycle (a pre-flight check arms and stops it
            // before the session does): its stop is the one the events report.
            self.events.stop_received_at = None;
            self.events.stop_reason = None;
        }
        match frame.message {
            Message::Arm => match self.state {
                RobotState::Idle => self.state = RobotState::Armed,
                RobotState::Stopped => {
                    self.state = if self.flags & status_flags::RELEASED != 0 {
                        RobotState::Flying
                    } else {
                        RobotState::Armed
                    };
                    self.flags &= !(status_flags::MOTOR_STOPPED | status_flags::WATCHDOG_TRIPPED);
                }
                _ => {}
            },
            Message::Release => {
                if self.state == RobotState::Armed {
                    self.state = RobotState::Flying;
                    self.flags |= status_flags::RELEASED;
                    self.events.released_at = Some(now);
                    self.events.released_at_timestamp = Some((now - self.start).as_secs_f64());
                    self.time_at_release = self.plant.time();
                } else {
                    self.counts.link_ignored += 1;
                }
            }
            Message::Command { omega_cmd } => {
                if self.state == RobotState::Flying {
                    self.plant.set_command(Vector3::new(
                        omega_cmd[0] as f64,
                        omega_cmd[1] as f64,
                        omega_cmd[2] as f64,
                    ));
                    self.counts.commands_applied += 1;
                } else if self.state != RobotState::Armed {
                    self.counts.link_ignored += 1;
                }
            }
            Message::Fire => {
                if self.state == RobotState::Flying && self.flags & status_flags::GEAR_FIRED == 0 {
                    self.plant.fire();
                    self.flags |= status_flags::GEAR_FIRED;
                    self.events.fired_sim_time = Some(self.sim_time());
                } else {
                    self.counts.link_ignored += 1;
                }
            }
            Message::Stop { reason } => {
                self.motor_stop();
                if self.events.stop_received_at.is_none() {
                    self.events.stop_received_at = Some(now);
                    self.events.stop_reason = Some(reason);
                }
            }
            Message::Heartbeat => {}
            Message::Ping => self.send_pong(now, frame.seq, frame.timestamp_us),
            Message::Status(_) | Message::Pong { .. } => self.counts.link_ignored += 1,
        }
        self.last_feed = now;
        if (self.state, self.flags) != before {
            self.send_status(now);
        }
    }

    /// Microseconds since the loop started: the C robot's clock.
    fn micros(&self, t: Instant) -> u64 {
        t.saturating_duration_since(self.start).as_micros() as u64
    }

    /// A host datagram through the C robot side: its filter and state machine, then its
    /// timers (a state change sends a status at once, as the Rust side does).
    fn handle_link_c(&mut self, d: &[u8], now: Instant) {
        let now_us = self.micros(now);
        let Some(c) = self.c_robot.as_mut() else {
            return;
        };
        let verdict = c.receive(d, now_us);
        let counts = c.counts();
        self.counts.link_accepted = counts.accepted;
        self.counts.link_bad_crc = counts.bad_crc;
        self.counts.link_malformed = counts.malformed;
        self.counts.link_duplicate = counts.duplicate;
        self.counts.link_out_of_order = counts.out_of_order;
        if verdict != Verdict::Accepted {
            return;
        }
        self.host = self.link_in_from;
        self.last_feed = now;
        // Bring the plant to now before the frame takes effect.
        self.advance_to(now);
        self.apply_c_actions(now);
        self.poll_c(now);
    }

    /// The C robot's timers at `now` (watchdog, due and periodic status), with the plant
    /// brought to `now` first (the status reports it, a watchdog stop acts on it).
    fn poll_c(&mut self, now: Instant) {
        self.robot_time = self.robot_time.max(now);
        self.advance_to(now);
        let now_us = self.micros(now);
        let rates = self.plant.rates();
        let (theta, tau) = (self.plant.theta(), self.plant.state().tau.y);
        let Some(c) = self.c_robot.as_mut() else {
            return;
        };
        c.set_joint(theta as f32, rates.theta_dot as f32, tau as f32);
        c.poll(now_us);
        self.apply_c_actions(now);
    }

    /// Carries out what the C robot asked for: motor, releaser, gear, status frames out.
    fn apply_c_actions(&mut self, now: Instant) {
        let Some(c) = self.c_robot.as_mut() else {
            return;
        };
        let actions = c.take_actions();
        let (ignored, trips, commands) = c.activity();
        self.state = c.state();
        self.flags = c.flags();
        self.counts.link_ignored = u64::from(ignored);
        self.counts.watchdog_trips = u64::from(trips);
        self.counts.commands_applied = u64::from(commands);
        self.counts.pongs_sent = u64::from(c.pongs());
        for a in actions {
            match a {
                RobotAction::Motor(w) => self.plant.set_command(Vector3::new(
                    f64::from(w[0]),
                    f64::from(w[1]),
                    f64::from(w[2]),
                )),
                RobotAction::Arm => {
                    if self.flags & status_flags::RELEASED == 0 {
                        // A new cycle of the held robot, as on the Rust side.
                        self.events.stop_received_at = None;
                        self.events.stop_reason = None;
                    }
                }
                RobotAction::Release => {
                    self.events.released_at = Some(now);
                    self.events.released_at_timestamp = Some((now - self.start).as_secs_f64());
                    self.time_at_release = self.plant.time();
                }
                RobotAction::Fire => {
                    self.plant.fire();
                    self.events.fired_sim_time = Some(self.sim_time());
                }
                RobotAction::Stopped(STOP_WATCHDOG) => {
                    self.events.watchdog_tripped_at = Some(now);
                }
                RobotAction::Stopped(reason) => {
                    if self.events.stop_received_at.is_none() {
                        self.events.stop_received_at = Some(now);
                        self.events.stop_reason = Some(match reason {
                            0 => StopReason::Done,
                            1 => StopReason::Operator,
                            2 => StopReason::MocapStale,
                            3 => StopReason::LinkLost,
                            _ => StopReason::Abort,
                        });
                    }
                }
                RobotAction::Send(frame) => {
                    if !self.link_down(now) {
                        self.send_robot_frame(&frame, now);
                    }
                }
            }
        }
    }

    fn motor_stop(&mut self) {
        self.plant.set_command(Vector3::zeros());
        self.state = RobotState::Stopped;
        self.flags |= status_flags::MOTOR_STOPPED;
    }

    fn check_watchdog(&mut self, now: Instant) {
        if matches!(self.state, RobotState::Armed | RobotState::Flying)
            && now.duration_since(self.last_feed) > self.cfg.watchdog
        {
            self.advance_to(now);
            self.motor_stop();
            self.flags |= status_flags::WATCHDOG_TRIPPED;
            self.counts.watchdog_trips += 1;
            self.events.watchdog_tripped_at = Some(now);
            self.send_status(now);
        }
    }

    /// Answers a ping at once (through the status channel's faults), stamped with the
    /// robot's clock.
    fn send_pong(&mut self, now: Instant, ping_seq: u32, ping_timestamp_us: u64) {
        if self.link_down(now) {
            return;
        }
        self.counts.pongs_sent += 1;
        self.send_robot_message(
            now,
            Message::Pong {
                ping_seq,
                ping_timestamp_us,
            },
        );
    }

    /// Whether `now` is in a link dropout window (counted: nothing is sent then).
    fn link_down(&mut self, now: Instant) -> bool {
        let down = self.in_window(&self.cfg.link_dropouts, now);
        if down {
            self.counts.status_frames_dropout += 1;
        }
        down
    }

    /// Sends a robot-to-host message stamped `now`, with the next number of the robot's one
    /// sequence (statuses and pongs).
    fn send_robot_message(&mut self, now: Instant, message: Message) {
        self.status_seq = self.status_seq.wrapping_add(1);
        let frame = LinkFrame {
            seq: self.status_seq,
            timestamp_us: self.micros(now),
            message,
        };
        let mut buf = [0u8; MAX_FRAME];
        if let Ok(n) = frame.encode(&mut buf) {
            self.send_robot_frame(&buf[..n], now);
        }
    }

    /// Queues a robot-to-host frame on the status channel and sends what is due.
    fn send_robot_frame(&mut self, frame: &[u8], now: Instant) {
        self.status_out.push(frame, now);
        while let Some(d) = self.status_out.pop_due(now) {
            if let Some(host) = self.host {
                match self.robot.send_to(&d, host) {
                    Ok(_) => self.counts.status_sent += 1,
                    Err(_) => self.counts.send_errors += 1,
                }
            }
        }
    }

    fn send_status(&mut self, now: Instant) {
        if self.host.is_none() || self.link_down(now) {
            return;
        }
        // The status reports the joint as it is now, as the robot's encoder reads it.
        self.advance_to(now);
        let rates = self.plant.rates();
        let tau = self.plant.state().tau;
        let c = self.filter.counts();
        let status = RobotStatus {
            state: self.state,
            flags: self.flags,
            last_accepted_seq: self.filter.last_accepted().unwrap_or(0),
            theta: self.plant.theta() as f32,
            theta_dot: rates.theta_dot as f32,
            tau: tau.y as f32,
            rx_accepted: c.accepted as u32,
            rx_rejected: c.rejected() as u32,
        };
        self.send_robot_message(now, Message::Status(status));
    }

    fn publish_snapshot(&mut self) {
        let mut fc = [FaultCounts::default(); 3];
        for c in &self.clients {
            let k = c.channel.counts();
            fc[0].offered += k.offered;
            fc[0].lost += k.lost;
            fc[0].corrupted += k.corrupted;
            fc[0].duplicated += k.duplicated;
            fc[0].reordered += k.reordered;
        }
        fc[0].corrupted = self.mocap_corrupted;
        fc[1] = self.link_in.counts();
        fc[2] = self.status_out.counts();
        let mut s = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        s.counts = self.counts;
        s.state = self.state;
        s.outputs = self.plant.outputs();
        s.events = self.events;
        s.fault_counts = fc;
        s.plant_error.clone_from(&self.plant_error);
        s.robot_side = if self.c_robot.is_some() {
            RobotSide::C
        } else {
            RobotSide::Rust
        };
    }
}
