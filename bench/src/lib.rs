//! Harpoon bench: FMI 2.0 and 3.0 Co-Simulation importers ([`fmi2`], [`fmi3`], either through
//! [`fmu::Fmu`]), a unit interface ([`unit`](mod@unit)) that
//! imported FMUs and the hardware-in-the-loop unit ([`hil`]) implement, a fixed-step master ([`master`]), TOML
//! system files ([`system`]), observers that record and summarise ([`observer`]), runs of
//! systems and single FMUs ([`run`]), parallel Monte Carlo sweeps ([`sweep`]) and the HIL
//! pre-flight check ([`preflight`]).
//! The CLI is `harpoon-bench` (`src/main.rs`); see `bench/README.md`.

pub mod archive;
pub mod compare;
pub mod error;
pub mod figures;
pub mod fit;
pub mod fmi2;
pub mod fmi3;
pub mod fmu;
pub mod hil;
pub mod master;
pub mod observer;
pub mod preflight;
pub mod report;
pub mod run;
pub mod ssp;
pub mod stop;
pub mod sweep;
pub mod system;
pub mod unit;

pub use error::{Error, Result};
