//! SIGINT and SIGTERM in every command: the command stops at its next step (or sample), writes
//! what it computed, leaves no temporary folder and exits 130 / 143; and memory stays bounded
//! whatever the length of the run or the number of samples (peak RSS read from /proc).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Peak memory budget of any command (issue 10: <= 200 MB).
const PEAK_RSS_LIMIT_KB: u64 = 200 * 1024;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The child's peak resident set so far (`VmHWM`, kB), if it is still there.
fn peak_rss_kb(child: &Child) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{}/status", child.id())).ok()?;
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
}

/// Runs the bench with `args` in a private TMPDIR, sends `signal` once `ready` holds (or after
/// `after`), waits for the exit; returns (exit code, stderr, peak RSS seen in kB, temp entries
/// left).
fn interrupt(
    args: &[&str],
    fmu_dir: &Path,
    signal: &str,
    after: Duration,
    ready: impl Fn() -> bool,
) -> (Option<i32>, String, u64, Vec<String>) {
    let tmp = tempfile::tempdir_in(common::scratch()).unwrap();
    let mut child = Command::new(common::bench_bin())
        .args(args)
        .env("TMPDIR", tmp.path())
        .env("HARPOON_FMU_DIR", fmu_dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let mut peak = 0;
    while started.elapsed() < after || !ready() {
        peak = peak.max(peak_rss_kb(&child).unwrap_or(0));
        assert!(
            started.elapsed() < after + Duration::from_secs(30),
            "{args:?}: never ready"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "{args:?} ended before the signal"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let t = Instant::now();
    let status = loop {
        peak = peak.max(peak_rss_kb(&child).unwrap_or(0));
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "{args:?}: no exit after SIG{signal}"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    let out = child.wait_with_output().unwrap();
    let left = std::fs::read_dir(tmp.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    (
        status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        peak,
        left,
    )
}

/// Every line of a CSV has the header's number of fields; returns the data rows.
fn csv_rows(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let n = lines.next().expect("a header").split(',').count();
    let mut rows = 0;
    for l in lines {
        assert_eq!(
            l.split(',').count(),
            n,
            "{}: a partial row: {l}",
            path.display()
        );
        rows += 1;
    }
    rows
}

#[test]
fn simulate_run_and_sweep_stop_on_a_signal_keep_their_results_and_clean_up() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let d = common::scratch().join("signals");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let plant = fmu_dir.join("harpoon_plant.fmu");
    // simulate, SIGINT: the rows so far.
    let csv = d.join("x.csv");
    let (code, err, peak, left) = interrupt(
        &[
            "simulate",
            plant.to_str().unwrap(),
            "--stop-time",
            "0.3",
            "--step-size",
            "1e-8",
            "--output",
            csv.to_str().unwrap(),
        ],
        &fmu_dir,
        "INT",
        Duration::from_millis(1500),
        || true,
    );
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("stopped by SIGINT"), "{err}");
    assert!(left.is_empty(), "temporary folders left: {left:?}");
    let rows = csv_rows(&csv);
    println!("simulate, SIGINT after 1.5 s: {rows} rows kept, peak RSS {peak} kB");
    assert!(rows > 1000, "{rows}");
    assert!(peak < PEAK_RSS_LIMIT_KB, "{peak} kB");
    // run, SIGTERM: results.csv and summary.json with the reason.
    let out = d.join("run");
    let (code, err, _, left) = interrupt(
        &[
            "run",
            root().join("systems/flip180.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--set",
            "plant.h_max=1e-7",
            "--no-plots",
        ],
        &fmu_dir,
        "TERM",
        Duration::from_millis(1000),
        || out.join("results.csv").is_file(),
    );
    assert_eq!(code, Some(143), "{err}");
    assert!(left.is_empty(), "temporary folders left: {left:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let why = summary["ended_early"].as_str().unwrap_or_default();
    assert!(why.contains("SIGTERM"), "{summary}");
    let rows = csv_rows(&out.join("results.csv"));
    assert_eq!(rows as u64, summary["steps"].as_u64().unwrap() + 1);
    // sweep of 1e9 samples, SIGINT: bounded memory, the samples done, marked incomplete; such a
    // shard is refused by merge.
    let out = d.join("sweep");
    let (code, err, peak, left) = interrupt(
        &[
            "sweep",
            root().join("systems/flip180.toml").to_str().unwrap(),
            "--samples",
            "1000000000",
            "--shard",
            "1/2",
            "--out",
            out.to_str().unwrap(),
        ],
        &fmu_dir,
        "INT",
        Duration::from_millis(3000),
        || true,
    );
    assert_eq!(code, Some(130), "{err}");
    assert!(left.is_empty(), "temporary folders left: {left:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["complete"], false);
    let rows = csv_rows(&out.join("samples.csv"));
    assert_eq!(rows as u64, json["aggregate"]["samples"].as_u64().unwrap());
    println!("sweep --samples 1e9, SIGINT after 3 s: {rows} samples kept, peak RSS {peak} kB");
    assert!(
        rows > 0 && peak < PEAK_RSS_LIMIT_KB,
        "{rows} rows, {peak} kB"
    );
    let (code, _, err, _) = common::run_cli(&[
        "merge",
        out.to_str().unwrap(),
        "--out",
        d.join("merged").to_str().unwrap(),
    ]);
    assert_eq!(code, 4);
    assert!(
        err.contains("incomplete") && err.contains("re-run it"),
        "{err}"
    );
}

#[test]
fn two_million_steps_stay_within_the_memory_bound() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("project FMUs not built (scripts/build-fmus)");
        return;
    };
    let csv = common::scratch().join("two-million.csv");
    let mut child = Command::new(common::bench_bin())
        .args([
            "simulate",
            fmu_dir.join("harpoon_plant.fmu").to_str().unwrap(),
            "--stop-time",
            "2000",
            "--step-size",
            "0.001",
            "--output",
            csv.to_str().unwrap(),
            "--record",
            "pitch_planar",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut peak = 0;
    let status = loop {
        peak = peak.max(peak_rss_kb(&child).unwrap_or(0));
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success());
    let rows = csv_rows(&csv);
    std::fs::remove_file(&csv).ok();
    println!("2e6 steps: {rows} rows, peak RSS {peak} kB");
    assert_eq!(rows, 2_000_001);
    assert!(peak > 0 && peak < PEAK_RSS_LIMIT_KB, "{peak} kB");
}
