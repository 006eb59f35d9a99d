//! Writes the FMU's generated files into a directory (used by `scripts/build-fmus`): for FMI
//! 2.0 `modelDescription.xml` and `documentation/index.html`, for FMI 3.0 the same under
//! `fmi3/`.
//!
//! `cargo run -p harpoon-plant --example describe_plant -- OUT_DIR`

use harpoon_plant::PlantFmu;

fn main() -> std::io::Result<()> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    let fmi3 = out.join("fmi3");
    for dir in [&out, &fmi3] {
        std::fs::create_dir_all(dir.join("documentation"))?;
    }
    std::fs::write(
        out.join("modelDescription.xml"),
        harpoon_fmi::fmi2::xml::model_description::<PlantFmu>(),
    )?;
    std::fs::write(
        out.join("documentation/index.html"),
        harpoon_fmi::fmi2::xml::documentation::<PlantFmu>(),
    )?;
    std::fs::write(
        fmi3.join("modelDescription.xml"),
        harpoon_fmi::fmi3::xml::model_description::<PlantFmu>(),
    )?;
    std::fs::write(
        fmi3.join("documentation/index.html"),
        harpoon_fmi::fmi3::xml::documentation::<PlantFmu>(),
    )?;
    Ok(())
}
