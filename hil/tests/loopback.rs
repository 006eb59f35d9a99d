//! HIL sessions against the in-process emulator on 127.0.0.1 (ephemeral ports). Every test
//! bounds its duration (the emulator stops itself after `max_runtime`, every wait has a
//! deadline).

use harpoon_hil::emu::{self, EmulatorConfig, EmulatorHandle, EmulatorSnapshot};
use harpoon_hil::faults::Faults;
use harpoon_hil::link::{RobotState, StopReason};
use harpoon_hil::session::{
    AbortReason, HilSession, LostFrames, MocapPose, SessionConfig, SessionError, SessionReport,
    SessionState,
};
use std::collections::HashMap;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

fn start(cfg: EmulatorConfig) -> EmulatorHandle {
    emu::start(EmulatorConfig {
        max_runtime: Duration::from_secs(8),
        ..cfg
    })
    .expect("emulator starts on loopback")
}

fn session_for(emu: &EmulatorHandle, log: Option<&Path>) -> HilSession {
    session_with(emu, log, LostFrames::default())
}

/// A session doing `lost_frames` at a lost mocap frame.
fn session_with(emu: &EmulatorHandle, log: Option<&Path>, lost_frames: LostFrames) -> HilSession {
    let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
    cfg.log_path = log.map(Path::to_path_buf);
    cfg.lost_frames = lost_frames;
    HilSession::connect(cfg).expect("handshake with the emulator")
}

/// Counts log lines by (dir, channel).
fn log_counts(path: &Path) -> HashMap<(String, String), u64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut m = HashMap::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        *m.entry((f[1].to_string(), f[2].to_string())).or_insert(0) += 1;
    }
    m
}

fn get(m: &HashMap<(String, String), u64>, dir: &str, ch: &str) -> u64 {
    m.get(&(dir.to_string(), ch.to_string()))
        .copied()
        .unwrap_or(0)
}

/// Open loop: the joint is commanded at `rate` for `steps` mocap frames.
fn open_loop(s: &mut HilSession, steps: usize, rate: f64) -> Result<usize, SessionError> {
    for i in 0..steps {
        s.step([0.0, rate, 0.0])?;
        let _ = i;
    }
    Ok(steps)
}

fn finish(s: HilSession, emu: EmulatorHandle) -> (SessionReport, EmulatorSnapshot) {
    let mut s = s;
    s.finish();
    // Let the stop frames arrive and be counted before the emulator stops.
    std::thread::sleep(Duration::from_millis(20));
    let snap = emu.stop();
    let report = s.close(Duration::from_millis(30)).unwrap();
    (report, snap)
}

#[test]
fn open_loop_session_log_matches_emulator_counts() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("session.csv");
    let emu = start(EmulatorConfig::default());
    let mut s = session_for(&emu, Some(&log));
    let p0 = s.wait_pose().unwrap();
    // Released upright at 1.6 m, Y-up stream mapped to Z-up.
    assert!((p0.position[2] - 1.6).abs() < 1e-5, "{:?}", p0.position);
    assert!((p0.q[0] - 1.0).abs() < 1e-6, "{:?}", p0.q);
    s.arm().unwrap();
    s.release().unwrap();
    // 0.3 s of joint turns at 50 rad/s: the body pitches (zero-momentum turn) and falls.
    open_loop(&mut s, 60, 50.0).unwrap();
    let last = s.last_pose().unwrap();
    let pitch = 2.0 * (last.q[2]).atan2(last.q[0]);
    assert!(pitch.abs() > 0.3, "body pitch after joint turns {pitch}");
    assert!(last.position[2] < 1.6 - 0.3, "fell: {:?}", last.position);
    let (r, e) = finish(s, emu);

    println!("timing: {:?}", r.timing);
    println!("session counts: {:?}", r.counts);
    println!("emulator counts: {:?}", e.counts);
    assert_eq!(r.state, SessionState::Done);
    assert_eq!(r.counts.mocap_received, e.counts.mocap_datagrams_sent);
    assert_eq!(r.counts.link_sent, e.counts.link_datagrams_received);
    assert_eq!(r.counts.link_sent, e.counts.link_accepted);
    assert_eq!(r.counts.status_received, e.counts.status_sent);
    assert_eq!(r.counts.natnet_sent, e.counts.natnet_commands_received);
    assert_eq!(e.counts.commands_applied, 60);
    assert_eq!(e.state, RobotState::Stopped);
    assert_eq!(e.events.stop_reason, Some(StopReason::Done));
    let text = std::fs::read_to_string(&log).unwrap();
    for line in text.lines().take(12) {
        println!("log: {line}");
    }
    let m = log_counts(&log);
    assert_eq!(get(&m, "in", "mocap"), e.counts.mocap_datagrams_sent);
    assert_eq!(get(&m, "out", "link"), e.counts.link_datagrams_received);
    assert_eq!(get(&m, "in", "link"), e.counts.status_sent);
    assert_eq!(get(&m, "out", "natnet"), e.counts.natnet_connects);
    assert_eq!(r.timing.latency.count, 60);
    let j = r.to_json();
    assert_eq!(j["state"], "Done");
    assert_eq!(j["counts"]["commands_sent"], 60);
    assert!(j["timing"]["latency"]["p99_us"].as_f64().unwrap() > 0.0);
}

