//! The controller FMU through its exported C functions: bit-for-bit the library controller in the
//! closed loop with the library plant, sampled-data semantics, FMU state, instances, misuse.

use harpoon_control::{Controller, ControllerParams, Measurement};
use harpoon_controller::fmi2_exports::FUNCTIONS;
use harpoon_controller::ControllerFmu;
use harpoon_dynamics::{Plant, PlantParams};
use harpoon_fmi::fmi2::abi::*;
use harpoon_fmi_testing::fmi2::Slave;

const R: [&str; 9] = [
    "R_11", "R_12", "R_13", "R_21", "R_22", "R_23", "R_31", "R_32", "R_33",
];
const OUT: [&str; 12] = [
    "omega_cmd_x",
    "omega_cmd_y",
    "omega_cmd_z",
    "u_x",
    "u_y",
    "u_z",
    "theta_err",
    "alpha",
    "ref_q_w",
    "ref_q_x",
    "ref_q_y",
    "ref_q_z",
];

fn vr(name: &str) -> u32 {
    harpoon_controller::INFO
        .variable_by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

fn vrs(names: &[&str]) -> Vec<u32> {
    names.iter().map(|n| vr(n)).collect()
}

fn slave() -> Slave {
    Slave::instantiate(
        FUNCTIONS,
        "controller",
        harpoon_fmi::fmi2::xml::guid::<ControllerFmu>(),
        false,
    )
    .expect("instantiate")
}

fn armed() -> Slave {
    let s = slave();
    assert_eq!(s.set_boolean(&[vr("arm")], &[true]), Fmi2Status::Ok);
    s.initialize();
    s
}

fn matrix(plant: &Plant) -> Vec<f64> {
    let m = plant.r_body().matrix();
    (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect()
}

/// One closed-loop sample through the FMU: attitude in, outputs out, then the step.
fn fmu_sample(s: &Slave, plant: &Plant, t: f64, h: f64) -> (Vec<f64>, bool) {
    assert_eq!(s.set_real(&vrs(&R), &matrix(plant)), Fmi2Status::Ok);
    let out = s.get_real(&vrs(&OUT)).unwrap();
    let fire = s.get_boolean(&[vr("fire")]).unwrap()[0];
    assert_eq!(s.do_step(t, h), Fmi2Status::Ok, "{:?}", s.take_log());
    (out, fire)
}

#[test]
fn closed_loop_flip_is_bit_for_bit_the_library_controller() {
    let s = armed();
    let mut lib = Controller::new(ControllerParams::default()).unwrap();
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let h = 0.005;
    let mut fired_at = None;
    for k in 0..100 {
        let t = k as f64 * h;
        let want = lib
            .step(&Measurement::attitude(*plant.r_body().matrix(), t))
            .unwrap();
        let (got, fire) = fmu_sample(&s, &plant, t, h);
        let want_v = [
            want.omega_cmd.x,
            want.omega_cmd.y,
            want.omega_cmd.z,
            want.u.x,
            want.u.y,
            want.u.z,
            want.theta_err,
            want.alpha,
            want.ref_q[0],
            want.ref_q[1],
            want.ref_q[2],
            want.ref_q[3],
        ];
        for (i, (a, b)) in got.iter().zip(want_v).enumerate() {
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "sample {k}, {}: {a} vs {b}",
                OUT[i]
            );
        }
        assert_eq!(fire, want.fire);
        if fire && fired_at.is_none() {
            fired_at = Some(t);
            plant.fire();
        }
        plant.set_command(want.omega_cmd);
        plant.do_step(h).unwrap();
    }
    let t = fired_at.expect("the flip fires within 0.5 s");
    assert!(t <= 0.30, "fired at {t}");
}

fn tilted(angle: f64) -> Vec<f64> {
    let m = harpoon_dynamics::So3::ry(angle);
    let m = m.matrix();
    (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect()
}

#[test]
fn set_then_read_is_answered_at_once_and_read_then_set_keeps_the_last_step() {
    let probe = [vr("omega_cmd_y"), vr("loop_delay_used")];
    let known = [vr("loop_delay_known")];
    let h = 0.005;
    // Feedthrough: the attitude set at the sample instant is answered at once, with loop delay
    // 0; setting it again re-answers; fmi2DoStep commits the last answer.
    let s = armed();
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.3)), Fmi2Status::Ok);
    let a = s.get_real(&probe).unwrap();
    assert_eq!(s.get_boolean(&known).unwrap(), [true]);
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.0)), Fmi2Status::Ok);
    let b = s.get_real(&probe).unwrap();
    assert_ne!(a[0], b[0]);
    assert_eq!((a[1], b[1]), (0.0, 0.0));
    assert_eq!(s.do_step(0.0, h), Fmi2Status::Ok);
    assert_eq!(
        s.get_real(&probe).unwrap()[0],
        b[0],
        "the last answer is committed"
    );
    // Read first: the outputs are the last step's (here the initial zero command) and stay so
    // at this point whatever is set; the sample is taken at fmi2DoStep from the inputs held.
    let s = armed();
    let before = s.get_real(&probe).unwrap();
    assert_eq!(before[0], 0.0);
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.3)), Fmi2Status::Ok);
    assert_eq!(
        s.get_real(&probe).unwrap(),
        before,
        "latched by the first read"
    );
    assert_eq!(s.do_step(0.0, h), Fmi2Status::Ok);
    let after = s.get_real(&probe).unwrap();
    assert_ne!(after[0], 0.0);
    assert_eq!(after[1], h, "predicted one step ahead");
    assert_eq!(
        s.get_boolean(&known).unwrap(),
        [false],
        "0 or 1 step: not known yet"
    );
    // The same sample as the library's with that timing.
    let mut lib = Controller::new(ControllerParams::default()).unwrap();
    let m = nalgebra::Matrix3::from_row_slice(&tilted(0.3));
    let want = lib
        .step(&Measurement {
            delay: h,
            delay_min: 0.0,
            ..Measurement::attitude(m, 0.0)
        })
        .unwrap();
    assert_eq!(after[0].to_bits(), want.omega_cmd.y.to_bits());
}

