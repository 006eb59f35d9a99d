//! The C ABI of FMI 3.0 Co-Simulation: the crate `harpoon-fmi3-abi`, shared with the bench's
//! importer (C types, [`Fmi3Status`], the function list [`fmi3_functions!`], [`Fmi3Functions`]).
//! Re-exported here so a model crate needs only this crate.

pub use harpoon_fmi3_abi::*;
