//! The flip flown in the loop: `systems/hil-emulated.toml` (the controller FMU against the
//! Harpoon emulator on loopback through NatNet and the robot link) against the simulated
//! `systems/flip180.toml`, all through `harpoon-bench run`: HIL time under 10 % loss and a 40 ms
//! dropout (summary times = session log times), lost frames held on the mocap's schedule
//! (`lost_frames = "hold"`, the default) or waited for (`"wait"`), each kind of abort with its
//! exit code and headline (connect 8, mocap lost 9, robot link 10, pose refused 11,
//! SIGINT/SIGTERM 130/143), an external robot's unmeasured outputs as null, and
//! `[unit.hil.emulator]`, `lost_frames` and `hold_margin` validation, and a shorter
//! `hold_margin` in the paced run. Each run
//! takes about a second of real time. (The other session faults are tested on the session
//! itself, `hil/tests/loopback.rs`.)

mod common;

use harpoon_hil::emu::{self, EmulatorConfig, EmulatorHandle};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// How a `harpoon-bench run` ended.
struct Outcome {
    code: Option<i32>,
    stderr: String,
    /// `summary.json`, if written.
    summary: Option<serde_json::Value>,
}

impl Outcome {
    /// The bench's first message (after the pre-flight check's table, which `run` prints
    /// first).
    fn first_line(&self) -> &str {
        self.stderr
            .lines()
            .find(|l| l.starts_with("harpoon-bench:"))
            .unwrap_or_default()
    }
}

fn run_cli(system: &Path, out: &Path, fmu_dir: &Path) -> Outcome {
    run_cli_figures(system, out, fmu_dir, false)
}

/// A `harpoon-bench run`, with its figures or without (`--no-plots`).
fn run_cli_figures(system: &Path, out: &Path, fmu_dir: &Path, figures: bool) -> Outcome {
    let _ = std::fs::remove_dir_all(out);
    let output = Command::new(common::bench_bin())
        .args(["run", &system.display().to_string(), "--out"])
        .arg(out)
        .args(if figures {
            &[][..]
        } else {
            &["--no-plots"][..]
        })
        .env("HARPOON_FMU_DIR", fmu_dir)
        .output()
        .unwrap();
    Outcome {
        code: output.status.code(),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        summary: out.join("summary.json").is_file().then(|| summary(out)),
    }
}

/// A run that must succeed; its summary.
fn run_ok(system: &Path, out: &Path, fmu_dir: &Path) -> serde_json::Value {
    let o = run_cli(system, out, fmu_dir);
    assert_eq!(o.code, Some(0), "{}: {}", system.display(), o.stderr);
    o.summary.expect("summary.json written")
}

use common::{external, hil_variant as variant, with_hil};

/// An emulator in this process for runs against an "external" robot.
fn emulator(cfg: EmulatorConfig) -> EmulatorHandle {
    emu::start(EmulatorConfig {
        max_runtime: Duration::from_secs(10),
        ..cfg
    })
    .expect("emulator starts on loopback")
}

/// One line of the session log.
#[derive(Debug, Clone)]
struct LogLine {
    t_s: f64,
    dir: String,
    channel: String,
    kind: String,
    number: i64,
    result: String,
    t_hil: Option<f64>,
}

fn read_log(path: &Path) -> Vec<LogLine> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t_s,dir,channel,kind,number,bytes,result,v0,v1,v2,v3,v4,v5,v6,t_hil_s")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 15, "{l}");
            LogLine {
                t_s: f[0].parse().unwrap(),
                dir: f[1].into(),
                channel: f[2].into(),
                kind: f[3].into(),
                number: f[4].parse().unwrap(),
                result: f[6].into(),
                t_hil: f[14].parse().ok(),
            }
        })
        .collect()
}

fn is_fresh(l: &LogLine) -> bool {
    l.dir == "in" && l.channel == "mocap" && l.result == "fresh"
}

