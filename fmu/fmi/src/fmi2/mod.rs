//! FMI 2.0: the C ABI, the exported functions and the generated modelDescription.xml.
//!
//! - [`abi`]: the C ABI (crate `harpoon-fmi2-abi`, shared with the importer).
//! - [`exports`]: every FMI 2.0 Co-Simulation and common function, generic over the model.
//! - [`xml`]: modelDescription.xml (GUID from its content) and documentation/index.html.

pub mod abi;
pub mod exports;
pub mod xml;
