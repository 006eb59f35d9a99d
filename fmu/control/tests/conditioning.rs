//! The mass matrices' factorisations cannot fail for validated parameters
//! (`harpoon_dynamics::MASS_CONDITION_MAX`): checked at the edge of what validation accepts, in the
//! three ways a parameter set gets there (a point-like appendage, a long joint arm, a flat
//! body), with a skewed axis, at many joint angles and relative attitudes.

use harpoon_control::{Controller, ControllerParams, JointModel};
use harpoon_dynamics::{Geometry, JointKind, Plant, PlantParams, So3, MASS_CONDITION_MAX};
use nalgebra::{Vector3, Vector6};

/// Parameter sets with `mass_condition_bound` just below the limit: `set(p, s)` applied to the
/// default set, `s` found by bisection on the (monotonic) bound.
fn at_the_limit() -> Vec<(&'static str, PlantParams)> {
    let target = 0.99 * MASS_CONDITION_MAX;
    let build = |set: &dyn Fn(&mut PlantParams, f64), s: f64| {
        let mut p = PlantParams::harpoon_v2();
        p.axis = [0.3, -0.8, 0.5];
        set(&mut p, s);
        p
    };
    let solve = |set: &dyn Fn(&mut PlantParams, f64), mut lo: f64, mut hi: f64| {
        let below = |s: f64| build(set, s).mass_condition_bound() < target;
        assert_ne!(below(lo), below(hi), "bracket");
        let lo_below = below(lo);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if below(mid) == lo_below {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        build(set, if lo_below { lo } else { hi })
    };
    let j_app = PlantParams::harpoon_v2().j_app;
    let y = PlantParams::harpoon_v2().j_body[1];
    vec![
        (
            "point-like appendage",
            solve(&|p, s| p.j_app = j_app.map(|j| j * s), 1e-6, 1.0),
        ),
        (
            "long arm",
            solve(
                &|p, s| {
                    p.d_body = [0.1 * s, 0.0, s];
                    p.d_app = [0.0, 0.0, s];
                },
                0.04,
                10.0,
            ),
        ),
        (
            "flat body",
            solve(
                &|p, s| {
                    p.j_body = [y * s, y, y];
                    p.j_app = [1e-5; 3];
                },
                1e-9,
                1.0,
            ),
        ),
    ]
}

#[test]
fn mass_matrices_factorise_at_the_edge_of_validation() {
    for (name, mut p) in at_the_limit() {
        let kappa = p.mass_condition_bound();
        assert!(
            (0.9 * MASS_CONDITION_MAX..=MASS_CONDITION_MAX).contains(&kappa),
            "{name}: {kappa:e}"
        );
        p.validate()
            .unwrap_or_else(|e| panic!("{name} ({kappa:e}): {e}"));
        let g = Geometry::new(&p).unwrap();
        let joint = JointModel::new(&p).unwrap();
        let mut checked = 0;
        for k in 0..400 {
            let theta = -40.0 + 0.2003 * k as f64;
            assert!(
                g.revolute_velocities(theta, &Vector3::new(1e-6, -2e-6, 3e-7), 1e-7)
                    .is_some(),
                "{name} theta {theta}"
            );
            assert!(g.revolute_joint_inertia_slope(theta).is_some(), "{name}");
            assert!(g.body_rate_per_joint_rate(theta).is_some(), "{name}");
            assert!(g.locked_inertia(theta).cholesky().is_some(), "{name}");
            let q = So3::from_euler_zyx(0.37 * k as f64, 0.011 * k as f64 - 2.0, 0.21 * k as f64);
            let m6 = g.mass_matrix(&q);
            assert!(m6.cholesky().is_some(), "{name} Q {q:?}");
            let blocks = joint.blocks(&q).unwrap();
            assert!(blocks.eff_inertia.try_inverse().is_some(), "{name}");
            checked += 1;
        }
        assert_eq!(checked, 400);
        // The plant and the controller build and report at every joint type.
        for kind in [JointKind::Locked, JointKind::Revolute, JointKind::Spherical] {
            p.joint_type = kind;
            p.omega_b0 = [0.5, 1.0, -0.5];
            let mut plant = Plant::new(p.clone()).unwrap_or_else(|e| panic!("{name}: {e}"));
            plant.set_command(Vector3::new(2.0, 40.0, -3.0));
            // The step may or may not converge for such a body; either way no panic, and the
            // rates exist.
            let _ = plant.do_step(0.005);
            let r = plant.rates();
            let v = Vector6::new(r.w_b.x, r.w_b.y, r.w_b.z, r.w_a.x, r.w_a.y, r.w_a.z);
            assert!(v.iter().all(|x| x.is_finite()), "{name} {kind:?}: {r:?}");
            let mut cp = ControllerParams {
                model: p.clone(),
                ..Default::default()
            };
            cp.rho_schedule = true;
            let mut ctl = Controller::new(cp).unwrap();
            for j in 0..20 {
                let r = So3::from_euler_zyx(0.0, 0.05 * j as f64, 0.0);
                let m = harpoon_control::Measurement::attitude(*r.matrix(), 0.005 * j as f64);
                ctl.step(&m)
                    .unwrap_or_else(|e| panic!("{name} {kind:?}: {e}"));
            }
        }
    }
}

#[test]
fn just_past_the_limit_is_refused() {
    for (name, p) in at_the_limit() {
        let mut q = p.clone();
        q.j_app = q.j_app.map(|j| j * 0.5);
        q.j_body = q.j_body.map(|j| j * 0.5);
        // Halving every moment raises the bound by 1.5 to 2: past the limit.
        let e = q.validate().unwrap_err();
        assert!(e.expected.contains("ill-conditioned"), "{name}: {e}");
    }
}
