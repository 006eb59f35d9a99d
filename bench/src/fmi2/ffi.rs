//! The C ABI of FMI 2.0 as seen from an importer: the crate `harpoon-fmi2-abi` (the one
//! declaration of the headers for both sides) with statuses read as [`Fmi2StatusRaw`], since a
//! foreign FMU may return a value no `fmi2Status` enumerator holds.

pub use harpoon_fmi2_abi::{
    raw_function_types, Fmi2Boolean, Fmi2Byte, Fmi2CallbackAllocateMemory, Fmi2CallbackFreeMemory,
    Fmi2Component, Fmi2ComponentEnvironment, Fmi2FmuState, Fmi2Integer, Fmi2Real, Fmi2StatusRaw,
    Fmi2String, Fmi2ValueReference, FMI2_CO_SIMULATION, FMI2_FALSE, FMI2_LAST_SUCCESSFUL_TIME,
    FMI2_TERMINATED, FMI2_TRUE, FUNCTION_NAMES,
};

/// `fmi2CallbackFunctions` as the importer fills it (the logger receives a raw status).
pub type Fmi2CallbackFunctions = harpoon_fmi2_abi::Fmi2CallbackFunctions<Fmi2StatusRaw>;
/// `fmi2CallbackLogger` (variadic in C: implemented by the C trampoline in `logger.c`).
pub type Fmi2CallbackLogger = harpoon_fmi2_abi::Fmi2CallbackLogger<Fmi2StatusRaw>;
/// The function table of an imported FMU, statuses raw.
pub type Fmi2Functions = harpoon_fmi2_abi::Fmi2Functions<Fmi2StatusRaw>;
/// A function taking only the component (enter/exit initialization, terminate, reset, cancel).
pub type ComponentFn = raw_function_types::fmi2Terminate;
