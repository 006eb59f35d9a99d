//! The two Moser-Veselov solvers against each other and against the existence condition (eq. 4),
//! and the locked joint as a free rigid body.

use harpoon_dynamics::{JointKind, MoserVeselov, MvError, MvSolver, Plant, PlantParams, So3};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_rotation(rng: &mut ChaCha8Rng) -> So3 {
    So3::from_quaternion([
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    ])
    .unwrap_or_default()
}

/// A random physical inertia (strict triangle inequality) in a random frame, scale ~1e-5.
fn random_inertia(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    loop {
        let m: [f64; 3] = [
            rng.gen_range(0.05..1.0),
            rng.gen_range(0.05..1.0),
            rng.gen_range(0.05..1.0),
        ];
        let [a, b, c] = m;
        let slack = (a + b - c).min(b + c - a).min(a + c - b);
        if slack > 0.02 * (a + b + c) {
            let r = *random_rotation(rng).matrix();
            return 1e-5 * r * Matrix3::from_diagonal(&Vector3::from(m)) * r.transpose();
        }
    }
}

#[test]
fn solvers_agree_on_10000_random_problems_inside_eq4_and_both_refuse_outside() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let (mut inside, mut outside, mut worst, mut worst_residual) = (0, 0, 0.0_f64, 0.0_f64);
    while inside < 10_000 || outside < 2_000 {
        let j = random_inertia(&mut rng);
        let mv = MoserVeselov::new(j).unwrap();
        let jd_max = mv.j_d().symmetric_eigenvalues().max();
        let h = 10f64.powf(rng.gen_range(-4.0..-1.5));
        let dir = Vector3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        )
        .normalize();
        // h |Pi| up to 3 lambda_max(J_d): covers small steps, large rotations per step and the
        // region beyond eq. 4.
        let pi = dir * rng.gen_range(0.0..3.0) * jd_max / h;
        let margin = mv.existence_margin(h, &pi) / (4.0 * jd_max * jd_max);
        if margin > 1e-3 && inside < 10_000 {
            inside += 1;
            let f_n = mv.solve(h, &pi, MvSolver::NewtonRodrigues).unwrap();
            let f_s = mv.solve(h, &pi, MvSolver::HamiltonianSchur).unwrap();
            let d = (f_n.matrix() - f_s.matrix()).abs().max();
            worst = worst.max(d);
            for f in [f_n, f_s] {
                assert!(f.orthogonality_error() < 1e-13);
                let res =
                    (mv.apply(&f) - h * pi).norm() / (jd_max * (1.0 + (h * pi).norm() / jd_max));
                worst_residual = worst_residual.max(res);
            }
            assert!(
                d <= 1e-12,
                "solvers disagree by {d:e} (J = {j}, h = {h}, Pi = {pi:?}, margin {margin:e})"
            );
        } else if margin < -1e-3 && outside < 2_000 {
            outside += 1;
            for solver in [MvSolver::NewtonRodrigues, MvSolver::HamiltonianSchur] {
                match mv.solve(h, &pi, solver) {
                    Err(MvError::NoSolution { min_eigenvalue, .. }) => {
                        assert!(min_eigenvalue < 0.0)
                    }
                    other => panic!("{solver:?} outside eq. 4 returned {other:?}"),
                }
            }
        }
    }
    println!(
        "10000 problems inside eq. 4: max |F_newton - F_schur| = {worst:.2e}, max relative \
         residual {worst_residual:.2e}; 2000 outside: both refused"
    );
    assert!(worst_residual < 1e-13);
}

fn locked_params() -> PlantParams {
    let mut p = PlantParams::harpoon_v2();
    p.joint_type = JointKind::Locked;
    p.theta0 = 1.1;
    p.omega_b0 = [3.0, -1.5, 6.0];
    p.h_max = 1e-3;
    p
}

/// The locked joint is a free rigid body with the locked inertia: the Moser-Veselov iteration
/// `Pi[k+1] = F^T Pi[k]`, `R[k+1] = R[k] F`, solved by both solvers at every step.
#[test]
fn locked_joint_is_a_free_rigid_body_over_1e6_steps() {
    let p = locked_params();
    let mut plant = Plant::new(p.clone()).unwrap();
    let j = plant.geometry().locked_inertia(p.theta0);
    let mv = MoserVeselov::new(j).unwrap();
    let jinv = j.try_inverse().unwrap();
    let h = p.h_max;
    let mut pi = j * Vector3::from(p.omega_b0);
    let mut r = *plant.r_body();
    let (pi0, e0) = (pi.norm(), 0.5 * pi.dot(&(jinv * pi)));
    let (mut max_solver_diff, mut max_plant_diff) = (0.0_f64, 0.0_f64);
    let (mut max_dpi, mut max_de) = (0.0_f64, 0.0_f64);
    let mut guess = None;
    for k in 0..1_000_000 {
        let f_n = mv.solve_newton(h, &pi, guess.as_ref()).unwrap();
        let f_s = mv.solve_schur(h, &pi).unwrap();
        max_solver_diff = max_solver_diff.max((f_n.matrix() - f_s.matrix()).abs().max());
        guess = Some(f_n.log());
        pi = f_n.transpose() * pi;
        r = r * f_n;
        plant.do_step(h).unwrap();
        if k < 10_000 {
            // Same map, different rounding: the two trajectories separate by round-off that
            // grows with time, so the per-step identity is checked over the first 1e4 steps.
            max_plant_diff = max_plant_diff.max((plant.r_body().matrix() - r.matrix()).abs().max());
        }
        max_dpi = max_dpi.max((pi.norm() - pi0).abs() / pi0);
        max_de = max_de.max((0.5 * pi.dot(&(jinv * pi)) - e0).abs() / e0);
    }
    println!(
        "locked, 1e6 steps: max |F_newton - F_schur| {max_solver_diff:.2e} (every step), \
         plant vs rigid body {max_plant_diff:.2e} (first 1e4 steps), {:.2e} (after 1e6), relative |Pi| drift {max_dpi:.2e}, \
         relative energy drift {max_de:.2e}, plant energy drift {:.2e}",
        (plant.r_body().matrix() - r.matrix()).abs().max(),
        (plant.energy() - e0).abs() / e0
    );
    assert!(max_solver_diff <= 1e-12);
    assert!(
        max_plant_diff <= 1e-9,
        "plant and rigid body differ by {max_plant_diff:e}"
    );
    // Round-off only: a random walk of ~eps per step gives ~2e-13 after 1e6 steps, while the
    // O(h^2) energy error of a non-conserving scheme would be ~1e-6 here.
    assert!(max_dpi <= 1e-12);
    assert!(max_de <= 1e-12);
}

/// The plant's locked joint gives the same trajectory with either solver.
#[test]
fn locked_plant_is_the_same_with_both_solvers() {
    let mut a = Plant::new(locked_params()).unwrap();
    let mut b = Plant::new(PlantParams {
        mv_solver: MvSolver::HamiltonianSchur,
        ..locked_params()
    })
    .unwrap();
    for _ in 0..10_000 {
        a.do_step(1e-3).unwrap();
        b.do_step(1e-3).unwrap();
    }
    let d = (a.r_body().matrix() - b.r_body().matrix()).abs().max();
    println!("locked plant, Newton vs Schur after 1e4 steps: {d:.2e}");
    assert!(d < 1e-10);
}
