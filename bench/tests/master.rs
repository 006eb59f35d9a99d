//! The master's algorithms, discard handling and rollback on the C test FMU.

mod common;

use harpoon_bench::run::run_system;

fn system(name: &str, body: &str) -> std::path::PathBuf {
    let p = common::scratch().join(format!("{name}.toml"));
    let text = format!(
        "stop_time = 1.0\nstep_size = 0.1\n{body}\n[[unit]]\nname = \"a\"\nfmu = \"{f}\"\n[unit.start]\nu = 1.0\n[[unit]]\nname = \"b\"\nfmu = \"{f}\"\n",
        f = common::test_fmu().display()
    );
    std::fs::write(&p, text).unwrap();
    p
}

fn last(outcome: &harpoon_bench::run::SystemOutcome, name: &str) -> f64 {
    *outcome.recorder.numeric(name).unwrap().last().unwrap()
}

#[test]
fn feedthrough_uses_values_at_t_and_gauss_seidel_the_fresh_ones() {
    let body = "connections = [\"a.x -> b.u\"]\nrecord = [\"a.x\", \"b.x\"]";
    let j = run_system(
        &system(
            "feedthrough",
            &format!("algorithm = \"feedthrough\"\n{body}"),
        ),
        None,
        &[],
        false,
    )
    .unwrap();
    let gs = run_system(
        &system(
            "gs",
            &format!("algorithm = \"gauss-seidel\"\norder = [\"a\", \"b\"]\n{body}"),
        ),
        None,
        &[],
        false,
    )
    .unwrap();
    let gs_rev = run_system(
        &system(
            "gs-rev",
            &format!("algorithm = \"gauss-seidel\"\norder = [\"b\", \"a\"]\n{body}"),
        ),
        None,
        &[],
        false,
    )
    .unwrap();
    // a.x(t_k) = 0.1 k; b.x += h * (a.x at t_k) for Jacobi, at t_{k+1} for Gauss-Seidel a-then-b.
    let jacobi: f64 = (0..10).map(|k| 0.1 * 0.1 * k as f64).sum();
    let seidel: f64 = (1..=10).map(|k| 0.1 * 0.1 * k as f64).sum();
    assert!((last(&j, "b.x") - jacobi).abs() < 1e-12);
    assert!((last(&gs, "b.x") - seidel).abs() < 1e-12);
    assert!((last(&gs_rev, "b.x") - jacobi).abs() < 1e-12);
    assert_eq!(j.report.steps, 10);
    assert_eq!(j.recorder.time.len(), 11);
}

