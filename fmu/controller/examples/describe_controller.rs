//! Writes the FMU's generated files into a directory (used by `scripts/build-fmus`):
//! `modelDescription.xml` and `documentation/index.html`.
//!
//! `cargo run -p harpoon-controller --example describe_controller -- OUT_DIR`

fn main() -> std::io::Result<()> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    std::fs::create_dir_all(out.join("documentation"))?;
    std::fs::write(
        out.join("modelDescription.xml"),
        harpoon_fmi2::xml::model_description::<harpoon_controller::ControllerFmu>(),
    )?;
    std::fs::write(
        out.join("documentation/index.html"),
        harpoon_fmi2::xml::documentation::<harpoon_controller::ControllerFmu>(),
    )?;
    Ok(())
}