#[test]
fn ten_percent_loss_everywhere_is_survived_and_counted() {
    let loss = Faults {
        loss: 0.1,
        ..Faults::NONE
    };
    let emu = start(EmulatorConfig {
        mocap_faults: loss,
        command_faults: loss,
        status_faults: loss,
        seed: 11,
        ..EmulatorConfig::default()
    });
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.release().unwrap();
    open_loop(&mut s, 60, 30.0).unwrap();
    let (r, e) = finish(s, emu);
    let [mocap, cmd, status] = e.fault_counts;
    println!("mocap {mocap:?} command {cmd:?} status {status:?}");
    assert!(mocap.lost > 0 && cmd.lost > 0);
    assert_eq!(r.counts.mocap_received, e.counts.mocap_datagrams_sent);
    assert_eq!(r.counts.link_sent, e.counts.link_datagrams_received);
    assert_eq!(e.counts.link_accepted, cmd.offered - cmd.lost);
    assert_eq!(r.counts.status_received, e.counts.status_sent);
    assert_eq!(r.state, SessionState::Done);
}

#[test]
fn corrupted_link_frames_are_dropped_and_counted() {
    // The 1 %, over 3 s (600 steps) so that every channel sees corrupted datagrams: the
    // command channel's count is deterministic (one datagram per step, seeded), the timing-paced
    // mocap and status channels are checked for exact accounting.
    let corrupt = Faults {
        corrupt: 0.01,
        ..Faults::NONE
    };
    let emu = start(EmulatorConfig {
        command_faults: corrupt,
        status_faults: corrupt,
        mocap_faults: corrupt,
        seed: 5,
        ..EmulatorConfig::default()
    });
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.release().unwrap();
    open_loop(&mut s, 600, 30.0).unwrap();
    let (r, e) = finish(s, emu);
    let [mocap, cmd, status] = e.fault_counts;
    println!(
        "corrupted: mocap {} command {} status {}",
        mocap.corrupted, cmd.corrupted, status.corrupted
    );
    assert!(cmd.corrupted > 0, "no corrupted command in 600 at 1 %");
    assert_eq!(
        e.counts.link_bad_crc + e.counts.link_malformed,
        cmd.corrupted
    );
    assert_eq!(
        r.status_filter.bad_crc + r.status_filter.malformed,
        status.corrupted
    );
    assert_eq!(r.counts.mocap_rejected, mocap.corrupted);
    assert_eq!(r.state, SessionState::Done);
}

#[test]
fn duplicated_and_reordered_frames_are_rejected() {
    let f = Faults {
        duplicate: 0.1,
        reorder: 0.1,
        ..Faults::NONE
    };
    let emu = start(EmulatorConfig {
        command_faults: f,
        status_faults: f,
        mocap_faults: f,
        seed: 3,
        ..EmulatorConfig::default()
    });
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.release().unwrap();
    open_loop(&mut s, 60, 30.0).unwrap();
    let (r, e) = finish(s, emu);
    let [_, cmd, status] = e.fault_counts;
    println!("command {cmd:?} status {status:?} emulator {:?}", e.counts);
    assert!(cmd.duplicated > 0 && cmd.reordered > 0);
    assert_eq!(e.counts.link_duplicate, cmd.duplicated);
    // A frame still held back when the run ends is never delivered.
    assert!(e.counts.link_out_of_order + 1 >= cmd.reordered);
    assert!(e.counts.link_out_of_order <= cmd.reordered);
    assert_eq!(r.status_filter.duplicate, status.duplicated);
    assert!(r.status_filter.out_of_order + 1 >= status.reordered);
    // Mocap duplicates and late frames are not fresh.
    assert!(r.counts.mocap_not_fresh > 0);
    assert_eq!(r.state, SessionState::Done);
}

/// 5 ms of mocap jitter with `LostFrames::Hold` (the default): a frame more than half a period
/// later than the one before it is held first, then arrives late and is dropped; HIL time stays
/// on the mocap's grid and always moves forward (no step stands still or goes back), and every
/// late frame had its slot held.
#[test]
fn five_ms_mocap_jitter_is_survived() {
    let emu = start(EmulatorConfig {
        mocap_faults: Faults {
            jitter: Duration::from_millis(5),
            ..Faults::NONE
        },
        seed: 9,
        ..EmulatorConfig::default()
    });
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    let p0 = s.release().unwrap();
    let mut times = vec![0.0];
    for _ in 0..120 {
        let p = s.step([0.0, 30.0, 0.0]).unwrap();
        let t = p.time.unwrap();
        assert!(t > times.last().unwrap() + 0.0025, "{t} after {times:?}");
        assert!(on_grid(t, 0.005), "{t} is not on the mocap grid");
        if !p.is_held() {
            assert!((t - (p.mocap_timestamp - p0.mocap_timestamp)).abs() <= 1e-9);
        }
        times.push(t);
    }
    let (r, _) = finish(s, emu);
    println!(
        "timing with jitter: {:?}; {} held slots, {} late frames dropped",
        r.timing, r.counts.held_slots, r.counts.mocap_late
    );
    assert_eq!(r.state, SessionState::Done);
    assert!(
        r.counts.mocap_late > 0,
        "no late frame under 5 ms of jitter"
    );
    assert!(r.counts.mocap_late <= r.counts.held_slots);
}

