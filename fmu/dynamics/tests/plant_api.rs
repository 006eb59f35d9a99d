//! The plant's interface: sub-stepping, bad input, state save/restore, free fall and the gear.

use harpoon_dynamics::{JointKind, Momenta, Plant, PlantError, PlantParams, PlantState, So3};
use nalgebra::Vector3;

#[test]
fn a_communication_step_is_split_into_internal_steps_of_at_most_h_max() {
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    plant.do_step(5e-3).unwrap();
    assert_eq!(plant.steps(), 5);
    plant.do_step(2.5e-3).unwrap();
    assert_eq!(plant.steps(), 8);
    assert!((plant.time() - 7.5e-3).abs() < 1e-15);
    plant.do_step(0.0).unwrap();
    assert_eq!(plant.steps(), 8);
}

#[test]
fn bad_steps_and_commands_are_errors_not_crashes() {
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    for dt in [f64::NAN, -1e-3, f64::INFINITY] {
        assert!(
            matches!(plant.do_step(dt), Err(PlantError::BadInput(_))),
            "{dt}"
        );
    }
    plant.set_command(Vector3::new(0.0, f64::NAN, 0.0));
    let e = plant.do_step(1e-3).unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    assert_eq!(plant.time(), 0.0);
    let mut p = PlantParams::harpoon_v2();
    p.m_app = 0.0;
    match Plant::new(p) {
        Err(PlantError::Param(e)) => assert_eq!(e.field, "m_app"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn saved_state_restores_a_bit_identical_continuation_also_through_json() {
    for joint in [JointKind::Locked, JointKind::Revolute, JointKind::Spherical] {
        let mut p = PlantParams::harpoon_v2();
        p.joint_type = joint;
        p.omega_b0 = [0.3, 1.0, -0.2];
        let mut plant = Plant::new(p).unwrap();
        plant.set_command(Vector3::new(1.0, 30.0, -2.0));
        for _ in 0..20 {
            plant.do_step(5e-3).unwrap();
        }
        let saved = plant.state().clone();
        let json = serde_json::to_string(&saved).unwrap();
        for _ in 0..20 {
            plant.do_step(5e-3).unwrap();
        }
        let reference = plant.outputs();
        plant.set_state(saved).unwrap();
        for _ in 0..20 {
            plant.do_step(5e-3).unwrap();
        }
        assert_eq!(plant.outputs(), reference, "{joint:?}");
        plant
            .set_state(serde_json::from_str::<PlantState>(&json).unwrap())
            .unwrap();
        for _ in 0..20 {
            plant.do_step(5e-3).unwrap();
        }
        assert_eq!(plant.outputs(), reference, "{joint:?} via JSON");
    }
}

/// The revolute step carries the joint angle's sine and cosine in its state: after `n` steps
/// they are `n mod 16` angle additions old (taken from the angle at the end of every 16th
/// step), and within round-off of the angle's own. A restored state's pair is checked: one off
/// its angle, or older than 16 steps, is refused, and one missing a field names it. A state
/// saved before the pair carried its age (the array `[theta, cos, sin]`) loads, and continues
/// as the saved run to round-off.
#[test]
fn the_carried_joint_sine_and_cosine_are_refreshed_checked_and_old_states_load() {
    let mut p = PlantParams::harpoon_v2();
    p.omega_b0 = [0.3, 1.0, -0.2];
    let mut plant = Plant::new(p).unwrap();
    plant.set_command(Vector3::new(1.0, 30.0, -2.0));
    let trig = |plant: &Plant| {
        let json = serde_json::to_value(plant.state()).unwrap();
        json["guess"]["joint_trig"].clone()
    };
    for n in 1..=40u64 {
        plant.do_step(1e-3).unwrap();
        let t = trig(&plant);
        assert_eq!(t["age"].as_u64(), Some(n % 16), "after {n} steps: {t}");
        let theta = t["theta"].as_f64().unwrap();
        assert_eq!(theta, plant.theta());
        let off = (t["sin"].as_f64().unwrap() - theta.sin())
            .abs()
            .max((t["cos"].as_f64().unwrap() - theta.cos()).abs());
        assert!(off < 1e-15, "after {n} steps: {off:e}");
    }
    let saved = serde_json::to_value(plant.state()).unwrap();
    let reference = {
        let mut p = plant.clone();
        for _ in 0..20 {
            p.do_step(5e-3).unwrap();
        }
        p.outputs()
    };
    let with = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = saved.clone();
        f(&mut v["guess"]["joint_trig"]);
        serde_json::from_value::<PlantState>(v).unwrap()
    };
    let before = plant.state().clone();
    for (state, needle) in [
        (
            with(&|t| t["sin"] = (t["sin"].as_f64().unwrap() + 1e-9).into()),
            "carried (sin, cos)",
        ),
        (with(&|t| t["age"] = 16.into()), "16 angle additions old"),
    ] {
        let e = plant.set_state(state).unwrap_err();
        assert!(matches!(e, PlantError::InvalidState(_)), "{e:?}");
        assert!(e.to_string().contains(needle), "{e}");
        assert_eq!(plant.state(), &before);
    }
    // A pair missing a field is refused by name; an array of other than three numbers too.
    let mut v = saved.clone();
    v["guess"]["joint_trig"]
        .as_object_mut()
        .unwrap()
        .remove("age");
    let e = serde_json::from_value::<PlantState>(v).unwrap_err();
    assert!(e.to_string().contains("missing field `age`"), "{e}");
    let mut v = saved.clone();
    v["guess"]["joint_trig"] = serde_json::json!([1.0, 0.0]);
    let e = serde_json::from_value::<PlantState>(v).unwrap_err();
    assert!(e.to_string().contains("invalid length 2"), "{e}");
    let old = with(&|t| {
        *t = serde_json::json!([t["theta"], t["cos"], t["sin"]]);
    });
    plant.set_state(old).unwrap();
    assert!(trig(&plant).is_null(), "an old state's pair is not used");
    for _ in 0..20 {
        plant.do_step(5e-3).unwrap();
    }
    let (a, b) = (plant.outputs(), reference);
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1.0);
    assert!(rel(a.theta, b.theta) < 1e-12, "{} {}", a.theta, b.theta);
    assert!(rel(a.pitch, b.pitch) < 1e-12, "{} {}", a.pitch, b.pitch);
}

/// A state that does not fit the plant is refused, naming why, and the plant is unchanged:
/// momenta of another joint type (once a panic for the locked joint, silently the wrong
/// physics for the others), non-finite values, attitudes off SO(3) or not related by the joint
/// angle, a torque beyond the servo, a gear of other parameters.
#[test]
fn set_state_refuses_states_that_do_not_fit_the_plant() {
    let plant_of = |joint| {
        let mut p = PlantParams::harpoon_v2();
        p.joint_type = joint;
        p.omega_b0 = [0.3, 1.0, -0.2];
        let mut plant = Plant::new(p).unwrap();
        plant.set_command(Vector3::new(1.0, 30.0, -2.0));
        plant.do_step(5e-3).unwrap();
        plant
    };
    let joints = [JointKind::Locked, JointKind::Revolute, JointKind::Spherical];
    for joint in joints {
        let mut plant = plant_of(joint);
        let before = plant.state().clone();
        let refused = |plant: &mut Plant, state: PlantState, needle: &str| {
            let e = plant.set_state(state).unwrap_err();
            assert!(matches!(e, PlantError::InvalidState(_)), "{e:?}");
            assert!(e.to_string().contains(needle), "{joint:?}: {e}");
        };
        for other in joints.into_iter().filter(|j| *j != joint) {
            let foreign = plant_of(other).state().clone();
            refused(&mut plant, foreign, "momenta of another joint type");
        }
        let mut s = before.clone();
        s.momenta = match s.momenta {
            Momenta::Locked { p } => Momenta::Locked { p: p * f64::NAN },
            Momenta::Revolute { p, .. } => Momenta::Revolute {
                p,
                p_theta: f64::INFINITY,
            },
            Momenta::Spherical { p_a, .. } => Momenta::Spherical {
                p_b: Vector3::new(f64::NAN, 0.0, 0.0),
                p_a,
            },
        };
        refused(&mut plant, s, "momenta not finite");
        let mut s = before.clone();
        s.t = -1.0;
        refused(&mut plant, s, "time");
        let mut s = before.clone();
        s.cmd.y = f64::NAN;
        refused(&mut plant, s, "cmd");
        // A matrix 1e-6 off SO(3), accepted by a loose conversion.
        let mut s = before.clone();
        let m = s.r_b.matrix() * 1.000001;
        s.r_b = So3::from_matrix(&m, 1.0).unwrap();
        refused(&mut plant, s, "R_b is not a rotation");
        let mut s = before.clone();
        s.tau = Vector3::new(0.0, 1.0, 0.0);
        refused(&mut plant, s, "motor torque");
        let mut s = before.clone();
        s.gear = harpoon_dynamics::Gear::new(6.0, 2.0, 9.81);
        refused(&mut plant, s, "gear of speed 6");
        if joint != JointKind::Spherical {
            let mut s = before.clone();
            s.theta += 0.1;
            refused(&mut plant, s, "joint rotation");
        }
        assert_eq!(plant.state(), &before, "{joint:?}: unchanged");
        plant.set_state(before.clone()).unwrap();
        plant.do_step(5e-3).unwrap();
    }
}

#[test]
fn the_system_com_falls_freely_and_the_body_follows_it() {
    let p = PlantParams::harpoon_v2();
    let mut plant = Plant::new(p.clone()).unwrap();
    plant.set_command(Vector3::new(0.0, 40.0, 0.0));
    let x_c0 = plant.com_position();
    for _ in 0..100 {
        plant.do_step(5e-3).unwrap();
    }
    let t = plant.time();
    let expected = x_c0 - Vector3::new(0.0, 0.0, 0.5 * p.gravity * t * t);
    assert!((plant.com_position() - expected).norm() < 1e-12);
    // Body COM = system COM + (m_a/M) z, z = R_a d_a - R_b d_b.
    let frac = p.m_app / (p.m_app + p.m_body);
    let z = *plant.r_app() * Vector3::from(p.d_app) - *plant.r_body() * Vector3::from(p.d_body);
    assert!((plant.body_position() - (plant.com_position() + frac * z)).norm() < 1e-15);
    let o = plant.outputs();
    assert_eq!(o.p, <[f64; 3]>::from(plant.body_position()));
}

#[test]
fn the_gear_fired_upright_goes_down_and_never_hits() {
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    plant.do_step(0.05).unwrap();
    plant.fire();
    plant.do_step(0.5).unwrap();
    let o = plant.outputs();
    assert!(o.gear_fired && !o.gear_hit);
    assert!((o.gear_hit_angle - std::f64::consts::PI).abs() < 1e-9);
    assert!(o.gear_p[2] < o.p[2], "gear below the body");
}

/// The Newton iteration stops at round-off: solving every step to a 1000x tighter tolerance
/// does not move the trajectory (a premature stop shows up here as ~1e-7 differences).
#[test]
fn newton_stops_only_at_round_off() {
    for joint in [JointKind::Revolute, JointKind::Spherical] {
        let mut p = PlantParams::harpoon_v2();
        p.joint_type = joint;
        p.omega_b0 = [0.5, 2.0, -0.3];
        let mut a = Plant::new(p.clone()).unwrap();
        let mut b = Plant::new(p).unwrap();
        b.set_newton_tolerance(1e-16);
        let cmd = |t: f64| Vector3::new(3.0 * (7.0 * t).sin(), 40.0 * (10.0 * t).sin(), 0.0);
        for _ in 0..100 {
            a.advance(5e-3, cmd).unwrap();
            b.advance(5e-3, cmd).unwrap();
        }
        let d = (a.r_body().matrix() - b.r_body().matrix()).norm()
            + (a.r_app().matrix() - b.r_app().matrix()).norm();
        println!("{joint:?}: default vs 1e-16 Newton tolerance after 500 steps: {d:.2e}");
        assert!(d < 1e-10, "{joint:?}: {d:e}");
    }
}

/// The rates kept from the end of a step are used only for the state they are of: after
/// `set_state` back to an earlier state the outputs are that state's, as a fresh plant given
/// it reports them, for every joint.
#[test]
fn outputs_after_set_state_are_of_the_state_set() {
    for joint in [JointKind::Locked, JointKind::Revolute, JointKind::Spherical] {
        let mut p = PlantParams::harpoon_v2();
        p.joint_type = joint;
        p.omega_b0 = [0.3, 1.0, -0.2];
        let mut plant = Plant::new(p.clone()).unwrap();
        plant.set_command(Vector3::new(1.0, 30.0, -2.0));
        plant.do_step(5e-3).unwrap();
        let early = plant.state().clone();
        let early_outputs = plant.outputs();
        plant.do_step(5e-3).unwrap();
        assert_ne!(plant.outputs().omega_b, early_outputs.omega_b, "{joint:?}");
        plant.set_state(early.clone()).unwrap();
        assert_eq!(plant.outputs(), early_outputs, "{joint:?}");
        let mut fresh = Plant::new(p).unwrap();
        fresh.set_state(early).unwrap();
        assert_eq!(fresh.outputs(), early_outputs, "{joint:?}");
    }
}

/// The internal steps are compiled for the baseline and for x86-64-v3
/// (`harpoon_dynamics::instruction_set`); both must step the same bits, every joint, at every
/// communication point, under a command that changes within the step.
#[test]
fn every_instruction_set_steps_the_same_bits() {
    use harpoon_dynamics::InstructionSet;
    if !InstructionSet::X86_64V3.available() {
        let reason = "this processor has no x86-64-v3, so only the baseline runs";
        if std::env::var_os("HARPOON_REQUIRE_ALL").is_some_and(|v| v == "1") {
            panic!("required prerequisite missing (HARPOON_REQUIRE_ALL=1): {reason}");
        }
        println!("SKIPPED: {reason}");
        return;
    }
    for joint in [JointKind::Locked, JointKind::Revolute, JointKind::Spherical] {
        let mut p = PlantParams::harpoon_v2();
        p.joint_type = joint;
        p.omega_b0 = [0.5, 2.0, -0.3];
        let mut baseline = Plant::new(p.clone()).unwrap();
        let mut wide = Plant::new(p).unwrap();
        let cmd = |t: f64| Vector3::new(3.0 * (7.0 * t).sin(), 40.0 * (10.0 * t).sin(), -t);
        for k in 0..200 {
            baseline
                .advance_on(InstructionSet::Baseline, 5e-3, cmd)
                .unwrap();
            wide.advance_on(InstructionSet::X86_64V3, 5e-3, cmd)
                .unwrap();
            let (a, b) = (
                serde_json::to_string(baseline.state()).unwrap(),
                serde_json::to_string(wide.state()).unwrap(),
            );
            assert_eq!(a, b, "{joint:?}: the states differ after step {k}");
        }
        assert_eq!(baseline.outputs(), wide.outputs(), "{joint:?}");
    }
}