/// The `time` column of `results.csv`.
fn result_times(dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

/// A column of `results.csv` by name.
fn result_column(dir: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let k = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

/// The flights run in real time against an emulator on loopback, one at a time: run together,
/// nine flights (each a bench process, an emulator and their threads) starve each other's loops
/// on a two-core machine, and the timing under test is no longer the emulated robot's (seen in
/// CI: loop period p99 11.4 ms instead of 5 ms, the fire 25 ms early). Held for a whole test.
fn realtime() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn num(s: &serde_json::Value, k: &str) -> f64 {
    s[k].as_f64().unwrap_or(f64::NAN)
}

#[test]
fn the_emulated_flip_fires_and_hits_like_the_simulated_one() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let sim = run_ok(
        &root().join("systems/flip180.toml"),
        &common::scratch().join("sim"),
        &fmu_dir,
    );
    let out = common::scratch().join("hil");
    let o = run_cli_figures(
        &root().join("systems/hil-emulated.toml"),
        &out,
        &fmu_dir,
        true,
    );
    assert_eq!(o.code, Some(0), "{}", o.stderr);
    let hil = o.summary.expect("summary.json written");
    let f = num;
    println!(
        "simulated: fired at {:.3} s, {:.2} deg; emulated HIL: fired at {:.3} s, {:.2} deg, gear \
         hit {} at {:.1} deg; loop period p99 {:.0} us, latency p50/p99 {:.0}/{:.0} us",
        f(&sim, "t_fire"),
        f(&sim, "theta_err_at_fire").to_degrees(),
        f(&hil, "t_fire"),
        f(&hil, "theta_err_at_fire").to_degrees(),
        hil["gear_hit"],
        f(&hil, "gear_hit_angle").to_degrees(),
        hil["plant"]["timing"]["period"]["p99_us"]
            .as_f64()
            .unwrap_or(f64::NAN),
        hil["plant"]["timing"]["latency"]["p50_us"]
            .as_f64()
            .unwrap_or(f64::NAN),
        hil["plant"]["timing"]["latency"]["p99_us"]
            .as_f64()
            .unwrap_or(f64::NAN),
    );
    assert_eq!(hil["fired"], true);
    assert_eq!(hil["gear_hit"], true);
    assert!((f(&hil, "t_fire") - f(&sim, "t_fire")).abs() <= 0.020);
    assert!(
        (f(&hil, "theta_err_at_fire") - f(&sim, "theta_err_at_fire")).abs() <= 1f64.to_radians()
    );
    assert!(hil["plant"]["timing"].is_object(), "{hil}");
    // The emulator's counters are JSON, not a debug string.
    let counts = &hil["plant"]["emulator_counts"];
    assert!(
        counts["commands_applied"].as_u64().unwrap() > 100,
        "{counts}"
    );
    assert!(hil["plant"]["failure"].is_null(), "{hil}");
    // The session log holds every frame, flushed as it went.
    let log = std::fs::read_to_string(out.join("session.csv")).unwrap();
    assert!(log.lines().count() > 200, "{} lines", log.lines().count());
    // A HIL run's figures: the flip's and the session's timing; its report has the timing.
    for name in [
        "attitude",
        "error",
        "gear",
        "hil_period",
        "hil_latency",
        "hil_mocap_age",
    ] {
        assert!(out.join(format!("figures/{name}.svg")).is_file(), "{name}");
    }
    let period = std::fs::read_to_string(out.join("figures/hil_period.svg")).unwrap();
    let commands = log
        .lines()
        .filter(|l| l.contains(",out,link,command,"))
        .count();
    assert!(
        period.contains(&format!("{} intervals", commands.saturating_sub(1)))
            || period.contains(&format!("{} intervals", commands.saturating_sub(2))),
        "the histogram counts the intervals between the {commands} commands logged"
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let p99 = &hil["plant"]["timing"]["period"]["p99_us"];
    assert!(
        html.contains(&format!(
            "data-key=\"plant.timing.period.p99_us\" data-value=\"{p99}\""
        )),
        "report's loop period p99 is summary.json's {p99}"
    );
}

/// `[unit.hil.emulator] robot_side = "c"`: the emulated robot's side of the link is the
/// firmware's C code (`hil/firmware/harpoon_link.c`); the flip fires within 20 ms of the Rust
/// side's (two real-time runs, as the HIL flip is compared with the simulated one), hits, and
/// logs a command per step and the same motor stop.
#[test]
fn the_emulated_flip_through_the_c_robot_side_fires_like_the_rust_side() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let system = variant("hil-c-robot", |b| {
        with_hil(b, "[unit.hil.emulator]\nrobot_side = \"c\"\n")
    });
    let out_c = system.parent().unwrap().join("out");
    let out_rust = common::scratch().join("hil-rust-robot");
    let rust = run_ok(
        &root().join("systems/hil-emulated.toml"),
        &out_rust,
        &fmu_dir,
    );
    let c = run_ok(&system, &out_c, &fmu_dir);
    let count = |dir: &Path, kind: &str| {
        read_log(&dir.join("session.csv"))
            .iter()
            .filter(|l| l.channel == "link" && l.kind == kind)
            .count() as i64
    };
    println!(
        "robot side Rust: fired at {:.4} s; C: {:.4} s; steps {} / {}, commands {} / {}, \
         status {} / {}",
        num(&rust, "t_fire"),
        num(&c, "t_fire"),
        num(&rust, "steps"),
        num(&c, "steps"),
        count(&out_rust, "command"),
        count(&out_c, "command"),
        count(&out_rust, "status"),
        count(&out_c, "status"),
    );
    assert_eq!(c["fired"], true);
    assert_eq!(c["gear_hit"], true);
    assert!((num(&c, "t_fire") - num(&rust, "t_fire")).abs() <= 0.020);
    assert!(c["plant"]["failure"].is_null(), "{c}");
    // Each run logs one command per master step (the steps follow the fresh poses, so their
    // number depends on the machine's load; tests/c_robot.rs compares the counts of two runs
    // of the session itself) and the same motor stop at the end.
    for (dir, summary) in [(&out_rust, &rust), (&out_c, &c)] {
        let steps = num(summary, "steps") as i64;
        assert!(
            (count(dir, "command") - steps).abs() <= 1,
            "{}",
            dir.display()
        );
        assert!(count(dir, "status") > 50, "{}", dir.display());
    }
    assert_eq!(count(&out_c, "stop"), count(&out_rust, "stop"));
}

/// HIL time is the motion capture's (NatNet frame timestamps since the release frame): with
/// `lost_frames = "wait"` (the loop waits for the next frame), under 10 % loss (every channel)
/// and with a 40 ms mocap dropout before the fire, `results.csv`'s times are the fresh poses'
/// times, with gaps where frames were lost; the controller's rate divides by the true interval
/// (it equals the finite difference over mocap time); and the summary's `t_fire` and `end_time`
/// are the session log's times (`t_hil_s`, and on the receive clock `t_s` since the release
/// frame) to 1 ms. (`"hold"`, the default: `hold_keeps_the_mocap_schedule_in_the_paced_run`.)
#[test]
fn summary_times_are_the_session_log_times_under_loss_and_a_dropout() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    for (name, faults, gap) in [
        ("time-loss", "loss = 0.1\nseed = 4\n", 0.010),
        ("time-dropout", "dropouts = [[0.1, 0.14]]\n", 0.040),
    ] {
        let system = variant(name, |b| {
            with_hil(
                b,
                &format!("lost_frames = \"wait\"\n[unit.hil.emulator]\n{faults}"),
            )
            .replace(
                "\"controller.fire\", ",
                "\"controller.fire\", \"controller.omega_m_y\", ",
            )
        });
        let out = system.parent().unwrap().join("out");
        // A 40 ms dropout leaves 45 ms between poses, 5 ms inside the 50 ms staleness limit: a
        // machine loaded enough to deliver the next frame 5 ms late aborts the run (exit 9, as it
        // must). Such a run is repeated, up to three times.
        let mut attempt = 1;
        let s = loop {
            let o = run_cli(&system, &out, &fmu_dir);
            if o.code == Some(9) && attempt < 3 {
                println!(
                    "{name}: attempt {attempt} aborted on stale mocap: {}",
                    o.first_line()
                );
                attempt += 1;
                continue;
            }
            assert_eq!(o.code, Some(0), "{name}: {}", o.stderr);
            break o.summary.expect("summary.json written");
        };
        let log = read_log(&out.join("session.csv"));
        let release = log
            .iter()
            .find(|l| is_fresh(l) && l.t_hil.is_some())
            .expect("a release frame");
        assert_eq!(release.t_hil, Some(0.0));
        let fire = log
            .iter()
            .find(|l| l.dir == "out" && l.kind == "fire")
            .unwrap_or_else(|| panic!("{name}: never fired: {s}"));
        let first_stop = log
            .iter()
            .position(|l| l.dir == "out" && l.kind == "stop")
            .expect("a motor stop at the end");
        let last_pose = log[..first_stop]
            .iter()
            .rev()
            .find(|l| is_fresh(l))
            .unwrap();
        let t_fire = num(&s, "t_fire");
        let fire_hil = fire.t_hil.unwrap();
        let fire_receive_clock = fire.t_s - release.t_s;
        let end = num(&s, "end_time");
        let times = result_times(&out);
        let fresh: Vec<f64> = log
            .iter()
            .filter(|l| is_fresh(l))
            .filter_map(|l| l.t_hil)
            .collect();
        let longest = times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        // The controller's rate (from distinct attitudes over their interval) against the
        // finite difference over mocap time, at every point after a lost frame.
        let omega_m = result_column(&out, "controller.omega_m_y");
        let omega_b = result_column(&out, "plant.omega_b_y");
        let mut rate_err: f64 = 0.0;
        let mut after_gaps = 0;
        for k in 1..times.len() {
            if times[k] - times[k - 1] > 0.0075 {
                after_gaps += 1;
                rate_err = rate_err.max((omega_m[k] - omega_b[k]).abs());
            }
        }
        println!(
            "{name}: t_fire {t_fire:.6} s; fire frame in the log at t_hil {fire_hil:.6} s \
             (diff {:.3} ms), {fire_receive_clock:.6} s after the release frame on the receive \
             clock (diff {:.3} ms); end_time {end:.6} s, last pose {:.6} s; {} steps, longest \
             interval {:.0} ms; controller rate vs mocap difference after {after_gaps} gaps: max \
             {rate_err:.2e} rad/s",
            (t_fire - fire_hil).abs() * 1e3,
            (t_fire - fire_receive_clock).abs() * 1e3,
            last_pose.t_hil.unwrap(),
            num(&s, "steps"),
            longest * 1e3,
        );
        assert_eq!(s["fired"], true, "{name}: {s}");
        assert!((t_fire - fire_hil).abs() <= 1e-3, "{name}");
        // Across clocks (mocap vs receive): loopback delivery varies by well under a ms; the
        // bound leaves room for a loaded machine and still catches steps x h (40 ms off).
        assert!((t_fire - fire_receive_clock).abs() <= 5e-3, "{name}");
        assert!((end - last_pose.t_hil.unwrap()).abs() <= 1e-3, "{name}");
        assert!(end >= 0.6 - 1e-9, "{name}: ended at {end}");
        assert_eq!(times.len() as f64, num(&s, "steps") + 1.0);
        for t in &times {
            assert!(
                fresh.iter().any(|f| (f - t).abs() <= 1e-6),
                "{name}: results time {t} is no fresh pose's time"
            );
        }
        assert!(longest >= gap - 1e-6, "{name}: longest interval {longest}");
        assert!(after_gaps > 0);
        assert!(rate_err <= 1e-3, "{name}: rate error {rate_err} rad/s");
        assert_eq!(s["plant"]["counts"]["held_slots"], 0, "{name}");
        assert_eq!(s["plant"]["lost_frames"], "wait", "{name}");
    }
}

