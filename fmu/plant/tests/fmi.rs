//! The plant FMU through its exported C functions: state machine, misuse matrix, FMU state,
//! independence of instances, and bit-for-bit agreement with the library plant.

use harpoon_dynamics::{Plant, PlantParams};
use harpoon_fmi::fmi2::abi::*;
use harpoon_fmi::Model;
use harpoon_fmi_testing::fmi2::Slave;
use harpoon_plant::fmi2_exports::FUNCTIONS;
use harpoon_plant::PlantFmu;
use nalgebra::Vector3;
use std::ptr::{null, null_mut};

mod common;

use common::{guid, slave, vr};

/// Every Real output's value reference.
fn real_outputs() -> Vec<u32> {
    harpoon_plant::VARIABLES
        .iter()
        .filter(|v| {
            v.causality == harpoon_fmi::Causality::Output
                && v.accessor.base_type() == harpoon_fmi::variables::BaseType::Real
        })
        .map(|v| v.value_reference)
        .collect()
}

fn command(t: f64) -> f64 {
    120.0 * (13.0 * t).sin()
}

#[test]
fn start_values_are_the_harpoon_v2_defaults() {
    let s = slave();
    assert_eq!(s.setup(0.0), Fmi2Status::Ok);
    assert_eq!(s.enter_initialization_mode(), Fmi2Status::Ok);
    let p = PlantParams::harpoon_v2();
    let got = s
        .get_real(&[
            vr("m_body"),
            vr("J_body_yy"),
            vr("J_app_xx"),
            vr("p0_z"),
            vr("h_max"),
        ])
        .unwrap();
    assert_eq!(
        got,
        vec![p.m_body, p.j_body[1], p.j_app[0], p.p0[2], p.h_max]
    );
    assert_eq!(
        s.get_integer(&[vr("joint_type"), vr("mv_solver")]).unwrap(),
        vec![1, 1]
    );
    // Outputs are available in initialization mode and follow the parameters.
    assert_eq!(s.set_real(&[vr("p0_z")], &[1.25]), Fmi2Status::Ok);
    assert_eq!(s.get_real(&[vr("p_z")]).unwrap(), vec![1.25]);
    assert_eq!(s.exit_initialization_mode(), Fmi2Status::Ok);
    assert_eq!(
        s.get_real(&[vr("q_w"), vr("R_22")]).unwrap(),
        vec![1.0, 1.0]
    );
}

#[test]
fn open_loop_at_1ms_is_bit_for_bit_the_library_plant() {
    let s = slave();
    s.initialize();
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let outputs = real_outputs();
    let h = 1e-3;
    let mut t = 0.0;
    for k in 0..300 {
        let cmd = command(t);
        assert_eq!(s.set_real(&[vr("omega_cmd_y")], &[cmd]), Fmi2Status::Ok);
        let fire = k == 200;
        if fire {
            assert_eq!(s.set_boolean(&[vr("fire")], &[true]), Fmi2Status::Ok);
            plant.fire();
        }
        assert_eq!(s.do_step(t, h), Fmi2Status::Ok);
        plant.set_command(Vector3::new(0.0, cmd, 0.0));
        plant.do_step(h).unwrap();
        t += h;
        let got = s.get_real(&outputs).unwrap();
        let o = plant.outputs();
        let want = [
            o.q[0],
            o.q[1],
            o.q[2],
            o.q[3],
            o.r[0][0],
            o.r[0][1],
            o.r[0][2],
            o.r[1][0],
            o.r[1][1],
            o.r[1][2],
            o.r[2][0],
            o.r[2][1],
            o.r[2][2],
            o.roll,
            o.pitch,
            o.yaw,
            o.pitch_planar,
            o.omega_b[0],
            o.omega_b[1],
            o.omega_b[2],
            o.theta,
            o.theta_dot,
            o.omega_rel[0],
            o.omega_rel[1],
            o.omega_rel[2],
            o.p[0],
            o.p[1],
            o.p[2],
            o.v[0],
            o.v[1],
            o.v[2],
            o.l[0],
            o.l[1],
            o.l[2],
            o.energy,
            o.tau[0],
            o.tau[1],
            o.tau[2],
            o.gear_p[0],
            o.gear_p[1],
            o.gear_p[2],
            o.gear_hit_angle,
            if o.gear_hit { o.t_hit } else { 0.0 },
            0.0,
            cmd,
            0.0,
            plant.gear().flight().map_or(0.0, |f| f.t_fire),
        ];
        assert_eq!(got.len(), want.len());
        for (i, (a, b)) in got.iter().zip(want).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "step {k}, output {i}: {a} vs {b}");
        }
        let flags = s.get_boolean(&[vr("gear_fired"), vr("gear_hit")]).unwrap();
        assert_eq!(flags, vec![o.gear_fired, o.gear_hit]);
    }
    assert!(s.get_boolean(&[vr("gear_fired")]).unwrap()[0]);
}

