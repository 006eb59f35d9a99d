//! An FMU not written in Rust or C: built by the `pythonfmu` pip package (its binary needs
//! libpython's symbols, which the importer preloads). Skipped, with the reason printed, when the
//! project venv has no `pythonfmu` (scripts/venv installs it).

mod common;

use std::path::Path;
use std::process::Command;

use harpoon_bench::run::{simulate_fmu, SimulateOptions};

#[test]
fn pythonfmu_fmu_runs_all_four_types_and_ends_by_discard() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let tool = root.join(".venv/bin/pythonfmu");
    if !tool.is_file() {
        common::skip(&format!(
            "{} not installed (run scripts/venv)",
            tool.display()
        ));
        return;
    }
    let dir = common::scratch().join("pythonfmu");
    std::fs::create_dir_all(&dir).unwrap();
    let script = root.join("bench/tests/support/py_test_fmu.py");
    let status = Command::new(&tool)
        .args(["build", "-f"])
        .arg(&script)
        .arg("-d")
        .arg(&dir)
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let fmu = dir.join("PyTestFmu.fmu");
    // Without libpython the load fails with the missing symbol and the library named (`info`
    // does not load the binary: `simulate` does).
    let out = Command::new(common::bench_bin())
        .arg("simulate")
        .arg(&fmu)
        .arg("--output")
        .arg(dir.join("nolib.csv"))
        .env("HARPOON_BENCH_LIBPYTHON", "/nonexistent/libpython3.so")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("undefined symbol: _Py") || err.contains("undefined symbol: Py"),
        "{err}"
    );
    assert!(
        err.contains("/nonexistent/libpython3.so") && err.contains("HARPOON_BENCH_LIBPYTHON"),
        "{err}"
    );
    let input = dir.join("in.csv");
    std::fs::write(&input, "time,u\n0,1\n0.5,2\n").unwrap();
    let opts = SimulateOptions {
        stop_time: Some(1.0),
        step_size: Some(0.1),
        start_values: vec![
            ("stop_at".into(), "0.75".into()),
            ("label".into(), "hey".into()),
        ],
        input: Some(input),
        record: vec!["x".into(), "counter".into(), "flag".into(), "label".into()],
        ..Default::default()
    };
    let (rec, report) = simulate_fmu(&fmu, &opts).unwrap();
    assert_eq!(report.steps, 7);
    assert!(report
        .ended_early
        .as_deref()
        .unwrap()
        .contains("fmi2Discard"));
    let x = rec.numeric("x").unwrap();
    // u (a continuous Real input) linear 1 -> 2 on [0, 0.5], then 2: x(0.7) = 0.1 * (1 + 1.2 +
    // 1.4 + 1.6 + 1.8 + 2 + 2) = 1.1.
    assert!((x[7] - 1.1).abs() < 1e-12, "{x:?}");
    assert_eq!(rec.numeric("counter").unwrap()[7], 7.0);
    assert_eq!(rec.numeric("flag").unwrap()[6], 1.0);
    match &rec.columns[3].data {
        harpoon_bench::observer::ColumnData::Text(v) => assert!(v.iter().all(|s| s == "hey")),
        other => panic!("label should be text: {other:?}"),
    }
}