/// `lost_frames = "hold"` (the default) with 10 % of the mocap frames lost: every step of the
/// paced run is one mocap period (times on the grid to 1e-9 s), a command goes out at every
/// slot, each held slot repeats the last fresh pose's outputs bit for bit (attitude, rates,
/// position, `frame_number`) with `mocap_age` growing, the held slots are the frames the
/// emulator dropped plus the late ones (from the frame numbers in the session log), and the
/// flip fires and hits like the simulated one. The same flight with `"wait"` has steps of two
/// periods instead. Both fire times are printed.
#[test]
fn hold_keeps_the_mocap_schedule_in_the_paced_run() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let sim = run_ok(
        &root().join("systems/flip180.toml"),
        &common::scratch().join("sim-hold"),
        &fmu_dir,
    );
    let faults = "[unit.hil.emulator]\nframe_loss = 0.1\nseed = 4\n";
    let hold = variant("hold-loss", |b| with_hil(b, faults));
    let wait = variant("wait-loss", |b| {
        with_hil(b, &format!("lost_frames = \"wait\"\n{faults}"))
    });
    let out = hold.parent().unwrap().join("out");
    let out_wait = wait.parent().unwrap().join("out");
    let s = run_ok(&hold, &out, &fmu_dir);
    let w = run_ok(&wait, &out_wait, &fmu_dir);
    let period = 0.005;
    let steps_of =
        |dir: &Path| -> Vec<f64> { result_times(dir).windows(2).map(|t| t[1] - t[0]).collect() };
    let times = result_times(&out);
    let frame = result_column(&out, "plant.frame_number");
    let age = result_column(&out, "plant.mocap_age");
    let repeated = [
        "plant.q_w",
        "plant.q_x",
        "plant.q_y",
        "plant.q_z",
        "plant.roll",
        "plant.pitch",
        "plant.yaw",
        "plant.pitch_planar",
        "plant.omega_b_x",
        "plant.omega_b_y",
        "plant.omega_b_z",
        "plant.p_z",
    ]
    .map(|n| (n, result_column(&out, n)));
    let log = read_log(&out.join("session.csv"));
    let held_lines = log.iter().filter(|l| l.kind == "held").count() as u64;
    let late = log.iter().filter(|l| l.result == "late").count() as u64;
    let commands = log.iter().filter(|l| l.kind == "command").count();
    let counts = &s["plant"]["counts"];
    assert_eq!(s["plant"]["hold_margin"], 0.5, "the default margin");
    let held = counts["held_slots"].as_u64().unwrap();
    // The frames the emulator dropped in the flight: the numbers in the release frame's to the
    // last fresh one's that never reached the session log.
    let release = log
        .iter()
        .find(|l| is_fresh(l) && l.t_hil.is_some())
        .unwrap();
    let last_fresh = log.iter().rev().find(|l| is_fresh(l)).unwrap();
    let seen: std::collections::BTreeSet<i64> = log
        .iter()
        .filter(|l| l.channel == "mocap" && l.number >= release.number)
        .map(|l| l.number)
        .filter(|&n| n <= last_fresh.number)
        .collect();
    let dropped = (last_fresh.number - release.number + 1) as u64 - seen.len() as u64;
    let late_in_flight = log
        .iter()
        .filter(|l| l.result == "late" && l.number <= last_fresh.number)
        .count() as u64;
    let held_in_flight = log
        .iter()
        .filter(|l| l.kind == "held" && l.t_hil.unwrap() < last_fresh.t_hil.unwrap())
        .count() as u64;
    let overruns = s["plant"]["emulator_counts"]["mocap_overruns"]
        .as_u64()
        .unwrap();
    let longest_wait = steps_of(&out_wait).into_iter().fold(0.0, f64::max);
    println!(
        "hold, 10 % frame loss: {} steps of 5 ms, {held} held slots ({dropped} frames dropped \
         by the emulator in the flight, {late} late), {commands} commands; fired at {:.4} s, \
         {:.2} deg, gear hit {} at {:.2} deg; wait: {} steps (longest {:.0} ms), {} held, fired \
         at {:.4} s, {:.2} deg, gear hit {}; simulated: fired at {:.4} s",
        num(&s, "steps"),
        num(&s, "t_fire"),
        num(&s, "theta_err_at_fire").to_degrees(),
        s["gear_hit"],
        num(&s, "gear_hit_angle").to_degrees(),
        num(&w, "steps"),
        longest_wait * 1e3,
        w["plant"]["counts"]["held_slots"],
        num(&w, "t_fire"),
        num(&w, "theta_err_at_fire").to_degrees(),
        w["gear_hit"],
        num(&sim, "t_fire"),
    );
    // Every step one period, on the grid; one command per slot.
    for (k, h) in steps_of(&out).iter().enumerate() {
        assert!((h - period).abs() <= 1e-9, "step {k}: {h} s");
    }
    for t in &times {
        assert!(
            (t - (t / period).round() * period).abs() <= 1e-9,
            "{t} is off the mocap grid"
        );
    }
    assert_eq!(times.len() as f64, num(&s, "steps") + 1.0);
    assert_eq!(commands as f64, num(&s, "steps"));
    assert!(held > 0, "no held slot at 10 % loss: {s}");
    assert_eq!(held_lines, held);
    assert_eq!(counts["mocap_late"].as_u64().unwrap(), late);
    // A held slot is a row whose frame number repeats the row before's: the pose outputs
    // repeat bit for bit and mocap_age grows.
    let mut held_rows = 0;
    for k in 1..times.len() {
        if frame[k] != frame[k - 1] {
            assert!(frame[k] > frame[k - 1]);
            continue;
        }
        held_rows += 1;
        for (n, v) in &repeated {
            assert_eq!(
                v[k].to_bits(),
                v[k - 1].to_bits(),
                "{n} at t = {}",
                times[k]
            );
        }
        assert!(age[k] > age[k - 1] + 0.002, "mocap_age at t = {}", times[k]);
    }
    assert_eq!(held_rows, held);
    // The held slots are the frames the emulator dropped and those that came late (one more
    // per frame an overrun of the emulator skipped without a number).
    assert!(
        held_in_flight >= dropped + late_in_flight
            && held_in_flight <= dropped + late_in_flight + overruns,
        "{held_in_flight} held vs {dropped} dropped + {late_in_flight} late ({overruns} overruns)"
    );
    assert!(dropped > 5, "{dropped} frames dropped");
    // The flip as before.
    assert_eq!(s["fired"], true, "{s}");
    assert_eq!(s["gear_hit"], true, "{s}");
    assert!((num(&s, "t_fire") - num(&sim, "t_fire")).abs() <= 0.020);
    assert!(
        (num(&s, "theta_err_at_fire") - num(&sim, "theta_err_at_fire")).abs() <= 1f64.to_radians()
    );
    assert_eq!(s["plant"]["lost_frames"], "hold");
    // Waiting instead: longer steps, nothing held.
    assert!(longest_wait >= 2.0 * period - 1e-9, "{longest_wait}");
    assert_eq!(w["plant"]["counts"]["held_slots"], 0);
    assert_eq!(w["fired"], true, "{w}");
}

