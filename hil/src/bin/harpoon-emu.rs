//! `harpoon-emu`: the Harpoon robot emulator on loopback. It serves NatNet (command port, frames
//! unicast to connected clients, optionally multicast) and the robot link, runs the plant in
//! real time, and prints its counters (JSON) when it stops: after `--duration-s` (exit 0), or on
//! SIGINT / SIGTERM (exit 130 / 143). Fault settings are checked by
//! [`harpoon_hil::faults::FaultSettings::validate`], as the bench's `[unit.hil.emulator]`.

use clap::Parser;
use harpoon_hil::emu::{self, EmulatorConfig, RobotSide};
use harpoon_hil::faults::{FaultSettings, SettingError};
use harpoon_hil::natnet::{NatNetVersion, UpAxis, DEFAULT_MULTICAST_GROUP};
use std::net::{Ipv4Addr, SocketAddrV4};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Harpoon robot emulator: the plant model in real time behind NatNet and the robot link.
#[derive(Debug, Parser)]
#[command(name = "harpoon-emu", version)]
struct Args {
    /// Address to bind (a loopback address).
    #[arg(long, default_value = "127.0.0.1")]
    bind: Ipv4Addr,
    /// NatNet command port (Motive: 1510; 0 = ephemeral).
    #[arg(long, default_value_t = 1510)]
    command_port: u16,
    /// NatNet data port frames are sent from (Motive: 1511; 0 = ephemeral).
    #[arg(long, default_value_t = 1511)]
    data_port: u16,
    /// Robot link port (0 = ephemeral).
    #[arg(long, default_value_t = 1512)]
    robot_port: u16,
    /// Mocap frames per second.
    #[arg(long, default_value_t = 200.0)]
    rate: f64,
    /// NatNet stream version served unless the client asks for another (3.0 .. 4.x).
    #[arg(long, default_value = "3.1")]
    natnet: String,
    /// Up axis of the stream: y (Motive default) or z.
    #[arg(long, default_value = "y")]
    up: UpAxis,
    /// Streaming id of the robot's rigid body.
    #[arg(long, default_value_t = 1)]
    rigid_body: i32,
    /// The robot's rigid-body name in the data descriptions (`NAT_MODELDEF`).
    #[arg(long, default_value = harpoon_hil::emu::DEFAULT_RIGID_BODY_NAME)]
    rigid_body_name: String,
    /// Also stream to the multicast group 239.255.42.99 at this port.
    #[arg(long)]
    multicast_port: Option<u16>,
    /// Robot-side watchdog (ms): motor stop when commands stop.
    #[arg(long, default_value_t = 50)]
    watchdog_ms: u64,
    /// Run time (s), then stop and print the counters.
    #[arg(long, default_value_t = 60.0)]
    duration_s: f64,
    /// Motion-capture attitude noise, standard deviation per body axis (deg).
    #[arg(long, default_value_t = 0.0)]
    noise_deg: f64,
    /// A plant parameter of the emulated robot, `NAME=VALUE` with the plant FMU's names
    /// (repeatable; e.g. `--plant servo_kv=4e-4`): a robot unlike the nominal model.
    #[arg(long)]
    plant: Vec<String>,
    /// Loss probability per datagram.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Corruption probability per datagram.
    #[arg(long, default_value_t = 0.0)]
    corrupt: f64,
    /// Duplication probability per datagram.
    #[arg(long, default_value_t = 0.0)]
    duplicate: f64,
    /// Reordering probability per datagram.
    #[arg(long, default_value_t = 0.0)]
    reorder: f64,
    /// Fixed extra delay (ms).
    #[arg(long, default_value_t = 0.0)]
    delay_ms: f64,
    /// Uniform random extra delay up to this (ms).
    #[arg(long, default_value_t = 0.0)]
    jitter_ms: f64,
    /// Channels the faults apply to, comma separated: mocap, command, status.
    #[arg(long, default_value = "mocap,command,status")]
    fault_channels: String,
    /// Mocap dropout window `START:END` in seconds after release (repeatable).
    #[arg(long)]
    dropout: Vec<String>,
    /// Robot-link dropout window `START:END` in seconds after release: host frames lost, no
    /// status sent (repeatable).
    #[arg(long)]
    link_dropout: Vec<String>,
    /// Seed of the fault generators.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Which code runs the robot's side of the link: rust (the emulator's own) or c (the
    /// firmware's hil/firmware/harpoon_link.c).
    #[arg(long, default_value = "rust")]
    robot_side: RobotSide,
}

fn parse_version(s: &str) -> Result<NatNetVersion, String> {
    let mut parts = s.split('.').map(|p| p.parse::<u8>());
    let major = parts.next().and_then(Result::ok);
    let minor = parts.next().unwrap_or(Ok(0)).ok();
    match (major, minor) {
        (Some(a), Some(b)) if NatNetVersion::new(a, b, 0, 0).is_supported() => {
            Ok(NatNetVersion::new(a, b, 0, 0))
        }
        _ => Err(format!("--natnet must be 3.x or 4.x, got {s:?}")),
    }
}

/// A window `START:END` (seconds; checked with the other settings).
fn parse_window(option: &str, s: &str) -> Result<(f64, f64), String> {
    let parsed = s
        .split_once(':')
        .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
    parsed.ok_or_else(|| format!("--{option} must be START:END in seconds, got {s:?}"))
}

