//! `harpoon-emu`: the Harpoon robot emulator on loopback. It serves NatNet (command port, frames
//! unicast to connected clients, optionally multicast) and the robot link, runs the plant in
//! real time, and prints its counters when it stops (after `--duration-s`, or when killed).

use clap::Parser;
use harpoon_hil::emu::{self, EmulatorConfig};
use harpoon_hil::faults::Faults;
use harpoon_hil::natnet::{NatNetVersion, UpAxis, DEFAULT_MULTICAST_GROUP};
use std::net::{Ipv4Addr, SocketAddrV4};
use std::process::ExitCode;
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
    /// Also stream to the multicast group 239.255.42.99 at this port.
    #[arg(long)]
    multicast_port: Option<u16>,
    /// Robot-side watchdog (ms): motor stop when commands stop.
    #[arg(long, default_value_t = 50)]
    watchdog_ms: u64,
    /// Run time (s), then stop and print the counters.
    #[arg(long, default_value_t = 60.0)]
    duration_s: f64,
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
    /// Seed of the fault generators.
    #[arg(long, default_value_t = 1)]
    seed: u64,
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

fn parse_window(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("--dropout must be START:END in seconds, got {s:?}"))?;
    let a: f64 = a.parse().map_err(|_| format!("bad dropout start {a:?}"))?;
    let b: f64 = b.parse().map_err(|_| format!("bad dropout end {b:?}"))?;
    if !(a.is_finite() && b.is_finite() && b > a) {
        return Err(format!("dropout END must be after START, got {s:?}"));
    }
    Ok((a, b))
}

fn ms(v: f64) -> Result<Duration, String> {
    if v.is_finite() && v >= 0.0 {
        Ok(Duration::from_secs_f64(v / 1e3))
    } else {
        Err(format!("delays must be >= 0 ms, got {v}"))
    }
}

fn run(a: Args) -> Result<(), String> {
    for (name, p) in [
        ("loss", a.loss),
        ("corrupt", a.corrupt),
        ("duplicate", a.duplicate),
        ("reorder", a.reorder),
    ] {
        if !(0.0..=1.0).contains(&p) {
            return Err(format!("--{name} must be a probability in [0, 1], got {p}"));
        }
    }
    let faults = Faults {
        loss: a.loss,
        corrupt: a.corrupt,
        duplicate: a.duplicate,
        reorder: a.reorder,
        delay: ms(a.delay_ms)?,
        jitter: ms(a.jitter_ms)?,
    };
    let mut cfg = EmulatorConfig {
        bind: a.bind,
        command_port: a.command_port,
        data_port: a.data_port,
        robot_port: a.robot_port,
        mocap_rate_hz: a.rate,
        natnet_version: parse_version(&a.natnet)?,
        up_axis: a.up,
        rigid_body_id: a.rigid_body,
        multicast: a.multicast_port.map(|p| {
            let [x, y, z, w] = DEFAULT_MULTICAST_GROUP;
            SocketAddrV4::new(Ipv4Addr::new(x, y, z, w), p)
        }),
        watchdog: Duration::from_millis(a.watchdog_ms),
        max_runtime: Duration::from_secs_f64(a.duration_s.clamp(0.0, 86_400.0) + 1.0),
        seed: a.seed,
        dropouts: a
            .dropout
            .iter()
            .map(|s| parse_window(s))
            .collect::<Result<_, _>>()?,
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
    let h = emu::start(cfg).map_err(|e| e.to_string())?;
    println!(
        "harpoon-emu: NatNet command {} data {} robot {}",
        h.natnet_command_addr(),
        h.natnet_data_addr(),
        h.robot_addr()
    );
    let end = Instant::now() + Duration::from_secs_f64(a.duration_s.clamp(0.0, 86_400.0));
    while Instant::now() < end && h.is_running() {
        std::thread::sleep(Duration::from_millis(50));
    }
    let s = h.stop();
    println!("state: {:?}", s.state);
    println!("counts: {:?}", s.counts);
    println!("faults (mocap, command, status): {:?}", s.fault_counts);
    if let Some(e) = s.plant_error {
        println!("plant error: {e}");
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("harpoon-emu: {e}");
            ExitCode::from(2)
        }
    }
}