#[test]
fn initialization_mode_reads_take_no_sample_and_loop_delay_fixes_the_timing() {
    let h = 0.005;
    let probe = [vr("omega_cmd_y")];
    let s = slave();
    assert_eq!(s.set_boolean(&[vr("arm")], &[true]), Fmi2Status::Ok);
    assert_eq!(s.setup(0.0), Fmi2Status::Ok);
    assert_eq!(s.enter_initialization_mode(), Fmi2Status::Ok);
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.3)), Fmi2Status::Ok);
    assert_eq!(s.get_real(&probe).unwrap(), [0.0], "initial output");
    assert_eq!(s.exit_initialization_mode(), Fmi2Status::Ok);
    // The inputs set in initialization mode are held, not "set here": a read is the last
    // step's output.
    assert_eq!(s.get_real(&probe).unwrap(), [0.0]);
    assert_eq!(s.do_step(0.0, h), Fmi2Status::Ok);
    assert_ne!(s.get_real(&probe).unwrap(), [0.0]);
    // loop_delay = 1: even set-then-read shows the last step's outputs, and the sample taken at
    // fmi2DoStep is predicted one step ahead, known.
    let s = slave();
    assert_eq!(s.set_integer(&[vr("loop_delay")], &[1]), Fmi2Status::Ok);
    assert_eq!(s.set_boolean(&[vr("arm")], &[true]), Fmi2Status::Ok);
    s.initialize();
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.3)), Fmi2Status::Ok);
    assert_eq!(s.get_real(&probe).unwrap(), [0.0]);
    assert_eq!(s.do_step(0.0, h), Fmi2Status::Ok);
    assert_eq!(s.get_real(&[vr("loop_delay_used")]).unwrap(), [h]);
    assert_eq!(s.get_boolean(&[vr("loop_delay_known")]).unwrap(), [true]);
    assert_eq!(
        s.set_integer(&[vr("loop_delay")], &[5]),
        Fmi2Status::Error,
        "out of range"
    );
}

