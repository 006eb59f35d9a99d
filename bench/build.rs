//! Compiles the C trampoline for the variadic FMI 2.0 logger callback.
fn main() {
    println!("cargo:rerun-if-changed=src/fmi2/logger.c");
    cc::Build::new()
        .file("src/fmi2/logger.c")
        .warnings(true)
        .compile("harpoon_bench_logger");
}
