//! The shipped FMUs' kernels (the plant's LGVI steps) are compiled for the baseline and for
//! x86-64-v3, and the processor picks (`harpoon_dynamics::instruction_set`): the flip system
//! must be the same bits either way. `systems/flip180.toml` and `roll20-pitch60.toml` (a
//! spherical joint) run by the CLI twice, once forced to the baseline
//! (`HARPOON_INSTRUCTION_SET=baseline`): the same results CSV byte for byte. Skips (fails under
//! `HARPOON_REQUIRE_ALL=1`) when the FMUs are missing or the processor has no x86-64-v3.

mod common;

use harpoon_dynamics::instruction_set::{InstructionSet, OVERRIDE_VARIABLE};
use std::path::Path;

/// `harpoon-bench run SYSTEM --out OUT --no-plots` with the FMUs of `fmu_dir`, the kernels forced
/// to the baseline or not; the results CSV.
fn results(system: &str, fmu_dir: &Path, out: &Path, baseline: bool) -> Vec<u8> {
    let system = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../systems")
        .join(system);
    common::run_ok(&system, out, fmu_dir, &[], |command| {
        command.env_remove(OVERRIDE_VARIABLE);
        if baseline {
            command.env(OVERRIDE_VARIABLE, "baseline");
        }
    });
    std::fs::read(out.join("results.csv")).unwrap()
}

#[test]
fn the_shipped_systems_fly_the_same_bits_on_every_instruction_set() {
    let Some(dir) = common::harpoon_fmu_dir() else {
        return common::skip("no FMUs: run scripts/build-fmus");
    };
    if !InstructionSet::X86_64V3.available() {
        return common::skip("this processor has no x86-64-v3: both runs would be the baseline's");
    }
    let scratch = common::scratch();
    for system in ["flip180.toml", "roll20-pitch60.toml"] {
        let wide = results(
            system,
            &dir,
            &scratch.join(format!("{system}-selected")),
            false,
        );
        let baseline = results(
            system,
            &dir,
            &scratch.join(format!("{system}-baseline")),
            true,
        );
        assert!(wide.len() > 10_000, "{system}");
        let first_difference = wide.iter().zip(&baseline).position(|(a, b)| a != b);
        assert_eq!(first_difference, None, "{system}: results.csv differ");
        assert_eq!(wide.len(), baseline.len(), "{system}");
    }
}