#[test]
fn outputs_hold_between_sample_instants() {
    let s = armed();
    let probe = [vr("omega_cmd_y")];
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.3)), Fmi2Status::Ok);
    let at_sample = s.get_real(&probe).unwrap()[0];
    // Steps of 1 ms with h = 5 ms: the sample at t = 0 is committed, then the output holds until
    // t = 5 ms whatever the inputs do.
    assert_eq!(s.do_step(0.0, 0.001), Fmi2Status::Ok);
    let held = s.get_real(&probe).unwrap()[0];
    assert_eq!(held, at_sample);
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.0)), Fmi2Status::Ok);
    assert_eq!(s.get_real(&probe).unwrap()[0], held);
    for k in 1..5 {
        assert_eq!(s.do_step(k as f64 * 0.001, 0.001), Fmi2Status::Ok);
    }
    // t = 5 ms is the next sample instant: set-then-read is answered again.
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.0)), Fmi2Status::Ok);
    assert_ne!(s.get_real(&probe).unwrap()[0], held);
}

#[test]
fn a_master_that_reads_after_the_step_gets_the_library_loop_with_one_step_of_delay() {
    // libcosim's order: set the attitude, step, read the command, apply it over the next step.
    // The FMU's samples are then the library controller's told "0 or 1 step", bit for bit, and
    // the flip fires in time.
    let s = armed();
    let mut lib = Controller::new(ControllerParams::default()).unwrap();
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let h = 0.005;
    let mut applied = (nalgebra::Vector3::zeros(), false);
    let mut fired_at = None;
    for k in 0..100 {
        let t = k as f64 * h;
        assert_eq!(s.set_real(&vrs(&R), &matrix(&plant)), Fmi2Status::Ok);
        let want = lib
            .step(&Measurement {
                delay: h,
                delay_min: 0.0,
                ..Measurement::attitude(*plant.r_body().matrix(), t)
            })
            .unwrap();
        plant.set_command(applied.0);
        if applied.1 && fired_at.is_none() {
            fired_at = Some(t);
            plant.fire();
        }
        plant.do_step(h).unwrap();
        assert_eq!(s.do_step(t, h), Fmi2Status::Ok);
        let got = s.get_real(&vrs(&OUT)).unwrap();
        assert_eq!(got[1].to_bits(), want.omega_cmd.y.to_bits(), "sample {k}");
        applied = (
            nalgebra::Vector3::new(got[0], got[1], got[2]),
            s.get_boolean(&[vr("fire")]).unwrap()[0],
        );
    }
    let t = fired_at.expect("the flip fires");
    assert!(t <= 0.30, "fired at {t}");
    assert!(plant.outputs().gear_hit);
}

