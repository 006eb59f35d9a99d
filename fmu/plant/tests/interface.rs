//! Every name of the interface other code relies on (`harpoon_interface::plant`) is a variable
//! of the plant's table.

#[test]
fn every_interface_name_is_a_plant_variable() {
    let names: Vec<&str> = harpoon_plant::VARIABLES.iter().map(|v| v.name).collect();
    let missing: Vec<&&str> = harpoon_interface::plant::ALL
        .iter()
        .filter(|n| !names.contains(n))
        .collect();
    assert!(missing.is_empty(), "not in the plant's table: {missing:?}");
}

/// `PlantParams::named_mut` (what the emulator and the calibration fit set parameters by)
/// reaches, for each of `NAMED_REALS`, the same field as the table's parameter of that name,
/// and the table has no real parameter it leaves out.
#[test]
fn named_plant_parameters_are_the_tables() {
    use harpoon_dynamics::params::NAMED_REALS;
    use harpoon_fmi::{Accessor, Causality, Model};
    use harpoon_plant::PlantFmu;
    for v in harpoon_plant::VARIABLES {
        let (Causality::Parameter, Accessor::Real { get, set, .. }) = (v.causality, &v.accessor)
        else {
            continue;
        };
        assert!(
            NAMED_REALS.contains(&v.name),
            "{} is not in NAMED_REALS",
            v.name
        );
        let mut fmu = PlantFmu::new();
        set.expect("a settable parameter")(&mut fmu, 0.123_456);
        let mut params = PlantFmu::new().params;
        *params.named_mut(v.name).expect("named") = 0.123_456;
        assert_eq!(fmu.params, params, "{}", v.name);
        assert_eq!(get(&fmu), Some(0.123_456), "{}", v.name);
    }
    let mut params = PlantFmu::new().params;
    for name in NAMED_REALS {
        assert!(params.named_mut(name).is_some(), "{name}");
        assert!(
            harpoon_plant::VARIABLES.iter().any(|v| v.name == name),
            "{name} is not a plant variable"
        );
    }
    assert!(params.named_mut("J_body_xy").is_none());
    assert!(params.named_mut("p0_w").is_none());
}
