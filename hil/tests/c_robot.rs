//! The emulator with its robot side in C (`EmulatorConfig::robot_side = RobotSide::C`: the
//! firmware's `hil/firmware/harpoon_link.c` through `harpoon_hil::firmware`), against the same
//! emulator with its Rust robot side: the closed-loop 180 deg flip flown through both, without
//! faults and under 10 % loss with 1 % corruption on every channel (fixed seeds), compared by
//! fire time and by the session log's line counts; and the C side's watchdog, stop and refusal
//! of replayed frames. Real time: each flip takes about 0.7 s.

use harpoon_control::{Controller, ControllerParams, Measurement};
use harpoon_hil::emu::{self, EmulatorConfig, EmulatorSnapshot, RobotSide};
use harpoon_hil::faults::Faults;
use harpoon_hil::link::{status_flags, LinkFrame, Message, RobotState, StopReason, MAX_FRAME};
use harpoon_hil::session::{
    AbortReason, HilSession, SessionConfig, SessionError, SessionReport, SessionState,
};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

fn start(cfg: EmulatorConfig) -> emu::EmulatorHandle {
    emu::start(EmulatorConfig {
        max_runtime: Duration::from_secs(8),
        ..cfg
    })
    .expect("emulator starts on loopback")
}

fn session_for(emu: &emu::EmulatorHandle, log: Option<&Path>) -> HilSession {
    let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
    cfg.log_path = log.map(Path::to_path_buf);
    HilSession::connect(cfg).expect("handshake with the emulator")
}

/// Session-log lines counted by `dir,channel,kind,result`.
fn log_counts(path: &Path) -> BTreeMap<String, u64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut m = BTreeMap::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        *m.entry(format!("{},{},{},{}", f[1], f[2], f[3], f[6]))
            .or_insert(0) += 1;
    }
    m
}

fn attitude(q: [f64; 4]) -> nalgebra::Matrix3<f64> {
    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner()
}

/// One emulated flip.
struct Flip {
    /// Plant time of the gear firing (s after the release).
    t_fire: f64,
    /// The controller's attitude error when it fired.
    err_fire: f64,
    log: BTreeMap<String, u64>,
    report: SessionReport,
    emu: EmulatorSnapshot,
}

/// The closed-loop flip (120 steps at 200 Hz, the controller on HIL time) through `side`.
fn flip(side: RobotSide, faults: Faults, seed: u64) -> Flip {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("session.csv");
    let emu = start(EmulatorConfig {
        robot_side: side,
        mocap_faults: faults,
        command_faults: faults,
        status_faults: faults,
        seed,
        ..EmulatorConfig::default()
    });
    let mut s = session_for(&emu, Some(&log));
    s.arm().unwrap();
    let mut pose = s.release().unwrap();
    let mut ctl = Controller::new(ControllerParams::default()).unwrap();
    let mut err_fire = None;
    for _ in 0..120 {
        let t = pose.time.expect("poses after the release have a HIL time");
        let out = ctl
            .step(&Measurement::attitude(attitude(pose.q), t))
            .expect("controller step");
        if out.fire && err_fire.is_none() {
            s.fire().unwrap();
            err_fire = Some(out.theta_err);
        }
        pose = s.step(out.omega_cmd.into()).unwrap();
    }
    s.finish();
    std::thread::sleep(Duration::from_millis(20));
    let snap = emu.stop();
    let report = s.close(Duration::from_millis(30)).unwrap();
    assert_eq!(
        snap.robot_side, side,
        "the emulator ran the {side} robot side"
    );
    assert_eq!(report.state, SessionState::Done);
    Flip {
        t_fire: snap.events.fired_sim_time.expect("the flip fires"),
        err_fire: err_fire.expect("the controller fired"),
        log: log_counts(&log),
        report,
        emu: snap,
    }
}