#[test]
fn angular_momentum_stays_zero_from_a_zero_momentum_release() {
    let s = slave();
    s.initialize();
    let l = [vr("L_x"), vr("L_y"), vr("L_z")];
    let h = 0.005;
    let mut worst: f64 = 0.0;
    for k in 0..200 {
        let t = k as f64 * h;
        assert_eq!(
            s.set_real(&[vr("omega_cmd_y")], &[command(t)]),
            Fmi2Status::Ok
        );
        assert_eq!(s.do_step(t, h), Fmi2Status::Ok);
        for x in s.get_real(&l).unwrap() {
            worst = worst.max(x.abs());
        }
    }
    // The joint momentum reaches ~1e-5 kg m^2/s; the total stays at rounding level.
    assert!(worst <= 1e-16, "|L| reached {worst:e}");
    let theta_dot = s.get_real(&[vr("theta_dot")]).unwrap()[0];
    assert!(theta_dot.abs() > 1.0, "the joint moved: {theta_dot}");
}

/// Runs `steps` of the test command from `t0`, returning every Real output after each step.
fn run(s: &Slave, t0: f64, steps: usize, h: f64) -> Vec<Vec<u64>> {
    let outputs = real_outputs();
    (0..steps)
        .map(|k| {
            let t = t0 + k as f64 * h;
            assert_eq!(
                s.set_real(&[vr("omega_cmd_y")], &[command(t)]),
                Fmi2Status::Ok
            );
            assert_eq!(s.do_step(t, h), Fmi2Status::Ok, "{:?}", s.take_log());
            s.get_real(&outputs)
                .unwrap()
                .iter()
                .map(|x| x.to_bits())
                .collect()
        })
        .collect()
}

#[test]
fn get_and_set_state_continue_bit_identically() {
    let s = slave();
    s.initialize();
    let h = 0.005;
    run(&s, 0.0, 20, h);
    let mut state = s.get_state().unwrap();
    let first = run(&s, 20.0 * h, 30, h);
    assert_eq!(s.set_state(state), Fmi2Status::Ok);
    let second = run(&s, 20.0 * h, 30, h);
    assert_eq!(first, second);
    // Overwriting an existing state and restoring it again.
    assert_eq!(
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe { (FUNCTIONS.get_fmu_state)(s.c, &mut state) },
        Fmi2Status::Ok
    );
    let third = run(&s, 50.0 * h, 5, h);
    assert_eq!(s.set_state(state), Fmi2Status::Ok);
    assert_eq!(third, run(&s, 50.0 * h, 5, h));
    assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
    assert!(state.is_null());
    // A freed state is unknown.
    assert_eq!(s.set_state(state), Fmi2Status::Error);
}

#[test]
fn serialized_state_continues_identically_in_a_new_instance() {
    let h = 0.005;
    let (bytes, expected) = {
        let s = slave();
        s.initialize();
        run(&s, 0.0, 25, h);
        let mut state = s.get_state().unwrap();
        let bytes = s.serialize(state).unwrap();
        assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
        let expected = run(&s, 25.0 * h, 25, h);
        (bytes, expected)
        // the instance is freed here
    };
    let fresh = slave();
    let mut state = fresh.deserialize(&bytes).unwrap();
    assert_eq!(fresh.set_state(state), Fmi2Status::Ok);
    assert_eq!(run(&fresh, 25.0 * h, 25, h), expected);
    assert_eq!(fresh.free_state(&mut state), Fmi2Status::Ok);
    // Corrupt and truncated bytes are rejected with a message (tests/state_tampering.rs: every
    // byte).
    assert!(fresh.deserialize(&bytes[..bytes.len() / 2]).is_err());
    assert!(fresh.logged_error("checksum mismatch"));
    assert!(fresh.deserialize(b"{}").is_err());
    assert!(fresh.logged_error("fewer than"));
    let e = harpoon_fmi::state_envelope::decode(&bytes).unwrap();
    assert_eq!(e.guid, guid());
    let wrong = harpoon_fmi::state_envelope::encode(
        "{00000000-0000-0000-0000-000000000000}",
        e.kind,
        e.payload,
    )
    .unwrap();
    assert!(fresh.deserialize(&wrong).is_err());
    assert!(fresh.logged_error("GUID"));
}

