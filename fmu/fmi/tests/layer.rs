//! The shared layer with a tiny test model exercising what the Harpoon FMUs rarely reach: String
//! variables, a discarded step (stepFailed state), a panic inside the model (caught at the C
//! boundary, instance in the error state, recoverable by fmi2Reset), through FMI 2.0 and FMI 3.0,
//! and when the layer runs the model's `calculate`.

use harpoon_fmi::fmi2::abi::*;
use harpoon_fmi::fmi2::xml;
use harpoon_fmi::*;
use harpoon_fmi_testing::fmi2::Slave;
use serde::{Deserialize, Serialize};

/// Counts steps; `mode` "discard" discards the next step halfway, "panic" panics in it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Probe {
    mode: String,
    gain: f64,
    count: Option<f64>,
    /// `Model::calculate` calls so far.
    calculations: u32,
}

type P = Probe;

static VARIABLES: &[Variable<Probe>] = &[
    Variable {
        name: "mode",
        value_reference: 0,
        description: "What the next step does",
        causality: Causality::Input,
        variability: Variability::Discrete,
        initial: None,
        unit: None,
        accessor: Accessor::String {
            get: |m: &P| Some(m.mode.clone()),
            set: Some(|m: &mut P, s: &str| m.mode = s.to_string()),
        },
    },
    real_parameter!(P, "gain", 1, None, "Count increment per second", m => m.gain),
    real_output!(P, "count", 2, Continuous, None, "Integrated gain", m => m.count),
    real_output!(P, "calculations", 3, Discrete, None, "Model::calculate calls so far", m => Some(f64::from(m.calculations))),
];

static INFO: ModelInfo<Probe> = ModelInfo::new(
    "probe",
    "Test model",
    "1",
    &[],
    DefaultExperiment {
        start_time: 0.0,
        stop_time: 1.0,
        step_size: 0.1,
    },
    VARIABLES,
    &[],
    "",
);

impl Model for Probe {
    type Snapshot = Probe;
    fn info() -> &'static ModelInfo<Self> {
        &INFO
    }
    fn new() -> Self {
        Probe {
            mode: "normal".into(),
            gain: 1.0,
            count: None,
            calculations: 0,
        }
    }
    fn initialize(&mut self, _start: f64, _events: &mut Events) -> Result<(), ModelError> {
        self.count = Some(0.0);
        Ok(())
    }
    fn do_step(&mut self, time: f64, step: f64, _events: &mut Events) -> Result<(), StepError> {
        match self.mode.as_str() {
            "panic" => panic!("probe asked to panic"),
            "discard" => {
                *self.count.as_mut().unwrap() += 0.5 * step * self.gain;
                Err(StepError::Discard {
                    message: "halfway".into(),
                    last_successful_time: time + 0.5 * step,
                })
            }
            _ => {
                *self.count.as_mut().unwrap() += step * self.gain;
                Ok(())
            }
        }
    }
    fn calculate(&mut self, _time: f64) -> Result<(), ModelError> {
        self.calculations += 1;
        Ok(())
    }
    fn snapshot(&self) -> Probe {
        self.clone()
    }
    fn restore(&mut self, s: Probe) -> Result<(), ModelError> {
        *self = s;
        Ok(())
    }
}

export_fmi2!(crate::Probe);
export_fmi3!(crate::Probe);

fn probe() -> Slave {
    let s = Slave::instantiate(
        fmi2_exports::FUNCTIONS,
        "probe",
        xml::guid::<Probe>(),
        false,
    )
    .unwrap();
    s.initialize();
    s
}

fn set_mode(s: &Slave, mode: &std::ffi::CStr) -> Fmi2Status {
    let value = [mode.as_ptr()];
    // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
    // pointers valid for the lengths announced, or NULL where the layer checks for it.
    unsafe { (s.f.set_string)(s.c, [0u32].as_ptr(), 1, value.as_ptr()) }
}

#[test]
fn strings_round_trip() {
    let s = probe();
    assert_eq!(set_mode(&s, c"something"), Fmi2Status::Ok);
    let mut out: [Fmi2String; 1] = [std::ptr::null()];
    assert_eq!(
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe { (s.f.get_string)(s.c, [0u32].as_ptr(), 1, out.as_mut_ptr()) },
        Fmi2Status::Ok
    );
    // SAFETY: the FMU returns a NUL-terminated string (static, or kept until its next call).
    assert_eq!(unsafe { std::ffi::CStr::from_ptr(out[0]) }, c"something");
    assert!(xml::model_description::<Probe>().contains("<String start=\"normal\"/>"));
}

