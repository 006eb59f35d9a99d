//! What a model implements to be exported as an FMI 2.0 and FMI 3.0 Co-Simulation FMU (function
//! names below are FMI 2.0's; the FMI 3.0 ones are called at the same points).

use crate::variables::ModelInfo;
use serde::{de::DeserializeOwned, Serialize};

/// A failure of the model itself (not of the call): the message names what went wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError(pub String);

impl ModelError {
    /// `invalid parameter NAME = VALUE: EXPECTED`, the parameter named as the FMU's variables
    /// (see [`ModelInfo::parameter_names`](crate::ModelInfo::parameter_names)).
    pub fn invalid_parameter<M>(
        info: &crate::ModelInfo<M>,
        prefixes: &[&str],
        field: &str,
        value: &str,
        expected: &str,
    ) -> ModelError {
        ModelError(format!(
            "invalid parameter {} = {value}: {expected}",
            info.parameter_names(field, prefixes)
        ))
    }
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Why a communication step did not complete.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    /// Only part of the step was computed (`fmi2Discard`): the model is consistent at
    /// `last_successful_time`, which `fmi2GetRealStatus(fmi2LastSuccessfulTime)` reports.
    Discard {
        /// What went wrong.
        message: String,
        /// Time the model reached (s).
        last_successful_time: f64,
    },
    /// The model cannot continue (`fmi2Error`).
    Error(String),
}

/// Messages about model events, logged under `logEvents` after the call.
pub type Events = Vec<String>;

/// A model the shared layer can export ([`crate::export_fmi2!`], [`crate::export_fmi3!`]).
///
/// Call sequence (the layer enforces it): [`Model::new`] at instantiation and `fmi2Reset`;
/// parameters and inputs set through the variable table; [`Model::initialize`] when calculated
/// values are first read in initialization mode and at `fmi2ExitInitializationMode` (again after
/// any parameter changed); then [`Model::do_step`] per `fmi2DoStep`, with inputs set between
/// steps. [`Model::snapshot`]/[`Model::restore`] back `fmi2GetFMUstate`/`fmi2SetFMUstate` and
/// their serialized forms, [`Model::snapshot_kind`] says which instances a state fits.
pub trait Model: Sized + Send + 'static {
    /// Everything needed to continue the simulation bit for bit (parameters, inputs, state).
    type Snapshot: Serialize + DeserializeOwned + Clone + Send + 'static;

    /// The model's static description and variable table.
    fn info() -> &'static ModelInfo<Self>;

    /// A model holding the start values of every variable.
    fn new() -> Self;

    /// Builds the model from its current parameters at `start_time`, validating them; an error
    /// names the offending variable and value.
    fn initialize(&mut self, start_time: f64, events: &mut Events) -> Result<(), ModelError>;

    /// Advances from `time` by `step` with the inputs as set. Only called after a successful
    /// [`Model::initialize`]; `step` is finite and positive.
    fn do_step(&mut self, time: f64, step: f64, events: &mut Events) -> Result<(), StepError>;

    /// Brings calculated values up to date with the current inputs at communication time
    /// `time`, before they are read (for outputs that depend directly on inputs). Only called
    /// once the model is initialized, and not again before a call other than a getter
    /// (`fmi2Get*`, `fmi3Get*`) may have changed the model. The default does nothing.
    fn calculate(&mut self, time: f64) -> Result<(), ModelError> {
        let _ = time;
        Ok(())
    }

    /// Called at `fmi2ExitInitializationMode`, once the model is (re)built: steps follow. Reads
    /// before it are initialization-mode reads. The default does nothing.
    fn start_stepping(&mut self) {}

    /// Called after an `fmi2Set*` call wrote at least one input (whether or not the values
    /// changed): a model whose outputs answer inputs set at the current communication point can
    /// tell them from inputs held since the last step. The default does nothing.
    fn inputs_set(&mut self) {}

    /// The complete state.
    fn snapshot(&self) -> Self::Snapshot;

    /// Whether [`Model::initialize`] has built the model: a state restored in a phase after
    /// initialization mode must have been (checked for deserialized states). The default says
    /// yes.
    fn is_initialized(&self) -> bool {
        true
    }

    /// Restores a state taken by [`Model::snapshot`] (possibly of another instance of the same
    /// model, via serialization). A snapshot read from bytes may have been built by hand: every
    /// value is checked (finite, consistent with the parameters) and an inconsistent one is an
    /// error, with `self` unchanged.
    fn restore(&mut self, snapshot: Self::Snapshot) -> Result<(), ModelError>;

    /// The kind of a snapshot: the structural parameters a state only makes sense with, as FMU
    /// variables (`"joint_type=1"`). A state is restored (`fmi2SetFMUstate`) or deserialized
    /// only into an instance of the same [`Model::state_kind`]; serialized states carry it in
    /// their envelope ([`crate::state_envelope`]). The default, `""`, accepts every state of
    /// the FMU.
    fn snapshot_kind(snapshot: &Self::Snapshot) -> String {
        let _ = snapshot;
        String::new()
    }

    /// The kind of this instance as its parameters stand now: by default the kind of its
    /// [`Model::snapshot`].
    fn state_kind(&self) -> String {
        Self::snapshot_kind(&self.snapshot())
    }
}
