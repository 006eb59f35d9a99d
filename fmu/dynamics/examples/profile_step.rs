//! Runs 20,000 revolute steps; used with `valgrind --tool=callgrind` to profile the LGVI step.
use harpoon_dynamics::{Plant, PlantParams};
use nalgebra::Vector3;
fn main() {
    let mut p = PlantParams::harpoon_v2();
    p.omega_b0 = [0.5, 2.0, -0.3];
    p.theta_dot0 = 5.0;
    let mut plant = Plant::new(p).unwrap();
    plant.set_command(Vector3::new(0.0, 40.0, 0.0));
    for _ in 0..20_000 {
        plant.do_step(1e-3).unwrap();
    }
    println!("{}", plant.theta());
}
