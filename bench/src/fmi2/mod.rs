//! FMI 2.0 Co-Simulation importer: archive extraction, model description, dynamic loading and a
//! safe instance wrapper.

pub mod archive;
pub mod ffi;
pub mod import;
pub mod logger;
pub mod model_description;

pub use import::{FmuStateHandle, ImportedFmu, Instance, StepStatus};
pub use logger::LogRecord;
pub use model_description::{
    Causality, ModelDescription, ScalarVariable, Variability, VariableType,
};

/// `fmi2Status` as reported by an FMU (any value outside 0..=5 becomes `Unknown`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fmi2Status {
    /// `fmi2OK`.
    Ok,
    /// `fmi2Warning`.
    Warning,
    /// `fmi2Discard`.
    Discard,
    /// `fmi2Error`.
    Error,
    /// `fmi2Fatal`.
    Fatal,
    /// `fmi2Pending`.
    Pending,
    /// A value that is no `fmi2Status`.
    Unknown(i32),
}

impl Fmi2Status {
    /// Converts the raw C value.
    pub fn from_raw(raw: i32) -> Fmi2Status {
        match raw {
            0 => Fmi2Status::Ok,
            1 => Fmi2Status::Warning,
            2 => Fmi2Status::Discard,
            3 => Fmi2Status::Error,
            4 => Fmi2Status::Fatal,
            5 => Fmi2Status::Pending,
            other => Fmi2Status::Unknown(other),
        }
    }

    /// The C name, e.g. `fmi2Discard`.
    pub fn name(self) -> String {
        match self {
            Fmi2Status::Ok => "fmi2OK".into(),
            Fmi2Status::Warning => "fmi2Warning".into(),
            Fmi2Status::Discard => "fmi2Discard".into(),
            Fmi2Status::Error => "fmi2Error".into(),
            Fmi2Status::Fatal => "fmi2Fatal".into(),
            Fmi2Status::Pending => "fmi2Pending".into(),
            Fmi2Status::Unknown(v) => format!("an invalid fmi2Status ({v})"),
        }
    }
}
