//! Throughput measurements for BENCHMARKS.md (ignored by default; run in release with
//! `cargo test --release -p harpoon-bench --test throughput -- --ignored --nocapture`).
//! Prints master overhead per step on the trivial C FMU and steps/s of the flip system;
//! `flip_in_loop_json` prints the flip's in-loop times as JSON lines for `scripts/bench-peers`.

mod common;

use std::time::Instant;

use harpoon_bench::fmi2::ImportedFmu;
use harpoon_bench::master::{Algorithm, CoSimMaster, Experiment};
use harpoon_bench::run::run_system;
use harpoon_bench::unit::{FmuUnit, SimulationUnit};

#[test]
#[ignore]
fn trivial_fmu_master_overhead() {
    let fmu = ImportedFmu::open(common::test_fmu()).unwrap();
    let n = 1_000_000u64;
    // Raw loop: the FMU's own cost per fmi2DoStep.
    let mut inst = fmu.instantiate("raw", false).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let t0 = Instant::now();
    for k in 0..n {
        inst.do_step(k as f64 * 1e-3, 1e-3, true).unwrap();
    }
    let raw = t0.elapsed().as_secs_f64() / n as f64;
    // Through the master, no observers.
    let unit: Box<dyn SimulationUnit> = Box::new(FmuUnit::new(&fmu, "a", false).unwrap());
    let exp = Experiment {
        start_time: 0.0,
        stop_time: n as f64 * 1e-3,
        step_size: 1e-3,
        algorithm: Algorithm::Feedthrough,
        order: vec![0],
        rollback: false,
    };
    let mut m = CoSimMaster::new(vec![unit], &[], exp).unwrap();
    m.setup().unwrap();
    m.initialize().unwrap();
    let t0 = Instant::now();
    let report = m.run(&mut [], &mut []).unwrap();
    let master = t0.elapsed().as_secs_f64() / report.steps as f64;
    println!(
        "trivial FMU: raw fmi2DoStep {:.1} ns/step, through the master {:.1} ns/step, overhead {:.1} ns/step ({:.2e} steps/s)",
        raw * 1e9,
        master * 1e9,
        (master - raw) * 1e9,
        1.0 / master
    );
}

#[test]
#[ignore]
fn flip_system_steps_per_second() {
    let Some(dir) = common::harpoon_fmu_dir() else {
        println!("SKIPPED: project FMUs not built");
        return;
    };
    std::env::set_var("HARPOON_FMU_DIR", &dir);
    let system = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/flip180.toml");
    let mut best = f64::INFINITY;
    let mut steps = 0;
    for _ in 0..5 {
        let t0 = Instant::now();
        let out = run_system(&system, None, &[], false).unwrap();
        best = best.min(t0.elapsed().as_secs_f64().min(out.wall_s));
        steps = out.report.steps;
    }
    // The master alone (no observers): what the FMUs themselves cost.
    let mut bare = f64::INFINITY;
    for _ in 0..5 {
        let file = harpoon_bench::system::SystemFile::read(&system).unwrap();
        let mut loaded = harpoon_bench::system::LoadedSystem::load(&system, file, &[]).unwrap();
        let t0 = Instant::now();
        loaded.master.run(&mut [], &mut []).unwrap();
        bare = bare.min(t0.elapsed().as_secs_f64());
    }
    println!(
        "flip180 without observers: {:.2} ms = {:.0} steps/s = {:.0}x real time",
        bare * 1e3,
        steps as f64 / bare,
        1.0 / bare
    );
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let py = root.join(".venv/bin/python");
    if py.is_file() {
        let out = std::process::Command::new(&py)
            .arg(root.join("bench/scripts/fmpy_throughput.py"))
            .arg(dir.join("harpoon_plant.fmu"))
            .arg(dir.join("harpoon_controller.fmu"))
            .arg(common::test_fmu())
            .output()
            .unwrap();
        println!(
            "FMPy FMU2Slave loops: {}",
            String::from_utf8_lossy(&out.stdout).trim()
        );
    } else {
        println!("FMPy comparison skipped: no .venv (scripts/venv)");
    }
    println!(
        "flip180 (plant h_max 1 ms + controller, 5 ms step, 1 s): {steps} steps in {:.2} ms = {:.0} steps/s = {:.0}x real time",
        best * 1e3,
        steps as f64 / best,
        1.0 / best
    );
}

/// The flip system's in-loop seconds (`SystemOutcome::wall_s`: the master's stepping loop with
/// its observers) as one JSON line per round, for `scripts/bench-peers`: `in_loop_s` with the
/// recorder streaming `results.csv` (what `harpoon-bench run --out` does, figures off),
/// `in_memory_s` with the recorder and the flip summary but no file, `bare_s` the master
/// without observers. `HARPOON_PEERS_ROUNDS` rounds (default 5).
#[test]
#[ignore]
fn flip_in_loop_json() {
    let Some(dir) = common::harpoon_fmu_dir() else {
        println!("SKIPPED: project FMUs not built");
        return;
    };
    std::env::set_var("HARPOON_FMU_DIR", &dir);
    let system = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/flip180.toml");
    let rounds: usize = std::env::var("HARPOON_PEERS_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(5);
    let out = tempfile::tempdir().unwrap();
    for _ in 0..rounds {
        let streamed = run_system(&system, Some(out.path()), &[], false).unwrap();
        let in_memory = run_system(&system, None, &[], false).unwrap();
        let file = harpoon_bench::system::SystemFile::read(&system).unwrap();
        let mut loaded = harpoon_bench::system::LoadedSystem::load(&system, file, &[]).unwrap();
        let t0 = Instant::now();
        loaded.master.run(&mut [], &mut []).unwrap();
        let bare = t0.elapsed().as_secs_f64();
        println!(
            "{{\"in_loop_s\": {:e}, \"in_memory_s\": {:e}, \"bare_s\": {bare:e}, \"steps\": {}}}",
            streamed.wall_s, in_memory.wall_s, streamed.report.steps
        );
    }
}
