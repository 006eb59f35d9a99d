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
