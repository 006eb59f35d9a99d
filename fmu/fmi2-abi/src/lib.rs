//! The C ABI of FMI 2.0 Co-Simulation, declared once for both sides: the FMUs' export layer
//! (`harpoon-fmi`) and the bench's importer. Written by hand from the official headers
//! `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h` (FMI 2.0.1, "default" platform); a C test
//! compiles against those headers and links against the FMUs, and this crate's tests check
//! struct sizes and offsets.
//!
//! - the C types and constants (below);
//! - [`Fmi2Status`], the one status enum, and [`Fmi2StatusRaw`], a status as an importer receives
//!   it (any integer);
//! - [`Causality`], [`Variability`], [`Initial`]: the variable attributes of modelDescription.xml;
//! - [`fmi2_functions!`]: every function an FMI 2.0 Co-Simulation FMU exports, each declared once
//!   (C name, field name, parameters, result), and what this crate expands it into: the
//!   function-pointer types ([`function_types`]), the names ([`FUNCTION_NAMES`]) and the function
//!   table ([`Fmi2Functions`], with [`Fmi2Functions::resolve`] for importers). The export layer
//!   expands the same list into the `#[no_mangle]` wrappers.
//!
//! Enumerations that arrive *from* the environment (`fmi2Type`, `fmi2StatusKind`) are taken as
//! plain `c_int`: a Rust enum holding a value outside its variants would be undefined behaviour.
//! For the same reason the types that carry a status are generic over it: an FMU returns
//! [`Fmi2Status`] (the default), an importer reads [`Fmi2StatusRaw`].

use std::ffi::{c_char, c_int, c_uint, c_void};

mod functions;
mod variables;

pub use functions::{function_types, raw_function_types, Fmi2Functions, FUNCTION_NAMES};
pub use variables::{Causality, Initial, Variability};

/// `fmi2Component`: an opaque pointer to an instance.
pub type Fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the environment's opaque pointer, handed back to callbacks.
pub type Fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: an opaque pointer to a saved FMU state.
pub type Fmi2FmuState = *mut c_void;
/// `fmi2ValueReference`.
pub type Fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type Fmi2Real = f64;
/// `fmi2Integer`.
pub type Fmi2Integer = c_int;
/// `fmi2Boolean` (`fmi2True` = 1, `fmi2False` = 0).
pub type Fmi2Boolean = c_int;
/// `fmi2Char`.
pub type Fmi2Char = c_char;
/// `fmi2String`: a NUL-terminated UTF-8 string.
pub type Fmi2String = *const c_char;
/// `fmi2Byte`.
pub type Fmi2Byte = c_char;

/// `fmi2True`.
pub const FMI2_TRUE: Fmi2Boolean = 1;
/// `fmi2False`.
pub const FMI2_FALSE: Fmi2Boolean = 0;
/// `fmi2TypesPlatform`, returned by `fmi2GetTypesPlatform`.
pub const FMI2_TYPES_PLATFORM: &std::ffi::CStr = c"default";
/// `fmi2Version`, returned by `fmi2GetVersion`.
pub const FMI2_VERSION: &std::ffi::CStr = c"2.0";

/// `fmi2Status`. An FMU returns it; an importer receives an [`Fmi2StatusRaw`] and converts it
/// with [`Fmi2StatusRaw::known`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Fmi2Status {
    /// `fmi2OK`.
    Ok = 0,
    /// `fmi2Warning`.
    Warning = 1,
    /// `fmi2Discard`.
    Discard = 2,
    /// `fmi2Error`.
    Error = 3,
    /// `fmi2Fatal`.
    Fatal = 4,
    /// `fmi2Pending`.
    Pending = 5,
}

impl Fmi2Status {
    /// Every status, in the order of its C value.
    pub const ALL: [Fmi2Status; 6] = [
        Fmi2Status::Ok,
        Fmi2Status::Warning,
        Fmi2Status::Discard,
        Fmi2Status::Error,
        Fmi2Status::Fatal,
        Fmi2Status::Pending,
    ];

