//! Builds the robot's side of the link (`firmware/harpoon_link.c`, portable C99) into a static
//! library for the emulator's C robot side (`harpoon_hil::firmware`). Warnings are errors, as
//! in the strict compile of `tests/firmware.rs`.

fn main() {
    println!("cargo:rerun-if-changed=firmware/harpoon_link.c");
    println!("cargo:rerun-if-changed=firmware/harpoon_link.h");
    cc::Build::new()
        .file("firmware/harpoon_link.c")
        .std("c99")
        .warnings(true)
        .extra_warnings(true)
        .flag_if_supported("-pedantic")
        .warnings_into_errors(true)
        .compile("harpoon_link");
}
