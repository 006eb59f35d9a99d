//! The flip flown in the loop: `systems/hil-emulated.toml` (the controller FMU against the
//! Harpoon emulator on loopback through NatNet and the robot link) against the simulated
//! `systems/flip180.toml`; a mocap dropout mid-flip and an operator stop (SIGINT, SIGTERM) mid-flight,
//! both through `harpoon-bench run`. Each run takes about a second of real time. (The other
//! session faults are tested on the session itself, `hil/tests/loopback.rs`.)

mod common;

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

fn run(system: &str, out: &Path, fmu_dir: &Path) -> serde_json::Value {
    run_file(&root().join(system), out, fmu_dir)
}

fn run_file(system: &Path, out: &Path, fmu_dir: &Path) -> serde_json::Value {
    let system = system.display().to_string();
    let output = Command::new(common::bench_bin())
        .args(["run", &system, "--out"])
        .arg(out)
        .arg("--no-plots")
        .env("HARPOON_FMU_DIR", fmu_dir)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{system}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    summary(out)
}

#[test]
fn the_emulated_flip_fires_and_hits_like_the_simulated_one() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let sim = run(
        "systems/flip180.toml",
        &common::scratch().join("sim"),
        &fmu_dir,
    );
    let out = common::scratch().join("hil");
    let hil = run("systems/hil-emulated.toml", &out, &fmu_dir);
    let f = |s: &serde_json::Value, k: &str| s[k].as_f64().unwrap_or(f64::NAN);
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
    // The session log holds every frame, flushed as it went.
    let log = std::fs::read_to_string(out.join("session.csv")).unwrap();
    assert!(log.lines().count() > 200, "{} lines", log.lines().count());
}

/// `hil-emulated.toml` with a 100 ms mocap dropout from 0.1 s after the release, before the
/// flip can fire (0.215 s): the run ends early with the session's stale-mocap abort, never
/// fires, and the motor stop goes out 50-60 ms after the last fresh pose (within 50 ms of the
/// first missing frame), as the session test requires.
#[test]
fn a_mocap_dropout_mid_flip_aborts_the_run_without_firing() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let base = std::fs::read_to_string(root().join("systems/hil-emulated.toml")).unwrap();
    let with_dropout = base.replace(
        "log = \"session.csv\"\n",
        "log = \"session.csv\"\n[unit.hil.emulator]\ndropouts = [[0.1, 0.2]]\n",
    );
    assert_ne!(
        with_dropout, base,
        "hil-emulated.toml no longer has the log line"
    );
    let dir = common::scratch().join("hil-dropout");
    std::fs::create_dir_all(&dir).unwrap();
    // The controller FMU is found through HARPOON_FMU_DIR (set by `run_file`).
    let system = dir.join("dropout.toml");
    std::fs::write(&system, with_dropout).unwrap();
    let s = run_file(&system, &dir.join("out"), &fmu_dir);
    let abort = s["plant"]["abort"].as_str().unwrap_or_default().to_string();
    let stop_ms = s["plant"]["stop_after_last_pose_ms"]
        .as_f64()
        .unwrap_or(f64::NAN);
    println!(
        "dropout: {abort}; motor stop {stop_ms:.1} ms after the last fresh pose; ended early: {}",
        s["ended_early"]
    );
    assert!(abort.contains("MocapStale"), "{s}");
    assert_eq!(s["fired"], false, "{s}");
    assert!(s["ended_early"].is_string(), "{s}");
    assert!((50.0..=60.0).contains(&stop_ms), "{stop_ms} ms");
}

#[test]
fn sigint_and_sigterm_mid_flight_are_operator_stops() {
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
        assert_eq!(status.code(), Some(code), "SIG{signal}");
        let s = summary(&out);
        let abort = s["plant"]["abort"].as_str().unwrap_or_default().to_string();
        println!(
            "SIG{signal}: exited {code} after {:?}; {abort}",
            t_sig.elapsed()
        );
        assert!(abort.contains("Operator"), "{s}");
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