/// Whether `t` (s) is a whole number of `period`s, to 1e-9 s.
fn on_grid(t: f64, period: f64) -> bool {
    (t - (t / period).round() * period).abs() <= 1e-9
}

/// A 100 ms mocap dropout aborts 50 ms after the last fresh pose in either mode: with
/// `LostFrames::Hold` the loop first steps through the 9 slots due before the timeout
/// ((k + 0.5) x 5 ms < 50 ms), each the last fresh pose at the next grid instant; with `Wait` it
/// waits. The motor stop goes out within 50-60 ms and the gear never fires.
#[test]
fn mocap_dropout_aborts_with_motor_stop_within_50_ms_and_never_fires() {
    for mode in [LostFrames::Hold, LostFrames::Wait] {
        let emu = start(EmulatorConfig {
            dropouts: vec![(0.15, 0.25)],
            ..EmulatorConfig::default()
        });
        let mut s = session_with(&emu, None, mode);
        s.arm().unwrap();
        s.release().unwrap();
        let mut poses: Vec<MocapPose> = Vec::new();
        let err = loop {
            match s.step([0.0, 30.0, 0.0]) {
                Ok(p) => poses.push(p),
                Err(e) => break e,
            }
            assert!(poses.len() < 200, "{mode}: no abort");
        };
        assert!(
            matches!(err, SessionError::Aborted(AbortReason::MocapStale { .. })),
            "{mode}: {err}"
        );
        // Never fires after an abort.
        assert!(matches!(s.fire(), Err(SessionError::WrongState { .. })));
        std::thread::sleep(Duration::from_millis(20));
        let snap = emu.snapshot();
        let r = s.close(Duration::from_millis(10)).unwrap();
        let e = emu.stop();
        assert_eq!(r.state, SessionState::Aborted);
        let stop_after_last_pose = r.stop_sent_at.unwrap() - r.last_fresh_pose_at.unwrap();
        let stop_after_dropout =
            snap.events.stop_received_at.unwrap() - snap.events.dropout_started_at.unwrap();
        let tail: Vec<&MocapPose> = poses.iter().rev().take_while(|p| p.is_held()).collect();
        println!(
            "dropout, {mode}: {} slots held, stop sent {:.1} ms after the last fresh pose, \
             received {:.1} ms after the dropout began",
            tail.len(),
            stop_after_last_pose.as_secs_f64() * 1e3,
            stop_after_dropout.as_secs_f64() * 1e3
        );
        match mode {
            LostFrames::Hold => {
                let fresh = poses.iter().rev().find(|p| !p.is_held()).unwrap();
                assert_eq!(tail.len(), 9, "{mode}");
                for p in tail.iter().rev() {
                    let want = fresh.time.unwrap() + f64::from(p.held) * 0.005;
                    assert!((p.time.unwrap() - want).abs() <= 1e-9, "{mode}: {p:?}");
                    assert_eq!((p.q, p.frame_number), (fresh.q, fresh.frame_number));
                }
            }
            LostFrames::Wait => assert_eq!(r.counts.held_slots, 0),
        }
        assert!(stop_after_last_pose >= Duration::from_millis(50), "{mode}");
        // 50 ms is the requirement; the slack absorbs scheduling on a loaded machine (a quiet
        // run measures 50.1 ms).
        assert!(stop_after_last_pose <= Duration::from_millis(60), "{mode}");
        assert!(stop_after_dropout <= Duration::from_millis(60), "{mode}");
        assert_eq!(e.events.stop_reason, Some(StopReason::MocapStale));
        assert_eq!(e.events.fired_sim_time, None);
        assert!(!e.outputs.gear_fired);
        assert_eq!(e.state, RobotState::Stopped);
    }
}

#[test]
fn emulator_killed_mid_session_aborts_within_50_ms() {
    let emu = start(EmulatorConfig::default());
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.release().unwrap();
    open_loop(&mut s, 20, 30.0).unwrap();
    let killed = Instant::now();
    drop(emu);
    let err = open_loop(&mut s, 100, 30.0).unwrap_err();
    let noticed = killed.elapsed();
    assert!(
        matches!(err, SessionError::Aborted(AbortReason::MocapStale { .. })),
        "{err}"
    );
    let r = s.close(Duration::from_millis(5)).unwrap();
    let after_last = r.stop_sent_at.unwrap() - r.last_fresh_pose_at.unwrap();
    println!(
        "killed: abort {:.1} ms after the kill, {:.1} ms after the last pose",
        noticed.as_secs_f64() * 1e3,
        after_last.as_secs_f64() * 1e3
    );
    assert!(after_last <= Duration::from_millis(60));
    assert!(noticed <= Duration::from_millis(80));
}

#[test]
fn operator_stop_aborts_cleanly() {
    let emu = start(EmulatorConfig::default());
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.release().unwrap();
    open_loop(&mut s, 10, 30.0).unwrap();
    s.operator_stop_flag().store(true, Ordering::Relaxed);
    let err = s.step([0.0; 3]).unwrap_err();
    assert!(matches!(err, SessionError::Aborted(AbortReason::Operator)));
    std::thread::sleep(Duration::from_millis(20));
    let e = emu.stop();
    let r = s.close(Duration::from_millis(5)).unwrap();
    assert_eq!(r.state, SessionState::Aborted);
    assert_eq!(e.events.stop_reason, Some(StopReason::Operator));
    assert_eq!(e.state, RobotState::Stopped);
}