#[test]
fn two_instances_are_independent_also_on_two_threads() {
    let h = 0.005;
    let reference = {
        let s = slave();
        s.initialize();
        run(&s, 0.0, 40, h)
    };
    // Interleaved in one thread, one of them with other parameters.
    let a = slave();
    let b = slave();
    assert_eq!(b.set_real(&[vr("servo_kv")], &[1e-4]), Fmi2Status::Ok);
    a.initialize();
    b.initialize();
    let mut got = Vec::new();
    for k in 0..40 {
        got.extend(run(&a, k as f64 * h, 1, h));
        run(&b, k as f64 * h, 1, h);
    }
    assert_eq!(got, reference);
    drop((a, b));
    // Two threads, each with its own instance.
    let threads: Vec<_> = (0..2)
        .map(|_| {
            std::thread::spawn(move || {
                let s = slave();
                s.initialize();
                run(&s, 0.0, 40, h)
            })
        })
        .collect();
    for t in threads {
        assert_eq!(t.join().unwrap(), reference);
    }
}

#[test]
fn invalid_parameters_fail_initialization_naming_the_variable() {
    let s = slave();
    assert_eq!(s.set_real(&[vr("J_body_zz")], &[1.0]), Fmi2Status::Ok);
    assert_eq!(s.setup(0.0), Fmi2Status::Ok);
    assert_eq!(s.enter_initialization_mode(), Fmi2Status::Ok);
    // Reading an output needs the model: refused, naming the parameter.
    assert_eq!(s.get_real(&[vr("q_w")]), Err(Fmi2Status::Error));
    assert!(s.logged_error("J_body_zz"));
    assert_eq!(s.exit_initialization_mode(), Fmi2Status::Error);
    let log = s.take_log();
    assert!(
        log.iter()
            .any(|r| r.message.contains("fmi2ExitInitializationMode")
                && r.message
                    .contains("J_body (J_body_xx, J_body_yy, J_body_zz)")
                && r.message.contains("triangle")),
        "{log:?}"
    );
    // In the error state only diagnostics, reset and free are useful; reset recovers.
    assert_eq!(s.do_step(0.0, 0.005), Fmi2Status::Error);
    assert_eq!(s.reset(), Fmi2Status::Ok);
    s.initialize();
    assert_eq!(s.do_step(0.0, 0.005), Fmi2Status::Ok);
    // Out-of-range integers are refused at once.
    let s = slave();
    assert_eq!(s.set_integer(&[vr("joint_type")], &[3]), Fmi2Status::Error);
    assert!(s.logged_error("joint_type (vr 200) = 3 is above its max = 2"));
    assert_eq!(s.set_integer(&[vr("mv_solver")], &[2]), Fmi2Status::Ok);
    // Mass properties whose mass matrices would be numerically singular: refused at
    // fmi2ExitInitializationMode, naming the body with the smallest moments.
    let s = slave();
    let tiny = [vr("J_app_xx"), vr("J_app_yy"), vr("J_app_zz")];
    assert_eq!(s.set_real(&tiny, &[1e-14; 3]), Fmi2Status::Ok);
    assert_eq!(s.setup(0.0), Fmi2Status::Ok);
    assert_eq!(s.enter_initialization_mode(), Fmi2Status::Ok);
    assert_eq!(s.exit_initialization_mode(), Fmi2Status::Error);
    assert!(s.logged_error(
        "invalid parameter J_app (J_app_xx, J_app_yy, J_app_zz) = [1e-14, 1e-14, 1e-14]: the \
         mass properties are too ill-conditioned"
    ));
}