/// An unknown `[unit.hil] lost_frames` is a system-file error (exit 4) naming the file, the
/// field, the value and the values allowed, before anything starts.
#[test]
fn an_unknown_lost_frames_value_is_a_system_file_error() {
    let _realtime = realtime();
    let first = refused_by_the_system_file(
        "lost-frames-bad",
        "lost_frames = \"drop\"\n",
        "unit 'plant': [unit.hil] lost_frames = \"drop\": use \"hold\"",
    );
    assert!(first.contains("or \"wait\""), "{first}");
}

/// Runs a variant of `hil-emulated.toml` with `lines` added to its `[unit.hil]` and expects a
/// system-file error: exit 4 within 5 s (before anything connects), the first message naming
/// the file and containing `want`, no `summary.json`. Returns that message.
fn refused_by_the_system_file(name: &str, lines: &str, want: &str) -> String {
    refused_as_edited(name, |b| with_hil(b, lines), want)
}

/// [`refused_by_the_system_file`] for the emulated system edited by `edit`.
fn refused_as_edited(name: &str, edit: impl Fn(&str) -> String, want: &str) -> String {
    let system = variant(name, edit);
    let out = system.parent().unwrap().join("out");
    let t = Instant::now();
    let o = run_cli(&system, &out, &root().join("target/fmu"));
    println!("{name}: exit {:?}; {}", o.code, o.first_line());
    assert_eq!(o.code, Some(4), "{name}: {}", o.stderr);
    let first = o.first_line().to_string();
    assert!(
        first.starts_with(&format!("harpoon-bench: error: {}: ", system.display()))
            && first.contains(want),
        "{name}: {first}"
    );
    assert!(
        t.elapsed() < Duration::from_secs(5),
        "{name}: refused before connecting"
    );
    assert!(o.summary.is_none(), "{name}: nothing written");
    first
}

