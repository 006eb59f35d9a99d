//! The C ABI of FMI 2.0, written by hand from the official headers `fmi2TypesPlatform.h` and
//! `fmi2FunctionTypes.h` (FMI 2.0.1, "default" platform). A C test compiles against those headers
//! and links against the FMUs, and this module's tests check struct sizes and offsets.
//!
//! Enumerations that arrive *from* the environment (`fmi2Type`, `fmi2StatusKind`) are taken as
//! plain `c_int`: a Rust enum holding a value outside its variants would be undefined behaviour.
//!
//! The function-pointer types, the callback struct and the function table take the status type
//! as a parameter `S`: an FMU returns [`Fmi2Status`] (the default), an importer reads statuses as
//! [`Fmi2StatusRaw`] since a foreign FMU may return any integer (reading one into the enum would
//! be undefined behaviour: importers use the raw aliases of `bench::fmi2::ffi`). Both sides share
//! this one file.

use std::ffi::{c_char, c_int, c_uint, c_void};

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

/// `fmi2Status`. Only ever returned to the environment, never read from it.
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
    /// The log category of a message reporting this status (`logStatusError`, ...).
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

/// `fmi2Status` as an importer receives it: a plain integer (any value may arrive).
pub type Fmi2StatusRaw = c_int;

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

/// `fmi2CallbackLogger`: a C variadic function. We only ever call it with the format `"%s"` and
/// one C string argument, which is sound; no variadic function is defined in Rust.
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
/// `fmi2CallbackAllocateMemory` (unused: `canNotUseMemoryManagementFunctions = true`).
pub type Fmi2CallbackAllocateMemory =
    Option<unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void>;
/// `fmi2CallbackFreeMemory` (unused).
pub type Fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(obj: *mut c_void)>;
/// `fmi2StepFinished` (unused: `fmi2DoStep` never returns `fmi2Pending`).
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

/// Function-pointer types of every function an FMI 2.0 Co-Simulation FMU exports, named as the
/// header's `fmi2...TYPE` typedefs. The export macro assigns each exported function to its type,
/// so a signature drift fails to compile on the Rust side too.
#[allow(missing_docs)]
pub mod function_types {
    use super::*;
    pub type GetTypesPlatform = unsafe extern "C" fn() -> *const c_char;
    pub type GetVersion = unsafe extern "C" fn() -> *const c_char;
    pub type SetDebugLogging<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, usize, *const Fmi2String) -> S;
    pub type Instantiate<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2String,
        c_int,
        Fmi2String,
        Fmi2String,
        *const Fmi2CallbackFunctions<S>,
        Fmi2Boolean,
        Fmi2Boolean,
    ) -> Fmi2Component;
    pub type FreeInstance = unsafe extern "C" fn(Fmi2Component);
    pub type SetupExperiment<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        Fmi2Boolean,
        Fmi2Real,
        Fmi2Real,
        Fmi2Boolean,
        Fmi2Real,
    ) -> S;
    pub type ComponentOnly<S = Fmi2Status> = unsafe extern "C" fn(Fmi2Component) -> S;
    pub type GetReal<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, *const Fmi2ValueReference, usize, *mut Fmi2Real) -> S;
    pub type GetInteger<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        *const Fmi2ValueReference,
        usize,
        *mut Fmi2Integer,
    ) -> S;
    pub type GetBoolean<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        *const Fmi2ValueReference,
        usize,
        *mut Fmi2Boolean,
    ) -> S;
    pub type GetString<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, *const Fmi2ValueReference, usize, *mut Fmi2String) -> S;
    pub type SetReal<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, *const Fmi2ValueReference, usize, *const Fmi2Real) -> S;
    pub type SetInteger<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        *const Fmi2ValueReference,
        usize,
        *const Fmi2Integer,
    ) -> S;
    pub type SetBoolean<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        *const Fmi2ValueReference,
        usize,
        *const Fmi2Boolean,
    ) -> S;
    pub type SetString<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        *const Fmi2ValueReference,
        usize,
        *const Fmi2String,
    ) -> S;
    pub type GetFmuState<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> S;
    pub type SetFmuState<S = Fmi2Status> = unsafe extern "C" fn(Fmi2Component, Fmi2FmuState) -> S;
    pub type FreeFmuState<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> S;
    pub type SerializedFmuStateSize<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut usize) -> S;
    pub type SerializeFmuState<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut Fmi2Byte, usize) -> S;
    pub type DeSerializeFmuState<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, *const Fmi2Byte, usize, *mut Fmi2FmuState) -> S;
    pub type GetDirectionalDerivative<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        *const Fmi2ValueReference,
        usize,
        *const Fmi2ValueReference,
        usize,
        *const Fmi2Real,
        *mut Fmi2Real,
    ) -> S;
    pub type SetRealInputDerivatives<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        *const Fmi2ValueReference,
        usize,
        *const Fmi2Integer,
        *const Fmi2Real,
    ) -> S;
    pub type GetRealOutputDerivatives<S = Fmi2Status> = unsafe extern "C" fn(
        Fmi2Component,
        *const Fmi2ValueReference,
        usize,
        *const Fmi2Integer,
        *mut Fmi2Real,
    ) -> S;
    pub type DoStep<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, Fmi2Real, Fmi2Real, Fmi2Boolean) -> S;
    pub type GetStatus<S = Fmi2Status> = unsafe extern "C" fn(Fmi2Component, c_int, *mut S) -> S;
    pub type GetRealStatus<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, c_int, *mut Fmi2Real) -> S;
    pub type GetIntegerStatus<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, c_int, *mut Fmi2Integer) -> S;
    pub type GetBooleanStatus<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, c_int, *mut Fmi2Boolean) -> S;
    pub type GetStringStatus<S = Fmi2Status> =
        unsafe extern "C" fn(Fmi2Component, c_int, *mut Fmi2String) -> S;
}

