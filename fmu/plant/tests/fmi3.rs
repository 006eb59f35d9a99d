//! The plant FMU through its exported FMI 3.0 functions (`fmi3_exports`): every function of the
//! ABI exported, the misuse matrix (every function in every state, NULL pointers, unknown value
//! references, wrong types, `nValues` mismatches, unknown and FMI 2.0 instances: `fmi3Error`
//! with a message, never a crash), instantiation checks, FMU states, two instances on two
//! threads, and the FMI 3.0 steps equal to the FMI 2.0 ones bit for bit.

mod common;

use common::vr;
use harpoon_fmi::fmi3::abi::*;
use harpoon_fmi::fmi3::xml::TIME_VALUE_REFERENCE;
use harpoon_fmi::instance::Phase;
use harpoon_fmi_testing::fmi3::Slave;
use harpoon_plant::fmi3_exports::{FUNCTIONS, OTHER_FUNCTIONS};
use harpoon_plant::PlantFmu;
use std::ptr::{null, null_mut};

fn token() -> &'static str {
    harpoon_fmi::fmi3::xml::instantiation_token::<PlantFmu>()
}

fn slave() -> Slave {
    Slave::instantiate(FUNCTIONS, "plant", token(), false).expect("instantiate")
}

/// The shared library cargo built for this crate (`target/<profile>/libharpoon_plant.so`).
fn cdylib() -> std::path::PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent()
        .and_then(|deps| deps.parent())
        .expect("target directory")
        .join("libharpoon_plant.so")
}

#[test]
fn every_function_of_the_abi_is_exported_by_the_shared_library() {
    // SAFETY: loading the FMU's own library runs no initialisers beyond Rust's std.
    let lib = unsafe { libloading::Library::new(cdylib()) }.expect("dlopen libharpoon_plant.so");
    let lookup = |name: &'static str| {
        // SAFETY: only the address is read.
        unsafe { lib.get::<*const std::ffi::c_void>(name.as_bytes()) }
            .map(|symbol| *symbol)
            .map_err(|e| format!("{name}: {e}"))
    };
    // SAFETY: the symbols are this crate's exports of these very signatures (the FUNCTIONS
    // tables compile only so); the library stays loaded while the tables are used.
    let table = unsafe { Fmi3Functions::<Fmi3StatusRaw>::resolve(lookup, |n| n.to_string()) }
        .unwrap_or_else(|e| panic!("missing symbol {e}"));
    // SAFETY: as above, for the Model Exchange and Scheduled Execution list.
    let other = unsafe { Fmi3OtherFunctions::<Fmi3StatusRaw>::resolve(lookup, |n| n.to_string()) }
        .unwrap_or_else(|e| panic!("missing symbol {e}"));
    // SAFETY: fmi3GetVersion takes nothing and returns a static string.
    let version = unsafe { std::ffi::CStr::from_ptr((table.get_version)()) };
    assert_eq!(version, c"3.0");
    // The library's instantiate refuses Model Exchange.
    // SAFETY: valid (NULL) arguments; no callback.
    let none = unsafe {
        (other.instantiate_model_exchange)(
            c"me".as_ptr(),
            c"x".as_ptr(),
            null(),
            0,
            0,
            null_mut(),
            None,
        )
    };
    assert!(none.is_null());
    assert_eq!(FUNCTION_NAMES.len() + OTHER_FUNCTION_NAMES.len(), 75);
}

