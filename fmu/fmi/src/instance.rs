//! The instance: the Co-Simulation state machine around one [`Model`] (one for both standards:
//! FMI 3.0's Step Mode is FMI 2.0's stepComplete, and the FMUs have no event or configuration
//! mode), the registry that turns the environment's `fmi2Component` / `fmi3Instance` pointers
//! into instances without dereferencing them, and the FMU-state store.
//!
//! Every entry point goes through [`with_instance`]: look the pointer up (an unknown or freed
//! pointer is rejected, never dereferenced), lock the instance, check that the function is
//! allowed in the current [`Phase`] (logging the function's name otherwise), run the body inside
//! `catch_unwind`. A call rejected for a bad argument (wrong state, NULL pointer, unknown value
//! reference, mismatched length, non-finite value) returns `fmi2Error` with a log message and
//! changes nothing; a failure of the model itself moves the instance to the error phase. An
//! instance answers only the functions of the standard it was instantiated in.

use crate::logger::Logger;
use crate::model::{Events, Model};
use crate::status::{Standard, StandardStatus, Status};
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::collections::{BTreeMap, HashMap};
use std::ffi::{c_void, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex, PoisonError, RwLock};

/// The states of the Co-Simulation state machine this layer implements (FMI 2.0 names; FMI 3.0
/// calls `StepComplete` Step Mode, see [`Phase::name`]). Steps are synchronous, so
/// `stepInProgress` and `stepCanceled` never occur.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// After `fmi2Instantiate` or `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// Initialized, ready for `fmi2DoStep`.
    StepComplete,
    /// `fmi2DoStep` returned `fmi2Discard`.
    StepFailed,
    /// After `fmi2Terminate`.
    Terminated,
    /// A call failed in the model; only diagnostics, `fmi2SetFMUstate`, `fmi2Reset` and
    /// `fmi2FreeInstance` make sense.
    Error,
}

impl Phase {
    /// The bit of this phase in a [`Mask`].
    pub const fn bit(self) -> u8 {
        match self {
            Phase::Instantiated => 1,
            Phase::InitializationMode => 2,
            Phase::StepComplete => 4,
            Phase::StepFailed => 8,
            Phase::Terminated => 16,
            Phase::Error => 32,
        }
    }

    /// The state's name in `standard`'s terms, for messages (FMI 2.0: the variant's name).
    pub fn name(self, standard: Standard) -> &'static str {
        match (standard, self) {
            (Standard::Fmi3, Phase::StepComplete) => "StepMode",
            (Standard::Fmi3, Phase::StepFailed) => "StepMode after a discarded step",
            (_, Phase::Instantiated) => "Instantiated",
            (_, Phase::InitializationMode) => "InitializationMode",
            (_, Phase::StepComplete) => "StepComplete",
            (_, Phase::StepFailed) => "StepFailed",
            (_, Phase::Terminated) => "Terminated",
            (_, Phase::Error) => "Error",
        }
    }

    /// Every phase.
    pub const ALL: [Phase; 6] = [
        Phase::Instantiated,
        Phase::InitializationMode,
        Phase::StepComplete,
        Phase::StepFailed,
        Phase::Terminated,
        Phase::Error,
    ];
}

/// A set of phases in which a function may be called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask(pub u8);

impl Mask {
    /// Whether `phase` is in the set.
    pub fn contains(self, phase: Phase) -> bool {
        self.0 & phase.bit() != 0
    }