/// Three units a -> b -> c; b's `y` feeds through from its `u`.
fn chain(name: &str, algorithm: &str) -> std::path::PathBuf {
    let p = common::scratch().join(format!("{name}.toml"));
    let f = common::test_fmu().display().to_string();
    let text = format!(
        "stop_time = 1.0\nstep_size = 0.1\nalgorithm = \"{algorithm}\"\n\
         connections = [\"a.x -> b.u\", \"b.y -> c.u\"]\nrecord = [\"a.x\", \"c.x\"]\n\
         [[unit]]\nname = \"a\"\nfmu = \"{f}\"\n[unit.start]\nu = 1.0\n\
         [[unit]]\nname = \"b\"\nfmu = \"{f}\"\n\
         [[unit]]\nname = \"c\"\nfmu = \"{f}\"\n"
    );
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn feedthrough_resolves_the_chain_at_each_point_and_parallel_delays_every_connection() {
    // a.x(t_k) = 0.1 k. Feedthrough: c.u(t_k) = b.y(t_k) = a.x(t_k), so c.x = sum h a.x(t_k).
    // Parallel (Jacobi): b.y is read before b.u is set, so c.u(t_k) = a.x(t_{k-1}) (and 0 at
    // the start, b.u's start value).
    let ft = run_system(&chain("chain-ft", "feedthrough"), None, &[], false).unwrap();
    let par = run_system(&chain("chain-par", "parallel"), None, &[], false).unwrap();
    let old = run_system(&chain("chain-old", "jacobi"), None, &[], false).unwrap();
    let want_ft: f64 = (0..10).map(|k| 0.1 * 0.1 * k as f64).sum();
    let want_par: f64 = (1..10).map(|k| 0.1 * 0.1 * (k - 1) as f64).sum();
    assert!(
        (last(&ft, "c.x") - want_ft).abs() < 1e-12,
        "{}",
        last(&ft, "c.x")
    );
    assert!(
        (last(&par, "c.x") - want_par).abs() < 1e-12,
        "{}",
        last(&par, "c.x")
    );
    // The old name is the feedthrough algorithm.
    assert_eq!(last(&old, "c.x"), last(&ft, "c.x"));
    let text = std::fs::read_to_string(chain("chain-old", "jacobi")).unwrap();
    let note = harpoon_bench::system::deprecated_algorithm_name(&text).expect("a deprecation note");
    assert!(note.contains("\"feedthrough\"") && note.contains("\"parallel\""));
    assert!(harpoon_bench::system::deprecated_algorithm_name(
        &std::fs::read_to_string(chain("chain-ft", "feedthrough")).unwrap()
    )
    .is_none());
}

#[test]
fn discard_with_terminate_ends_the_run_early() {
    let out = run_system(
        &system("term", "record = [\"a.x\"]"),
        None,
        &[("a".into(), "discard_at".into(), toml::Value::Float(0.45))],
        false,
    )
    .unwrap();
    assert_eq!(out.report.steps, 4);
    assert!((out.report.end_time - 0.4).abs() < 1e-12);
    assert!(out
        .report
        .ended_early
        .as_deref()
        .unwrap()
        .contains("a returned fmi2Discard"));
    assert!((last(&out, "a.x") - 0.4).abs() < 1e-12);
}

#[test]
fn rollback_retries_discarded_steps_in_halves() {
    let set = [(
        "a".to_string(),
        "max_step".to_string(),
        toml::Value::Float(0.03),
    )];
    let out = run_system(
        &system(
            "rollback",
            "rollback = true\nrecord = [\"a.x\", \"a.counter\"]",
        ),
        None,
        &set,
        false,
    )
    .unwrap();
    assert!(out.report.ended_early.is_none());
    assert_eq!(out.report.steps, 10);
    assert!(out.report.rollbacks >= 20, "{:?}", out.report);
    assert!((last(&out, "a.x") - 1.0).abs() < 1e-12);
    assert_eq!(last(&out, "a.counter"), 40.0); // each 0.1 step done as four 0.025 steps
    let no_rb = run_system(
        &system("no-rollback", "record = [\"a.x\"]"),
        None,
        &set,
        false,
    )
    .unwrap();
    assert_eq!(no_rb.report.steps, 0);
    assert!(no_rb.report.ended_early.unwrap().contains("no rollback"));
}

/// A run's `results.csv` replaces an old regular file (a new file: a hard link to the old one
/// keeps the old rows) and is written through a symbolic link (the link stays, its target gets
/// the rows). A read-only one is left to the file system's permissions (not removed).
#[cfg(unix)]
#[test]
fn results_replace_an_old_file_and_are_written_through_a_link() {
    let sys = system("replace", "record = [\"a.x\"]");
    let dir = common::scratch().join("replace-out");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let results = dir.join("results.csv");
    std::fs::write(&results, "old rows\n").unwrap();
    let kept = dir.join("old.csv");
    std::fs::hard_link(&results, &kept).unwrap();
    run_system(&sys, Some(&dir), &[], false).unwrap();
    let rows = std::fs::read_to_string(&results).unwrap();
    assert!(rows.starts_with("time,a.x\n"), "{rows}");
    assert_eq!(rows.lines().count(), 12);
    assert_eq!(std::fs::read_to_string(&kept).unwrap(), "old rows\n");

    let target = dir.join("target.csv");
    std::fs::write(&target, "old rows\n").unwrap();
    std::fs::remove_file(&results).unwrap();
    std::os::unix::fs::symlink(&target, &results).unwrap();
    run_system(&sys, Some(&dir), &[], false).unwrap();
    assert!(std::fs::symlink_metadata(&results)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read_to_string(&target).unwrap(), rows);

    std::fs::remove_file(&results).unwrap();
    std::fs::write(&results, "old rows\n").unwrap();
    let mut readonly = std::fs::metadata(&results).unwrap().permissions();
    readonly.set_readonly(true);
    std::fs::set_permissions(&results, readonly).unwrap();
    std::fs::hard_link(&results, dir.join("old2.csv")).unwrap();
    // As root the file is opened and rewritten in place; otherwise the run is refused. Either
    // way it is not replaced: the hard link sees what the path holds.
    let outcome = run_system(&sys, Some(&dir), &[], false);
    let now = std::fs::read_to_string(&results).unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("old2.csv")).unwrap(), now);
    match outcome {
        Ok(_) => assert_eq!(now, rows),
        Err(e) => {
            assert!(e.to_string().contains("results.csv"), "{e}");
            assert_eq!(now, "old rows\n");
        }
    }
}