#[test]
fn instantiation_checks_token_event_mode_and_name() {
    let (s, log) = Slave::instantiate_with(FUNCTIONS, "p", "{wrong}", false, false, false);
    assert!(s.is_none());
    assert!(log.iter().any(|r| r.status == Fmi3Status::Error
        && r.message
            .contains("instantiationToken = {wrong} does not match")));
    let fmi2_guid = harpoon_fmi::fmi2::xml::guid::<PlantFmu>();
    assert_ne!(fmi2_guid, token());
    assert!(Slave::instantiate(FUNCTIONS, "p", fmi2_guid, false).is_none());
    let (s, log) = Slave::instantiate_with(FUNCTIONS, "p", token(), false, true, false);
    assert!(s.is_none());
    assert!(
        log.iter()
            .any(|r| r.message.contains("eventModeUsed = true")),
        "{log:?}"
    );
    // earlyReturnAllowed is accepted; the FMU never returns early.
    let (s, _) = Slave::instantiate_with(FUNCTIONS, "p", token(), false, false, true);
    let s = s.expect("earlyReturnAllowed accepted");
    s.initialize();
    let step = s.step(0.0, 0.005);
    assert_eq!(step.status, Fmi3Status::Ok);
    assert_eq!(
        (
            step.event_handling_needed,
            step.terminate_simulation,
            step.early_return
        ),
        (FMI3_FALSE, FMI3_FALSE, FMI3_FALSE)
    );
    assert_eq!(step.last_successful_time, 0.005);
    // SAFETY: NULL instance name and no callback: refused, nothing dereferenced but the token.
    let c = unsafe {
        (FUNCTIONS.instantiate_co_simulation)(
            null(),
            c"x".as_ptr(),
            null(),
            0,
            0,
            0,
            0,
            null(),
            0,
            null_mut(),
            None,
            None,
        )
    };
    assert!(c.is_null());
    let token = std::ffi::CString::new(token()).unwrap();
    // SAFETY: valid strings, one required intermediate variable (refused).
    let c = unsafe {
        (FUNCTIONS.instantiate_co_simulation)(
            c"p".as_ptr(),
            token.as_ptr(),
            null(),
            0,
            0,
            0,
            0,
            [0u32].as_ptr(),
            1,
            null_mut(),
            None,
            None,
        )
    };
    assert!(c.is_null());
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
            assert_eq!(s.enter_initialization_mode(0.0), Fmi3Status::Ok);
        }
        Phase::StepComplete => s.initialize(),
        Phase::Terminated => {
            s.initialize();
            assert_eq!(s.terminate(), Fmi3Status::Ok);
        }
        Phase::Error => {
            s.set_float64(&[vr("m_body")], &[0.0]);
            s.enter_initialization_mode(0.0);
            assert_eq!(s.exit_initialization_mode(), Fmi3Status::Error);
        }
        other => unreachable!("{other:?}"),
    }
    s.take_log();
    s
}

type Call = fn(&Slave) -> Fmi3Status;