#[test]
fn a_feedthrough_step_over_a_lost_frame_coasts_and_a_read_first_one_decides() {
    // The paced HIL loop: set the attitude, read the command, step; a lost frame makes the step
    // 10 ms (two lost frames 15 ms). The FMU shows the first sample's command for the whole step
    // and coasts over the others: bit for bit the library controller that steps at every
    // received frame and coasts at every lost one, on a plant that holds each command read.
    let s = armed();
    let mut lib = Controller::new(ControllerParams::default()).unwrap();
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let h = 0.005;
    let lost = |k: usize| k % 7 == 3 || k == 40 || k == 41;
    let (mut k, mut coasted, mut fired_at) = (0, 0, None);
    while k < 100 {
        let t = k as f64 * h;
        let n = (1..).find(|&n| !lost(k + n)).unwrap();
        let want = lib
            .step(&Measurement::attitude(*plant.r_body().matrix(), t))
            .unwrap();
        let (got, fire) = fmu_sample(&s, &plant, t, n as f64 * h);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let want_cmd = [want.omega_cmd.x, want.omega_cmd.y, want.omega_cmd.z];
        assert_eq!(bits(&got[..3]), bits(&want_cmd), "sample {k}");
        assert_eq!(fire, want.fire, "sample {k}");
        for j in 1..n {
            assert_eq!(lib.coast((k + j) as f64 * h).unwrap(), want);
            coasted += 1;
        }
        if n > 1 {
            // After the step the FMU shows the command applied at its start (read in a saved
            // state: a read here would latch the next point as read-first).
            let mut saved = s.get_state().unwrap();
            let after = s.get_real(&vrs(&OUT)).unwrap();
            assert_eq!(
                bits(&after),
                bits(&got),
                "sample {k}: after the {n}-sample step"
            );
            assert_eq!(s.set_state(saved), Fmi2Status::Ok);
            assert_eq!(s.free_state(&mut saved), Fmi2Status::Ok);
        }
        if fire && fired_at.is_none() {
            fired_at = Some(t);
            plant.fire();
        }
        plant.set_command(want.omega_cmd);
        plant.do_step(n as f64 * h).unwrap();
        k += n;
    }
    assert!(coasted >= 15, "{coasted} samples coasted");
    let t = fired_at.expect("the flip fires");
    assert!(t <= 0.30, "fired at {t}");
    assert!(plant.outputs().gear_hit);

    // Read first, then set, then a 10 ms step: the command read after the step is the last
    // sample's, so both samples are decisions (the library's, told "0 or 1 step").
    let s = armed();
    let mut lib = Controller::new(ControllerParams::default()).unwrap();
    let m = nalgebra::Matrix3::from_row_slice(&tilted(0.3));
    assert_eq!(s.get_real(&[vr("omega_cmd_y")]).unwrap(), [0.0]);
    assert_eq!(s.set_real(&vrs(&R), &tilted(0.3)), Fmi2Status::Ok);
    assert_eq!(s.do_step(0.0, 2.0 * h), Fmi2Status::Ok);
    let told = |t: f64| Measurement {
        delay: h,
        delay_min: 0.0,
        ..Measurement::attitude(m, t)
    };
    let first = lib.step(&told(0.0)).unwrap();
    let second = lib.step(&told(h)).unwrap();
    assert_ne!(first.omega_cmd, second.omega_cmd);
    let got = s.get_real(&[vr("omega_cmd_y")]).unwrap()[0];
    assert_eq!(got.to_bits(), second.omega_cmd.y.to_bits());
}

/// Runs the closed loop with the library plant, returning the FMU outputs' bits.
fn run(s: &Slave, plant: &mut Plant, k0: usize, n: usize) -> Vec<Vec<u64>> {
    let h = 0.005;
    (k0..k0 + n)
        .map(|k| {
            let (out, _) = fmu_sample(s, plant, k as f64 * h, h);
            plant.set_command(nalgebra::Vector3::new(out[0], out[1], out[2]));
            plant.do_step(h).unwrap();
            out.iter().map(|x| x.to_bits()).collect()
        })
        .collect()
}

#[test]
fn state_save_restore_and_serialization_continue_identically() {
    let s = armed();
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    run(&s, &mut plant, 0, 20);
    let mut state = s.get_state().unwrap();
    let plant_at_20 = plant.clone();
    let first = run(&s, &mut plant, 20, 20);
    assert_eq!(s.set_state(state), Fmi2Status::Ok);
    let mut replay = plant_at_20.clone();
    assert_eq!(run(&s, &mut replay, 20, 20), first);
    let bytes = s.serialize(state).unwrap();
    assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
    drop(s);
    let fresh = slave();
    let mut copy = fresh.deserialize(&bytes).unwrap();
    assert_eq!(fresh.set_state(copy), Fmi2Status::Ok);
    let mut replay = plant_at_20;
    assert_eq!(run(&fresh, &mut replay, 20, 20), first);
    assert_eq!(fresh.free_state(&mut copy), Fmi2Status::Ok);
}