/// `[unit.hil] hold_margin` outside (0, 1) is a system-file error (exit 4) naming the field,
/// the value and the range, before anything starts.
#[test]
fn a_hold_margin_outside_a_period_is_a_system_file_error() {
    let _realtime = realtime();
    for (name, value) in [
        ("hold-margin-zero", "0.0"),
        ("hold-margin-period", "1.0"),
        ("hold-margin-negative", "-0.25"),
        ("hold-margin-nan", "nan"),
    ] {
        let shown = value.trim_end_matches(".0").replace("nan", "NaN");
        refused_by_the_system_file(
            name,
            &format!("hold_margin = {value}\n"),
            &format!(
                "unit 'plant': [unit.hil] hold_margin = {shown} must be a fraction of a mocap \
                 period in (0, 1)"
            ),
        );
    }
}

/// `[unit.hil] hold_margin = 0.25` reaches the session: under 10 % frame loss the loop holds a
/// lost frame's slot a quarter period past its due time, 1.25 periods after the last fresh pose
/// arrived (the default's 1.5), the summary gives the margin, and the flip fires and hits.
#[test]
fn a_shorter_hold_margin_holds_the_slot_sooner() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let system = variant("hold-margin-quarter", |b| {
        with_hil(
            b,
            "hold_margin = 0.25\n[unit.hil.emulator]\nframe_loss = 0.1\nseed = 4\n",
        )
    });
    let out = system.parent().unwrap().join("out");
    let s = run_ok(&system, &out, &fmu_dir);
    assert_eq!(s["plant"]["hold_margin"], 0.25, "{}", s["plant"]);
    assert_eq!(s["plant"]["lost_frames"], "hold");
    let period = 0.005;
    let log = read_log(&out.join("session.csv"));
    // For each first held slot after a fresh pose: its wait since that pose's arrival.
    let mut last_fresh = None;
    let mut waits = Vec::new();
    for l in &log {
        if is_fresh(l) {
            last_fresh = Some(l.t_s);
        } else if l.kind == "held" {
            if let Some(t) = last_fresh.take() {
                waits.push((l.t_s - t) / period);
            }
        }
    }
    waits.sort_by(f64::total_cmp);
    let median = waits.get(waits.len() / 2).copied().unwrap_or(f64::NAN);
    println!(
        "hold_margin 0.25: {} first held slots, wait since the last fresh pose: median {median:.3} \
         periods (min {:.3}, max {:.3}); fired at {:.4} s, gear hit {}",
        waits.len(),
        waits.first().copied().unwrap_or(f64::NAN),
        waits.last().copied().unwrap_or(f64::NAN),
        num(&s, "t_fire"),
        s["gear_hit"],
    );
    assert!(waits.len() >= 5, "held slots: {}", waits.len());
    assert!(
        (1.2..=1.45).contains(&median),
        "median wait {median} periods: 1.25 expected (the default margin gives 1.5)"
    );
    assert_eq!(s["fired"], true, "{s}");
    assert_eq!(s["gear_hit"], true, "{s}");
}

