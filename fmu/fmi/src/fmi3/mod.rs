//! FMI 3.0 Co-Simulation: the C ABI, the exported functions and the generated
//! modelDescription.xml.
//!
//! - [`abi`]: the C ABI (crate `harpoon-fmi3-abi`, shared with the importer).
//! - [`exports`]: every FMI 3.0 Co-Simulation and common function, generic over the model.
//! - [`xml`]: modelDescription.xml (instantiation token from its content) and
//!   documentation/index.html.

pub mod abi;
pub mod exports;
pub mod xml;