/// The C names of every function an FMI 2.0 Co-Simulation FMU exports, in the field order of
/// [`Fmi2Functions`].
pub const FUNCTION_NAMES: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// The table of an FMU's exported functions, typed as the header's function pointers.
#[derive(Clone, Copy)]
#[allow(missing_docs)]
pub struct Fmi2Functions<S = Fmi2Status> {
    pub get_types_platform: function_types::GetTypesPlatform,
    pub get_version: function_types::GetVersion,
    pub set_debug_logging: function_types::SetDebugLogging<S>,
    pub instantiate: function_types::Instantiate<S>,
    pub free_instance: function_types::FreeInstance,
    pub setup_experiment: function_types::SetupExperiment<S>,
    pub enter_initialization_mode: function_types::ComponentOnly<S>,
    pub exit_initialization_mode: function_types::ComponentOnly<S>,
    pub terminate: function_types::ComponentOnly<S>,
    pub reset: function_types::ComponentOnly<S>,
    pub get_real: function_types::GetReal<S>,
    pub get_integer: function_types::GetInteger<S>,
    pub get_boolean: function_types::GetBoolean<S>,
    pub get_string: function_types::GetString<S>,
    pub set_real: function_types::SetReal<S>,
    pub set_integer: function_types::SetInteger<S>,
    pub set_boolean: function_types::SetBoolean<S>,
    pub set_string: function_types::SetString<S>,
    pub get_fmu_state: function_types::GetFmuState<S>,
    pub set_fmu_state: function_types::SetFmuState<S>,
    pub free_fmu_state: function_types::FreeFmuState<S>,
    pub serialized_fmu_state_size: function_types::SerializedFmuStateSize<S>,
    pub serialize_fmu_state: function_types::SerializeFmuState<S>,
    pub de_serialize_fmu_state: function_types::DeSerializeFmuState<S>,
    pub get_directional_derivative: function_types::GetDirectionalDerivative<S>,
    pub set_real_input_derivatives: function_types::SetRealInputDerivatives<S>,
    pub get_real_output_derivatives: function_types::GetRealOutputDerivatives<S>,
    pub do_step: function_types::DoStep<S>,
    pub cancel_step: function_types::ComponentOnly<S>,
    pub get_status: function_types::GetStatus<S>,
    pub get_real_status: function_types::GetRealStatus<S>,
    pub get_integer_status: function_types::GetIntegerStatus<S>,
    pub get_boolean_status: function_types::GetBooleanStatus<S>,
    pub get_string_status: function_types::GetStringStatus<S>,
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
        assert_eq!(size_of::<Fmi2EventInfo>(), 32);
        assert_eq!(offset_of!(Fmi2EventInfo, next_event_time), 24);
        assert_eq!(size_of::<Fmi2Status>(), size_of::<c_int>());
        assert_eq!(size_of::<Fmi2ValueReference>(), 4);
    }
}