/// Every instance function with valid arguments and the phases it is allowed in (`&[]`: no
/// phase, the FMU provides no such mode), each FMI 3.0 function but `fmi3GetVersion`, the
/// instantiation functions and `fmi3FreeInstance`.
fn calls() -> Vec<(&'static str, &'static [Phase], Call)> {
    use Phase::*;
    const ANY: &[Phase] = &[
        Instantiated,
        InitializationMode,
        StepComplete,
        Terminated,
        Error,
    ];
    const GET: &[Phase] = &[InitializationMode, StepComplete, Terminated, Error];
    const SET: &[Phase] = &[Instantiated, InitializationMode, StepComplete];
    const NEVER: &[Phase] = &[];
    // SAFETY (every closure): a live instance; pointers NULL only with zero lengths, else valid
    // for the lengths announced.
    vec![
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetDebugLogging", ANY, |s| unsafe {
            (FUNCTIONS.set_debug_logging)(s.c, 1, 0, null())
        }),
        ("fmi3EnterInitializationMode", &[Instantiated], |s| {
            s.enter_initialization_mode(0.0)
        }),
        ("fmi3ExitInitializationMode", &[InitializationMode], |s| {
            s.exit_initialization_mode()
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3EnterEventMode", NEVER, |s| unsafe {
            (FUNCTIONS.enter_event_mode)(s.c)
        }),
        ("fmi3Terminate", &[StepComplete], |s| s.terminate()),
        ("fmi3Reset", ANY, |s| s.reset()),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetFloat32", GET, |s| unsafe {
            (FUNCTIONS.get_float32)(s.c, null(), 0, null_mut(), 0)
        }),
        ("fmi3GetFloat64", GET, |s| {
            s.get_float64(&[vr("m_body")])
                .err()
                .unwrap_or(Fmi3Status::Ok)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetInt8", GET, |s| unsafe {
            (FUNCTIONS.get_int8)(s.c, null(), 0, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetUInt8", GET, |s| unsafe {
            (FUNCTIONS.get_uint8)(s.c, null(), 0, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetInt16", GET, |s| unsafe {
            (FUNCTIONS.get_int16)(s.c, null(), 0, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetUInt16", GET, |s| unsafe {
            (FUNCTIONS.get_uint16)(s.c, null(), 0, null_mut(), 0)
        }),
        ("fmi3GetInt32", GET, |s| {
            s.get_int32(&[vr("joint_type")])
                .err()
                .unwrap_or(Fmi3Status::Ok)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetUInt32", GET, |s| unsafe {
            (FUNCTIONS.get_uint32)(s.c, null(), 0, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetInt64", GET, |s| unsafe {
            (FUNCTIONS.get_int64)(s.c, null(), 0, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetUInt64", GET, |s| unsafe {
            (FUNCTIONS.get_uint64)(s.c, null(), 0, null_mut(), 0)
        }),
        ("fmi3GetBoolean", GET, |s| {
            s.get_boolean(&[vr("fire")]).err().unwrap_or(Fmi3Status::Ok)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetString", GET, |s| unsafe {
            (FUNCTIONS.get_string)(s.c, null(), 0, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetBinary", GET, |s| unsafe {
            (FUNCTIONS.get_binary)(s.c, null(), 0, null_mut(), null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetClock", NEVER, |s| unsafe {
            (FUNCTIONS.get_clock)(s.c, null(), 0, null_mut())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetFloat32", SET, |s| unsafe {
            (FUNCTIONS.set_float32)(s.c, null(), 0, null(), 0)
        }),
        ("fmi3SetFloat64", SET, |s| {
            s.set_float64(&[vr("omega_cmd_y")], &[1.0])
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetInt8", SET, |s| unsafe {
            (FUNCTIONS.set_int8)(s.c, null(), 0, null(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetUInt8", SET, |s| unsafe {
            (FUNCTIONS.set_uint8)(s.c, null(), 0, null(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetInt16", SET, |s| unsafe {
            (FUNCTIONS.set_int16)(s.c, null(), 0, null(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetUInt16", SET, |s| unsafe {
            (FUNCTIONS.set_uint16)(s.c, null(), 0, null(), 0)
        }),
        ("fmi3SetInt32", &[Instantiated, InitializationMode], |s| {
            s.set_int32(&[vr("joint_type")], &[1])
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetUInt32", SET, |s| unsafe {
            (FUNCTIONS.set_uint32)(s.c, null(), 0, null(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetInt64", SET, |s| unsafe {
            (FUNCTIONS.set_int64)(s.c, null(), 0, null(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetUInt64", SET, |s| unsafe {
            (FUNCTIONS.set_uint64)(s.c, null(), 0, null(), 0)
        }),
        ("fmi3SetBoolean", SET, |s| {
            s.set_boolean(&[vr("fire")], &[false])
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetString", SET, |s| unsafe {
            (FUNCTIONS.set_string)(s.c, null(), 0, null(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetBinary", SET, |s| unsafe {
            (FUNCTIONS.set_binary)(s.c, null(), 0, null(), null(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetClock", NEVER, |s| unsafe {
            (FUNCTIONS.set_clock)(s.c, null(), 0, null())
        }),
        ("fmi3GetNumberOfVariableDependencies", NEVER, |s| {
            let mut n = 0;
            // SAFETY: a live instance; pointers NULL only with zero lengths or where the
            // layer must check, else valid for the lengths announced.
            unsafe { (FUNCTIONS.get_number_of_variable_dependencies)(s.c, 100, &mut n) }
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetVariableDependencies", NEVER, |s| unsafe {
            (FUNCTIONS.get_variable_dependencies)(
                s.c,
                100,
                null_mut(),
                null_mut(),
                null_mut(),
                null_mut(),
                0,
            )
        }),
        ("fmi3GetFMUState", ANY, |s| {
            let mut state = null_mut();
            // SAFETY: a live instance; pointers NULL only with zero lengths or where the
            // layer must check, else valid for the lengths announced.
            unsafe { (FUNCTIONS.get_fmu_state)(s.c, &mut state) }
        }),
        ("fmi3SetFMUState", ANY, |s| {
            let state = s.get_state().expect("state");
            s.set_state(state)
        }),
        ("fmi3FreeFMUState", ANY, |s| {
            let mut state = s.get_state().expect("state");
            s.free_state(&mut state)
        }),
        ("fmi3SerializedFMUStateSize", ANY, |s| {
            let state = s.get_state().expect("state");
            let mut size = 0;
            // SAFETY: a live instance; pointers NULL only with zero lengths or where the
            // layer must check, else valid for the lengths announced.
            unsafe { (FUNCTIONS.serialized_fmu_state_size)(s.c, state, &mut size) }
        }),
        ("fmi3SerializeFMUState", ANY, |s| {
            let state = s.get_state().expect("state");
            s.serialize(state).err().unwrap_or(Fmi3Status::Ok)
        }),
        ("fmi3DeserializeFMUState", ANY, |s| {
            let bytes = s.serialize(s.get_state().expect("state")).expect("bytes");
            s.deserialize(&bytes).err().unwrap_or(Fmi3Status::Ok)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetDirectionalDerivative", GET, |s| unsafe {
            (FUNCTIONS.get_directional_derivative)(
                s.c,
                null(),
                0,
                null(),
                0,
                null(),
                0,
                null_mut(),
                0,
            )
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetAdjointDerivative", GET, |s| unsafe {
            (FUNCTIONS.get_adjoint_derivative)(s.c, null(), 0, null(), 0, null(), 0, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3EnterConfigurationMode", NEVER, |s| unsafe {
            (FUNCTIONS.enter_configuration_mode)(s.c)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3ExitConfigurationMode", NEVER, |s| unsafe {
            (FUNCTIONS.exit_configuration_mode)(s.c)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetIntervalDecimal", NEVER, |s| unsafe {
            (FUNCTIONS.get_interval_decimal)(s.c, null(), 0, null_mut(), null_mut())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetIntervalFraction", NEVER, |s| unsafe {
            (FUNCTIONS.get_interval_fraction)(s.c, null(), 0, null_mut(), null_mut(), null_mut())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetShiftDecimal", NEVER, |s| unsafe {
            (FUNCTIONS.get_shift_decimal)(s.c, null(), 0, null_mut())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetShiftFraction", NEVER, |s| unsafe {
            (FUNCTIONS.get_shift_fraction)(s.c, null(), 0, null_mut(), null_mut())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetIntervalDecimal", NEVER, |s| unsafe {
            (FUNCTIONS.set_interval_decimal)(s.c, null(), 0, null())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetIntervalFraction", NEVER, |s| unsafe {
            (FUNCTIONS.set_interval_fraction)(s.c, null(), 0, null(), null())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetShiftDecimal", NEVER, |s| unsafe {
            (FUNCTIONS.set_shift_decimal)(s.c, null(), 0, null())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetShiftFraction", NEVER, |s| unsafe {
            (FUNCTIONS.set_shift_fraction)(s.c, null(), 0, null(), null())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3EvaluateDiscreteStates", NEVER, |s| unsafe {
            (FUNCTIONS.evaluate_discrete_states)(s.c)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3UpdateDiscreteStates", NEVER, |s| unsafe {
            (FUNCTIONS.update_discrete_states)(
                s.c,
                null_mut(),
                null_mut(),
                null_mut(),
                null_mut(),
                null_mut(),
                null_mut(),
            )
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3EnterStepMode", NEVER, |s| unsafe {
            (FUNCTIONS.enter_step_mode)(s.c)
        }),
        (
            "fmi3GetOutputDerivatives",
            &[StepComplete, Terminated, Error],
            // SAFETY: a live instance; pointers NULL only with zero lengths or where the
            // layer must check, else valid for the lengths announced.
            |s| unsafe {
                (FUNCTIONS.get_output_derivatives)(s.c, null(), 0, null(), null_mut(), 0)
            },
        ),
        ("fmi3DoStep", &[StepComplete], |s| s.do_step(0.0, 0.005)),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3EnterContinuousTimeMode", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.enter_continuous_time_mode)(s.c)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3CompletedIntegratorStep", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.completed_integrator_step)(s.c, 1, null_mut(), null_mut())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetTime", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.set_time)(s.c, 0.0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3SetContinuousStates", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.set_continuous_states)(s.c, null(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetContinuousStateDerivatives", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.get_continuous_state_derivatives)(s.c, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetEventIndicators", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.get_event_indicators)(s.c, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetContinuousStates", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.get_continuous_states)(s.c, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetNominalsOfContinuousStates", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.get_nominals_of_continuous_states)(s.c, null_mut(), 0)
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetNumberOfEventIndicators", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.get_number_of_event_indicators)(s.c, null_mut())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3GetNumberOfContinuousStates", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.get_number_of_continuous_states)(s.c, null_mut())
        }),
        // SAFETY: a live instance; pointers NULL only with zero lengths or where the
        // layer must check, else valid for the lengths announced.
        ("fmi3ActivateModelPartition", NEVER, |s| unsafe {
            (OTHER_FUNCTIONS.activate_model_partition)(s.c, 0, 0.0)
        }),
    ]
}

#[test]
fn the_matrix_covers_every_instance_function() {
    let mut listed: Vec<&str> = calls().iter().map(|(n, _, _)| *n).collect();
    listed.extend([
        "fmi3GetVersion",
        "fmi3InstantiateCoSimulation",
        "fmi3InstantiateModelExchange",
        "fmi3InstantiateScheduledExecution",
        "fmi3FreeInstance",
    ]);
    listed.sort_unstable();
    let mut all = [FUNCTION_NAMES, OTHER_FUNCTION_NAMES].concat();
    all.sort_unstable();
    assert_eq!(listed, all);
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
                assert!(
                    log.iter()
                        .all(|r| !r.message.contains("illegal call sequence")),
                    "{name} in {phase:?}: {log:?}"
                );
                match name {
                    // Allowed, but provided nowhere: fmi3Error with the reason.
                    "fmi3GetDirectionalDerivative"
                    | "fmi3GetAdjointDerivative"
                    | "fmi3GetOutputDerivatives" => {
                        assert_eq!(status, Fmi3Status::Error);
                        assert!(log.iter().any(|r| r.message.starts_with(name)), "{log:?}");
                    }
                    _ => assert_eq!(status, Fmi3Status::Ok, "{name} in {phase:?}: {log:?}"),
                }
            } else {
                assert_eq!(status, Fmi3Status::Error, "{name} in {phase:?}");
                let message = format!("{name}:");
                assert!(
                    log.iter()
                        .any(|r| r.status == Fmi3Status::Error && r.message.starts_with(&message)),
                    "{name} in {phase:?} logged {log:?}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 150, "{checked} wrong-state calls checked");
}

#[test]
fn null_pointers_bad_references_types_and_lengths_are_rejected_with_a_message() {
    let s = in_phase(Phase::StepComplete);
    let q_w = [vr("q_w")];
    let mut out = [0.0; 2];
    let mut flag = FMI3_FALSE;
    let mut time = 0.0;
    // SAFETY: a live instance; pointers NULL where the layer must check, else valid for the
    // lengths announced (nValues larger than an array is never read: it is refused first).
    unsafe {
        assert_eq!(
            (FUNCTIONS.get_float64)(s.c, null(), 1, out.as_mut_ptr(), 1),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fmi3GetFloat64: argument valueReferences[] is NULL"));
        assert_eq!(
            (FUNCTIONS.get_float64)(s.c, q_w.as_ptr(), 1, null_mut(), 1),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fmi3GetFloat64: argument values[] is NULL"));
        assert_eq!(
            (FUNCTIONS.get_float64)(s.c, q_w.as_ptr(), 1, out.as_mut_ptr(), 2),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fmi3GetFloat64: nValues = 2 but nValueReferences = 1"));
        assert_eq!(
            (FUNCTIONS.set_float64)(s.c, q_w.as_ptr(), 1, out.as_ptr(), 0),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fmi3SetFloat64: nValues = 0 but nValueReferences = 1"));
        assert_eq!(
            (FUNCTIONS.set_boolean)(s.c, [vr("fire")].as_ptr(), 1, [2u8].as_ptr(), 1),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fire (vr 3) = 2 rejected: an fmi3Boolean is 0"));
        for (event, terminate, early, last) in [
            (
                null_mut(),
                &mut flag as *mut u8,
                &mut flag as *mut u8,
                &mut time as *mut f64,
            ),
            (&mut flag, null_mut(), &mut flag, &mut time),
            (&mut flag, &mut flag, null_mut(), &mut time),
            (&mut flag, &mut flag, &mut flag, null_mut()),
        ] {
            assert_eq!(
                (FUNCTIONS.do_step)(s.c, 0.0, 0.005, 1, event, terminate, early, last),
                Fmi3Status::Error
            );
            assert!(s.logged_error("fmi3DoStep: argument"));
        }
        // Nothing stepped: the FMU is still at t = 0.
        assert_eq!(s.do_step(0.0, 0.005), Fmi3Status::Ok);
        assert_eq!(
            (FUNCTIONS.get_fmu_state)(s.c, null_mut()),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fmi3GetFMUState: argument FMUstate is NULL"));
        assert_eq!(
            (FUNCTIONS.set_fmu_state)(s.c, null_mut()),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fmi3SetFMUState: argument FMUstate is NULL"));
        assert_eq!(
            (FUNCTIONS.serialized_fmu_state_size)(s.c, null_mut(), null_mut()),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fmi3SerializedFMUStateSize"));
        assert_eq!(
            (FUNCTIONS.deserialize_fmu_state)(s.c, null(), 4, &mut null_mut()),
            Fmi3Status::Error
        );
        assert!(s.logged_error("fmi3DeserializeFMUState: argument serializedState is NULL"));
        assert_eq!(
            (FUNCTIONS.set_debug_logging)(s.c, 1, 1, null()),
            Fmi3Status::Error
        );
        assert!(s.logged_error("argument categories[] is NULL"));
        assert_eq!(
            (FUNCTIONS.set_debug_logging)(s.c, 1, 1, [c"logStatusPending".as_ptr()].as_ptr()),
            Fmi3Status::Error
        );
        assert!(s.logged_error("unknown log category \"logStatusPending\""));
    }
    assert_eq!(s.get_float64(&[9999]), Err(Fmi3Status::Error));
    assert!(s.logged_error("unknown value reference 9999"));
    assert_eq!(s.get_float64(&[vr("fire")]), Err(Fmi3Status::Error));
    assert!(s.logged_error("fire (vr 3) is of type Boolean, not Float64"));
    assert_eq!(s.get_int32(&[vr("m_body")]), Err(Fmi3Status::Error));
    assert!(s.logged_error("m_body (vr 201) is of type Float64, not Int32"));
    assert_eq!(s.get_int32(&[TIME_VALUE_REFERENCE]), Err(Fmi3Status::Error));
    assert!(s.logged_error("time (vr 999999) is of type Float64, not Int32"));
    assert_eq!(
        s.set_float64(&[TIME_VALUE_REFERENCE], &[1.0]),
        Fmi3Status::Error
    );
    assert!(s.logged_error("is the independent variable and cannot be set"));
    assert_eq!(s.set_float64(&[vr("q_w")], &[1.0]), Fmi3Status::Error);
    assert!(s.logged_error("q_w (vr 100) has causality output and cannot be set"));
    assert_eq!(s.set_float64(&[vr("m_body")], &[1.0]), Fmi3Status::Error);
    assert!(s.logged_error("m_body (vr 201) (fixed parameter) cannot be set in state StepMode"));
    assert_eq!(
        s.set_float64(&[vr("omega_cmd_y")], &[f64::NAN]),
        Fmi3Status::Error
    );
    assert!(s.logged_error("omega_cmd_y (vr 1) = NaN rejected"));
    // The other types: no variable has them, each value reference refused by name.
    let mut byte = [0u8];
    // SAFETY: arrays of the lengths announced.
    unsafe {
        assert_eq!(
            (FUNCTIONS.get_uint8)(s.c, [vr("fire")].as_ptr(), 1, byte.as_mut_ptr(), 1),
            Fmi3Status::Error
        );
    }
    assert!(s.logged_error(
        "fire (vr 3) is of type Boolean, not UInt8 (this FMU has no UInt8 variables)"
    ));
    // The independent variable reads the communication time.
    assert_eq!(
        s.get_float64(&[TIME_VALUE_REFERENCE, vr("q_w")]).unwrap(),
        vec![0.005, 1.0]
    );
    assert_eq!(s.do_step(0.0, 0.005), Fmi3Status::Error);
    assert!(s.logged_error("currentCommunicationPoint = 0 but the FMU is at t = 0.005"));
}

#[test]
fn unknown_freed_and_fmi2_instances_never_crash() {
    let s = slave();
    let mut flag = FMI3_FALSE;
    let mut time = 0.0;
    let foreign = [0u8; 64].as_ptr() as Fmi3Instance;
    for c in [null_mut(), foreign] {
        // SAFETY: the layer looks instances up and never dereferences them.
        unsafe {
            assert_eq!(
                (FUNCTIONS.do_step)(c, 0.0, 0.005, 1, &mut flag, &mut flag, &mut flag, &mut time),
                Fmi3Status::Error
            );
            assert_eq!((FUNCTIONS.terminate)(c), Fmi3Status::Error);
            (FUNCTIONS.free_instance)(c);
        }
    }
    // An FMI 2.0 instance of the same FMU answers no FMI 3.0 function (and is not freed by
    // fmi3FreeInstance).
    let two = common::slave();
    // SAFETY: as above.
    unsafe {
        assert_eq!(
            (FUNCTIONS.enter_initialization_mode)(two.c, 0, 0.0, 0.0, 0, 0.0),
            Fmi3Status::Error
        );
        (FUNCTIONS.free_instance)(two.c);
    }
    assert!(two
        .logged_error("fmi3EnterInitializationMode: the instance was created by fmi2Instantiate"));
    assert_eq!(two.setup(0.0), harpoon_fmi::fmi2::abi::Fmi2Status::Ok);
    // And the other way round.
    // SAFETY: as above.
    let status = unsafe { (harpoon_plant::fmi2_exports::FUNCTIONS.terminate)(s.c) };
    assert_eq!(status, harpoon_fmi::fmi2::abi::Fmi2Status::Error);
    assert!(
        s.logged_error("fmi2Terminate: the instance was created by fmi3InstantiateCoSimulation")
    );
    // A freed instance is unknown.
    let c = s.c;
    drop(s);
    // SAFETY: as above.
    assert_eq!(unsafe { (FUNCTIONS.reset)(c) }, Fmi3Status::Error);
}

fn real_outputs() -> Vec<u32> {
    harpoon_plant::INFO
        .variables
        .iter()
        .filter(|v| {
            v.causality == harpoon_fmi::Causality::Output
                && v.accessor.base_type() == harpoon_fmi::variables::BaseType::Real
        })
        .map(|v| v.value_reference)
        .collect()
}

fn command(t: f64) -> f64 {
    80.0 * (t * 12.0).sin()
}

/// Steps through FMI 3.0 with a varying command; every real output's bits after each step.
fn run(s: &Slave, t0: f64, steps: usize, h: f64) -> Vec<Vec<u64>> {
    let outputs = real_outputs();
    (0..steps)
        .map(|k| {
            let t = t0 + k as f64 * h;
            assert_eq!(
                s.set_float64(&[vr("omega_cmd_y")], &[command(t)]),
                Fmi3Status::Ok
            );
            let step = s.step(t, h);
            assert_eq!(step.status, Fmi3Status::Ok, "{:?}", s.take_log());
            assert_eq!(step.last_successful_time, t + h);
            s.get_float64(&outputs)
                .unwrap()
                .iter()
                .map(|x| x.to_bits())
                .collect()
        })
        .collect()
}

/// The same through FMI 2.0.
fn run2(s: &harpoon_fmi_testing::fmi2::Slave, steps: usize, h: f64) -> Vec<Vec<u64>> {
    let outputs = real_outputs();
    (0..steps)
        .map(|k| {
            let t = k as f64 * h;
            s.set_real(&[vr("omega_cmd_y")], &[command(t)]);
            s.do_step(t, h);
            s.get_real(&outputs)
                .unwrap()
                .iter()
                .map(|x| x.to_bits())
                .collect()
        })
        .collect()
}

#[test]
fn fmi3_steps_equal_fmi2_steps_bit_for_bit() {
    let h = 0.005;
    let three = slave();
    three.initialize();
    let two = common::slave();
    two.initialize();
    assert_eq!(run(&three, 0.0, 40, h), run2(&two, 40, h));
}

#[test]
fn states_round_trip_get_set_serialize() {
    let h = 0.005;
    let s = slave();
    s.initialize();
    run(&s, 0.0, 20, h);
    let mut state = s.get_state().unwrap();
    let first = run(&s, 20.0 * h, 30, h);
    assert_eq!(s.set_state(state), Fmi3Status::Ok);
    assert_eq!(run(&s, 20.0 * h, 30, h), first);
    let bytes = s.serialize(state).unwrap();
    assert_eq!(s.free_state(&mut state), Fmi3Status::Ok);
    assert!(state.is_null());
    assert_eq!(s.set_state(state), Fmi3Status::Error);
    let e = harpoon_fmi::state_envelope::decode(&bytes).unwrap();
    assert_eq!(e.guid, token());
    // Into a new instance: continues identically.
    let fresh = slave();
    let mut copy = fresh.deserialize(&bytes).unwrap();
    assert_eq!(fresh.set_state(copy), Fmi3Status::Ok);
    assert_eq!(run(&fresh, 20.0 * h, 30, h), first);
    assert_eq!(fresh.free_state(&mut copy), Fmi3Status::Ok);
    // A state of the FMI 2.0 instance (its GUID) is not one of this FMU's FMI 3.0 states.
    let two = common::slave();
    let two_state = two.get_state().unwrap();
    let two_bytes = two.serialize(two_state).unwrap();
    assert!(fresh.deserialize(&two_bytes).is_err());
    assert!(fresh.logged_error("serialized state is for instantiationToken"));
    assert!(fresh.deserialize(&bytes[..bytes.len() - 1]).is_err());
    assert!(fresh.logged_error("checksum mismatch"));
}

#[test]
fn two_instances_on_two_threads_equal_one() {
    let h = 0.005;
    let reference = {
        let s = slave();
        s.initialize();
        run(&s, 0.0, 40, h)
    };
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
fn debug_logging_traces_calls_with_fmi3_names() {
    let s = Slave::instantiate(FUNCTIONS, "plant", token(), true).unwrap();
    s.initialize();
    let log = s.take_log();
    assert!(
        log.iter().any(
            |r| r.category == "logAll" && r.message.starts_with("fmi3EnterInitializationMode(")
        ),
        "{log:?}"
    );
    // SAFETY: one valid category name.
    let status = unsafe { (FUNCTIONS.set_debug_logging)(s.c, 0, 1, [c"logAll".as_ptr()].as_ptr()) };
    assert_eq!(status, Fmi3Status::Ok);
    s.take_log();
    assert_eq!(s.do_step(0.0, 0.005), Fmi3Status::Ok);
    assert!(s.take_log().iter().all(|r| r.category != "logAll"));
}