/// A settings error with the option's name (`jitter_ms` is `--jitter-ms`, `dropouts`
/// `--dropout`).
fn option_error(e: SettingError) -> String {
    let option = match e.field {
        "dropouts" => "dropout".to_string(),
        "link_dropouts" => "link-dropout".to_string(),
        f => f.replace('_', "-"),
    };
    format!("--{option} {}: {}", e.value, e.expected)
}

fn run(a: Args, signal: &AtomicUsize) -> Result<Option<i32>, String> {
    let settings = FaultSettings {
        loss: a.loss,
        corrupt: a.corrupt,
        duplicate: a.duplicate,
        reorder: a.reorder,
        delay_ms: a.delay_ms,
        jitter_ms: a.jitter_ms,
        dropouts: a
            .dropout
            .iter()
            .map(|s| parse_window("dropout", s))
            .collect::<Result<_, _>>()?,
        link_dropouts: a
            .link_dropout
            .iter()
            .map(|s| parse_window("link-dropout", s))
            .collect::<Result<_, _>>()?,
    };
    let faults = settings.faults().map_err(option_error)?;
    if !(a.noise_deg.is_finite() && a.noise_deg >= 0.0) {
        return Err(format!(
            "--noise-deg {}: must be an angle >= 0 deg",
            a.noise_deg
        ));
    }
    let overrides = a
        .plant
        .iter()
        .map(|s| {
            s.split_once('=')
                .and_then(|(n, v)| Some((n.trim(), v.trim().parse::<f64>().ok()?)))
                .ok_or_else(|| format!("--plant {s:?}: must be NAME=VALUE"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let plant = emu::plant_with(overrides).map_err(|e| format!("--plant: {e}"))?;
    if !(a.duration_s.is_finite() && a.duration_s >= 0.0) {
        return Err(format!(
            "--duration-s {}: must be a time >= 0 s",
            a.duration_s
        ));
    }
    let mut cfg = EmulatorConfig {
        bind: a.bind,
        command_port: a.command_port,
        data_port: a.data_port,
        robot_port: a.robot_port,
        mocap_rate_hz: a.rate,
        natnet_version: parse_version(&a.natnet)?,
        up_axis: a.up,
        rigid_body_id: a.rigid_body,
        rigid_body_name: a.rigid_body_name,
        multicast: a.multicast_port.map(|p| {
            let [x, y, z, w] = DEFAULT_MULTICAST_GROUP;
            SocketAddrV4::new(Ipv4Addr::new(x, y, z, w), p)
        }),
        watchdog: Duration::from_millis(a.watchdog_ms),
        max_runtime: Duration::from_secs_f64(a.duration_s.clamp(0.0, 86_400.0) + 1.0),
        seed: a.seed,
        robot_side: a.robot_side,
        plant,
        mocap_noise: a.noise_deg.to_radians(),
        dropouts: settings.dropouts,
        link_dropouts: settings.link_dropouts,
        ..EmulatorConfig::default()
    };
    for ch in a
        .fault_channels
        .split(',')
        .map(str::trim)
        .filter(|c| !c.is_empty())
    {
        match ch {
            "mocap" => cfg.mocap_faults = faults,
            "command" => cfg.command_faults = faults,
            "status" => cfg.status_faults = faults,
            other => {
                return Err(format!(
                    "unknown fault channel {other:?} (mocap, command, status)"
                ))
            }
        }
    }
    let robot_side = cfg.robot_side;
    let h = emu::start(cfg).map_err(|e| e.to_string())?;
    println!(
        "harpoon-emu: NatNet command {} data {} robot {} (robot side: {})",
        h.natnet_command_addr(),
        h.natnet_data_addr(),
        h.robot_addr(),
        robot_side
    );
    let end = Instant::now() + Duration::from_secs_f64(a.duration_s.clamp(0.0, 86_400.0));
    let mut stopped_by = None;
    while Instant::now() < end && h.is_running() {
        let sig = signal.load(Ordering::SeqCst);
        if sig != 0 {
            stopped_by = Some(sig as i32);
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let s = h.stop();
    if let Some(sig) = stopped_by {
        let name = if sig == signal_hook::consts::SIGTERM {
            "SIGTERM"
        } else {
            "SIGINT"
        };
        println!("stopped by {name}");
    }
    let json = |v: serde_json::Result<String>| v.unwrap_or_else(|e| format!("\"{e}\""));
    println!("state: {:?}", s.state);
    println!("counts: {}", json(serde_json::to_string(&s.counts)));
    println!(
        "faults (mocap, command, status): {}",
        json(serde_json::to_string(&s.fault_counts))
    );
    if let Some(e) = s.plant_error {
        println!("plant error: {e}");
    }
    Ok(stopped_by)
}

fn main() -> ExitCode {
    let args = Args::parse();
    // SIGINT / SIGTERM: stop, print the counters, exit 128 + the signal's number.
    let signal = Arc::new(AtomicUsize::new(0));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register_usize(sig, signal.clone(), sig as usize) {
            eprintln!("harpoon-emu: warning: cannot handle signal {sig} ({e}); it will kill without counters");
        }
    }
    match run(args, &signal) {
        Ok(None) => ExitCode::SUCCESS,
        Ok(Some(sig)) => ExitCode::from((128 + sig) as u8),
        Err(e) => {
            eprintln!("harpoon-emu: {e}");
            ExitCode::from(2)
        }
    }
}
