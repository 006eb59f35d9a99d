//! The C ABI of FMI 2.0 as seen from an importer, written by hand from the official headers
//! `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h` (FMI 2.0.1, "default" platform; copies ship
//! with FMPy in `fmpy/c-code/`). Only types and function-pointer signatures live here: no calls.

use std::ffi::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: the FMU's opaque instance pointer.
pub type Fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the importer's pointer handed back to callbacks.
pub type Fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: an opaque saved state owned by the FMU.
pub type Fmi2FmuState = *mut c_void;
/// `fmi2ValueReference`.
pub type Fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type Fmi2Real = f64;
/// `fmi2Integer`.
pub type Fmi2Integer = c_int;
/// `fmi2Boolean` (`fmi2True` = 1, `fmi2False` = 0).
pub type Fmi2Boolean = c_int;
/// `fmi2String`: a NUL-terminated string.
pub type Fmi2String = *const c_char;
/// `fmi2Byte`.
pub type Fmi2Byte = c_char;
/// `fmi2Status` as returned by the FMU: kept as a plain integer, since an FMU may return anything.
pub type Fmi2StatusRaw = c_int;

/// `fmi2True`.
pub const FMI2_TRUE: Fmi2Boolean = 1;
/// `fmi2False`.
pub const FMI2_FALSE: Fmi2Boolean = 0;
/// `fmi2CoSimulation` of `fmi2Type`.
pub const FMI2_COSIMULATION: c_int = 1;
/// `fmi2LastSuccessfulTime` of `fmi2StatusKind`.
pub const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
/// `fmi2Terminated` of `fmi2StatusKind`.
pub const FMI2_TERMINATED: c_int = 3;

/// `fmi2CallbackLogger` (variadic in C: implemented by the C trampoline in `logger.c`).
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    Fmi2ComponentEnvironment,
    Fmi2String,
    Fmi2StatusRaw,
    Fmi2String,
    Fmi2String,
    ...
);
/// `fmi2CallbackAllocateMemory`.
pub type Fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
/// `fmi2CallbackFreeMemory`.
pub type Fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
/// `fmi2StepFinished`.
pub type Fmi2StepFinished = unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2StatusRaw);

/// `fmi2CallbackFunctions`, passed by pointer to `fmi2Instantiate`; FMUs may keep the pointer, so
/// the importer keeps the struct alive (boxed) for the instance's whole life.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    /// Logger (mandatory).
    pub logger: Option<Fmi2CallbackLogger>,
    /// calloc-like allocator (mandatory in FMI 2.0).
    pub allocate_memory: Option<Fmi2CallbackAllocateMemory>,
    /// free-like deallocator (mandatory in FMI 2.0).
    pub free_memory: Option<Fmi2CallbackFreeMemory>,
    /// Asynchronous step completion (not used: NULL).
    pub step_finished: Option<Fmi2StepFinished>,
    /// Handed back as the first argument of the logger.
    pub component_environment: Fmi2ComponentEnvironment,
}

/// `fmi2GetTypesPlatform` / `fmi2GetVersion`.
pub type GetStringFn = unsafe extern "C" fn() -> Fmi2String;
/// `fmi2SetDebugLogging`.
pub type SetDebugLoggingFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2Boolean, usize, *const Fmi2String) -> Fmi2StatusRaw;
/// `fmi2Instantiate`.
pub type InstantiateFn = unsafe extern "C" fn(
    Fmi2String,
    c_int,
    Fmi2String,
    Fmi2String,
    *const Fmi2CallbackFunctions,
    Fmi2Boolean,
    Fmi2Boolean,
) -> Fmi2Component;
/// `fmi2FreeInstance`.
pub type FreeInstanceFn = unsafe extern "C" fn(Fmi2Component);
/// `fmi2SetupExperiment`.
pub type SetupExperimentFn = unsafe extern "C" fn(
    Fmi2Component,
    Fmi2Boolean,
    Fmi2Real,
    Fmi2Real,
    Fmi2Boolean,
    Fmi2Real,
) -> Fmi2StatusRaw;
/// Functions taking only the component: enter/exit initialization, terminate, reset, cancel step.
pub type ComponentFn = unsafe extern "C" fn(Fmi2Component) -> Fmi2StatusRaw;
/// `fmi2GetReal`.
pub type GetRealFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2Real,
) -> Fmi2StatusRaw;
/// `fmi2GetInteger` and `fmi2GetBoolean` (both `int` arrays).
pub type GetIntFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut c_int,
) -> Fmi2StatusRaw;
/// `fmi2GetString`.
pub type GetStringsFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *mut Fmi2String,
) -> Fmi2StatusRaw;
/// `fmi2SetReal`.
pub type SetRealFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Real,
) -> Fmi2StatusRaw;
/// `fmi2SetInteger` and `fmi2SetBoolean`.
pub type SetIntFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const c_int,
) -> Fmi2StatusRaw;
/// `fmi2SetString`.
pub type SetStringsFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2String,
) -> Fmi2StatusRaw;
/// `fmi2GetFMUstate`.
pub type GetFmuStateFn = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2StatusRaw;
/// `fmi2SetFMUstate`.
pub type SetFmuStateFn = unsafe extern "C" fn(Fmi2Component, Fmi2FmuState) -> Fmi2StatusRaw;
/// `fmi2FreeFMUstate`.
pub type FreeFmuStateFn = unsafe extern "C" fn(Fmi2Component, *mut Fmi2FmuState) -> Fmi2StatusRaw;
/// `fmi2SerializedFMUstateSize`.
pub type SerializedSizeFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut usize) -> Fmi2StatusRaw;
/// `fmi2SerializeFMUstate`.
pub type SerializeFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2FmuState, *mut Fmi2Byte, usize) -> Fmi2StatusRaw;
/// `fmi2DeSerializeFMUstate`.
pub type DeserializeFn =
    unsafe extern "C" fn(Fmi2Component, *const Fmi2Byte, usize, *mut Fmi2FmuState) -> Fmi2StatusRaw;
/// `fmi2GetDirectionalDerivative`.
pub type GetDirectionalDerivativeFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Real,
    *mut Fmi2Real,
) -> Fmi2StatusRaw;
/// `fmi2SetRealInputDerivatives` (and, with a mutable last array, `fmi2GetRealOutputDerivatives`).
pub type RealDerivativesFn = unsafe extern "C" fn(
    Fmi2Component,
    *const Fmi2ValueReference,
    usize,
    *const Fmi2Integer,
    *mut Fmi2Real,
) -> Fmi2StatusRaw;
/// `fmi2DoStep`.
pub type DoStepFn =
    unsafe extern "C" fn(Fmi2Component, Fmi2Real, Fmi2Real, Fmi2Boolean) -> Fmi2StatusRaw;
/// `fmi2GetStatus`.
pub type GetStatusFn =
    unsafe extern "C" fn(Fmi2Component, c_int, *mut Fmi2StatusRaw) -> Fmi2StatusRaw;
/// `fmi2GetRealStatus`.
pub type GetRealStatusFn =
    unsafe extern "C" fn(Fmi2Component, c_int, *mut Fmi2Real) -> Fmi2StatusRaw;
/// `fmi2GetIntegerStatus` and `fmi2GetBooleanStatus`.
pub type GetIntStatusFn = unsafe extern "C" fn(Fmi2Component, c_int, *mut c_int) -> Fmi2StatusRaw;
/// `fmi2GetStringStatus`.
pub type GetStringStatusFn =
    unsafe extern "C" fn(Fmi2Component, c_int, *mut Fmi2String) -> Fmi2StatusRaw;
