//! us per controller step, governor search included (goal <= 20 us, issue 3).
//! Run: `cargo bench -p harpoon-control --bench controller`.
//!
//! - `flip_180_replay`: the 120 samples (0.6 s) of the closed-loop 180 deg flip replayed on a
//!   fresh controller (built outside the timing); divide by 120 for the mean step
//!   (`Throughput::Elements` reports it).
//! - `mid_flip_step`: one step at t = 0.1 s of the flip, where the governor bisects on alpha.
//! - `spherical_step`: one step at t = 0.1 s of the 3-D roll/pitch case (spherical joint).

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use harpoon_control::Controller;
use harpoon_dynamics::JointKind;

#[path = "support/record.rs"]
mod record;
use record::{meas, record};

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("controller");
    let (rs, cp) = record(JointKind::Revolute, 0.0, std::f64::consts::PI, 120);
    g.throughput(Throughput::Elements(rs.len() as u64));
    // The fresh controller is built outside the timed routine: `Controller::new` (the joint
    // model's Fourier coefficients) is a one-off cost, not part of the per-step goal.
    let fresh = Controller::new(cp.clone()).expect("controller");
    g.bench_function("flip_180_replay", |b| {
        b.iter_batched_ref(
            || fresh.clone(),
            |ctl| {
                for (k, r) in rs.iter().enumerate() {
                    black_box(ctl.step(&meas(*r, k, cp.h)).unwrap());
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.throughput(Throughput::Elements(1));
    for (name, joint, roll_d, pitch_d) in [
        (
            "mid_flip_step",
            JointKind::Revolute,
            0.0,
            std::f64::consts::PI,
        ),
        (
            "spherical_step",
            JointKind::Spherical,
            -20f64.to_radians(),
            60f64.to_radians(),
        ),
    ] {
        let (rs, cp) = record(joint, roll_d, pitch_d, 21);
        let mut ctl = Controller::new(cp.clone()).expect("controller");
        for (k, r) in rs[..20].iter().enumerate() {
            ctl.step(&meas(*r, k, cp.h)).unwrap();
        }
        let r = rs[20];
        g.bench_function(name, |b| {
            b.iter_batched(
                || ctl.clone(),
                |mut c| black_box(c.step(&meas(r, 20, cp.h)).unwrap()),
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(controller, benches);
criterion_main!(controller);