    /// The phases of the set, for messages.
    pub fn describe(self, standard: Standard) -> String {
        Phase::ALL
            .iter()
            .filter(|p| self.contains(**p))
            .map(|p| p.name(standard))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Allowed phases per function (FMI 2.0 section 4.2.4, FMI 3.0 section 4.2, Co-Simulation state
/// machines).
pub mod masks {
    use super::{Mask, Phase::*};

    const fn of(phases: &[super::Phase]) -> Mask {
        let mut bits = 0;
        let mut i = 0;
        while i < phases.len() {
            bits |= phases[i].bit();
            i += 1;
        }
        Mask(bits)
    }

    /// Every phase.
    pub const ANY: Mask = of(&[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ]);
    /// `fmi2SetupExperiment`, `fmi2EnterInitializationMode`, `fmi3EnterInitializationMode`.
    pub const INSTANTIATED: Mask = of(&[Instantiated]);
    /// `fmi2ExitInitializationMode`.
    pub const INITIALIZATION_MODE: Mask = of(&[InitializationMode]);
    /// `fmi2Terminate`.
    pub const TERMINATE: Mask = of(&[StepComplete, StepFailed]);
    /// `fmi2GetReal` and the other getters, `fmi2GetDirectionalDerivative`.
    pub const GET: Mask = of(&[
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ]);
    /// `fmi2SetReal` and the other setters (each variable is checked further).
    pub const SET: Mask = of(&[Instantiated, InitializationMode, StepComplete]);
    /// `fmi2SetRealInputDerivatives`.
    pub const SET_INPUT_DERIVATIVES: Mask = of(&[Instantiated, InitializationMode, StepComplete]);
    /// `fmi2GetRealOutputDerivatives`, `fmi3GetOutputDerivatives`.
    pub const GET_OUTPUT_DERIVATIVES: Mask = of(&[StepComplete, StepFailed, Terminated, Error]);
    /// `fmi2DoStep`, `fmi3DoStep`.
    pub const DO_STEP: Mask = of(&[StepComplete]);
    /// `fmi2CancelStep`: only while a step is in progress, which never happens here.
    pub const CANCEL_STEP: Mask = Mask(0);
    /// `fmi2GetStatus` and its typed variants.
    pub const GET_STATUS: Mask = of(&[StepComplete, StepFailed, Terminated]);
}

/// A rejected or failed call: the status to return and the message to log.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// [`Status::Error`] or [`Status::Discard`].
    pub status: Status,
    /// What was wrong, naming the argument or variable and the value.
    pub message: String,
    /// Whether the instance moves to [`Phase::Error`] (model failures) or stays (bad calls).
    pub enter_error_phase: bool,
}

impl Failure {
    /// A rejected call: `fmi2Error`, nothing changed.
    pub fn rejected(message: impl Into<String>) -> Self {
        Failure {
            status: Status::Error,
            message: message.into(),
            enter_error_phase: false,
        }
    }

    /// A model failure: `fmi2Error`, the instance enters the error phase.
    pub fn model(message: impl Into<String>) -> Self {
        Failure {
            status: Status::Error,
            message: message.into(),
            enter_error_phase: true,
        }
    }

    /// `fmi2Discard` (the phase is set by the caller).
    pub fn discard(message: impl Into<String>) -> Self {
        Failure {
            status: Status::Discard,
            message: message.into(),
            enter_error_phase: false,
        }
    }
}

/// What a function body returns: a status (usually [`Status::Ok`]) or a failure to log.
pub type CallResult = Result<Status, Failure>;

/// A saved FMU state: the layer's part and the model's snapshot. Its serialized form is the
/// payload of a [`crate::state_envelope`], which carries the GUID and the kind.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SavedState<S> {
    /// Phase at saving.
    pub phase: Phase,
    /// Communication time (s).
    pub time: f64,
    /// `startTime` of `fmi2SetupExperiment`.
    pub start_time: f64,
    /// `stopTime`, if defined.
    pub stop_time: Option<f64>,
    /// Whether parameters changed since the model was last initialized.
    pub dirty: bool,
    /// The model's state.
    pub model: S,
}

impl<S> SavedState<S> {
    /// Checks the layer's part of a state read from bytes: finite times, and no pending
    /// re-initialization in a phase after initialization.
    pub fn check(&self) -> Result<(), String> {
        for (name, t) in [("time", self.time), ("startTime", self.start_time)] {
            if !t.is_finite() {
                return Err(format!("the state's {name} = {t} is not finite"));
            }
        }
        if let Some(stop) = self.stop_time.filter(|t| !t.is_finite()) {
            return Err(format!("the state's stopTime = {stop} is not finite"));
        }
        let stepping = matches!(
            self.phase,
            Phase::StepComplete | Phase::StepFailed | Phase::Terminated
        );
        if stepping && self.dirty {
            return Err(format!(
                "the state is in phase {:?} but marked as not initialized",
                self.phase
            ));
        }
        Ok(())
    }
}

/// One FMU instance.
pub struct Instance<M: Model> {
    /// The instance's logger.
    pub logger: Logger,
    /// Current phase.
    pub phase: Phase,
    /// Current communication time (s).
    pub time: f64,
    /// `startTime` (s).
    pub start_time: f64,
    /// `stopTime` (s), if defined.
    pub stop_time: Option<f64>,
    /// Parameters or inputs changed since the last [`Model::initialize`] (or never initialized).
    pub dirty: bool,
    /// [`Model::calculate`] ran, and only getters were called since: the calculated values are
    /// up to date and the next get need not run it again ([`crate::calls::prepare_get`]).
    pub calculated: bool,
    /// The model.
    pub model: M,
    /// Strings handed out by the last `fmi2GetString`, kept alive until the next one.
    pub strings: Vec<CString>,
    /// Saved FMU states, keyed by the address handed to the environment.
    pub states: HashMap<usize, Box<SavedState<M::Snapshot>>>,
}

impl<M: Model> Instance<M> {
    /// A fresh instance in [`Phase::Instantiated`].
    pub fn new(logger: Logger) -> Self {
        Instance {
            logger,
            phase: Phase::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            dirty: true,
            calculated: false,
            model: M::new(),
            strings: Vec::new(),
            states: HashMap::new(),
        }
    }

