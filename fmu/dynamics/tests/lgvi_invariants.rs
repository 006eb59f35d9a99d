//! Long-run invariants of the LGVI (1e6 steps at h = 1 ms): orthogonality, total angular
//! momentum, and the bounded energy error of the free joint compared with RK4.

use harpoon_dynamics::{ContinuousModel, JointKind, Plant, PlantParams};
use nalgebra::Vector3;

const STEPS: usize = 1_000_000;
const H: f64 = 1e-3;

/// A changing joint-rate command: two incommensurate tones, bounded joint excursion.
fn changing_command(t: f64) -> Vector3<f64> {
    Vector3::new(
        4.0 * (1.3 * t).sin(),
        30.0 * (2.0 * std::f64::consts::PI * 0.7 * t).sin() + 8.0 * (5.1 * t).cos(),
        -3.0 * (0.9 * t).cos(),
    )
}

fn run_with_servo(joint: JointKind, omega_b0: [f64; 3]) -> (Plant, f64, f64, f64) {
    let mut p = PlantParams::harpoon_v2();
    p.joint_type = joint;
    p.omega_b0 = omega_b0;
    p.h_max = H;
    let mut plant = Plant::new(p).unwrap();
    let l0 = plant.initial_angular_momentum();
    let (mut max_dl, mut max_orth_b, mut max_orth_a) = (0.0_f64, 0.0_f64, 0.0_f64);
    for k in 0..STEPS {
        plant.advance(H, changing_command).unwrap();
        if k % 100 == 0 || k == STEPS - 1 {
            max_dl = max_dl.max((plant.angular_momentum() - l0).norm());
            max_orth_b = max_orth_b.max(plant.r_body().orthogonality_error());
            max_orth_a = max_orth_a.max(plant.r_app().orthogonality_error());
        }
    }
    (plant, max_dl, max_orth_b, max_orth_a)
}

/// From a zero-momentum release the revolute joint's body-frame momentum is rotated, never
/// summed (`P[k+1] = F_b^T P[k]`), so it stays exactly zero; the tumbling test below is the one
/// that measures its round-off. This run is about orthogonality under a changing command.
#[test]
fn revolute_zero_momentum_release_keeps_momentum_and_orthogonality_over_1e6_steps() {
    let (plant, dl, ob, oa) = run_with_servo(JointKind::Revolute, [0.0; 3]);
    let travel = plant.theta();
    println!(
        "revolute, zero-momentum release, servo on a changing command, 1e6 steps of 1 ms: \
         max |L - L0| = {dl:.2e} N m s, max ||R^T R - I|| body {ob:.2e}, appendage {oa:.2e} \
         (joint ended at {travel:.2} rad)"
    );
    assert!(dl <= 1e-15, "momentum drift {dl:e} N m s");
    assert!(ob <= 1e-12 && oa <= 1e-12, "orthogonality {ob:e} / {oa:e}");
}

#[test]
fn spherical_zero_momentum_release_keeps_momentum_and_orthogonality_over_1e6_steps() {
    let (_, dl, ob, oa) = run_with_servo(JointKind::Spherical, [0.0; 3]);
    println!(
        "spherical, zero-momentum release, servo on a changing command, 1e6 steps of 1 ms: \
         max |L - L0| = {dl:.2e} N m s, max ||R^T R - I|| body {ob:.2e}, appendage {oa:.2e}"
    );
    assert!(dl <= 1e-15, "momentum drift {dl:e} N m s");
    assert!(ob <= 1e-12 && oa <= 1e-12, "orthogonality {ob:e} / {oa:e}");
}

#[test]
fn spherical_tumbling_release_keeps_relative_momentum_over_1e6_steps() {
    let (plant, dl, ob, oa) = run_with_servo(JointKind::Spherical, [1.5, 2.0, -1.0]);
    let l0 = plant.initial_angular_momentum().norm();
    println!(
        "spherical, tumbling release (|L0| = {l0:.3e} N m s), servo on, 1e6 steps of 1 ms: \
         relative momentum drift {:.2e}, max ||R^T R - I|| body {ob:.2e}, appendage {oa:.2e}",
        dl / l0
    );
    assert!(dl / l0 <= 1e-12, "relative momentum drift {:e}", dl / l0);
    assert!(ob <= 1e-12 && oa <= 1e-12, "orthogonality {ob:e} / {oa:e}");
}

#[test]
fn revolute_tumbling_release_keeps_relative_momentum_over_1e6_steps() {
    let (plant, dl, ob, oa) = run_with_servo(JointKind::Revolute, [1.5, 2.0, -1.0]);
    let l0 = plant.initial_angular_momentum().norm();
    println!(
        "revolute, tumbling release (|L0| = {l0:.3e} N m s), servo on, 1e6 steps of 1 ms: \
         relative momentum drift {:.2e}, max ||R^T R - I|| body {ob:.2e}, appendage {oa:.2e}",
        dl / l0
    );
    assert!(dl / l0 <= 1e-12, "relative momentum drift {:e}", dl / l0);
    assert!(ob <= 1e-12 && oa <= 1e-12, "orthogonality {ob:e} / {oa:e}");
}

/// Max |E - E0| over the first and the last tenth of a run.
fn tenths(errors: &[f64]) -> (f64, f64) {
    let n = errors.len() / 10;
    let first = errors[..n].iter().cloned().fold(0.0, f64::max);
    let last = errors[errors.len() - n..]
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    (first, last)
}

#[test]
fn free_joint_energy_error_is_bounded_for_the_lgvi_and_drifts_for_rk4() {
    let mut p = PlantParams::harpoon_v2();
    p.servo_kv = 0.0; // servo off: a free joint
    p.omega_b0 = [2.0, 3.0, -1.5];
    p.theta_dot0 = 8.0;
    p.h_max = H;
    let mut plant = Plant::new(p.clone()).unwrap();
    let e0 = plant.energy();
    let oracle = ContinuousModel::new(&p).unwrap();
    let mut y = oracle.initial_state(&p);
    let e0_rk = oracle.energy(&y);
    let zero = |_t: f64| Vector3::zeros();
    let mut lgvi = Vec::with_capacity(STEPS / 100);
    let mut rk4 = Vec::with_capacity(STEPS / 100);
    for k in 0..STEPS {
        plant.do_step(H).unwrap();
        y = oracle.rk4_step(k as f64 * H, &y, H, &zero);
        if k % 100 == 0 {
            lgvi.push((plant.energy() - e0).abs() / e0);
            rk4.push((oracle.energy(&y) - e0_rk).abs() / e0_rk);
        }
    }
    let (lf, ll) = tenths(&lgvi);
    let (rf, rl) = tenths(&rk4);
    println!(
        "free joint, 1e6 steps of 1 ms, relative energy error: LGVI first tenth {lf:.3e}, last \
         tenth {ll:.3e}; RK4 first tenth {rf:.3e}, last tenth {rl:.3e}"
    );
    assert!(
        ll <= 2.0 * lf,
        "LGVI energy error has a trend: {lf:e} -> {ll:e}"
    );
    assert!(rl > 2.0 * rf, "RK4 was expected to drift: {rf:e} -> {rl:e}");
}
