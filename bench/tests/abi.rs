//! The one FMI 2.0 function list (`harpoon_fmi2_abi::fmi2_functions!`) against the built FMUs:
//! each declared function is a defined dynamic symbol of both FMUs' shared libraries (read with
//! `nm -D`, and looked up with dlsym), no other `fmi2*` symbol is exported, and the importer
//! resolves them all. Skipped, with the reason printed, when the FMUs have not been built
//! (`scripts/build-fmus`).

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use harpoon_bench::fmi2::ImportedFmu;
use harpoon_fmi2_abi::FUNCTION_NAMES;

/// The defined `fmi2*` function symbols of a shared library's dynamic symbol table, or `None`
/// when `nm` cannot be run.
fn exported_fmi2_functions(library: &Path) -> Option<BTreeSet<String>> {
    let output = Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(library)
        .output()
        .ok()?;
    assert!(
        output.status.success(),
        "nm -D {}: {}",
        library.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    Some(
        String::from_utf8_lossy(&output.stdout)
            .lines()
            .filter_map(|line| {
                // "<address> <type> <name>"; T: a function in the text section.
                let mut fields = line.split_whitespace();
                let (_, kind, name) = (fields.next()?, fields.next()?, fields.next()?);
                (kind == "T" && name.starts_with("fmi2")).then(|| name.to_string())
            })
            .collect(),
    )
}

#[test]
fn every_declared_function_is_exported_by_both_fmus_and_resolved_by_the_importer() {
    let Some(fmu_dir) = common::harpoon_fmu_dir() else {
        common::skip("no harpoon_plant.fmu/harpoon_controller.fmu in $HARPOON_FMU_DIR, $CARGO_TARGET_DIR/fmu or target/fmu; run scripts/build-fmus");
        return;
    };
    let declared: BTreeSet<String> = FUNCTION_NAMES.iter().map(|n| n.to_string()).collect();
    assert_eq!(declared.len(), 34, "FMI 2.0 Co-Simulation has 34 functions");
    for id in ["harpoon_plant", "harpoon_controller"] {
        // The importer resolves every declared function (a missing one fails `open`).
        let fmu = ImportedFmu::open(fmu_dir.join(format!("{id}.fmu")))
            .unwrap_or_else(|e| panic!("{id}: {e}"));
        let library = fmu
            .extracted_dir()
            .join(format!("binaries/linux64/{id}.so"));

        match exported_fmi2_functions(&library) {
            Some(exported) => assert_eq!(
                exported, declared,
                "{id}: the fmi2* functions in the dynamic symbol table differ from the list"
            ),
            None => common::skip("nm (binutils) is not installed: dynamic symbol table not read"),
        }

        // SAFETY: loading the FMU's library runs its (Rust, side-effect free) initialisers.
        let handle = unsafe { libloading::Library::new(&library) }.unwrap();
        for name in FUNCTION_NAMES {
            // SAFETY: the symbol is only read as an address, never called.
            let address = unsafe { handle.get::<*const std::ffi::c_void>(name.as_bytes()) }
                .unwrap_or_else(|e| panic!("{id}: dlsym({name}): {e}"));
            assert!(!address.is_null(), "{id}: {name} is NULL");
        }
    }
}