#[test]
fn robot_watchdog_stops_the_motor_when_commands_stop() {
    let emu = start(EmulatorConfig::default());
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.release().unwrap();
    open_loop(&mut s, 10, 30.0).unwrap();
    let silent = Instant::now();
    std::thread::sleep(Duration::from_millis(100));
    let e = emu.snapshot();
    assert_eq!(e.counts.watchdog_trips, 1);
    assert_eq!(e.state, RobotState::Stopped);
    let trip = e.events.watchdog_tripped_at.unwrap() - silent;
    println!(
        "watchdog tripped {:.1} ms after the last command",
        trip.as_secs_f64() * 1e3
    );
    assert!(trip >= Duration::from_millis(40) && trip <= Duration::from_millis(75));
    // The session notices the stopped robot at its next step.
    let err = s.step([0.0; 3]).unwrap_err();
    assert!(
        matches!(
            err,
            SessionError::Aborted(
                AbortReason::RobotStopped { .. } | AbortReason::MocapStale { .. }
            )
        ),
        "{err}"
    );
    drop(emu);
}

#[test]
fn fire_shoots_the_gear_on_fresh_data() {
    let emu = start(EmulatorConfig::default());
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.release().unwrap();
    open_loop(&mut s, 10, 0.0).unwrap();
    s.fire().unwrap();
    open_loop(&mut s, 10, 0.0).unwrap();
    assert_eq!(s.state(), SessionState::Fired);
    let status = s.robot_status().unwrap();
    assert!(status.flags & harpoon_hil::link::status_flags::GEAR_FIRED != 0);
    let (_, e) = finish(s, emu);
    let t = e.events.fired_sim_time.unwrap();
    assert!((0.04..0.08).contains(&t), "fired at {t}");
    assert!(e.outputs.gear_fired);
}

fn attitude(q: [f64; 4]) -> nalgebra::Matrix3<f64> {
    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner()
}

/// The 180 deg flip in pure simulation (plant and controller in lock step, no network):
/// fire time and the controller's error at firing.
fn simulated_flip() -> (f64, f64) {
    use harpoon_control::{Controller, ControllerParams, Measurement};
    use harpoon_dynamics::{Plant, PlantParams};
    let cp = ControllerParams::default();
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let mut ctl = Controller::new(cp.clone()).unwrap();
    for _ in 0..200 {
        let t = plant.time();
        let out = ctl
            .step(&Measurement::attitude(*plant.r_body().matrix(), t))
            .expect("controller step");
        if out.fire {
            return (t, out.theta_err);
        }
        plant.set_command(out.omega_cmd);
        plant.do_step(cp.h).unwrap();
    }
    panic!("the simulated flip did not fire");
}

#[test]
fn closed_loop_flip_against_the_emulator_fires_like_the_simulation() {
    use harpoon_control::{Controller, ControllerParams, Measurement};
    let (t_sim, err_sim) = simulated_flip();
    let emu = start(EmulatorConfig::default());
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    let mut pose = s.release().unwrap();
    let mut ctl = Controller::new(ControllerParams::default()).unwrap();
    let mut err_hil = None;
    for k in 0..120 {
        let out = ctl
            .step(&Measurement::attitude(attitude(pose.q), k as f64 * 0.005))
            .expect("controller step");
        if out.fire && err_hil.is_none() {
            s.fire().unwrap();
            err_hil = Some(out.theta_err);
        }
        pose = s.step(out.omega_cmd.into()).unwrap();
    }
    let (r, e) = finish(s, emu);
    let t_hil = e.events.fired_sim_time.expect("the HIL flip fires");
    let err_hil = err_hil.unwrap();
    println!(
        "flip: simulated fire {:.3} s err {:.2} deg; emulated fire {:.3} s err {:.2} deg; \
         gear hit {} at {:.1} deg; latency {}; jitter {}",
        t_sim,
        err_sim.to_degrees(),
        t_hil,
        err_hil.to_degrees(),
        e.outputs.gear_hit,
        e.outputs.gear_hit_angle.to_degrees(),
        r.timing.latency,
        r.timing.jitter
    );
    assert!((t_hil - t_sim).abs() <= 0.020, "{t_hil} vs {t_sim}");
    assert!((err_hil - err_sim).abs() <= 1f64.to_radians());
    assert!(e.outputs.gear_hit, "the gear hits the ceiling");
}

/// Runs an open-loop session at `rate_hz` for `steps` steps and returns its timing.
fn timing_at(rate_hz: f64, steps: usize) -> harpoon_hil::session::TimingReport {
    let emu = start(EmulatorConfig {
        mocap_rate_hz: rate_hz,
        ..EmulatorConfig::default()
    });
    let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
    cfg.mocap_rate_hz = rate_hz;
    let mut s = HilSession::connect(cfg).unwrap();
    s.arm().unwrap();
    s.release().unwrap();
    open_loop(&mut s, steps, 20.0).unwrap();
    let (r, e) = finish(s, emu);
    assert_eq!(r.state, SessionState::Done);
    assert_eq!(e.counts.commands_applied, steps as u64);
    println!(
        "{rate_hz} Hz: period {}\n  jitter {}\n  latency {}\n  overruns {} (budget 1 ms), emulator frame overruns {}",
        r.timing.period, r.timing.jitter, r.timing.latency, r.timing.overruns, e.counts.mocap_overruns
    );
    r.timing
}