    /// The C name, e.g. `fmi2Discard`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Fmi2Status::Ok => "fmi2OK",
            Fmi2Status::Warning => "fmi2Warning",
            Fmi2Status::Discard => "fmi2Discard",
            Fmi2Status::Error => "fmi2Error",
            Fmi2Status::Fatal => "fmi2Fatal",
            Fmi2Status::Pending => "fmi2Pending",
        }
    }

    /// The log category of a message reporting this status (`logStatusError`, ...).
    #[must_use]
    pub fn category(self) -> &'static str {
        match self {
            Fmi2Status::Ok => "logAll",
            Fmi2Status::Warning => "logStatusWarning",
            Fmi2Status::Discard => "logStatusDiscard",
            Fmi2Status::Error => "logStatusError",
            Fmi2Status::Fatal => "logStatusFatal",
            Fmi2Status::Pending => "logStatusPending",
        }
    }
}

/// `fmi2Status` as an importer receives it from a foreign FMU: the C `int`, which may hold a
/// value no [`Fmi2Status`] has. Same ABI as `int` (`repr(transparent)`).
///
/// ```
/// use harpoon_fmi2_abi::{Fmi2Status, Fmi2StatusRaw};
/// assert_eq!(Fmi2StatusRaw(2).known(), Some(Fmi2Status::Discard));
/// assert_eq!(Fmi2StatusRaw(7).known(), None);
/// assert_eq!(Fmi2StatusRaw(7).name(), "an invalid fmi2Status (7)");
/// assert!(Fmi2StatusRaw(0) == Fmi2Status::Ok);
/// ```
#[repr(transparent)]
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Fmi2StatusRaw(pub c_int);

impl Fmi2StatusRaw {
    /// The status, or `None` for a value that is no `fmi2Status`.
    #[must_use]
    pub fn known(self) -> Option<Fmi2Status> {
        Fmi2Status::ALL.get(usize::try_from(self.0).ok()?).copied()
    }

    /// The C name (`fmi2Discard`), or `an invalid fmi2Status (N)`.
    #[must_use]
    pub fn name(self) -> String {
        match self.known() {
            Some(status) => status.name().to_string(),
            None => format!("an invalid fmi2Status ({})", self.0),
        }
    }
}

impl From<Fmi2Status> for Fmi2StatusRaw {
    fn from(status: Fmi2Status) -> Self {
        Fmi2StatusRaw(status as c_int)
    }
}

impl PartialEq<Fmi2Status> for Fmi2StatusRaw {
    fn eq(&self, other: &Fmi2Status) -> bool {
        self.0 == *other as c_int
    }
}

/// As the variant (`Ok`, `Discard`), or `Unknown(N)` for a value that is no `fmi2Status`.
impl std::fmt::Debug for Fmi2StatusRaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.known() {
            Some(status) => status.fmt(f),
            None => write!(f, "Unknown({})", self.0),
        }
    }
}

/// `fmi2Type` value `fmi2ModelExchange`.
pub const FMI2_MODEL_EXCHANGE: c_int = 0;
/// `fmi2Type` value `fmi2CoSimulation`.
pub const FMI2_CO_SIMULATION: c_int = 1;

/// `fmi2StatusKind` value `fmi2DoStepStatus`.
pub const FMI2_DO_STEP_STATUS: c_int = 0;
/// `fmi2StatusKind` value `fmi2PendingStatus`.
pub const FMI2_PENDING_STATUS: c_int = 1;
/// `fmi2StatusKind` value `fmi2LastSuccessfulTime`.
pub const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
/// `fmi2StatusKind` value `fmi2Terminated`.
pub const FMI2_TERMINATED: c_int = 3;

