//! Test support of the plant FMU's tests: value references by name and a fresh instance.
#![allow(dead_code)]

use harpoon_fmi_testing::fmi2::Slave;
use harpoon_plant::fmi2_exports::FUNCTIONS;
use harpoon_plant::PlantFmu;

/// The value reference of the variable `name`.
pub fn vr(name: &str) -> u32 {
    harpoon_plant::INFO
        .variable_by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

/// The plant FMU's GUID.
pub fn guid() -> &'static str {
    harpoon_fmi::fmi2::xml::guid::<PlantFmu>()
}

/// A new plant instance through the exported functions.
pub fn slave() -> Slave {
    Slave::instantiate(FUNCTIONS, "plant", guid(), false).expect("instantiate")
}