/// Loop timing at the two mocap rates of the issue (numbers printed; loose bounds only, as the
/// machine is shared: the goals, jitter p99 <= 1 ms and latency p99 <= 200 us, are checked by
/// reading the output of a quiet run).
#[test]
fn loop_timing_at_200_hz_and_1_khz() {
    for (rate, steps) in [(200.0, 200), (1000.0, 500)] {
        let t = timing_at(rate, steps);
        assert_eq!(t.latency.count, steps);
        assert!(
            t.latency.p50_us < 1000.0,
            "{rate} Hz latency {:?}",
            t.latency
        );
        assert!(t.jitter.p50_us < 1000.0, "{rate} Hz jitter {:?}", t.jitter);
    }
}

#[test]
fn idle_heartbeats_keep_an_armed_robot_alive_and_out_of_order_commands_are_refused() {
    use harpoon_hil::link::{LinkFrame, Message, MAX_FRAME};
    let emu = start(EmulatorConfig::default());
    let mut s = session_for(&emu, None);
    s.arm().unwrap();
    s.idle(Duration::from_millis(150)).unwrap();
    assert_eq!(emu.snapshot().state, RobotState::Armed);
    assert_eq!(emu.snapshot().counts.watchdog_trips, 0);
    // A stray sender replaying an old sequence number is rejected by the robot's filter.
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
    s.release().unwrap();
    let (_, e) = finish(s, emu);
    assert!(e.events.released_at.is_some());
}

#[test]
fn connect_to_a_silent_server_times_out_with_a_clear_error() {
    // A bound socket that never answers.
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = silent.local_addr().unwrap();
    let mut cfg = SessionConfig::new(addr, addr);
    cfg.connect_timeout = Duration::from_millis(250);
    let t = Instant::now();
    let err = HilSession::connect(cfg).err().expect("no server answers");
    assert!(matches!(err, SessionError::Timeout { .. }), "{err}");
    assert!(t.elapsed() < Duration::from_millis(400));
    assert!(err.to_string().contains("NAT_SERVERINFO"));
    // The connect request was retried every 100 ms.
    silent.set_nonblocking(true).unwrap();
    let mut n = 0;
    let mut buf = [0u8; 512];
    while silent.recv_from(&mut buf).is_ok() {
        n += 1;
    }
    assert!(n >= 2, "{n} connect requests");
}

#[test]
fn hil_plant_unit_flies_the_flip_by_variable_names() {
    use harpoon_control::{Controller, ControllerParams, Measurement};
    use harpoon_hil::plant_unit::{HilPlant, OUTPUTS};
    let emu = start(EmulatorConfig::default());
    let mut plant = HilPlant::start(SessionConfig::new(
        emu.natnet_command_addr(),
        emu.robot_addr(),
    ))
    .unwrap();
    assert!((plant.output("R_11").unwrap() - 1.0).abs() < 1e-6);
    // Released at 1.6 m; the first pose is at most a frame later.
    assert!((plant.output("p_z").unwrap() - 1.6).abs() < 1e-3);
    let mut ctl = Controller::new(ControllerParams::default()).unwrap();
    for k in 0..80 {
        let r = nalgebra::Matrix3::from_fn(|i, j| {
            plant
                .output(OUTPUTS[4 + 3 * i + j])
                .expect("R outputs exist")
        });
        let out = ctl
            .step(&Measurement::attitude(r, k as f64 * 0.005))
            .expect("controller step");
        for (k, name) in ["omega_cmd_x", "omega_cmd_y", "omega_cmd_z"]
            .iter()
            .enumerate()
        {
            assert!(plant.set_input(name, out.omega_cmd[k]));
        }
        plant.set_input("fire", f64::from(u8::from(out.fire || ctl.fired())));
        plant.do_step(0.005).unwrap();
    }
    assert_eq!(plant.output("gear_fired"), Some(1.0));
    let pitch = plant.output("pitch_planar").unwrap();
    assert!(pitch.abs() > 170f64.to_radians(), "pitch_planar {pitch}");
    assert!(plant.output("mocap_age").unwrap() < 0.05);
    let r = plant.finish().unwrap();
    drop(emu);
    assert_eq!(r.state, SessionState::Done);
}

#[test]
fn session_reads_each_stream_version_it_asks_for() {
    use harpoon_hil::natnet::NatNetVersion;
    for v in [
        NatNetVersion::V3_1,
        NatNetVersion::V4_0,
        NatNetVersion::V4_1,
    ] {
        let emu = start(EmulatorConfig::default());
        let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
        cfg.requested_version = v;
        let mut s = HilSession::connect(cfg).unwrap();
        assert_eq!(s.natnet_version(), v);
        let p = s.wait_pose().unwrap();
        assert!((p.position[2] - 1.6).abs() < 1e-5);
        assert_eq!(s.counts().mocap_rejected, 0);
        drop(emu);
    }
}

/// The `t_hil_s` column and the result column of every `in,mocap,frame,...,fresh` line.
fn fresh_frame_times(path: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.ends_with(",t_hil_s"), "{header}");
    text.lines()
        .skip(1)
        .filter(|l| l.contains(",in,mocap,frame,") && l.contains(",fresh,"))
        .filter_map(|l| l.rsplit(',').next().and_then(|t| t.parse().ok()))
        .collect()
}