/// `hil-emulated.toml` with a 100 ms mocap dropout from 0.1 s after the release, before the
/// flip can fire: the session (holding the lost frames' slots, the default) aborts on stale
/// mocap, never fires, the motor stop goes out 50-60 ms after the last fresh pose; results and summary are written, the run exits 9 and its
/// first stderr line (and `ended_early`) give the reason and its time, the log's.
#[test]
fn a_mocap_dropout_mid_flip_aborts_with_exit_9_and_the_reason() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let system = variant("hil-dropout", |b| {
        with_hil(b, "[unit.hil.emulator]\ndropouts = [[0.1, 0.2]]\n")
    });
    let out = system.parent().unwrap().join("out");
    let o = run_cli_figures(&system, &out, &fmu_dir, true);
    let s = o.summary.clone().expect("summary.json written on abort");
    // The timing figures shade the dropout and mark the abort with its reason.
    let latency = std::fs::read_to_string(out.join("figures/hil_latency.svg")).unwrap();
    assert!(latency.contains("mocap dropout") && latency.contains("abort: "));
    let stop_ms = s["plant"]["stop_after_last_pose_ms"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let abort_time = num(&s["plant"], "abort_time_s");
    let log = read_log(&out.join("session.csv"));
    let abort_line = log
        .iter()
        .find(|l| l.kind == "abort")
        .expect("abort logged");
    println!(
        "dropout: exit {:?}; {}; motor stop {stop_ms:.1} ms after the last fresh pose; abort at \
         {abort_time:.6} s, log {:.6} s",
        o.code,
        o.first_line(),
        abort_line.t_hil.unwrap_or(f64::NAN)
    );
    assert_eq!(o.code, Some(9), "{}", o.stderr);
    let first = o.first_line();
    assert!(
        first.starts_with(
            "harpoon-bench: error: plant: HIL aborted, motion capture lost: no fresh tracked \
             pose for "
        ),
        "{first}"
    );
    assert!(first.contains(&format!("at t = {abort_time:.3} s; motor stop commanded")));
    assert!((0.14..0.17).contains(&abort_time), "{abort_time}");
    assert!((abort_time - abort_line.t_hil.unwrap()).abs() <= 1e-3);
    assert!(
        s["ended_early"]
            .as_str()
            .unwrap_or_default()
            .contains("HIL aborted, motion capture lost"),
        "{s}"
    );
    assert_eq!(s["plant"]["failure"]["kind"], "mocap_lost");
    assert_eq!(s["plant"]["failure"]["exit_code"], 9);
    assert_eq!(s["fired"], false, "{s}");
    assert!((50.0..=60.0).contains(&stop_ms), "{stop_ms} ms");
    assert!(result_times(&out).len() > 10, "results.csv written");
    // The loop stepped on through the slots due before the timeout (9 at 200 Hz), then aborted.
    let held = s["plant"]["counts"]["held_slots"].as_u64().unwrap_or(0);
    assert!(held >= 9, "{held} held slots");
}

/// A robot-link dropout (the host's frames lost, no status): 100 ms, the robot's watchdog
/// stops the motor and says so when the link returns; 700 ms, no status for 250 ms. Both exit
/// 10 with the reason first.
#[test]
fn a_robot_link_loss_aborts_with_exit_10() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    for (name, window, want) in [
        (
            "link-short",
            "[[0.1, 0.2]]",
            "the robot reports its motor stopped",
        ),
        ("link-long", "[[0.1, 0.8]]", "no robot status for"),
    ] {
        let system = variant(name, |b| {
            with_hil(
                b,
                &format!("[unit.hil.emulator]\nlink_dropouts = {window}\n"),
            )
        });
        let out = system.parent().unwrap().join("out");
        let o = run_cli(&system, &out, &fmu_dir);
        println!("{name}: exit {:?}; {}", o.code, o.first_line());
        assert_eq!(o.code, Some(10), "{name}: {}", o.stderr);
        assert!(
            o.first_line()
                .starts_with("harpoon-bench: error: plant: HIL aborted, robot link: ")
                && o.first_line().contains(want),
            "{}",
            o.first_line()
        );
        let s = o.summary.expect("summary.json written on abort");
        assert_eq!(s["plant"]["failure"]["kind"], "robot_link");
        assert!(out.join("results.csv").is_file());
    }
}

/// No connection: a NatNet server that never answers, a robot that never answers, a rigid body
/// id not in the stream, a rigid-body name Motive does not describe. Each exits 8 and says
/// which.
#[test]
fn connect_failures_exit_8_and_say_what_did_not_answer() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let quiet = silent.local_addr().unwrap();
    let e = emulator(EmulatorConfig::default());
    let cases = [
        (
            "connect-natnet",
            quiet,
            quiet,
            "",
            "no NAT_SERVERINFO answer within",
        ),
        (
            "connect-robot",
            e.natnet_command_addr(),
            quiet,
            "",
            "pre-flight check failed, the robot was neither armed nor released: robot link: no \
             answer from the robot at",
        ),
        (
            "connect-body",
            e.natnet_command_addr(),
            e.robot_addr(),
            "rigid_body_id = 7\n",
            "rigid body 7 is not in the stream; ids seen: 1",
        ),
        (
            "connect-body-name",
            e.natnet_command_addr(),
            e.robot_addr(),
            "rigid_body = \"Harpon\"\n",
            "Motive describes no rigid body named \"Harpon\"; rigid bodies described: \"Harpoon\" (id 1)",
        ),
    ];
    for (name, natnet, robot, extra, want) in cases {
        let system = variant(name, |b| {
            external(b, natnet, robot).replace("rigid_body_id = 1\n", extra)
        });
        let out = system.parent().unwrap().join("out");
        let o = run_cli(&system, &out, &fmu_dir);
        println!("{name}: exit {:?}; {}", o.code, o.first_line());
        assert_eq!(o.code, Some(8), "{name}: {}", o.stderr);
        assert!(
            o.first_line()
                .starts_with("harpoon-bench: error: plant: HIL connection failed: ")
                && o.first_line().contains(want),
            "{name}: {}",
            o.first_line()
        );
    }
    drop(e);
}

