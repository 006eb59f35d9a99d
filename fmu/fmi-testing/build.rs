//! Compiles the bench importer's C trampoline for the variadic FMI 2.0 logger callback (the same
//! source file, `bench/src/fmi2/logger.c`), so the tests log through a real C variadic function.
fn main() {
    let trampoline = "../../bench/src/fmi2/logger.c";
    println!("cargo:rerun-if-changed={trampoline}");
    cc::Build::new()
        .file(trampoline)
        .warnings(true)
        .compile("harpoon_fmi_testing_logger");
}