/// Serialized controller states that were changed (every byte once), are of another nominal
/// joint type, or were built by hand with a valid checksum but inconsistent content: refused
/// with a message, never a panic.
#[test]
fn changed_foreign_and_hand_built_states_are_refused() {
    use harpoon_fmi::state_envelope;
    let s = armed();
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    run(&s, &mut plant, 0, 10);
    let mut state = s.get_state().unwrap();
    let bytes = s.serialize(state).unwrap();
    assert_eq!(s.free_state(&mut state), Fmi2Status::Ok);
    let refused = |b: &[u8], needle: &str, what: &str| {
        assert_eq!(s.deserialize(b), Err(Fmi2Status::Error), "{what}");
        let log = s.take_log();
        assert!(
            log.iter().any(|r| r.status == Fmi2Status::Error
                && r.message.starts_with("fmi2DeSerializeFMUstate: ")
                && r.message.contains(needle)),
            "{what}: expected \"{needle}\" in {log:?}"
        );
        assert!(log.iter().all(|r| !r.message.contains("panic")), "{log:?}");
    };
    for i in 0..bytes.len() {
        let mut b = bytes.clone();
        b[i] ^= 0xff;
        let needle = match i {
            0..=7 => "bad magic",
            8..=9 => "format version",
            _ => "checksum mismatch",
        };
        refused(&b, needle, &format!("byte {i}"));
    }
    // Another nominal joint type.
    let spherical = slave();
    assert_eq!(
        spherical.set_integer(&[vr("model_joint_type")], &[2]),
        Fmi2Status::Ok
    );
    assert_eq!(spherical.deserialize(&bytes), Err(Fmi2Status::Error));
    assert!(spherical
        .logged_error("state for model_joint_type=1 given to an instance with model_joint_type=2"));
    // Hand-built, valid checksum.
    let e = state_envelope::decode(&bytes).unwrap();
    let forge = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_slice(e.payload).unwrap();
        edit(&mut v);
        state_envelope::encode(e.guid, e.kind, &serde_json::to_vec(&v).unwrap()).unwrap()
    };
    refused(
        &forge(&|v| v["model"]["controller"]["state"]["track"]["len"] = 1000.into()),
        "model track of 1000 points",
        "track length",
    );
    refused(
        &forge(&|v| v["model"]["loop_delay"] = 1_000_000.into()),
        "loop_delay (vr 248) = 1000000 is above its max = 4",
        "loop_delay",
    );
    refused(
        &forge(&|v| v["model"]["controller"]["params"]["k_omega"] = 1.0.into()),
        "built from other parameters",
        "controller parameters",
    );
    refused(
        &forge(&|v| v["model"]["params"]["model"]["joint_type"] = "spherical".into()),
        "payload is for model_joint_type=2 but its envelope says model_joint_type=1",
        "payload kind",
    );
    // The instance goes on.
    let mut copy = s.deserialize(&bytes).unwrap();
    assert_eq!(s.set_state(copy), Fmi2Status::Ok);
    assert_eq!(s.free_state(&mut copy), Fmi2Status::Ok);
}

#[test]
fn two_instances_are_independent_also_on_two_threads() {
    let reference = {
        let s = armed();
        run(
            &s,
            &mut Plant::new(PlantParams::harpoon_v2()).unwrap(),
            0,
            30,
        )
    };
    let threads: Vec<_> = (0..2)
        .map(|i| {
            std::thread::spawn(move || {
                let other = slave();
                assert_eq!(
                    other.set_real(&[vr("pitch_d")], &[1.0 + i as f64]),
                    Fmi2Status::Ok
                );
                other.initialize();
                let s = armed();
                let mut p1 = Plant::new(PlantParams::harpoon_v2()).unwrap();
                let mut p2 = p1.clone();
                let mut got = Vec::new();
                for k in 0..30 {
                    got.extend(run(&s, &mut p1, k, 1));
                    run(&other, &mut p2, k, 1);
                }
                got
            })
        })
        .collect();
    for t in threads {
        assert_eq!(t.join().unwrap(), reference);
    }
}