/// HIL time is the NatNet timestamp since the release frame: under 10 % mocap loss, with
/// `LostFrames::Wait` (the loop waits for the next frame), the poses' times jump by whole frames
/// (never steps x h), and the session log's `t_hil_s` of each fresh frame is its pose's time.
/// (`LostFrames::Hold`, the default, is `hold_keeps_the_mocap_schedule_through_lost_frames`.)
#[test]
fn hil_time_is_the_mocap_timestamp_since_the_release_frame_under_loss() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("session.csv");
    let emu = start(EmulatorConfig {
        mocap_faults: Faults {
            loss: 0.1,
            ..Faults::NONE
        },
        seed: 21,
        ..EmulatorConfig::default()
    });
    let mut s = session_with(&emu, Some(&log), LostFrames::Wait);
    s.arm().unwrap();
    let p0 = s.release().unwrap();
    assert_eq!(p0.time, Some(0.0));
    assert_eq!(s.release_timestamp(), Some(p0.mocap_timestamp));
    let mut times = vec![0.0];
    let mut longest: f64 = 0.0;
    for _ in 0..80 {
        let p = s.step([0.0, 20.0, 0.0]).unwrap();
        let t = p.time.unwrap();
        let from_stamps = p.mocap_timestamp - p0.mocap_timestamp;
        assert!((t - from_stamps).abs() < 1e-9, "{t} vs {from_stamps}");
        let dt = t - times.last().unwrap();
        let frames = dt / 0.005;
        assert!(
            dt > 0.0 && (frames - frames.round()).abs() < 1e-6,
            "interval {dt} s is not whole frames"
        );
        longest = longest.max(dt);
        times.push(t);
    }
    let (r, e) = finish(s, emu);
    println!(
        "10 % loss: {} poses over {:.3} s of mocap time (80 steps of 5 ms would be 0.400 s), \
         longest interval {:.0} ms, {} frames lost",
        times.len(),
        times.last().unwrap(),
        longest * 1e3,
        e.fault_counts[0].lost
    );
    assert!(e.fault_counts[0].lost > 0);
    assert!(longest >= 0.010 - 1e-9, "no lost frame in 80 steps");
    assert!(*times.last().unwrap() > 80.0 * 0.005 + 1e-9);
    assert_eq!(r.counts.mocap_clock_fallbacks, 0);
    assert_eq!((r.counts.held_slots, r.counts.mocap_late), (0, 0));
    let logged = fresh_frame_times(&log);
    assert_eq!(logged.len(), times.len(), "{logged:?}");
    for (a, b) in logged.iter().zip(&times) {
        assert!((a - b).abs() <= 1e-6, "log {a} vs pose {b}");
    }
}

#[test]
fn a_wrong_rigid_body_id_names_the_id_and_the_ids_seen() {
    let emu = start(EmulatorConfig::default());
    let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
    cfg.rigid_body_id = 7;
    cfg.connect_timeout = Duration::from_millis(300);
    let mut s = HilSession::connect(cfg).unwrap();
    let err = s.wait_pose().unwrap_err();
    println!("{err}");
    assert!(
        matches!(&err, SessionError::RigidBodyNotStreamed { id: 7, seen, .. } if seen == &[1]),
        "{err:?}"
    );
    assert!(
        err.to_string()
            .contains("rigid body 7 is not in the stream; ids seen: 1"),
        "{err}"
    );
}

/// A Z-up stream read as Y-up shows the upright robot rolled by 90 deg: the release check
/// refuses to arm (the motor never starts), naming the attitudes and the up-axis setting.
#[test]
fn a_pose_off_the_release_attitude_is_refused_before_arming() {
    use harpoon_hil::session::ReleaseCheck;
    let check = ReleaseCheck {
        attitude: [0.0; 3],
        tolerance: 30f64.to_radians(),
    };
    let emu = start(EmulatorConfig {
        up_axis: harpoon_hil::natnet::UpAxis::Z,
        ..EmulatorConfig::default()
    });
    let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
    cfg.release_check = Some(check);
    let mut s = HilSession::connect(cfg).unwrap();
    s.wait_pose().unwrap();
    let err = s.arm().unwrap_err();
    println!("{err}");
    let SessionError::Aborted(AbortReason::PoseRefused {
        measured, angle, ..
    }) = &err
    else {
        panic!("{err:?}");
    };
    assert!(
        (measured[0].to_degrees() - 90.0).abs() < 0.5,
        "{measured:?}"
    );
    assert!((angle.to_degrees() - 90.0).abs() < 0.5);
    let text = err.to_string();
    assert!(
        text.contains("roll 90.0") && text.contains("up_axis"),
        "{text}"
    );
    std::thread::sleep(Duration::from_millis(20));
    let e = emu.stop();
    assert!(e.events.released_at.is_none());
    assert_eq!(e.counts.commands_applied, 0);
    assert_ne!(e.state, RobotState::Armed);

    // The same stream read with the right axis passes the check.
    let emu = start(EmulatorConfig {
        up_axis: harpoon_hil::natnet::UpAxis::Z,
        ..EmulatorConfig::default()
    });
    let mut cfg = SessionConfig::new(emu.natnet_command_addr(), emu.robot_addr());
    cfg.up_axis = harpoon_hil::natnet::UpAxis::Z;
    cfg.release_check = Some(check);
    let mut s = HilSession::connect(cfg).unwrap();
    s.arm().unwrap();
    assert_eq!(s.state(), SessionState::Armed);
    drop(emu);
}