/// The rigid body named in the system file (`rigid_body = "Harpoon"`) is found through the
/// data descriptions and flown: the emulated flip fires as with the id.
#[test]
fn a_rigid_body_named_in_the_system_file_is_flown() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let system = variant("by-name", |b| with_hil(b, "rigid_body = \"Harpoon\"\n"));
    let out = system.parent().unwrap().join("out");
    let s = run_ok(&system, &out, &fmu_dir);
    let t_fire = num(&s, "t_fire");
    println!("by name: t_fire {t_fire}");
    assert!(t_fire > 0.1 && t_fire < 0.4, "{s}");
    let log = std::fs::read_to_string(out.join("session.csv")).unwrap();
    assert!(
        log.lines().any(|l| l.contains(",natnet,modeldef,")),
        "no data descriptions in the session log"
    );
}

/// A Z-up stream read as Y-up (the system's default): the upright robot seen rolled by 90 deg
/// is refused before arming (exit 11), the message names both attitudes and the setting, and
/// the robot is never armed or released.
#[test]
fn a_pose_off_the_release_attitude_is_refused_with_exit_11() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let e = emulator(EmulatorConfig {
        up_axis: harpoon_hil::natnet::UpAxis::Z,
        ..EmulatorConfig::default()
    });
    let system = variant("pose-refused", |b| {
        external(b, e.natnet_command_addr(), e.robot_addr())
    });
    let out = system.parent().unwrap().join("out");
    let o = run_cli(&system, &out, &fmu_dir);
    println!("pose refused: exit {:?}; {}", o.code, o.first_line());
    assert_eq!(o.code, Some(11), "{}", o.stderr);
    let first = o.first_line();
    assert!(
        first.starts_with(
            "harpoon-bench: error: plant: HIL release refused: pre-flight check failed, the \
             robot was neither armed nor released: release attitude: pose before the release \
             is roll 90.0 / pitch 0.0 / yaw 0.0 deg but the release attitude is roll 0.0"
        ) && first.contains("up_axis"),
        "{first}"
    );
    let log = read_log(&out.join("session.csv"));
    assert!(!log.iter().any(|l| l.dir == "out" && l.kind == "arm"));
    let snap = e.stop();
    assert!(snap.events.released_at.is_none());
    assert_eq!(snap.counts.commands_applied, 0);
}

/// Against an external robot (here an emulator the bench does not know about) the gear's
/// ceiling contact and the momentum are not measured: null in summary.json, not false / 0.
#[test]
fn an_external_robot_reports_what_it_cannot_measure_as_null() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let e = emulator(EmulatorConfig::default());
    let system = variant("external", |b| {
        external(b, e.natnet_command_addr(), e.robot_addr())
    });
    let out = system.parent().unwrap().join("out");
    let s = run_ok(&system, &out, &fmu_dir);
    let snap = e.stop();
    println!(
        "external: fired {} at {}; gear_hit {}, gear_hit_angle {}, t_hit {}, momentum_drift {} \
         (the emulator saw the hit: {})",
        s["fired"],
        s["t_fire"],
        s["gear_hit"],
        s["gear_hit_angle"],
        s["t_hit"],
        s["momentum_drift"],
        snap.outputs.gear_hit
    );
    assert_eq!(s["fired"], true, "{s}");
    for k in ["gear_hit", "gear_hit_angle", "t_hit", "momentum_drift"] {
        assert!(s[k].is_null(), "{k}: {s}");
    }
    assert!(s["plant"]["emulator_counts"].is_null());
}

/// `[unit.hil]`, `[unit.hil.emulator]` and `[unit.hil.emulator.plant]` out of range are
/// system-file errors (exit 4) naming the file, the unit, the table, the field and the value,
/// before anything starts (the emulator's tables: the validation `harpoon-emu` uses).
#[test]
fn hil_settings_out_of_range_are_system_file_errors() {
    let _realtime = realtime();
    let emu = "[unit.hil.emulator]";
    let plant = "[unit.hil.emulator.plant]";
    for (name, table, line, want) in [
        (
            "emu-loss",
            emu,
            "loss = 1.5",
            "loss = 1.5: must be a probability in [0, 1]",
        ),
        (
            "emu-jitter",
            emu,
            "jitter_ms = -3",
            "jitter_ms = -3: must be a delay",
        ),
        (
            "emu-dropout",
            emu,
            "dropouts = [[0.25, 0.2]]",
            "dropouts = [0.25, 0.2]: a window [start, end] needs 0 <= start < end",
        ),
        (
            "emu-robot-side",
            emu,
            "robot_side = \"verilog\"",
            "robot_side = \"verilog\": use \"rust\" (the emulator's own robot side) or \"c\"",
        ),
        (
            "emu-delay",
            emu,
            "delay_ms = -5",
            "delay_ms = -5: must be a delay",
        ),
        (
            "emu-frame-loss",
            emu,
            "frame_loss = 2",
            "frame_loss = 2: must be a probability in [0, 1]",
        ),
        (
            "emu-noise",
            emu,
            "noise_deg = -0.1",
            "noise_deg = -0.1: must be an angle >= 0 deg",
        ),
        (
            "emu-up-axis",
            emu,
            "up_axis = \"x\"",
            "up_axis = \"x\": use \"y\" or \"z\"",
        ),
        (
            "emu-plant-name",
            plant,
            "J_bdy_yy = 1e-5",
            "unknown plant parameter `J_bdy_yy`; the plant's real parameters are m_body, m_app",
        ),
        (
            "emu-plant-value",
            plant,
            "m_app = -1",
            "invalid parameter `m_app` = -1.0",
        ),
        (
            "release-tolerance",
            "",
            "release_tolerance_deg = 0",
            "release_tolerance_deg = 0 must be in (0, 180] deg",
        ),
    ] {
        let shown = if table.is_empty() {
            "[unit.hil]"
        } else {
            table
        };
        refused_by_the_system_file(
            name,
            &format!("{table}\n{line}\n"),
            &format!("unit 'plant': {shown} {want}"),
        );
    }
    refused_as_edited(
        "mocap-rate",
        |b| b.replace("mocap_rate_hz = 200.0", "mocap_rate_hz = 0.5"),
        "unit 'plant': [unit.hil] mocap_rate_hz = 0.5 must be a rate from 1 to 10000 Hz",
    );
}

