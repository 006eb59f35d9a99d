//! FMI 2.0 Co-Simulation importer: archive extraction, model description, dynamic loading and a
//! safe instance wrapper.

/// The archive extraction both importers share ([`crate::archive`]).
pub use crate::archive;
pub mod ffi;
pub mod import;
pub mod logger;
pub mod model_description;

pub use import::{FmuStateHandle, ImportedFmu, Instance, StepStatus};
pub use logger::LogRecord;
pub use model_description::{
    Causality, Initial, ModelDescription, ScalarVariable, Variability, VariableType,
};

/// The one `fmi2Status` enum (`harpoon-fmi2-abi`), and a status as an FMU reported it: the raw
/// C value, converted with [`Fmi2StatusRaw::known`] (`None`: a value that is no `fmi2Status`).
pub use harpoon_fmi2_abi::{Fmi2Status, Fmi2StatusRaw};
