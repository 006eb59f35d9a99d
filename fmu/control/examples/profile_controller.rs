//! Replays the 180 deg flip's measurements (1 s at 200 Hz) through a fresh controller 100
//! times (or the number of times given as the argument); used with `valgrind --tool=callgrind`
//! or `perf record` to profile `Controller::step` (BENCHMARKS.md).
use harpoon_control::Controller;
use harpoon_dynamics::JointKind;

#[path = "../benches/support/record.rs"]
mod record;
use record::{meas, record};

fn main() {
    let (rs, cp) = record(JointKind::Revolute, 0.0, std::f64::consts::PI, 200);
    let rounds = match std::env::args().nth(1) {
        Some(n) => n.parse().expect("the argument is the number of replays"),
        None => 100,
    };
    let mut fired = 0;
    for _ in 0..rounds {
        let mut ctl = Controller::new(cp.clone()).expect("default controller");
        for (k, r) in rs.iter().enumerate() {
            fired += usize::from(ctl.step(&meas(*r, k, cp.h)).unwrap().fire);
        }
    }
    println!("{fired} fire samples");
}
