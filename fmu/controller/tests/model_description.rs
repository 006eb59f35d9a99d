//! The checked-in `modelDescription/harpoon_controller.xml` is what the variable table generates.
//! Regenerate with `HARPOON_BLESS=1 cargo test -p harpoon-controller --test model_description`.

use harpoon_controller::ControllerFmu;

#[test]
fn model_description_matches_the_variable_table() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../modelDescription/harpoon_controller.xml");
    let xml = harpoon_fmi2::xml::model_description::<ControllerFmu>();
    if let Err(message) = harpoon_fmi2::xml::check_or_bless(&path, &xml) {
        panic!("{message}");
    }
}

#[test]
fn variable_table_is_consistent() {
    let problems = harpoon_controller::INFO.check();
    assert!(problems.is_empty(), "{problems:#?}");
}