#[test]
fn debug_logging_categories_filter_messages() {
    let s = Slave::instantiate(FUNCTIONS, "plant", guid(), true).unwrap();
    s.initialize();
    let log = s.take_log();
    assert!(log
        .iter()
        .any(|r| r.category == "logAll" && r.message.starts_with("fmi2SetupExperiment(")));
    assert!(log
        .iter()
        .any(|r| r.category == "logEvents" && r.message.contains("plant built")));
    let off = [c"logAll".as_ptr()];
    assert_eq!(
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe { (FUNCTIONS.set_debug_logging)(s.c, FMI2_FALSE, 1, off.as_ptr()) },
        Fmi2Status::Ok
    );
    s.take_log();
    assert_eq!(s.do_step(0.0, 0.005), Fmi2Status::Ok);
    assert!(s.take_log().iter().all(|r| r.category != "logAll"));
    let unknown = [c"logNothing".as_ptr()];
    assert_eq!(
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe { (FUNCTIONS.set_debug_logging)(s.c, FMI2_TRUE, 1, unknown.as_ptr()) },
        Fmi2Status::Error
    );
    assert!(s.logged_error("unknown log category \"logNothing\""));
    // Errors are logged even with logging off.
    let quiet = slave();
    assert_eq!(quiet.do_step(0.0, 0.005), Fmi2Status::Error);
    assert!(quiet.logged_error("fmi2DoStep: illegal call sequence"));
}

// ---------------------------------------------------------------------------------------------
// Misuse matrix
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
    Error,
}

const PHASES: [Phase; 5] = [
    Phase::Instantiated,
    Phase::InitializationMode,
    Phase::StepComplete,
    Phase::Terminated,
    Phase::Error,
];

fn in_phase(phase: Phase) -> Slave {
    let s = slave();
    match phase {
        Phase::Instantiated => {}
        Phase::InitializationMode => {
            s.setup(0.0);
            s.enter_initialization_mode();
        }
        Phase::StepComplete => s.initialize(),
        Phase::Terminated => {
            s.initialize();
            assert_eq!(s.terminate(), Fmi2Status::Ok);
        }
        Phase::Error => {
            s.set_real(&[vr("m_body")], &[0.0]);
            s.setup(0.0);
            s.enter_initialization_mode();
            assert_eq!(s.exit_initialization_mode(), Fmi2Status::Error);
        }
    }
    s.take_log();
    s
}

type Call = fn(&Slave) -> Fmi2Status;

