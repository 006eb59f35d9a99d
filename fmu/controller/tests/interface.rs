//! Every name of the interface other code relies on (`harpoon_interface::controller`) is a variable
//! of the controller's table.

#[test]
fn every_interface_name_is_a_controller_variable() {
    let names: Vec<&str> = harpoon_controller::VARIABLES
        .iter()
        .map(|v| v.name)
        .collect();
    let missing: Vec<&&str> = harpoon_interface::controller::ALL
        .iter()
        .filter(|n| !names.contains(n))
        .collect();
    assert!(
        missing.is_empty(),
        "not in the controller's table: {missing:?}"
    );
}
