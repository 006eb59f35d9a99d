//! Test support (a dev-dependency only): drives an FMU's exported functions from Rust as a
//! master would, capturing every log message. Used by the FMU crates' tests and benchmarks.
//!
//! - [`fmi2`]: an FMI 2.0 instance over an `Fmi2Functions` table (an FMU crate's
//!   `fmi2_exports::FUNCTIONS`); its variadic logger is the bench importer's C trampoline.
//! - [`fmi3`]: an FMI 3.0 instance over an `Fmi3Functions` table (`fmi3_exports::FUNCTIONS`);
//!   FMI 3.0's logger is not variadic, so a Rust function receives the messages directly.

pub mod fmi2;
pub mod fmi3;
pub mod model_descriptions;