/// Every instance function with valid arguments and the phases it is allowed in.
fn calls() -> Vec<(&'static str, &'static [Phase], Call)> {
    use Phase::*;
    const GET: &[Phase] = &[InitializationMode, StepComplete, Terminated, Error];
    const SET: &[Phase] = &[Instantiated, InitializationMode, StepComplete];
    const STATUS: &[Phase] = &[StepComplete, Terminated];
    vec![
        ("fmi2SetupExperiment", &[Instantiated], |s| s.setup(0.0)),
        ("fmi2EnterInitializationMode", &[Instantiated], |s| {
            s.enter_initialization_mode()
        }),
        ("fmi2ExitInitializationMode", &[InitializationMode], |s| {
            s.exit_initialization_mode()
        }),
        ("fmi2DoStep", &[StepComplete], |s| s.do_step(0.0, 0.005)),
        ("fmi2Terminate", &[StepComplete], |s| s.terminate()),
        ("fmi2GetReal", GET, |s| {
            s.get_real(&[vr("m_body")]).err().unwrap_or(Fmi2Status::Ok)
        }),
        ("fmi2GetInteger", GET, |s| {
            s.get_integer(&[vr("joint_type")])
                .err()
                .unwrap_or(Fmi2Status::Ok)
        }),
        ("fmi2GetBoolean", GET, |s| {
            s.get_boolean(&[vr("fire")]).err().unwrap_or(Fmi2Status::Ok)
        }),
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        ("fmi2GetString", GET, |s| unsafe {
            (FUNCTIONS.get_string)(s.c, null(), 0, null_mut())
        }),
        ("fmi2SetReal", SET, |s| {
            s.set_real(&[vr("omega_cmd_y")], &[1.0])
        }),
        ("fmi2SetInteger", &[Instantiated, InitializationMode], |s| {
            s.set_integer(&[vr("joint_type")], &[1])
        }),
        ("fmi2SetBoolean", SET, |s| {
            s.set_boolean(&[vr("fire")], &[false])
        }),
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        ("fmi2SetString", SET, |s| unsafe {
            (FUNCTIONS.set_string)(s.c, null(), 0, null())
        }),
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        ("fmi2GetDirectionalDerivative", GET, |s| unsafe {
            (FUNCTIONS.get_directional_derivative)(s.c, null(), 0, null(), 0, null(), null_mut())
        }),
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        ("fmi2SetRealInputDerivatives", &[], |s| unsafe {
            (FUNCTIONS.set_real_input_derivatives)(s.c, null(), 0, null(), null())
        }),
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        ("fmi2GetRealOutputDerivatives", &[], |s| unsafe {
            (FUNCTIONS.get_real_output_derivatives)(s.c, null(), 0, null(), null_mut())
        }),
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        ("fmi2CancelStep", &[], |s| unsafe {
            (FUNCTIONS.cancel_step)(s.c)
        }),
        ("fmi2GetStatus", STATUS, |s| {
            let mut v = Fmi2Status::Ok;
            // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
            // pointers valid for the lengths announced, or NULL where the layer checks for it.
            unsafe { (FUNCTIONS.get_status)(s.c, FMI2_DO_STEP_STATUS, &mut v) }
        }),
        ("fmi2GetRealStatus", STATUS, |s| {
            let mut v = 0.0;
            // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
            // pointers valid for the lengths announced, or NULL where the layer checks for it.
            unsafe { (FUNCTIONS.get_real_status)(s.c, FMI2_LAST_SUCCESSFUL_TIME, &mut v) }
        }),
        ("fmi2GetIntegerStatus", STATUS, |s| {
            let mut v = 0;
            // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
            // pointers valid for the lengths announced, or NULL where the layer checks for it.
            unsafe { (FUNCTIONS.get_integer_status)(s.c, FMI2_DO_STEP_STATUS, &mut v) }
        }),
        ("fmi2GetBooleanStatus", STATUS, |s| {
            let mut v = 0;
            // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
            // pointers valid for the lengths announced, or NULL where the layer checks for it.
            unsafe { (FUNCTIONS.get_boolean_status)(s.c, FMI2_TERMINATED, &mut v) }
        }),
        ("fmi2GetStringStatus", STATUS, |s| {
            let mut v: Fmi2String = null();
            // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
            // pointers valid for the lengths announced, or NULL where the layer checks for it.
            unsafe { (FUNCTIONS.get_string_status)(s.c, FMI2_PENDING_STATUS, &mut v) }
        }),
    ]
}