    /// Runs [`Model::initialize`] if parameters changed since the last run; logs its events.
    pub fn ensure_initialized(&mut self, function: &str) -> Result<(), Failure> {
        if !self.dirty {
            return Ok(());
        }
        let mut events = Events::new();
        let result = self.model.initialize(self.start_time, &mut events);
        self.log_events(&events);
        match result {
            Ok(()) => {
                self.dirty = false;
                Ok(())
            }
            Err(e) => Err(Failure::rejected(format!(
                "{function}: the model cannot be initialized: {e}"
            ))),
        }
    }

    /// Logs model events under `logEvents`.
    pub fn log_events(&self, events: &Events) {
        for e in events {
            self.logger.event(e);
        }
    }

    /// The layer's state plus the model's snapshot.
    pub fn save(&self) -> SavedState<M::Snapshot> {
        SavedState {
            phase: self.phase,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            dirty: self.dirty,
            model: self.model.snapshot(),
        }
    }

    /// Checks that a state of kind `kind` (see [`Model::snapshot_kind`]) may be restored into
    /// this instance: its kind must be the instance's.
    pub fn check_kind(&self, kind: &str) -> Result<(), Failure> {
        let own = self.model.state_kind();
        if kind == own {
            Ok(())
        } else {
            Err(Failure::rejected(format!(
                "state for {} given to an instance with {} (set the same structural \
                 parameters first)",
                describe_kind(kind),
                describe_kind(&own)
            )))
        }
    }

