//! FMI 3.0 Co-Simulation importer, on `harpoon-fmi3-abi` alone: the model description reader,
//! dynamic loading and a checked instance wrapper ([`import`]), the log callback
//! ([`logger`]) and the instance as a [`crate::unit::SimulationUnit`] ([`unit`](mod@unit)). The archive
//! extraction is the FMI 2.0 importer's ([`crate::archive`]).

pub mod import;
pub mod logger;
pub mod model_description;
pub mod unit;

pub use import::{DoStepResult, ImportedFmu, Instance};
pub use logger::LogRecord;
pub use model_description::ModelDescription;
pub use unit::FmuUnit;

/// The one `fmi3Status` enum and a status as an FMU reported it (`harpoon-fmi3-abi`).
pub use harpoon_fmi3_abi::{Fmi3Status, Fmi3StatusRaw};
