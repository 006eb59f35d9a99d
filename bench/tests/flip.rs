//! End to end: `systems/flip180.toml` with the project's FMUs through the CLI, compared with the
//! library-level closed loop (`harpoon-controller`'s `library_flip` example, which the FMPy-driven
//! loop of tests/python/test_closed_loop.py matches to 1e-9). Skipped, with the reason printed,
//! when the FMUs have not been built (`scripts/build-fmus`).

mod common;

use std::path::Path;
use std::process::Command;

#[test]
fn flip180_runs_and_matches_the_library_closed_loop() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("no harpoon_plant.fmu/harpoon_controller.fmu in $HARPOON_FMU_DIR, $CARGO_TARGET_DIR/fmu or target/fmu; run scripts/build-fmus");
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = common::scratch().join("flip180");
    let output = Command::new(common::bench_bin())
        .args([
            "run",
            root.join("systems/flip180.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .env("HARPOON_FMU_DIR", &fmu_dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "fired",
        "t_fire",
        "theta_err_at_fire",
        "gear_hit",
        "gear_hit_angle",
        "t_hit",
        "max_abs_omega_cmd",
        "momentum_drift",
        "steps",
        "wall_s",
        "steps_per_s",
    ] {
        assert!(
            summary.get(key).is_some(),
            "summary.json lacks {key}: {summary}"
        );
    }
    assert_eq!(summary["fired"], true);
    assert_eq!(summary["steps"], 200);
    for png in ["attitude.png", "command.png", "error.png", "gear.png"] {
        assert!(out.join("figures").join(png).is_file(), "{png}");
    }
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "time");
    let col = header
        .iter()
        .position(|h| *h == "plant.pitch_planar")
        .unwrap();
    let pitch: Vec<f64> = lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();

    // The library closed loop, built by scripts/build-fmus next to the FMUs.
    let example = fmu_dir
        .parent()
        .unwrap()
        .join("release/examples/library_flip");
    if !example.is_file() {
        common::skip(&format!("the 1e-9 comparison: {} not built (cargo build --release -p harpoon-controller --examples)", example.display()));
        return;
    }
    let reference = Command::new(&example).arg("0.6").output().unwrap();
    assert!(reference.status.success());
    let r: serde_json::Value = serde_json::from_slice(&reference.stdout).unwrap();
    let close = |a: &serde_json::Value, b: &serde_json::Value, what: &str| {
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        assert!((a - b).abs() <= 1e-9, "{what}: bench {a} vs library {b}");
    };
    close(&summary["t_fire"], &r["t_fire"], "t_fire");
    close(
        &summary["theta_err_at_fire"],
        &r["err_fire"],
        "error at fire",
    );
    assert_eq!(summary["gear_hit"], r["gear_hit"]);
    close(
        &summary["gear_hit_angle"],
        &r["gear_hit_angle"],
        "gear hit angle",
    );
    let ref_pitch: Vec<f64> = r["pitch_planar"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(ref_pitch.len(), 120);
    let worst = ref_pitch
        .iter()
        .zip(&pitch[1..])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-9, "pitch trajectory differs by {worst}");
    println!(
        "flip180: fired at {} s, max pitch difference to the library loop {worst:e}",
        summary["t_fire"]
    );
}
