//! FMU calls as the ecosystem makes them, checked against FMPy on the C test FMU:
//! `noSetFMUStatePriorToCurrentPoint` (true unless rollback may set a state back) and input CSVs
//! (continuous Real inputs linear between rows, a repeated time a step, discrete inputs held).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

const INPUT: &str = "time,u,n_in\n0,0,0\n0.5,1,0\n0.5,2,1\n1,0,1\n";

/// The project venv's python with FMPy, or None (the test is then skipped, never in CI).
fn fmpy_python() -> Option<PathBuf> {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    let ok = py.is_file()
        && Command::new(&py)
            .args(["-c", "import fmpy"])
            .status()
            .is_ok_and(|s| s.success());
    if !ok {
        common::skip("FMPy not installed in .venv (run scripts/venv)");
    }
    ok.then_some(py)
}

/// Columns of a CSV (header names, then one vector per column).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.trim_matches('"').to_string())
        .collect();
    let mut cols = vec![Vec::new(); header.len()];
    for line in lines.filter(|l| !l.is_empty()) {
        for (k, cell) in line.split(',').enumerate() {
            cols[k].push(match cell {
                "True" | "true" => 1.0,
                "False" | "false" => 0.0,
                c => c.parse().unwrap(),
            });
        }
    }
    (header, cols)
}

fn column<'a>(csv: &'a (Vec<String>, Vec<Vec<f64>>), name: &str) -> &'a [f64] {
    let k = csv.0.iter().position(|h| h == name).unwrap_or_else(|| {
        panic!("no column {name} in {:?}", csv.0);
    });
    &csv.1[k]
}

/// FMPy's `simulate_fmu` of `fmu` from 0 to 1 s in 0.1 s steps with `input`, as CSV.
fn fmpy_results(py: &Path, fmu: &Path, input: &Path, out: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let script = r#"
import sys
from fmpy import simulate_fmu
from fmpy.util import read_csv, write_csv
fmu, inp, out = sys.argv[1:4]
r = simulate_fmu(fmu, start_time=0, stop_time=1, step_size=0.1, output_interval=0.1,
                 input=read_csv(inp), output=['x', 'y', 'counter'], validate=False)
write_csv(out, r)
"#;
    let status = Command::new(py)
        .arg("-c")
        .arg(script)
        .arg(fmu)
        .arg(input)
        .arg(out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "FMPy failed: {}",
        String::from_utf8_lossy(&status.stderr)
    );
    read_csv(out)
}

fn bench_results(
    fmu: &Path,
    input: &Path,
    out: &Path,
    extra: &[&str],
) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut args = vec![
        "simulate",
        fmu.to_str().unwrap(),
        "--stop-time",
        "1",
        "--step-size",
        "0.1",
        "--input",
        input.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
        "--record",
        "x",
        "--record",
        "y",
        "--record",
        "counter",
    ];
    args.extend_from_slice(extra);
    let (code, _, err, _) = common::run_cli(&args);
    assert_eq!(code, 0, "{err}");
    read_csv(out)
}

fn assert_close(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: {a:?} vs {b:?}");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-12,
            "{what}[{k}]: {x} vs {y}\n{a:?}\n{b:?}"
        );
    }
}

#[test]
fn continuous_input_is_interpolated_as_fmpy_does() {
    let Some(py) = fmpy_python() else { return };
    let dir = common::scratch().join("interp");
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("in.csv");
    std::fs::write(&input, INPUT).unwrap();
    let fmu = common::test_fmu();
    let ours = bench_results(&fmu, &input, &dir.join("bench.csv"), &[]);
    let theirs = fmpy_results(&py, &fmu, &input, &dir.join("fmpy.csv"));
    assert_close("time", column(&ours, "time"), column(&theirs, "time"));
    // x and counter integrate the inputs applied at each point: equal to FMPy's. (FMPy samples
    // the feedthrough output y before it sets the next point's inputs, the bench after, so y is
    // checked against the input itself.)
    for name in ["x", "counter"] {
        assert_close(name, column(&ours, name), column(&theirs, name));
    }
    // The independent reference: y = u at each point (k = 1, bias 0): a ramp 0 -> 1 on
    // [0, 0.5], the step to 2 at 0.5, a ramp 2 -> 0 on [0.5, 1]; n_in held (0, then 1 from 0.5).
    let y = column(&ours, "y");
    let want = [0.0, 0.2, 0.4, 0.6, 0.8, 2.0, 1.6, 1.2, 0.8, 0.4, 0.0];
    assert_close("y vs the ramp", y, &want);
    let counter = column(&ours, "counter");
    assert_eq!(
        counter,
        &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 9.0, 11.0, 13.0, 15.0]
    );

    // --hold-inputs: piecewise constant from each row (the later of repeated times).
    let held = bench_results(&fmu, &input, &dir.join("held.csv"), &["--hold-inputs"]);
    let want = [0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 2.0, 2.0, 2.0, 2.0, 0.0];
    assert_close("held y", column(&held, "y"), &want);
}

#[test]
fn no_set_prior_is_true_unless_rollback_may_set_a_state_back() {
    let Some(py) = fmpy_python() else { return };
    let dir = common::scratch().join("noset");
    std::fs::create_dir_all(&dir).unwrap();
    let fmu = common::test_fmu_with(
        "needs_no_set.fmu",
        &common::Md::default(),
        &["NEEDS_NO_SET_PRIOR"],
    );
    let input = dir.join("in.csv");
    std::fs::write(&input, "time,u\n0,1\n1,1\n").unwrap();
    // Without rollback the bench passes true, as FMPy does: the state moves, x = t.
    let ours = bench_results(&fmu, &input, &dir.join("bench.csv"), &[]);
    let theirs = fmpy_results(&py, &fmu, &input, &dir.join("fmpy.csv"));
    let x = column(&ours, "x");
    assert_close("x vs FMPy", x, column(&theirs, "x"));
    assert!((x[10] - 1.0).abs() < 1e-12, "x did not move: {x:?}");

    // With rollback on (states saved before each step) it passes false: this FMU then keeps its
    // steps pending and x stays 0.
    let system = dir.join("rollback.toml");
    std::fs::write(
        &system,
        format!(
            "stop_time = 1.0\nstep_size = 0.1\nrollback = true\nrecord = [\"a.x\"]\n\
             [[unit]]\nname = \"a\"\nfmu = \"{}\"\n[unit.start]\nu = 1.0\n",
            fmu.display()
        ),
    )
    .unwrap();
    let out = dir.join("rollback-out");
    let (code, _, err, _) = common::run_cli(&[
        "run",
        system.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ]);
    assert_eq!(code, 0, "{err}");
    let rolled = read_csv(&out.join("results.csv"));
    assert!(
        column(&rolled, "a.x").iter().all(|&x| x == 0.0),
        "with rollback the flag must be false: {:?}",
        column(&rolled, "a.x")
    );
}

#[test]
fn input_csv_errors_name_the_row() {
    let dir = common::scratch().join("badinput");
    std::fs::create_dir_all(&dir).unwrap();
    let fmu = common::test_fmu();
    let input = dir.join("nan.csv");
    std::fs::write(&input, "time,u\n0,1\n0.5,NaN\n1,2\n").unwrap();
    let out = dir.join("out.csv");
    let (code, _, err, _) = common::run_cli(&[
        "simulate",
        fmu.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 4, "{err}");
    assert!(
        err.contains("nan.csv") && err.contains("row 3") && err.contains("'u'"),
        "{err}"
    );
}