/// The robot side's own accounting, exact in every run: every link datagram the session sent
/// arrived, and what the fault channel delivered was accepted or rejected by kind.
fn check_accounting(name: &str, f: &Flip) {
    let e = &f.emu.counts;
    let [_, cmd, status] = f.emu.fault_counts;
    assert_eq!(
        f.report.counts.link_sent, e.link_datagrams_received,
        "{name}"
    );
    let delivered = cmd.offered - cmd.lost + cmd.duplicated;
    let judged = e.link_accepted
        + e.link_bad_crc
        + e.link_malformed
        + e.link_duplicate
        + e.link_out_of_order;
    assert_eq!(
        judged, delivered,
        "{name}: every delivered frame judged once"
    );
    assert_eq!(
        e.link_bad_crc + e.link_malformed,
        cmd.corrupted,
        "{name}: corruption caught"
    );
    assert_eq!(f.report.counts.status_received, e.status_sent, "{name}");
    assert_eq!(
        f.report.status_filter.bad_crc + f.report.status_filter.malformed,
        status.corrupted,
        "{name}: the host caught every corrupted status from the C encoder"
    );
    assert!(
        f.emu.outputs.gear_fired && f.emu.outputs.gear_hit,
        "{name}: the gear hits"
    );
    assert_eq!(f.emu.events.stop_reason, Some(StopReason::Done), "{name}");
    assert_eq!(f.emu.state, RobotState::Stopped, "{name}");
}

fn get(m: &BTreeMap<String, u64>, key: &str) -> u64 {
    m.get(key).copied().unwrap_or(0)
}

#[test]
fn the_c_robot_side_flies_the_flip_like_the_rust_side_with_and_without_faults() {
    let lossy = Faults {
        loss: 0.1,
        corrupt: 0.01,
        ..Faults::NONE
    };
    for (name, faults, seed) in [
        ("no faults", Faults::NONE, 1),
        ("10 % loss, 1 % corruption", lossy, 17),
    ] {
        let rust = flip(RobotSide::Rust, faults, seed);
        let c = flip(RobotSide::C, faults, seed);
        check_accounting(&format!("{name}, Rust side"), &rust);
        check_accounting(&format!("{name}, C side"), &c);
        if !faults.is_none() {
            // Seed 17 corrupts commands and status frames within the flight (checked, so the
            // comparison covers the C side's CRC rejections and its status frames' CRC).
            for f in [&rust, &c] {
                let [mocap, cmd, status] = f.emu.fault_counts;
                assert!(mocap.lost > 0 && cmd.lost > 0 && status.lost > 0, "{name}");
                assert!(
                    cmd.corrupted > 0 && status.corrupted > 0,
                    "{name}: {cmd:?} {status:?}"
                );
            }
            assert_eq!(
                rust.emu.fault_counts[1].corrupted, c.emu.fault_counts[1].corrupted,
                "{name}: the same command frames corrupted"
            );
        }
        println!(
            "{name}: fire at {:.3} s (Rust side) vs {:.3} s (C side), diff {:.1} ms; error at \
             fire {:.2} vs {:.2} deg; gear hit at {:.1} vs {:.1} deg",
            rust.t_fire,
            c.t_fire,
            (c.t_fire - rust.t_fire) * 1e3,
            rust.err_fire.to_degrees(),
            c.err_fire.to_degrees(),
            rust.emu.outputs.gear_hit_angle.to_degrees(),
            c.emu.outputs.gear_hit_angle.to_degrees(),
        );
        let keys: std::collections::BTreeSet<&String> =
            rust.log.keys().chain(c.log.keys()).collect();
        for k in &keys {
            println!(
                "  {k:<40} Rust {:>5}  C {:>5}",
                get(&rust.log, k),
                get(&c.log, k)
            );
        }
        println!(
            "  robot: accepted {} / {}, bad CRC {} / {}, malformed {} / {}, commands applied {} \
             / {}, ignored {} / {}, status sent {} / {}",
            rust.emu.counts.link_accepted,
            c.emu.counts.link_accepted,
            rust.emu.counts.link_bad_crc,
            c.emu.counts.link_bad_crc,
            rust.emu.counts.link_malformed,
            c.emu.counts.link_malformed,
            rust.emu.counts.commands_applied,
            c.emu.counts.commands_applied,
            rust.emu.counts.link_ignored,
            c.emu.counts.link_ignored,
            rust.emu.counts.status_sent,
            c.emu.counts.status_sent,
        );
        // Fire time: one real-time flip against another, bounded as the HIL flip is against
        // the simulated one (20 ms, tests/loopback.rs); the error at firing within 1 deg.
        assert!(
            (c.t_fire - rust.t_fire).abs() <= 0.020,
            "{name}: {} vs {}",
            c.t_fire,
            rust.t_fire
        );
        assert!(
            (c.err_fire - rust.err_fire).abs() <= 1f64.to_radians(),
            "{name}"
        );
        // The frames the host sends by its own step count are the same in number.
        for k in [
            "out,link,arm,sent",
            "out,link,release,sent",
            "out,link,command,sent",
            "out,link,stop,sent",
            "out,natnet,connect,sent",
        ] {
            assert_eq!(get(&rust.log, k), get(&c.log, k), "{name}: {k}");
        }
        assert_eq!(get(&c.log, "out,link,command,sent"), 120, "{name}");
        // The robot saw the same faults on the same frames (the command channel is seeded and
        // fed one frame per step): equal counts of commands applied, up to the few fire frames
        // the host repeats until the status says fired (their number follows the round trip).
        let fires = |f: &Flip| get(&f.log, "out,link,fire,sent") as i64;
        assert!((fires(&rust) - fires(&c)).abs() <= 2, "{name}: fire frames");
        let applied = |f: &Flip| f.emu.counts.commands_applied as i64;
        assert!(
            (applied(&rust) - applied(&c)).abs() <= 2,
            "{name}: commands applied {} vs {}",
            applied(&rust),
            applied(&c)
        );
        // Paced by the clock (status every 10 ms and on changes, mocap at 200 Hz): equal to a
        // few frames over the 0.7 s flight.
        for k in ["in,link,status,ok", "in,mocap,frame,fresh"] {
            let (a, b) = (get(&rust.log, k) as i64, get(&c.log, k) as i64);
            assert!(a > 50 && (a - b).abs() <= 5, "{name}: {k}: {a} vs {b}");
        }
    }
}

