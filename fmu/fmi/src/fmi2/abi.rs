//! The C ABI of FMI 2.0: the crate `harpoon-fmi2-abi`, shared with the bench's importer (C types,
//! [`Fmi2Status`], the function list [`fmi2_functions!`], [`Fmi2Functions`]). Re-exported here so
//! a model crate needs only this crate.

pub use harpoon_fmi2_abi::*;