/// The `model_*` parameters set the controller's nominal model: the FMU then computes what the
/// library controller with that model computes, bit for bit, and a bad value is named by its
/// FMU variables.
#[test]
fn nominal_model_parameters_reach_the_controller() {
    let mut cp = ControllerParams::default();
    cp.model.m_app *= 1.3;
    cp.model.j_body[1] *= 0.7;
    cp.model.servo_kv *= 2.0;
    cp.model.theta0 = 0.4;
    let s = slave();
    let names = [
        "model_m_app",
        "model_J_body_yy",
        "model_servo_kv",
        "model_theta0",
    ];
    let values = [
        cp.model.m_app,
        cp.model.j_body[1],
        cp.model.servo_kv,
        cp.model.theta0,
    ];
    assert_eq!(s.set_real(&vrs(&names), &values), Fmi2Status::Ok);
    assert_eq!(s.set_boolean(&[vr("arm")], &[true]), Fmi2Status::Ok);
    s.initialize();
    let mut lib = Controller::new(cp).unwrap();
    let mut nominal = Controller::new(ControllerParams::default()).unwrap();
    let mut plant = Plant::new(PlantParams::harpoon_v2()).unwrap();
    let h = 0.005;
    let mut differs = false;
    for k in 0..40 {
        let m = Measurement::attitude(*plant.r_body().matrix(), k as f64 * h);
        let want = lib.step(&m).unwrap();
        differs |= nominal.step(&m).unwrap().omega_cmd != want.omega_cmd;
        let (got, _) = fmu_sample(&s, &plant, k as f64 * h, h);
        for (i, w) in [want.omega_cmd.x, want.omega_cmd.y, want.omega_cmd.z]
            .iter()
            .enumerate()
        {
            assert_eq!(got[i].to_bits(), w.to_bits(), "sample {k}, {}", OUT[i]);
        }
        plant.set_command(want.omega_cmd);
        plant.do_step(h).unwrap();
    }
    assert!(
        differs,
        "the changed nominal model must change the commands"
    );
    let s = slave();
    // A negative inertia is below the declared min = 0: refused when set.
    assert_eq!(
        s.set_real(&[vr("model_J_body_xx")], &[-1e-6]),
        Fmi2Status::Error
    );
    assert!(s.logged_error("is below its min = 0"), "{:?}", s.take_log());
    // Zero is within the declared range but not a valid inertia: refused at initialization.
    assert_eq!(s.set_real(&[vr("model_J_body_xx")], &[0.0]), Fmi2Status::Ok);
    assert_eq!(s.setup(0.0), Fmi2Status::Ok);
    assert_eq!(s.enter_initialization_mode(), Fmi2Status::Ok);
    assert_eq!(s.exit_initialization_mode(), Fmi2Status::Error);
    assert!(
        s.logged_error(
            "invalid parameter model_J_body (model_J_body_xx, model_J_body_yy, model_J_body_zz) = "
        ),
        "{:?}",
        s.take_log()
    );
}

#[test]
fn misuse_is_rejected_with_messages() {
    let s = slave();
    assert_eq!(s.set_real(&[vr("R_11")], &[f64::NAN]), Fmi2Status::Error);
    assert!(s.logged_error("R_11 (vr 0) = NaN rejected"));
    assert_eq!(s.set_real(&[vr("K_omega")], &[-1.0]), Fmi2Status::Ok);
    assert_eq!(s.setup(0.0), Fmi2Status::Ok);
    assert_eq!(s.enter_initialization_mode(), Fmi2Status::Ok);
    assert_eq!(s.exit_initialization_mode(), Fmi2Status::Error);
    assert!(s.logged_error("invalid parameter K_omega = -1.0"));
    assert_eq!(s.reset(), Fmi2Status::Ok);
    // The command delay is at most 4 h (with `loop_delay`'s 4 samples, the prediction's
    // 8-sample reach), the observer gain in (0, 1].
    assert_eq!(s.set_real(&[vr("rate_gain")], &[1.5]), Fmi2Status::Error);
    assert!(s.logged_error("is above its max = 1"), "{:?}", s.take_log());
    for (name, bad) in [("command_delay", 0.021), ("rate_gain", 0.0)] {
        assert_eq!(s.set_real(&[vr(name)], &[bad]), Fmi2Status::Ok);
        assert_eq!(s.setup(0.0), Fmi2Status::Ok);
        assert_eq!(s.enter_initialization_mode(), Fmi2Status::Ok);
        assert_eq!(s.exit_initialization_mode(), Fmi2Status::Error);
        assert!(
            s.logged_error(&format!("invalid parameter {name} = {bad:?}")),
            "{:?}",
            s.take_log()
        );
        assert_eq!(s.reset(), Fmi2Status::Ok);
    }
    assert_eq!(
        s.set_integer(&[vr("gov_iterations")], &[0]),
        Fmi2Status::Error
    );
    assert!(s.logged_error("below its min = 1"));
    s.initialize();
    assert_eq!(s.set_real(&[vr("pitch_d")], &[1.0]), Fmi2Status::Error);
    assert!(s.logged_error("cannot be set in state StepComplete"));
    assert_eq!(s.set_real(&[vr("alpha")], &[1.0]), Fmi2Status::Error);
    assert!(s.logged_error("has causality output"));
    // A garbage attitude is the controller's fault path, not a call error.
    assert_eq!(s.set_real(&[vr("R_11")], &[7.0]), Fmi2Status::Ok);
    assert!(s.get_boolean(&[vr("fault")]).unwrap()[0]);
}