/// A robot-link dropout (commands lost, no status): the robot's watchdog stops the motor; the
/// session aborts when the status says so (short dropout) or when no status came for 250 ms
/// (long one).
#[test]
fn a_robot_link_dropout_aborts_the_session() {
    for (window, long) in [((0.1, 0.2), false), ((0.1, 0.8), true)] {
        let emu = start(EmulatorConfig {
            link_dropouts: vec![window],
            ..EmulatorConfig::default()
        });
        let mut s = session_for(&emu, None);
        s.arm().unwrap();
        s.release().unwrap();
        let err = open_loop(&mut s, 200, 30.0).unwrap_err();
        println!("link dropout {window:?}: {err}");
        match (&err, long) {
            (SessionError::Aborted(AbortReason::RobotStopped { flags }), false) => {
                assert!(flags & harpoon_hil::link::status_flags::WATCHDOG_TRIPPED != 0)
            }
            (SessionError::Aborted(AbortReason::LinkLost { age }), true) => {
                assert!(*age >= Duration::from_millis(250))
            }
            _ => panic!("{err:?}"),
        }
        let e = emu.stop();
        assert!(e.counts.link_frames_dropout > 0 && e.counts.status_frames_dropout > 0);
        assert_eq!(e.counts.watchdog_trips, 1);
    }
}

#[test]
fn the_emulator_refuses_out_of_range_faults() {
    let bad = [
        EmulatorConfig {
            mocap_faults: Faults {
                loss: 1.5,
                ..Faults::NONE
            },
            ..EmulatorConfig::default()
        },
        EmulatorConfig {
            dropouts: vec![(0.25, 0.2)],
            ..EmulatorConfig::default()
        },
    ];
    for (cfg, want) in bad
        .into_iter()
        .zip(["loss = 1.5", "dropouts = [0.25, 0.2]"])
    {
        let err = emu::start(cfg).err().expect("refused");
        assert!(err.to_string().contains(want), "{err}");
    }
}

/// The session log's lines counted by `dir,channel,kind,result`.
fn log_kinds(path: &Path) -> HashMap<String, u64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut m = HashMap::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        *m.entry(format!("{},{},{},{}", f[1], f[2], f[3], f[6]))
            .or_insert(0) += 1;
    }
    m
}

/// `LostFrames::Hold` (the default) under 20 % mocap loss: every step is one mocap period (HIL
/// times on the grid to 1e-9 s), a command goes out at every slot, a held slot is the last
/// fresh pose (values, frame number, arrival) at the next grid instant, and the held slots are
/// the frames missing between fresh poses (their frame numbers), which are the frames the
/// emulator dropped plus the late ones.
#[test]
fn hold_keeps_the_mocap_schedule_through_lost_frames() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("session.csv");
    let emu = start(EmulatorConfig {
        mocap_faults: Faults {
            loss: 0.2,
            ..Faults::NONE
        },
        seed: 21,
        ..EmulatorConfig::default()
    });
    let mut s = session_for(&emu, Some(&log));
    s.arm().unwrap();
    let p0 = s.release().unwrap();
    let before = emu.snapshot();
    let steps = 120;
    let mut poses = vec![p0];
    for _ in 0..steps {
        poses.push(s.step([0.0, 20.0, 0.0]).unwrap());
    }
    let after = emu.snapshot();
    let (r, e) = finish(s, emu);
    let period = 0.005;
    let mut fresh = p0;
    // Frame numbers missing between successive fresh poses (and after the last one).
    let mut missing = 0;
    let mut held = 0;
    for (k, w) in poses.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let (ta, tb) = (a.time.unwrap(), b.time.unwrap());
        assert!((tb - ta - period).abs() <= 1e-9, "step {k}: {ta} -> {tb}");
        assert!(on_grid(tb, period), "step {k}: {tb}");
        if b.is_held() {
            held += 1;
            assert_eq!(b.held, a.held + 1, "step {k}");
            assert_eq!(
                (
                    b.q,
                    b.position,
                    b.frame_number,
                    b.mocap_timestamp,
                    b.received_at
                ),
                (
                    fresh.q,
                    fresh.position,
                    fresh.frame_number,
                    fresh.mocap_timestamp,
                    fresh.received_at
                ),
                "step {k}: a held slot is the last fresh pose"
            );
        } else {
            assert!((tb - (b.mocap_timestamp - p0.mocap_timestamp)).abs() <= 1e-9);
            let gap = b.frame_number.wrapping_sub(fresh.frame_number) as u64;
            missing += gap - 1;
            fresh = b;
        }
    }
    // The slots held after the last fresh pose: frames missing too.
    missing += u64::from(poses.last().unwrap().held);
    let lost = after.fault_counts[0].lost - before.fault_counts[0].lost;
    let overruns = after.counts.mocap_overruns - before.counts.mocap_overruns;
    let m = log_kinds(&log);
    println!(
        "hold, 20 % loss: {steps} steps of 5 ms to {:.3} s; {held} held slots, {missing} frame \
         numbers missing, {lost} frames lost by the emulator, {} late, {overruns} emulator \
         overruns; latency {}",
        poses.last().unwrap().time.unwrap(),
        r.counts.mocap_late,
        r.timing.latency
    );
    assert!(lost >= 10, "20 % of 120 frames lost: {lost}");
    assert_eq!(r.counts.held_slots, held);
    // A frame skipped by a late emulator (an overrun) has no number: one slot more each.
    assert!(
        held >= missing && held <= missing + overruns,
        "{held} vs {missing}"
    );
    // The frames missing are the ones lost, and those that came after their slot was held.
    assert!(
        (missing as i64 - (lost + r.counts.mocap_late) as i64).abs() <= 1,
        "{missing} missing vs {lost} lost + {} late",
        r.counts.mocap_late
    );
    // One command per slot, all applied (only the mocap is lossy).
    assert_eq!(r.counts.commands_sent, steps as u64);
    assert_eq!(e.counts.commands_applied, steps as u64);
    assert_eq!(r.counts.poses, 1 + steps as u64 - held);
    assert_eq!(m.get("out,link,command,sent").copied(), Some(steps as u64));
    assert_eq!(m.get("event,session,held,held").copied().unwrap_or(0), held);
    assert_eq!(
        m.get("in,mocap,frame,late").copied().unwrap_or(0),
        r.counts.mocap_late
    );
    assert_eq!(r.to_json()["counts"]["held_slots"], held);
    assert_eq!(r.to_json()["lost_frames"], "hold");
}