#[test]
fn sigint_and_sigterm_mid_flight_are_operator_stops() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let out = common::scratch().join(format!("hil-sig{signal}"));
        let _ = std::fs::remove_dir_all(&out);
        let mut child = Command::new(common::bench_bin())
            .args([
                "run",
                root().join("systems/hil-emulated.toml").to_str().unwrap(),
                "--out",
            ])
            .arg(&out)
            .arg("--no-plots")
            .env("HARPOON_FMU_DIR", &fmu_dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the robot flies (the session log grows), then signal.
        let started = Instant::now();
        let log = out.join("session.csv");
        while std::fs::read_to_string(&log)
            .map(|t| t.lines().count())
            .unwrap_or(0)
            < 60
        {
            assert!(
                started.elapsed() < Duration::from_secs(10),
                "session never started"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        let sent = Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let t_sig = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            assert!(
                t_sig.elapsed() < Duration::from_secs(5),
                "no exit after SIG{signal}"
            );
            std::thread::sleep(Duration::from_millis(5));
        };
        let mut stderr = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
        assert_eq!(status.code(), Some(code), "SIG{signal}: {stderr}");
        let s = summary(&out);
        let abort = s["plant"]["abort"].as_str().unwrap_or_default().to_string();
        println!(
            "SIG{signal}: exited {code} after {:?}; {abort}; first stderr line: {}",
            t_sig.elapsed(),
            stderr.lines().next().unwrap_or_default()
        );
        assert!(abort.contains("HIL aborted by the operator"), "{s}");
        assert_eq!(s["plant"]["failure"]["exit_code"], code);
        assert!(s["ended_early"].is_string(), "{s}");
        // The session log has the motor stop sent (repeated), then the abort.
        let text = std::fs::read_to_string(&log).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let abort_line = lines
            .iter()
            .position(|l| l.contains(",session,abort,") && l.contains("operator stop"))
            .unwrap_or_else(|| panic!("SIG{signal}: no operator abort in the session log"));
        assert!(
            lines[..abort_line]
                .iter()
                .rev()
                .take(5)
                .any(|l| l.contains(",out,link,stop,") && l.contains(",sent,")),
            "SIG{signal}: no motor stop sent with the abort"
        );
        assert!(out.join("results.csv").is_file());
    }
}

/// The emulated robot can differ from the nominal model (`[unit.hil.emulator.plant]`): a
/// robot with the body's inertia x1.3, the appendage's mass x0.8 and the servo gain x2 flies
/// the default controller's flip late (it fires after 0.3 s, the nominal robot at 0.215 s),
/// and `harpoon-bench fit` of its session log finds the body's inertia, the appendage's mass
/// and the servo gain within 5 % (the noisy, lossy and delayed case over many seeds is
/// `tests/fit_emulated.rs`).
#[test]
fn a_perturbed_emulated_robot_is_flown_and_fitted() {
    let _realtime = realtime();
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let truth = [
        ("J_body_yy", 1.2285e-5),
        ("m_app", 3.84e-3),
        ("servo_kv", 4e-4),
    ];
    let system = variant("perturbed", |b| {
        with_hil(
            b,
            "[unit.hil.emulator.plant]\nJ_body_xx = 9.96177e-6\nJ_body_yy = 1.2285e-5\nJ_body_zz = 2.59077e-6\nm_app = 3.84e-3\nservo_kv = 4e-4\n",
        )
    });
    let out = system.parent().unwrap().join("out");
    let s = run_ok(&system, &out, &fmu_dir);
    let t_fire = num(&s, "t_fire");
    println!("perturbed robot: t_fire {t_fire} s");
    assert!(t_fire > 0.3, "{s}");
    let fit_dir = system.parent().unwrap().join("fit");
    let fit = common::fit_ok(&[&out], &fit_dir, &[], "the perturbed robot's fit");
    for (name, want) in truth {
        let e = fit["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap();
        let got = e["estimate"].as_f64().unwrap();
        println!("{name}: {got:e} (truth {want:e}, 95 % {})", e["ci95"]);
        assert!(((got - want) / want).abs() < 0.05, "{name}: {e}");
    }
    assert!(fit_dir.join("model.toml").is_file());
    assert!(fit_dir.join("figures/fit_flight1.svg").is_file());
}