#[test]
fn every_function_in_every_wrong_state_is_an_error_with_a_message() {
    let mut checked = 0;
    for phase in PHASES {
        for (name, allowed, call) in calls() {
            let s = in_phase(phase);
            let status = call(&s);
            let log = s.take_log();
            if allowed.contains(&phase) {
                // Functions that are "allowed" but never provided answer fmi2Error/fmi2Discard
                // for that reason, not for the state.
                assert!(
                    log.iter()
                        .all(|r| !r.message.contains("illegal call sequence")),
                    "{name} in {phase:?}: {log:?}"
                );
                match name {
                    // Provided nowhere: fmi2Error with a reason.
                    "fmi2GetDirectionalDerivative" => assert_eq!(status, Fmi2Status::Error),
                    // Status kinds this FMU never has: fmi2Discard with a reason.
                    "fmi2GetStatus" | "fmi2GetIntegerStatus" | "fmi2GetStringStatus" => {
                        assert_eq!(status, Fmi2Status::Discard);
                        assert!(log.iter().any(|r| r.message.starts_with(name)), "{log:?}");
                    }
                    _ => assert_ne!(status, Fmi2Status::Error, "{name} in {phase:?}: {log:?}"),
                }
            } else {
                assert!(
                    matches!(status, Fmi2Status::Error | Fmi2Status::Discard),
                    "{name} in {phase:?} returned {status:?}"
                );
                let message = format!("{name}:");
                assert!(
                    log.iter()
                        .any(|r| r.status == status && r.message.starts_with(&message)),
                    "{name} in {phase:?} logged {log:?}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 60, "{checked} wrong-state calls checked");
}

#[test]
fn functions_allowed_everywhere_work_in_every_state() {
    for phase in PHASES {
        let s = in_phase(phase);
        let mut state = s.get_state().unwrap_or_else(|e| panic!("{phase:?}: {e:?}"));
        let bytes = s.serialize(state).unwrap();
        let mut copy = s.deserialize(&bytes).unwrap();
        assert_eq!(
            s.set_state(copy),
            Fmi2Status::Ok,
            "{phase:?}: {:?}",
            s.take_log()
        );
        assert_eq!(s.free_state(&mut copy), Fmi2Status::Ok);
        assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
        assert_eq!(
            // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
            // pointers valid for the lengths announced, or NULL where the layer checks for it.
            unsafe { (FUNCTIONS.set_debug_logging)(s.c, FMI2_TRUE, 0, null()) },
            Fmi2Status::Ok
        );
        assert_eq!(s.reset(), Fmi2Status::Ok, "{phase:?}");
    }
}

#[test]
fn null_pointers_are_rejected_with_a_message() {
    let s = in_phase(Phase::StepComplete);
    let vrs = [vr("q_w")];
    let mut out = [0.0];
    // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
    // pointers valid for the lengths announced, or NULL where the layer checks for it.
    unsafe {
        assert_eq!(
            (FUNCTIONS.get_real)(s.c, null(), 1, out.as_mut_ptr()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("fmi2GetReal: argument vr[] is NULL"));
        assert_eq!(
            (FUNCTIONS.get_real)(s.c, vrs.as_ptr(), 1, null_mut()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("argument value[] is NULL"));
        assert_eq!(
            (FUNCTIONS.set_real)(s.c, vrs.as_ptr(), 1, null()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("fmi2SetReal: argument value[] is NULL"));
        assert_eq!(
            (FUNCTIONS.get_integer)(s.c, null(), 1, null_mut()),
            Fmi2Status::Error
        );
        assert_eq!(
            (FUNCTIONS.get_boolean)(s.c, null(), 1, null_mut()),
            Fmi2Status::Error
        );
        assert_eq!(
            (FUNCTIONS.set_integer)(s.c, null(), 1, null()),
            Fmi2Status::Error
        );
        assert_eq!(
            (FUNCTIONS.set_boolean)(s.c, null(), 1, null()),
            Fmi2Status::Error
        );
        assert_eq!(
            (FUNCTIONS.get_string)(s.c, null(), 1, null_mut()),
            Fmi2Status::Error
        );
        assert_eq!(
            (FUNCTIONS.set_string)(s.c, null(), 1, null()),
            Fmi2Status::Error
        );
        let strings: [Fmi2String; 1] = [null()];
        assert_eq!(
            (FUNCTIONS.set_string)(s.c, vrs.as_ptr(), 1, strings.as_ptr()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("fmi2SetString"));
        assert_eq!(
            (FUNCTIONS.get_fmu_state)(s.c, null_mut()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("fmi2GetFMUstate: argument FMUstate is NULL"));
        assert_eq!(
            (FUNCTIONS.set_fmu_state)(s.c, null_mut()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("fmi2SetFMUstate: argument FMUstate is NULL"));
        assert_eq!(
            (FUNCTIONS.free_fmu_state)(s.c, null_mut()),
            Fmi2Status::Error
        );
        let mut size = 0;
        assert_eq!(
            (FUNCTIONS.serialized_fmu_state_size)(s.c, null_mut(), &mut size),
            Fmi2Status::Error
        );
        let state = s.get_state().unwrap();
        assert_eq!(
            (FUNCTIONS.serialized_fmu_state_size)(s.c, state, null_mut()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("argument size is NULL"));
        assert_eq!(
            (FUNCTIONS.serialized_fmu_state_size)(s.c, state, &mut size),
            Fmi2Status::Ok
        );
        assert_eq!(
            (FUNCTIONS.serialize_fmu_state)(s.c, state, null_mut(), size),
            Fmi2Status::Error
        );
        assert!(s.logged_error("serializedState"));
        let mut buffer = vec![0 as Fmi2Byte; size + 1];
        // Mismatched length.
        assert_eq!(
            (FUNCTIONS.serialize_fmu_state)(s.c, state, buffer.as_mut_ptr(), size + 1),
            Fmi2Status::Error
        );
        assert!(s.logged_error("fmi2SerializedFMUstateSize"));
        let mut new_state: Fmi2FmuState = null_mut();
        assert_eq!(
            (FUNCTIONS.de_serialize_fmu_state)(s.c, null(), 10, &mut new_state),
            Fmi2Status::Error
        );
        assert_eq!(
            (FUNCTIONS.de_serialize_fmu_state)(s.c, buffer.as_ptr(), size, null_mut()),
            Fmi2Status::Error
        );
        assert_eq!(
            (FUNCTIONS.set_debug_logging)(s.c, FMI2_TRUE, 2, null()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("argument categories[] is NULL"));
        assert_eq!(
            (FUNCTIONS.get_real_status)(s.c, FMI2_LAST_SUCCESSFUL_TIME, null_mut()),
            Fmi2Status::Error
        );
        assert!(s.logged_error("fmi2GetRealStatus: argument value is NULL"));
        let mut t = 0.0;
        assert_eq!(
            (FUNCTIONS.get_real_status)(s.c, 17, &mut t),
            Fmi2Status::Error
        );
        assert!(s.logged_error("status kind 17"));
        // A garbage state pointer is looked up, never dereferenced.
        let garbage = 0x1234usize as Fmi2FmuState;
        assert_eq!((FUNCTIONS.set_fmu_state)(s.c, garbage), Fmi2Status::Error);
        assert!(s.logged_error("not a live state"));
        // nvr = 0 with NULL arrays is a valid empty call.
        assert_eq!(
            (FUNCTIONS.get_real)(s.c, null(), 0, null_mut()),
            Fmi2Status::Ok
        );
    }
}

#[test]
fn null_and_foreign_instances_never_crash() {
    let garbage = 0xdead_beef_usize as Fmi2Component;
    for c in [null_mut(), garbage] {
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe {
            let mut x = 0.0;
            let v = [0u32];
            assert_eq!(
                (FUNCTIONS.get_real)(c, v.as_ptr(), 1, &mut x),
                Fmi2Status::Error
            );
            assert_eq!(
                (FUNCTIONS.set_real)(c, v.as_ptr(), 1, &x),
                Fmi2Status::Error
            );
            assert_eq!(
                (FUNCTIONS.do_step)(c, 0.0, 0.1, FMI2_TRUE),
                Fmi2Status::Error
            );
            assert_eq!(
                (FUNCTIONS.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0),
                Fmi2Status::Error
            );
            assert_eq!((FUNCTIONS.enter_initialization_mode)(c), Fmi2Status::Error);
            assert_eq!((FUNCTIONS.exit_initialization_mode)(c), Fmi2Status::Error);
            assert_eq!((FUNCTIONS.terminate)(c), Fmi2Status::Error);
            assert_eq!((FUNCTIONS.reset)(c), Fmi2Status::Error);
            assert_eq!(
                (FUNCTIONS.set_debug_logging)(c, 1, 0, null()),
                Fmi2Status::Error
            );
            let mut st: Fmi2FmuState = null_mut();
            assert_eq!((FUNCTIONS.get_fmu_state)(c, &mut st), Fmi2Status::Error);
            (FUNCTIONS.free_instance)(c);
        }
    }
    // A freed instance is unknown afterwards.
    let s = slave();
    let c = s.c;
    drop(s);
    // SAFETY: `c` is a freed handle: the layer looks it up and never dereferences it.
    assert_eq!(unsafe { (FUNCTIONS.terminate)(c) }, Fmi2Status::Error);
    // SAFETY: `c` is a freed handle: the layer looks it up and never dereferences it.
    unsafe { (FUNCTIONS.free_instance)(c) };
    // Instantiate refuses bad arguments, logging why.
    assert!(Slave::instantiate(FUNCTIONS, "x", "{not-the-guid}", false).is_none());
    // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
    // pointers valid for the lengths announced, or NULL where the layer checks for it.
    unsafe {
        assert!(
            (FUNCTIONS.instantiate)(c"x".as_ptr(), 1, c"g".as_ptr(), null(), null(), 0, 0)
                .is_null()
        );
    }
    // SAFETY: the FMU returns a NUL-terminated string (static, or kept until its next call).
    assert!(unsafe { std::ffi::CStr::from_ptr((FUNCTIONS.get_version)()) } == c"2.0");
    // SAFETY: the FMU returns a NUL-terminated string (static, or kept until its next call).
    assert!(unsafe { std::ffi::CStr::from_ptr((FUNCTIONS.get_types_platform)()) } == c"default");
}

#[test]
fn unknown_references_wrong_types_and_non_finite_values_are_rejected() {
    let s = in_phase(Phase::StepComplete);
    assert_eq!(s.get_real(&[9999]), Err(Fmi2Status::Error));
    assert!(s.logged_error("unknown value reference 9999"));
    assert_eq!(s.get_real(&[vr("fire")]), Err(Fmi2Status::Error));
    assert!(s.logged_error("fire (vr 3) is of type Boolean, not Real"));
    assert_eq!(s.set_real(&[vr("q_w")], &[1.0]), Fmi2Status::Error);
    assert!(s.logged_error("q_w (vr 100) has causality output and cannot be set"));
    assert_eq!(s.set_real(&[vr("m_body")], &[0.03]), Fmi2Status::Error);
    assert!(s.logged_error("m_body (vr 201) (fixed parameter) cannot be set in state StepComplete"));
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(s.set_real(&[vr("omega_cmd_y")], &[bad]), Fmi2Status::Error);
        assert!(s.logged_error("omega_cmd_y (vr 1) = "));
    }
    // A rejected call changes nothing, also for the valid entries before the bad one.
    assert_eq!(
        s.set_real(&[vr("omega_cmd_x"), vr("omega_cmd_y")], &[5.0, f64::NAN]),
        Fmi2Status::Error
    );
    assert_eq!(s.get_real(&[vr("omega_cmd_x")]).unwrap(), vec![0.0]);
    assert_eq!(s.do_step(0.0, f64::NAN), Fmi2Status::Error);
    assert!(s.logged_error("communicationStepSize = NaN"));
    assert_eq!(s.do_step(f64::INFINITY, 0.005), Fmi2Status::Error);
    assert!(s.logged_error("currentCommunicationPoint = inf"));
    assert_eq!(s.do_step(0.0, -0.005), Fmi2Status::Error);
    assert_eq!(s.do_step(0.3, 0.005), Fmi2Status::Error);
    assert!(s.logged_error("but the FMU is at t = 0"));
    // Still usable after all that.
    assert_eq!(s.do_step(0.0, 0.005), Fmi2Status::Ok);
    let p = slave();
    assert_eq!(p.set_real(&[vr("h_max")], &[f64::NAN]), Fmi2Status::Error);
    assert!(p.logged_error("h_max (vr 235) = NaN rejected: not a finite number"));
    assert_eq!(
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe { (FUNCTIONS.setup_experiment)(p.c, 0, 0.0, f64::NAN, 0, 0.0) },
        Fmi2Status::Error
    );
    assert!(p.logged_error("startTime = NaN"));
    // A stop time is enforced.
    assert_eq!(
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe { (FUNCTIONS.setup_experiment)(p.c, 0, 0.0, 0.0, 1, 0.01) },
        Fmi2Status::Ok
    );
    assert_eq!(p.enter_initialization_mode(), Fmi2Status::Ok);
    assert_eq!(p.exit_initialization_mode(), Fmi2Status::Ok);
    assert_eq!(p.do_step(0.0, 0.01), Fmi2Status::Ok);
    assert_eq!(p.do_step(0.01, 0.01), Fmi2Status::Error);
    assert!(p.logged_error("passes stopTime"));
}

#[test]
fn model_trait_reports_start_values_through_getters() {
    // The XML's start values come from a fresh model's getters: harpoon-v2.
    let m = PlantFmu::new();
    assert_eq!(m.params, PlantParams::harpoon_v2());
    let xml = harpoon_fmi::fmi2::xml::model_description::<PlantFmu>();
    assert!(xml.contains("name=\"m_body\""));
    assert!(xml.contains("start=\"0.0252\""));
}