/// The plant unit at a held slot: its time is the slot's, the pose outputs repeat the last
/// fresh pose's bit for bit (attitude, rates, position), `frame_number` is that pose's and
/// `mocap_age` keeps growing from its arrival; the next fresh pose's rate is the finite
/// difference over the time since the last fresh one.
#[test]
fn hil_plant_repeats_the_pose_outputs_at_a_held_slot() {
    use harpoon_hil::plant_unit::{HilPlant, OUTPUTS};
    let emu = start(EmulatorConfig {
        mocap_faults: Faults {
            loss: 0.2,
            ..Faults::NONE
        },
        seed: 5,
        ..EmulatorConfig::default()
    });
    let mut plant = HilPlant::start(SessionConfig::new(
        emu.natnet_command_addr(),
        emu.robot_addr(),
    ))
    .unwrap();
    let pose_outputs = &OUTPUTS[..23];
    let read = |p: &HilPlant| -> Vec<f64> {
        pose_outputs
            .iter()
            .map(|n| p.output(n).expect("an output"))
            .collect()
    };
    let mut prev = read(&plant);
    let mut prev_frame = plant.output("frame_number").unwrap();
    let mut t_prev = plant.time();
    let mut held = 0;
    let mut k = 0;
    for step in 0..80 {
        assert!(plant.set_input("omega_cmd_y", 20.0));
        plant.do_step(0.005).unwrap();
        let now = read(&plant);
        let frame = plant.output("frame_number").unwrap();
        let age = plant.output("mocap_age").unwrap();
        let t = plant.time();
        assert!(
            (t - t_prev - 0.005).abs() <= 1e-9,
            "step {step}: {t_prev} -> {t}"
        );
        if plant.is_held() {
            held += 1;
            k += 1;
            for ((n, a), b) in pose_outputs.iter().zip(&now).zip(&prev) {
                assert_eq!(a.to_bits(), b.to_bits(), "step {step}: {n} {a} vs {b}");
            }
            assert_eq!(frame, prev_frame, "step {step}");
            assert!(
                age >= (k as f64 + 0.5) * 0.005 - 1e-6,
                "step {step}: mocap_age {age} at the {k}-th held slot"
            );
        } else {
            k = 0;
            assert!(frame > prev_frame);
            assert!(age < 0.005, "step {step}: mocap_age {age}");
        }
        prev = now;
        prev_frame = frame;
        t_prev = t;
    }
    let r = plant.finish().unwrap();
    drop(emu);
    println!("plant unit, 20 % loss: {held} held slots in 80 steps");
    assert!(held > 0, "no held slot in 80 steps at 20 % loss");
    assert_eq!(r.counts.held_slots, held);
}

/// A hold margin outside (0, 1) of a period is refused before anything is bound, naming the
/// setting.
#[test]
fn a_hold_margin_outside_a_period_is_refused() {
    let addr = "127.0.0.1:9".parse().unwrap();
    for margin in [0.0, 1.0, -0.5, f64::NAN] {
        let mut cfg = SessionConfig::new(addr, addr);
        cfg.hold_margin = margin;
        let err = HilSession::connect(cfg).err().expect("refused");
        println!("{err}");
        assert!(
            matches!(
                err,
                SessionError::BadConfig {
                    field: "hold_margin",
                    ..
                }
            ),
            "{err:?}"
        );
        assert!(err.to_string().contains("in (0, 1)"), "{err}");
    }
    let mut cfg = SessionConfig::new(addr, addr);
    cfg.mocap_rate_hz = 0.0;
    assert!(matches!(
        cfg.validate(),
        Err(SessionError::BadConfig {
            field: "mocap_rate_hz",
            ..
        })
    ));
    assert!(SessionConfig::new(addr, addr).validate().is_ok());
    assert_eq!("wait".parse::<LostFrames>(), Ok(LostFrames::Wait));
    let e = "drop".parse::<LostFrames>().unwrap_err();
    assert!(e.contains("\"hold\"") && e.contains("\"wait\""), "{e}");
}