#[test]
fn a_discarded_step_enters_step_failed_with_the_last_successful_time() {
    let s = probe();
    assert_eq!(s.do_step(0.0, 0.1), Fmi2Status::Ok);
    let saved = s.get_state().unwrap();
    assert_eq!(set_mode(&s, c"discard"), Fmi2Status::Ok);
    assert_eq!(s.do_step(0.1, 0.1), Fmi2Status::Discard);
    assert!(s
        .take_log()
        .iter()
        .any(|r| r.status == Fmi2Status::Discard && r.message.contains("halfway")));
    let mut t = 0.0;
    assert_eq!(
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe { (s.f.get_real_status)(s.c, FMI2_LAST_SUCCESSFUL_TIME, &mut t) },
        Fmi2Status::Ok
    );
    assert!((t - 0.15).abs() < 1e-12, "{t}");
    let mut terminated = 1;
    assert_eq!(
        // SAFETY: a live instance (or a handle the layer looks up, never dereferences);
        // pointers valid for the lengths announced, or NULL where the layer checks for it.
        unsafe { (s.f.get_boolean_status)(s.c, FMI2_TERMINATED, &mut terminated) },
        Fmi2Status::Ok
    );
    assert_eq!(terminated, FMI2_FALSE);
    // stepFailed: no further step, outputs readable, restart from a saved state.
    assert_eq!(s.do_step(0.15, 0.1), Fmi2Status::Error);
    assert!(s.logged_error("StepFailed"));
    assert!(s.get_real(&[2]).is_ok());
    assert_eq!(s.set_state(saved), Fmi2Status::Ok);
    assert_eq!(s.do_step(0.1, 0.1), Fmi2Status::Ok);
    assert_eq!(s.get_real(&[2]).unwrap(), vec![0.2]);
}

#[test]
fn a_panic_in_the_model_is_an_error_not_a_crash() {
    let s = probe();
    assert_eq!(set_mode(&s, c"panic"), Fmi2Status::Ok);
    assert_eq!(s.do_step(0.0, 0.1), Fmi2Status::Error);
    assert!(s.logged_error("internal error (panic: probe asked to panic)"));
    assert_eq!(s.do_step(0.0, 0.1), Fmi2Status::Error);
    assert!(s.logged_error("illegal call sequence: not allowed in state Error"));
    assert_eq!(s.reset(), Fmi2Status::Ok);
    s.initialize();
    assert_eq!(s.do_step(0.0, 0.1), Fmi2Status::Ok);
}

fn probe3() -> harpoon_fmi_testing::fmi3::Slave {
    let s = harpoon_fmi_testing::fmi3::Slave::instantiate(
        fmi3_exports::FUNCTIONS,
        "probe",
        harpoon_fmi::fmi3::xml::instantiation_token::<Probe>(),
        false,
    )
    .unwrap();
    s.initialize();
    s
}

fn set_mode3(s: &harpoon_fmi_testing::fmi3::Slave, mode: &std::ffi::CStr) -> Fmi3Status {
    let value = [mode.as_ptr()];
    // SAFETY: a live instance; arrays of one element.
    unsafe { (s.f.set_string)(s.c, [0u32].as_ptr(), 1, value.as_ptr(), 1) }
}

use harpoon_fmi::fmi3::abi::{Fmi3Status, Fmi3String, FMI3_FALSE};

#[test]
fn fmi3_strings_round_trip_and_start_as_a_child_element() {
    let s = probe3();
    assert_eq!(set_mode3(&s, c"something"), Fmi3Status::Ok);
    let mut out: [Fmi3String; 1] = [std::ptr::null()];
    assert_eq!(
        // SAFETY: a live instance; arrays of one element.
        unsafe { (s.f.get_string)(s.c, [0u32].as_ptr(), 1, out.as_mut_ptr(), 1) },
        Fmi3Status::Ok
    );
    // SAFETY: the FMU returns a NUL-terminated string kept until its next string read.
    assert_eq!(unsafe { std::ffi::CStr::from_ptr(out[0]) }, c"something");
    let xml = harpoon_fmi::fmi3::xml::model_description::<Probe>();
    assert!(xml.contains("<Start value=\"normal\"/>"), "{xml}");
}