/// Every output that answers a change of an input at a feedthrough point declares that input
/// in ModelStructure (the table `FEEDTHROUGH`), and the joint estimate, the allocation ratio and
/// the loop-delay outputs declare none.
#[test]
fn declared_dependencies_cover_what_the_outputs_answer() {
    let info = &harpoon_controller::INFO;
    let outputs: Vec<_> = info
        .variables
        .iter()
        .filter(|v| v.causality == harpoon_fmi::Causality::Output)
        .collect();
    let inputs: Vec<_> = info
        .variables
        .iter()
        .filter(|v| v.causality == harpoon_fmi::Causality::Input)
        .collect();
    for name in [
        "theta_est",
        "rho_used",
        "loop_delay_used",
        "loop_delay_known",
    ] {
        assert!(info.dependencies(name).is_empty(), "{name}");
    }
    assert!(info.dependencies("fire").contains(&"arm"));
    assert!(!info.dependencies("omega_cmd_y").contains(&"arm"));
    // Near the target and at rest the fire latch answers `arm`; with the rate input, the
    // command answers `omega_b_*`.
    for use_rate_input in [false, true] {
        let s = slave();
        assert_eq!(
            s.set_boolean(&[vr("use_rate_input")], &[use_rate_input]),
            Fmi2Status::Ok
        );
        assert_eq!(s.set_real(&[vr("pitch_d")], &[0.01]), Fmi2Status::Ok);
        s.initialize();
        let read = |s: &Slave| -> Vec<f64> {
            outputs
                .iter()
                .map(|v| match v.accessor.base_type() {
                    harpoon_fmi::variables::BaseType::Real => {
                        s.get_real(&[v.value_reference]).unwrap()[0]
                    }
                    _ => f64::from(u8::from(s.get_boolean(&[v.value_reference]).unwrap()[0])),
                })
                .collect()
        };
        assert_eq!(s.set_real(&vrs(&R), &tilted(0.0)), Fmi2Status::Ok);
        let base = read(&s);
        let mut answered = std::collections::BTreeSet::new();
        for input in &inputs {
            let vr = [input.value_reference];
            // Perturbed, read, restored.
            let changed = match input.accessor.base_type() {
                harpoon_fmi::variables::BaseType::Boolean => {
                    let old = s.get_boolean(&vr).unwrap()[0];
                    assert_eq!(s.set_boolean(&vr, &[!old]), Fmi2Status::Ok);
                    let now = read(&s);
                    assert_eq!(s.set_boolean(&vr, &[old]), Fmi2Status::Ok);
                    now
                }
                _ => {
                    let old = s.get_real(&vr).unwrap()[0];
                    assert_eq!(s.set_real(&vr, &[old + 0.02]), Fmi2Status::Ok);
                    let now = read(&s);
                    assert_eq!(s.set_real(&vr, &[old]), Fmi2Status::Ok);
                    now
                }
            };
            for (o, (a, b)) in outputs.iter().zip(base.iter().zip(&changed)) {
                if a.to_bits() != b.to_bits() {
                    answered.insert((o.name, input.name));
                    assert!(
                        info.dependencies(o.name).contains(&input.name),
                        "{} answers {} but does not declare it",
                        o.name,
                        input.name
                    );
                }
            }
        }
        // The test has teeth: the command answers the attitude, fire answers arm, and with the
        // rate input the command answers it.
        assert!(answered.contains(&("omega_cmd_y", "R_13")), "{answered:?}");
        assert!(answered.contains(&("fire", "arm")), "{answered:?}");
        assert_eq!(
            answered.contains(&("omega_cmd_y", "omega_b_y")),
            use_rate_input,
            "{answered:?}"
        );
    }
}
