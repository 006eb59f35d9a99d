//! Prints the revolute plant's trajectory for comparing two builds of the LGVI step: after 1 s
//! (200 communication steps of 5 ms) of the benchmark's tumbling release (servo tracking
//! 40 rad/s) and of a sinusoidal command, `R_b` (row-major), `theta`, the energy and the world
//! angular momentum, with every digit (`{:e}` of an `f64` round-trips). Compare two outputs with
//! `max |a - b|` per line.
use harpoon_dynamics::{Plant, PlantParams};
use nalgebra::Vector3;

fn print(name: &str, plant: &Plant) {
    let r = plant.r_body().matrix();
    let row: Vec<String> = r.transpose().iter().map(|x| format!("{x:e}")).collect();
    let l = plant.angular_momentum();
    println!("{name} R_b {}", row.join(" "));
    println!("{name} theta {:e}", plant.theta());
    println!("{name} energy {:e}", plant.energy());
    println!("{name} L {:e} {:e} {:e}", l.x, l.y, l.z);
}

fn main() {
    let mut p = PlantParams::harpoon_v2();
    p.omega_b0 = [0.5, 2.0, -0.3];
    p.theta_dot0 = 5.0;
    let mut tumbling = Plant::new(p.clone()).unwrap();
    tumbling.set_command(Vector3::new(0.0, 40.0, 0.0));
    let mut sine = Plant::new(p).unwrap();
    let cmd = |t: f64| Vector3::new(3.0 * (7.0 * t).sin(), 40.0 * (10.0 * t).sin(), 0.0);
    print("tumbling_0s", &tumbling);
    for _ in 0..200 {
        tumbling.do_step(5e-3).unwrap();
        sine.advance(5e-3, cmd).unwrap();
    }
    print("tumbling_1s", &tumbling);
    print("sine_1s", &sine);
}
