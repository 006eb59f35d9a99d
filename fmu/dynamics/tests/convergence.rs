//! The LGVI against the continuous model (DOP853 at 1e-13): second-order convergence for every
//! joint kind, and the zero-angular-momentum turn.

use harpoon_dynamics::{ContinuousModel, JointKind, OracleState, Plant, PlantParams};
use nalgebra::Vector3;

const STEPS_H: [f64; 4] = [4e-3, 2e-3, 1e-3, 5e-4];
const ORACLE_TOL: f64 = 1e-13;

/// Max over `checkpoints` of `||R_b - R_b*|| + ||R_a - R_a*||` (Frobenius).
fn lgvi_error(
    params: &PlantParams,
    h: f64,
    cmd: impl Fn(f64) -> Vector3<f64> + Copy,
    reference: &[(f64, OracleState)],
    oracle: &ContinuousModel,
) -> f64 {
    let mut p = params.clone();
    p.h_max = h;
    let mut plant = Plant::new(p).unwrap();
    let mut worst = 0.0_f64;
    for (t, y) in reference {
        let dt = t - plant.time();
        plant.advance(dt, cmd).unwrap();
        let e = (plant.r_body().matrix() - oracle.r_body(y)).norm()
            + (plant.r_app().matrix() - oracle.r_app(y)).norm();
        worst = worst.max(e);
    }
    worst
}

fn oracle_checkpoints(
    params: &PlantParams,
    cmd: impl Fn(f64) -> Vector3<f64> + Copy,
    t_end: f64,
    n: usize,
) -> (ContinuousModel, Vec<(f64, OracleState)>) {
    let oracle = ContinuousModel::new(params).unwrap();
    let mut y = oracle.initial_state(params);
    let mut out = Vec::new();
    let mut t = 0.0;
    for k in 1..=n {
        // Checkpoints on the 4 ms grid, so every step size lands on them exactly.
        let t1 = t_end * k as f64 / n as f64;
        y = oracle.integrate(t, &y, t1, &cmd, ORACLE_TOL).unwrap();
        t = t1;
        out.push((t, y));
    }
    (oracle, out)
}

fn assert_second_order(
    label: &str,
    params: &PlantParams,
    cmd: impl Fn(f64) -> Vector3<f64> + Copy,
) {
    let (oracle, reference) = oracle_checkpoints(params, cmd, 0.5, 5);
    let errors: Vec<f64> = STEPS_H
        .iter()
        .map(|&h| lgvi_error(params, h, cmd, &reference, &oracle))
        .collect();
    let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    let errs: Vec<String> = errors.iter().map(|e| format!("{e:.3e}")).collect();
    println!("{label}: errors {errs:?} at h = 4, 2, 1, 0.5 ms; orders {orders:.3?}");
    for o in &orders {
        assert!(
            (o - 2.0).abs() <= 0.2,
            "{label}: order {o} outside 2 +- 0.2"
        );
    }
}

fn tumbling(joint: JointKind) -> PlantParams {
    let mut p = PlantParams::harpoon_v2();
    p.joint_type = joint;
    p.omega_b0 = [0.5, 2.0, -0.3];
    p.theta0 = 0.4;
    p.theta_dot0 = 5.0;
    p
}

#[test]
fn revolute_converges_with_order_two_under_a_sinusoidal_rate_command() {
    assert_second_order("revolute", &tumbling(JointKind::Revolute), |t| {
        Vector3::new(0.0, 20.0 * (10.0 * t).sin(), 0.0)
    });
}

#[test]
fn spherical_converges_with_order_two() {
    assert_second_order("spherical", &tumbling(JointKind::Spherical), |t| {
        Vector3::new(
            3.0 * (7.0 * t).sin(),
            20.0 * (10.0 * t).sin(),
            -2.0 * (5.0 * t).cos(),
        )
    });
}

#[test]
fn locked_converges_with_order_two() {
    assert_second_order("locked", &tumbling(JointKind::Locked), |_| Vector3::zeros());
}

/// One full joint turn from rest over 0.5 s: `theta_dot_cmd = 2 pi/T (1 - cos(2 pi t/T))`.
fn full_turn(t: f64) -> Vector3<f64> {
    let period = 0.5;
    let w = if t < period {
        2.0 * std::f64::consts::PI / period
            * (1.0 - (2.0 * std::f64::consts::PI * t / period).cos())
    } else {
        0.0
    };
    Vector3::new(0.0, w, 0.0)
}

#[test]
fn zero_angular_momentum_turn_pitches_the_body_as_the_oracle_predicts() {
    let params = PlantParams::harpoon_v2();
    let t_end = 0.7; // the servo lags; by 0.7 s the joint has come to rest
    let oracle = ContinuousModel::new(&params).unwrap();
    let y0 = oracle.initial_state(&params);
    let mut y = y0;
    let mut t = 0.0;
    for k in 1..=7 {
        // Integrate across the command's kink at 0.5 s as separate segments.
        let t1 = 0.1 * k as f64;
        y = oracle.integrate(t, &y, t1, &full_turn, ORACLE_TOL).unwrap();
        t = t1;
    }
    let r = oracle.r_body(&y);
    let pitch_ref = r[(0, 2)].atan2(r[(2, 2)]);
    let joint_travel = oracle.theta(&y);
    let mut errors = Vec::new();
    for h in [2e-3, 1e-3, 5e-4] {
        let mut p = params.clone();
        p.h_max = h;
        let mut plant = Plant::new(p).unwrap();
        let mut max_l = 0.0_f64;
        while plant.time() < t_end - 1e-12 {
            plant
                .advance(0.1_f64.min(t_end - plant.time()), full_turn)
                .unwrap();
            max_l = max_l.max(plant.angular_momentum().norm());
        }
        let err = (plant.r_body().pitch_planar() - pitch_ref).abs();
        println!(
            "ZAM turn at h = {h}: body pitch {:.6} rad (oracle {pitch_ref:.6}, joint travel \
             {joint_travel:.4} rad), error {err:.2e}, max |L| {max_l:.1e}",
            plant.r_body().pitch_planar()
        );
        assert!(max_l <= 1e-15, "momentum left zero: {max_l:e}");
        errors.push(err);
        if h == 1e-3 {
            assert!(err <= 1e-4, "pitch error {err:e} rad at h = 1 ms");
        }
    }
    assert!((pitch_ref + 1.55).abs() < 0.05, "oracle pitch {pitch_ref}");
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((order - 2.0).abs() <= 0.2, "ZAM pitch error order {order}");
    }
}
