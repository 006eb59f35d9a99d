//! The checked-in `modelDescription/harpoon_plant.xml` (FMI 2.0) and
//! `modelDescription/fmi3/harpoon_plant.xml` (FMI 3.0) are what the variable table generates, and
//! they describe the same variables. Regenerate with
//! `HARPOON_BLESS=1 cargo test -p harpoon-plant --test model_description`.

use harpoon_plant::PlantFmu;

#[test]
fn model_description_matches_the_variable_table() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../modelDescription/harpoon_plant.xml");
    let xml = harpoon_fmi::fmi2::xml::model_description::<PlantFmu>();
    if let Err(message) = harpoon_fmi::xml::check_or_bless(&path, &xml) {
        panic!("{message}");
    }
}

#[test]
fn fmi3_model_description_matches_the_variable_table() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../modelDescription/fmi3/harpoon_plant.xml");
    let xml = harpoon_fmi::fmi3::xml::model_description::<PlantFmu>();
    if let Err(message) = harpoon_fmi::xml::check_or_bless(&path, &xml) {
        panic!("{message}");
    }
}

/// Same names, value references (unique across types, `time` included), types, causalities,
/// variabilities, start values, units, ranges and output dependencies in both standards.
#[test]
fn fmi2_and_fmi3_describe_the_same_variables() {
    let fmi2 = harpoon_fmi::fmi2::xml::model_description::<PlantFmu>();
    let fmi3 = harpoon_fmi::fmi3::xml::model_description::<PlantFmu>();
    if let Err(problems) = harpoon_fmi_testing::model_descriptions::compare(&fmi2, &fmi3) {
        panic!("{problems:#?}");
    }
    assert!(fmi3.contains("fmiVersion=\"3.0\""));
    assert!(fmi3.contains(&format!(
        "instantiationToken=\"{}\"",
        harpoon_fmi::fmi3::xml::instantiation_token::<PlantFmu>()
    )));
}

#[test]
fn variable_table_is_consistent() {
    let problems = harpoon_plant::INFO.check();
    assert!(problems.is_empty(), "{problems:#?}");
}