#[test]
fn the_c_robot_side_trips_its_watchdog_stops_and_refuses_replays() {
    // Replay: a stray sender's old release is refused by the C filter.
    let emu = start(EmulatorConfig {
        robot_side: RobotSide::C,
        ..EmulatorConfig::default()
    });
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.idle(Duration::from_millis(120)).unwrap();
    let snap = emu.snapshot();
    assert_eq!(
        snap.state,
        RobotState::Armed,
        "heartbeats keep the armed robot alive"
    );
    assert_eq!(snap.counts.watchdog_trips, 0);
    let stray = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut buf = [0u8; MAX_FRAME];
    let n = LinkFrame {
        seq: 1,
        timestamp_us: 0,
        message: Message::Release,
    }
    .encode(&mut buf)
    .unwrap();
    stray.send_to(&buf[..n], emu.robot_addr()).unwrap();
    s.idle(Duration::from_millis(30)).unwrap();
    let snap = emu.snapshot();
    assert_eq!(snap.counts.link_out_of_order, 1);
    assert_eq!(
        snap.state,
        RobotState::Armed,
        "the replayed release was refused"
    );
    // Watchdog: commands stop after 10 steps; the C robot stops the motor 50 ms later.
    s.release().unwrap();
    for _ in 0..10 {
        s.step([0.0, 30.0, 0.0]).unwrap();
    }
    let silent = Instant::now();
    std::thread::sleep(Duration::from_millis(100));
    let e = emu.snapshot();
    assert_eq!(e.robot_side, RobotSide::C);
    assert_eq!(e.counts.watchdog_trips, 1);
    assert_eq!(e.state, RobotState::Stopped);
    let trip = e.events.watchdog_tripped_at.unwrap() - silent;
    println!(
        "C robot side: watchdog tripped {:.1} ms after the last command",
        trip.as_secs_f64() * 1e3
    );
    assert!(trip >= Duration::from_millis(40) && trip <= Duration::from_millis(75));
    let err = s.step([0.0; 3]).unwrap_err();
    match err {
        SessionError::Aborted(AbortReason::RobotStopped { flags }) => {
            assert!(flags & status_flags::WATCHDOG_TRIPPED != 0);
            assert!(flags & status_flags::MOTOR_STOPPED != 0);
        }
        SessionError::Aborted(AbortReason::MocapStale { .. }) => {}
        other => panic!("{other}"),
    }
    drop(emu);
}

#[test]
fn robot_side_names_parse_and_unknown_ones_are_refused() {
    assert_eq!("c".parse::<RobotSide>(), Ok(RobotSide::C));
    assert_eq!("Rust".parse::<RobotSide>(), Ok(RobotSide::Rust));
    let e = "verilog".parse::<RobotSide>().unwrap_err();
    assert!(e.contains("\"rust\"") && e.contains("\"c\""), "{e}");
    assert_eq!(RobotSide::default(), RobotSide::Rust);
}