#[test]
fn fmi3_discarded_step_reports_the_last_successful_time() {
    let s = probe3();
    assert_eq!(s.do_step(0.0, 0.1), Fmi3Status::Ok);
    let saved = s.get_state().unwrap();
    assert_eq!(set_mode3(&s, c"discard"), Fmi3Status::Ok);
    let step = s.step(0.1, 0.1);
    assert_eq!(step.status, Fmi3Status::Discard);
    assert!((step.last_successful_time - 0.15).abs() < 1e-12, "{step:?}");
    assert_eq!(
        (
            step.event_handling_needed,
            step.terminate_simulation,
            step.early_return
        ),
        (FMI3_FALSE, FMI3_FALSE, FMI3_FALSE)
    );
    assert!(s
        .take_log()
        .iter()
        .any(|r| r.status == Fmi3Status::Discard && r.message.contains("halfway")));
    // After the discard: no further step, outputs readable, restart from a saved state.
    assert_eq!(s.do_step(0.15, 0.1), Fmi3Status::Error);
    assert!(s.logged_error("StepMode after a discarded step"));
    assert!(s.get_float64(&[2]).is_ok());
    assert_eq!(s.terminate(), Fmi3Status::Ok);
    assert_eq!(s.set_state(saved), Fmi3Status::Ok);
    assert_eq!(s.do_step(0.1, 0.1), Fmi3Status::Ok);
    assert_eq!(s.get_float64(&[2]).unwrap(), vec![0.2]);
}

#[test]
fn fmi3_panic_in_the_model_is_an_error_not_a_crash() {
    let s = probe3();
    assert_eq!(set_mode3(&s, c"panic"), Fmi3Status::Ok);
    assert_eq!(s.do_step(0.0, 0.1), Fmi3Status::Error);
    assert!(s.logged_error("internal error (panic: probe asked to panic)"));
    assert_eq!(s.do_step(0.0, 0.1), Fmi3Status::Error);
    assert!(s.logged_error("illegal call sequence: not allowed in state Error"));
    assert_eq!(s.reset(), Fmi3Status::Ok);
    s.initialize();
    assert_eq!(s.do_step(0.0, 0.1), Fmi3Status::Ok);
}

/// The layer runs `calculate` before the first read after any call but a getter, and not for
/// reads that follow only reads (values, a saved state): FMI 2.0 and FMI 3.0.
#[test]
fn calculate_runs_once_per_change_of_the_model() {
    let s = probe();
    let calculations = |s: &Slave| s.get_real(&[3]).unwrap()[0];
    // Reads, then reads again: one calculation.
    s.get_real(&[2]).unwrap();
    let first = calculations(&s);
    s.get_real(&[2, 3]).unwrap();
    let saved = s.get_state().unwrap();
    assert_eq!(calculations(&s), first, "only reads since");
    // Each call that may change the model: an input set, a step, a restored state.
    assert_eq!(set_mode(&s, c"normal"), Fmi2Status::Ok);
    assert_eq!(calculations(&s), first + 1.0, "after a set");
    assert_eq!(calculations(&s), first + 1.0);
    assert_eq!(s.do_step(0.0, 0.1), Fmi2Status::Ok);
    assert_eq!(calculations(&s), first + 2.0, "after a step");
    assert_eq!(s.set_state(saved), Fmi2Status::Ok);
    // The restored model counted as it was when saved (`first`), then calculated again.
    assert_eq!(calculations(&s), first + 1.0, "after a restore");

    // FMI 3.0: the same rule.
    let s = probe3();
    let calculations = |s: &harpoon_fmi_testing::fmi3::Slave| s.get_float64(&[3]).unwrap()[0];
    s.get_float64(&[2]).unwrap();
    let first = calculations(&s);
    assert_eq!(calculations(&s), first, "only reads since");
    assert_eq!(set_mode3(&s, c"normal"), Fmi3Status::Ok);
    assert_eq!(calculations(&s), first + 1.0, "after a set");
    assert_eq!(s.do_step(0.0, 0.1), Fmi3Status::Ok);
    assert_eq!(calculations(&s), first + 2.0, "after a step");
}