/// `fmi2CallbackLogger`: a C variadic function (`status` is `S`, see the crate docs). The FMUs
/// only ever call it with the format `"%s"` and one C string argument; no variadic function is
/// defined in Rust (the environments' loggers are C: the bench's `logger.c`).
pub type Fmi2CallbackLogger<S = Fmi2Status> = Option<
    unsafe extern "C" fn(
        component_environment: Fmi2ComponentEnvironment,
        instance_name: Fmi2String,
        status: S,
        category: Fmi2String,
        message: Fmi2String,
        ...
    ),
>;
/// `fmi2CallbackAllocateMemory` (unused by the FMUs: `canNotUseMemoryManagementFunctions`).
pub type Fmi2CallbackAllocateMemory =
    Option<unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void>;
/// `fmi2CallbackFreeMemory` (unused by the FMUs).
pub type Fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(obj: *mut c_void)>;
/// `fmi2StepFinished` (unused: the FMUs' `fmi2DoStep` never returns `fmi2Pending`).
pub type Fmi2StepFinished<S = Fmi2Status> =
    Option<unsafe extern "C" fn(component_environment: Fmi2ComponentEnvironment, status: S)>;

/// `fmi2CallbackFunctions`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Fmi2CallbackFunctions<S = Fmi2Status> {
    /// `logger`.
    pub logger: Fmi2CallbackLogger<S>,
    /// `allocateMemory`.
    pub allocate_memory: Fmi2CallbackAllocateMemory,
    /// `freeMemory`.
    pub free_memory: Fmi2CallbackFreeMemory,
    /// `stepFinished`.
    pub step_finished: Fmi2StepFinished<S>,
    /// `componentEnvironment`.
    pub component_environment: Fmi2ComponentEnvironment,
}

/// `fmi2EventInfo` (Model Exchange only; here for ABI completeness).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct Fmi2EventInfo {
    /// `newDiscreteStatesNeeded`.
    pub new_discrete_states_needed: Fmi2Boolean,
    /// `terminateSimulation`.
    pub terminate_simulation: Fmi2Boolean,
    /// `nominalsOfContinuousStatesChanged`.
    pub nominals_of_continuous_states_changed: Fmi2Boolean,
    /// `valuesOfContinuousStatesChanged`.
    pub values_of_continuous_states_changed: Fmi2Boolean,
    /// `nextEventTimeDefined`.
    pub next_event_time_defined: Fmi2Boolean,
    /// `nextEventTime`.
    pub next_event_time: Fmi2Real,
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{offset_of, size_of};

    /// Layout of the structs on the LP64 "default" platform, as gcc lays out the header's
    /// structs (the C test in `tests/python` prints the same numbers from C).
    #[test]
    fn struct_layouts_match_the_header() {
        assert_eq!(size_of::<Fmi2CallbackFunctions>(), 40);
        assert_eq!(offset_of!(Fmi2CallbackFunctions, component_environment), 32);
        assert_eq!(size_of::<Fmi2CallbackFunctions<Fmi2StatusRaw>>(), 40);
        assert_eq!(size_of::<Fmi2EventInfo>(), 32);
        assert_eq!(offset_of!(Fmi2EventInfo, next_event_time), 24);
        assert_eq!(size_of::<Fmi2Status>(), size_of::<c_int>());
        assert_eq!(size_of::<Fmi2StatusRaw>(), size_of::<c_int>());
        assert_eq!(size_of::<Fmi2ValueReference>(), 4);
    }

    #[test]
    fn raw_statuses_convert_both_ways() {
        for status in Fmi2Status::ALL {
            let raw = Fmi2StatusRaw::from(status);
            assert_eq!(raw.known(), Some(status));
            assert_eq!(raw.name(), status.name());
            assert_eq!(format!("{raw:?}"), format!("{status:?}"));
        }
        for invalid in [-1, 6, i32::MAX, i32::MIN] {
            assert_eq!(Fmi2StatusRaw(invalid).known(), None);
            assert_eq!(
                format!("{:?}", Fmi2StatusRaw(invalid)),
                format!("Unknown({invalid})")
            );
        }
    }
}
