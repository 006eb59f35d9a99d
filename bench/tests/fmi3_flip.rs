//! The bench's FMI 3.0 flip equals its FMI 2.0 flip bit for bit: `systems/flip180.toml` run with
//! the FMI 3.0 FMUs (`scripts/build-fmus` writes them to `target/fmu/fmi3/`) and with the FMI 2.0
//! ones, the same results CSV byte for byte and the same summary but for its timing. Skips (fails
//! under `HARPOON_REQUIRE_ALL=1`) when either set of FMUs is missing. One test in this binary: it
//! sets `HARPOON_FMU_DIR`, which the system file reads.

mod common;

use std::path::{Path, PathBuf};

/// Where the FMI 3.0 FMUs are: `$HARPOON_FMU3_DIR`, else `fmi3/` beside the FMI 2.0 ones, else
/// `target/fmu/fmi3`.
fn fmi3_dir(fmi2_dir: &Path) -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Ok(d) = std::env::var("HARPOON_FMU3_DIR") {
        candidates.push(PathBuf::from(d));
    }
    candidates.push(fmi2_dir.join("fmi3"));
    candidates.push(root.join("target/fmu/fmi3"));
    candidates.into_iter().find(|d| {
        d.join("harpoon_plant.fmu").is_file() && d.join("harpoon_controller.fmu").is_file()
    })
}

/// Runs the flip with the FMUs of `dir`; (results.csv, summary.json without timing).
fn flip(dir: &Path, out: &Path) -> (Vec<u8>, serde_json::Value) {
    std::env::set_var("HARPOON_FMU_DIR", dir);
    let system = Path::new(env!("CARGO_MANIFEST_DIR")).join("../systems/flip180.toml");
    harpoon_bench::run::run_system(&system, Some(out), &[], false).unwrap();
    let mut summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let map = summary.as_object_mut().unwrap();
    for timing in ["wall_s", "steps_per_s", "real_time_factor"] {
        map.remove(timing);
    }
    (std::fs::read(out.join("results.csv")).unwrap(), summary)
}

#[test]
fn the_fmi3_flip_equals_the_fmi2_flip_bit_for_bit() {
    let Some(dir2) = common::harpoon_fmu_dir() else {
        return common::skip("no FMI 2.0 FMUs: run scripts/build-fmus");
    };
    let Some(dir3) = fmi3_dir(&dir2) else {
        return common::skip(
            "no FMI 3.0 FMUs (target/fmu/fmi3/harpoon_plant.fmu, harpoon_controller.fmu): run \
             scripts/build-fmus, or set HARPOON_FMU3_DIR",
        );
    };
    let scratch = common::scratch();
    let (csv2, summary2) = flip(&dir2, &scratch.join("flip2"));
    let (csv3, summary3) = flip(&dir3, &scratch.join("flip3"));
    assert!(summary2["fired"].as_bool().unwrap(), "{summary2}");
    assert_eq!(summary3, summary2);
    assert!(csv2.len() > 10_000);
    let first_difference = csv2.iter().zip(&csv3).position(|(a, b)| a != b);
    assert_eq!(first_difference, None, "results.csv differ");
    assert_eq!(csv3.len(), csv2.len());
}
