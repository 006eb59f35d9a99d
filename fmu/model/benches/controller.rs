//! us per controller step, governor search included (goal <= 20 us, issue 3).
//! Run: `cargo bench -p harpoon-model --bench controller`.
//!
//! - `flip_180_replay`: the 120 samples (0.6 s) of the closed-loop 180 deg flip replayed on a
//!   fresh controller; divide by 120 for the mean step (`Throughput::Elements` reports it).
//! - `mid_flip_step`: one step at t = 0.1 s of the flip, where the governor bisects on alpha.
//! - `spherical_step`: one step at t = 0.1 s of the 3-D roll/pitch case (spherical joint).

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use harpoon_model::{Controller, ControllerParams, JointKind, Measurement, Plant, PlantParams};
use nalgebra::Matrix3;

/// The measurements of a closed-loop run and the controller after `k_stop` of them.
fn record(
    joint: JointKind,
    roll_d: f64,
    pitch_d: f64,
    n: usize,
) -> (Vec<Matrix3<f64>>, ControllerParams) {
    let mut pp = PlantParams::harpoon_v2();
    pp.joint_type = joint;
    let mut cp = ControllerParams {
        roll_d,
        pitch_d,
        ..ControllerParams::default()
    };
    cp.model.joint_type = joint;
    let mut plant = Plant::new(pp).expect("default plant");
    let mut ctl = Controller::new(cp.clone()).expect("default controller");
    let mut rs = Vec::with_capacity(n);
    for _ in 0..n {
        let r = *plant.r_body().matrix();
        rs.push(r);
        let out = ctl.step(&Measurement {
            r,
            omega: None,
            arm: true,
        });
        if out.fire {
            plant.fire();
        }
        plant.set_command(out.omega_cmd);
        plant.do_step(cp.h).expect("plant step");
    }
    (rs, cp)
}

fn meas(r: Matrix3<f64>) -> Measurement {
    Measurement {
        r,
        omega: None,
        arm: true,
    }
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("controller");
    let (rs, cp) = record(JointKind::Revolute, 0.0, std::f64::consts::PI, 120);
    g.throughput(Throughput::Elements(rs.len() as u64));
    g.bench_function("flip_180_replay", |b| {
        b.iter(|| {
            let mut ctl = Controller::new(cp.clone()).expect("controller");
            for r in &rs {
                black_box(ctl.step(&meas(*r)));
            }
        })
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
        let mut ctl = Controller::new(cp).expect("controller");
        for r in &rs[..20] {
            ctl.step(&meas(*r));
        }
        let r = rs[20];
        g.bench_function(name, |b| {
            b.iter_batched(
                || ctl.clone(),
                |mut c| black_box(c.step(&meas(r))),
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(controller, benches);
criterion_main!(controller);