    /// Restores a saved state: its kind must be this instance's, the model validates its part.
    /// On failure nothing changes.
    pub fn load(&mut self, saved: &SavedState<M::Snapshot>) -> Result<(), Failure> {
        self.check_kind(&M::snapshot_kind(&saved.model))?;
        saved.check().map_err(Failure::rejected)?;
        self.model
            .restore(saved.model.clone())
            .map_err(|e| Failure::rejected(format!("the FMU state cannot be restored: {e}")))?;
        self.phase = saved.phase;
        self.time = saved.time;
        self.start_time = saved.start_time;
        self.stop_time = saved.stop_time;
        self.dirty = saved.dirty;
        Ok(())
    }
}

/// A kind for messages: `"(no kind)"` for the empty kind.
pub fn describe_kind(kind: &str) -> &str {
    if kind.is_empty() {
        "(no kind)"
    } else {
        kind
    }
}

/// A registered instance, type-erased so one registry serves every model type.
type Entry = Arc<dyn Any + Send + Sync>;

/// Live instances by the address handed out as `fmi2Component`. The address is only a key: an
/// instance is reached through its `Arc`, so a freed or foreign pointer is never dereferenced,
/// and a call in flight keeps its instance alive even if another thread frees it. A B-tree: a
/// few pointer comparisons per call for the handful of live instances, where a hash map would
/// spend more on hashing the key than the rest of the lookup.
static REGISTRY: RwLock<BTreeMap<usize, Entry>> = RwLock::new(BTreeMap::new());

/// Registers a new instance and returns its `fmi2Component` / `fmi3Instance`.
pub fn register<M: Model>(instance: Instance<M>) -> *mut c_void {
    let entry: Arc<Mutex<Instance<M>>> = Arc::new(Mutex::new(instance));
    let key = Arc::as_ptr(&entry) as usize;
    let mut registry = REGISTRY.write().unwrap_or_else(PoisonError::into_inner);
    registry.insert(key, entry);
    key as *mut c_void
}

/// The instance behind `c`, if `c` is a live instance of model `M`.
#[inline]
pub fn lookup<M: Model>(c: *mut c_void) -> Option<Arc<Mutex<Instance<M>>>> {
    if c.is_null() {
        return None;
    }
    let registry = REGISTRY.read().unwrap_or_else(PoisonError::into_inner);
    let entry = registry.get(&(c as usize))?.clone();
    drop(registry);
    entry.downcast::<Mutex<Instance<M>>>().ok()
}

/// Removes `c` from the registry; returns the instance if it was a live instance of `M`.
pub fn unregister<M: Model>(c: *mut c_void) -> Option<Arc<Mutex<Instance<M>>>> {
    let instance = lookup::<M>(c)?;
    let mut registry = REGISTRY.write().unwrap_or_else(PoisonError::into_inner);
    registry.remove(&(c as usize));
    Some(instance)
}

/// The text of a panic payload.
pub fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Whether the FMI function `function` (`fmi2...` or `fmi3...`) only reads: the getters
/// (`fmi2Get*`, `fmi3Get*`: values, states, status, derivatives) change nothing in the model,
/// every other function may. (FMI 3.0's `fmi3GetClock` resets a clock; this layer has no
/// clocks and refuses it.)
#[inline]
fn reads_only(function: &str) -> bool {
    function.as_bytes().get(4..7) == Some(b"Get")
}

/// Runs one FMI function for the instance behind `c`: lookup, lock, trace under `logAll`,
/// standard check (`S`'s), phase check against `allowed`, then `body` inside `catch_unwind`.
/// Failures are logged as `"<function>: <message>"`; a panic puts the instance into the error
/// phase.
#[inline]
pub fn with_instance<M: Model, S: StandardStatus>(
    c: *mut c_void,
    function: &'static str,
    allowed: Mask,
    trace: impl FnOnce() -> String,
    body: impl FnOnce(&mut Instance<M>) -> CallResult,
) -> S {
    S::from_status(run_call::<M>(
        c,
        S::STANDARD,
        function,
        allowed,
        trace,
        body,
    ))
}

/// [`with_instance`] in the layer's own [`Status`].
#[inline]
fn run_call<M: Model>(
    c: *mut c_void,
    standard: Standard,
    function: &'static str,
    allowed: Mask,
    trace: impl FnOnce() -> String,
    body: impl FnOnce(&mut Instance<M>) -> CallResult,
) -> Status {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        // An unknown pointer has no logger to report to: the status is all we can give.
        let Some(entry) = lookup::<M>(c) else {
            return Status::Error;
        };
        let mut guard = entry.lock().unwrap_or_else(PoisonError::into_inner);
        let instance = &mut *guard;
        if instance.logger.standard() != standard {
            let made_by = match instance.logger.standard() {
                Standard::Fmi2 => "fmi2Instantiate",
                Standard::Fmi3 => "fmi3InstantiateCoSimulation",
            };
            instance.logger.status(
                Status::Error,
                &format!(
                    "{function}: the instance was created by {made_by}: call that standard's \
                     functions"
                ),
            );
            return Status::Error;
        }
        if instance.logger.traces_calls() {
            instance.logger.trace(&format!("{function}({})", trace()));
        }
        if !allowed.contains(instance.phase) {
            let message = if allowed.0 == 0 {
                format!(
                    "{function}: illegal call sequence: not allowed in state {} (only while an \
                     asynchronous step is in progress, which this FMU never has)",
                    instance.phase.name(standard)
                )
            } else {
                format!(
                    "{function}: illegal call sequence: not allowed in state {} (allowed in: {})",
                    instance.phase.name(standard),
                    allowed.describe(standard)
                )
            };
            instance.logger.status(Status::Error, &message);
            return Status::Error;
        }
        if !reads_only(function) {
            instance.calculated = false;
        }
        match body(instance) {
            Ok(status) => status,
            Err(failure) => {
                if failure.enter_error_phase {
                    instance.phase = Phase::Error;
                }
                let message = if failure.message.starts_with(function) {
                    failure.message
                } else {
                    format!("{function}: {}", failure.message)
                };
                instance.logger.status(failure.status, &message);
                failure.status
            }
        }
    }));
    match outcome {
        Ok(status) => status,
        Err(payload) => {
            let message = panic_message(payload.as_ref());
            // The panic left the instance's lock poisoned; the instance is consistent enough to
            // log and to be reset or freed.
            let report = catch_unwind(AssertUnwindSafe(|| {
                if let Some(entry) = lookup::<M>(c) {
                    let mut instance = entry.lock().unwrap_or_else(PoisonError::into_inner);
                    instance.phase = Phase::Error;
                    instance.logger.status(
                        Status::Error,
                        &format!(
                            "{function}: internal error (panic: {message}); the instance is in \
                             the error state: call {}",
                            match standard {
                                Standard::Fmi2 => "fmi2Reset or fmi2FreeInstance",
                                Standard::Fmi3 => "fmi3Reset or fmi3FreeInstance",
                            }
                        ),
                    );
                }
            }));
            drop(report);
            Status::Error
        }
    }
}
