//! The FMI 2.0 Co-Simulation functions, generic over the [`Model`]. [`crate::export_fmi2!`]
//! emits the `#[no_mangle] extern "C"` symbols that call these.
//!
//! # Safety
//!
//! Every function here is `unsafe` because the environment hands over raw pointers: each one
//! must be NULL or valid for the documented number of elements (the FMI 2.0 contract). NULL is
//! checked and rejected with a log message; so are misaligned pointers and unknown
//! `fmi2Component`/`fmi2FMUstate` handles, which are looked up, never dereferenced.

use crate::abi::*;
use crate::instance::{
    describe_kind, masks, register, unregister, with_instance, CallResult, Failure, Instance,
    Phase, SavedState,
};
use crate::logger::Logger;
use crate::model::{Events, Model, StepError};
use crate::state_envelope;
use crate::variables::{Accessor, BaseType, Causality, Initial, Variability, Variable};
use std::ffi::{c_char, c_int, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

// ---------------------------------------------------------------------------------------------
// Pointer helpers: the only places that turn environment pointers into references.
// ---------------------------------------------------------------------------------------------

/// Checks a pointer the environment passes for `n` elements of `T`.
fn check_array<T>(ptr: *const T, n: usize, what: &str) -> Result<(), Failure> {
    if n == 0 {
        return Ok(());
    }
    if ptr.is_null() {
        return Err(Failure::rejected(format!(
            "argument {what} is NULL but {n} element(s) were announced"
        )));
    }
    if !ptr.is_aligned() {
        return Err(Failure::rejected(format!("argument {what} is misaligned")));
    }
    if n.checked_mul(std::mem::size_of::<T>().max(1))
        .is_none_or(|bytes| bytes > isize::MAX as usize)
    {
        return Err(Failure::rejected(format!(
            "argument {what}: {n} elements is more than memory can hold"
        )));
    }
    Ok(())
}

/// An input array from the environment.
///
/// # Safety
/// `ptr` must be NULL or valid for reading `n` elements (FMI contract).
unsafe fn input_slice<'a, T>(ptr: *const T, n: usize, what: &str) -> Result<&'a [T], Failure> {
    check_array(ptr, n, what)?;
    if n == 0 {
        return Ok(&[]);
    }
    // SAFETY: non-NULL, aligned, size fits; validity for n elements is the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// An output array from the environment.
///
/// # Safety
/// `ptr` must be NULL or valid for writing `n` elements (FMI contract).
unsafe fn output_slice<'a, T>(ptr: *mut T, n: usize, what: &str) -> Result<&'a mut [T], Failure> {
    check_array(ptr as *const T, n, what)?;
    if n == 0 {
        return Ok(&mut []);
    }
    // SAFETY: as `input_slice`, for writing.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// A single output value from the environment.
///
/// # Safety
/// `ptr` must be NULL or valid for writing one `T`.
unsafe fn output_ref<'a, T>(ptr: *mut T, what: &str) -> Result<&'a mut T, Failure> {
    // SAFETY: the caller's contract, for one element.
    let slice = unsafe { output_slice(ptr, 1, what)? };
    Ok(&mut slice[0])
}

/// A C string from the environment.
///
/// # Safety
/// `ptr` must be NULL or point to a NUL-terminated string.
unsafe fn input_str<'a>(ptr: *const c_char, what: &str) -> Result<&'a str, Failure> {
    if ptr.is_null() {
        return Err(Failure::rejected(format!("argument {what} is NULL")));
    }
    // SAFETY: non-NULL and NUL-terminated by the FMI contract.
    let s = unsafe { CStr::from_ptr(ptr) };
    s.to_str()
        .map_err(|_| Failure::rejected(format!("argument {what} is not valid UTF-8")))
}

fn describe<M>(v: &Variable<M>) -> String {
    format!("{} (vr {})", v.name, v.value_reference)
}

fn bool_of(b: Fmi2Boolean) -> bool {
    b != FMI2_FALSE
}

fn fmi_bool(b: bool) -> Fmi2Boolean {
    if b {
        FMI2_TRUE
    } else {
        FMI2_FALSE
    }
}

/// Looks up `vr` as a variable of `base` type.
fn variable_of<M: Model>(vr: u32, base: BaseType) -> Result<&'static Variable<M>, Failure> {
    let v = M::info().variable(vr).ok_or_else(|| {
        Failure::rejected(format!(
            "unknown value reference {vr} ({} has no such variable)",
            M::info().model_identifier
        ))
    })?;
    if v.accessor.base_type() != base {
        return Err(Failure::rejected(format!(
            "{} is of type {}, not {}",
            describe(v),
            v.accessor.base_type().as_str(),
            base.as_str()
        )));
    }
    Ok(v)
}

/// Whether `v` may be set in `phase` (FMI 2.0 section 4.2.4).
fn check_settable<M: Model>(v: &Variable<M>, phase: Phase) -> Result<(), Failure> {
    if !v.accessor.settable() {
        return Err(Failure::rejected(format!(
            "{} has causality {} and cannot be set",
            describe(v),
            v.causality.as_str()
        )));
    }
    let allowed = match phase {
        Phase::Instantiated => {
            v.causality == Causality::Input
                || matches!(v.initial, Some(Initial::Exact) | Some(Initial::Approx))
        }
        Phase::InitializationMode => {
            v.causality == Causality::Input || v.initial == Some(Initial::Exact)
        }
        Phase::StepComplete => {
            v.causality == Causality::Input
                || (v.causality == Causality::Parameter && v.variability == Variability::Tunable)
        }
        _ => false,
    };
    if allowed {
        Ok(())
    } else {
        Err(Failure::rejected(format!(
            "{} ({} {}) cannot be set in state {phase:?}: fixed parameters are set before \
             fmi2ExitInitializationMode",
            describe(v),
            v.variability.as_str(),
            v.causality.as_str()
        )))
    }
}

/// Before reading calculated variables: in initialization mode (re)build the model, then let it
/// bring its calculated values up to date with the inputs.
fn prepare_get<M: Model>(
    instance: &mut Instance<M>,
    function: &str,
    vrs: &[u32],
) -> Result<(), Failure> {
    let needs_model = vrs.iter().any(|vr| {
        M::info()
            .variable(*vr)
            .is_some_and(|v| !matches!(v.causality, Causality::Parameter | Causality::Input))
    });
    if !needs_model {
        return Ok(());
    }
    if instance.phase == Phase::InitializationMode {
        instance.ensure_initialized(function)?;
    }
    if !instance.dirty {
        let time = instance.time;
        instance
            .model
            .calculate(time)
            .map_err(|e| Failure::rejected(format!("outputs cannot be computed: {e}")))?;
    }
    Ok(())
}

/// Reads `vrs` into `out` through the table.
fn get_values<M: Model, T>(
    instance: &mut Instance<M>,
    function: &str,
    vrs: &[u32],
    out: &mut [T],
    base: BaseType,
    read: impl Fn(&Accessor<M>, &M) -> Option<T>,
) -> CallResult {
    prepare_get(instance, function, vrs)?;
    for (vr, slot) in vrs.iter().zip(out.iter_mut()) {
        let v = variable_of::<M>(*vr, base)?;
        *slot = read(&v.accessor, &instance.model).ok_or_else(|| {
            Failure::rejected(format!(
                "{} is not available before the model is initialized",
                describe(v)
            ))
        })?;
    }
    Ok(Fmi2Status::Ok)
}

/// Checks every value first, then writes them all: a rejected call changes nothing.
fn set_values<M: Model, T: Copy>(
    instance: &mut Instance<M>,
    vrs: &[u32],
    values: &[T],
    base: BaseType,
    check: impl Fn(&Variable<M>, T) -> Result<(), String>,
    write: impl Fn(&Accessor<M>, &mut M, T),
) -> CallResult {
    // Two passes without allocating (this runs for every fmi2Set* of every step): all checks,
    // then all writes; the second lookup cannot fail after the first succeeded.
    for (vr, value) in vrs.iter().zip(values) {
        let v = variable_of::<M>(*vr, base)?;
        check_settable(v, instance.phase)?;
        check(v, *value).map_err(Failure::rejected)?;
    }
    let mut input = false;
    for (vr, &value) in vrs.iter().zip(values) {
        let v = variable_of::<M>(*vr, base)?;
        write(&v.accessor, &mut instance.model, value);
        if v.causality == Causality::Parameter && instance.phase != Phase::StepComplete {
            instance.dirty = true;
        }
        input |= v.causality == Causality::Input;
    }
    if input {
        instance.model.inputs_set();
    }
    Ok(Fmi2Status::Ok)
}

/// `min <= x <= max`, else a message naming the variable (`name` is only called on failure:
/// this runs for every value set).
fn check_range<T: PartialOrd + std::fmt::Display + Copy>(
    name: impl FnOnce() -> String,
    x: T,
    min: Option<T>,
    max: Option<T>,
) -> Result<(), String> {
    if let Some(lo) = min {
        if x < lo {
            return Err(format!("{} = {x} is below its min = {lo}", name()));
        }
    }
    if let Some(hi) = max {
        if x > hi {
            return Err(format!("{} = {x} is above its max = {hi}", name()));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Common functions
// ---------------------------------------------------------------------------------------------

/// `fmi2GetTypesPlatform`.
pub fn get_types_platform<M: Model>() -> *const c_char {
    FMI2_TYPES_PLATFORM.as_ptr()
}

/// `fmi2GetVersion`.
pub fn get_version<M: Model>() -> *const c_char {
    FMI2_VERSION.as_ptr()
}

/// `fmi2Instantiate`. Returns NULL (after logging why, when a logger was given) for a NULL
/// callback struct, a NULL instance name, a type other than Co-Simulation or a wrong GUID.
///
/// # Safety
/// Pointers must be NULL or valid per FMI 2.0.
pub unsafe fn instantiate<M: Model>(
    instance_name: Fmi2String,
    fmu_type: c_int,
    fmu_guid: Fmi2String,
    _fmu_resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() || !functions.is_aligned() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL and aligned; the struct is the environment's, read once by value.
        let callbacks = unsafe { *functions };
        let name = if instance_name.is_null() {
            None
        } else {
            // SAFETY: non-NULL, NUL-terminated by the FMI contract.
            Some(unsafe { CStr::from_ptr(instance_name) }.to_owned())
        };
        let logger = Logger::new(
            callbacks.logger,
            callbacks.component_environment,
            name.clone().unwrap_or_else(|| c"(NULL)".to_owned()),
            bool_of(logging_on),
        );
        let info = M::info();
        let fail = |message: String| {
            logger.status(
                Fmi2Status::Error,
                &format!("fmi2Instantiate: {message}; no instance created"),
            );
            std::ptr::null_mut()
        };
        if name.is_none() {
            return fail("argument instanceName is NULL".into());
        }
        if fmu_type != FMI2_CO_SIMULATION {
            return fail(format!(
                "fmuType = {fmu_type}: {} supports only Co-Simulation (fmi2CoSimulation = 1)",
                info.model_identifier
            ));
        }
        // SAFETY: NULL or NUL-terminated by the FMI contract.
        let guid = match unsafe { input_str(fmu_guid, "fmuGUID") } {
            Ok(g) => g,
            Err(f) => return fail(f.message),
        };
        let expected = crate::xml::guid::<M>();
        if guid != expected {
            return fail(format!(
                "fmuGUID = {guid} does not match this binary's {expected} (modelDescription.xml \
                 and binary out of step?)"
            ));
        }
        if logger.traces_calls() {
            logger.trace(&format!(
                "fmi2Instantiate(instanceName={}, fmuType={fmu_type}, fmuGUID={guid}, \
                 loggingOn={logging_on})",
                logger.instance_name()
            ));
        }
        register(Instance::<M>::new(logger))
    }));
    outcome.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`. An unknown or already freed pointer is ignored.
///
/// # Safety
/// `c` must be NULL or a value returned by `fmi2Instantiate` (unknown values are ignored).
pub unsafe fn free_instance<M: Model>(c: Fmi2Component) {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        if let Some(entry) = unregister::<M>(c) {
            let instance = entry
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            if instance.logger.traces_calls() {
                instance.logger.trace("fmi2FreeInstance()");
            }
        }
    }));
    drop(outcome);
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// `categories` must be NULL or valid for `n_categories` strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n_categories: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2SetDebugLogging",
        masks::ANY,
        || format!("loggingOn={logging_on}, nCategories={n_categories}"),
        |instance| {
            // SAFETY: FMI contract on `categories`.
            let pointers = unsafe { input_slice(categories, n_categories, "categories[]")? };
            let mut names = Vec::with_capacity(pointers.len());
            for (i, p) in pointers.iter().enumerate() {
                // SAFETY: each entry NULL or NUL-terminated by the FMI contract.
                names.push(unsafe { input_str(*p, &format!("categories[{i}]"))? });
            }
            instance
                .logger
                .set_debug_logging(bool_of(logging_on), &names)
                .map_err(|unknown| {
                    Failure::rejected(format!(
                        "unknown log category \"{unknown}\" (known: {})",
                        crate::logger::LOG_CATEGORIES
                            .iter()
                            .map(|c| c.name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })?;
            Ok(Fmi2Status::Ok)
        },
    )
}

/// `fmi2SetupExperiment`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn setup_experiment<M: Model>(
    c: Fmi2Component,
    tolerance_defined: Fmi2Boolean,
    tolerance: Fmi2Real,
    start_time: Fmi2Real,
    stop_time_defined: Fmi2Boolean,
    stop_time: Fmi2Real,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2SetupExperiment",
        masks::INSTANTIATED,
        || {
            format!(
                "toleranceDefined={tolerance_defined}, tolerance={tolerance}, \
                 startTime={start_time}, stopTimeDefined={stop_time_defined}, stopTime={stop_time}"
            )
        },
        |instance| {
            if !start_time.is_finite() {
                return Err(Failure::rejected(format!(
                    "startTime = {start_time} is not finite"
                )));
            }
            if bool_of(tolerance_defined) && !(tolerance.is_finite() && tolerance > 0.0) {
                return Err(Failure::rejected(format!(
                    "tolerance = {tolerance} must be finite and positive"
                )));
            }
            let stop = if bool_of(stop_time_defined) {
                if !(stop_time.is_finite() && stop_time >= start_time) {
                    return Err(Failure::rejected(format!(
                        "stopTime = {stop_time} must be finite and >= startTime = {start_time}"
                    )));
                }
                Some(stop_time)
            } else {
                None
            };
            instance.start_time = start_time;
            instance.time = start_time;
            instance.stop_time = stop;
            instance.dirty = true;
            Ok(Fmi2Status::Ok)
        },
    )
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn enter_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2EnterInitializationMode",
        masks::INSTANTIATED,
        String::new,
        |instance| {
            instance.phase = Phase::InitializationMode;
            Ok(Fmi2Status::Ok)
        },
    )
}

/// `fmi2ExitInitializationMode`: builds the model from the parameters (validating them).
///
/// # Safety
/// `c` as for every function.
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2ExitInitializationMode",
        masks::INITIALIZATION_MODE,
        String::new,
        |instance| {
            instance
                .ensure_initialized("fmi2ExitInitializationMode")
                .map_err(|f| Failure::model(f.message))?;
            instance.time = instance.start_time;
            instance.phase = Phase::StepComplete;
            instance.model.start_stepping();
            Ok(Fmi2Status::Ok)
        },
    )
}

/// `fmi2Terminate`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn terminate<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2Terminate",
        masks::TERMINATE,
        String::new,
        |instance| {
            instance.phase = Phase::Terminated;
            Ok(Fmi2Status::Ok)
        },
    )
}

/// `fmi2Reset`: back to the start values, as after `fmi2Instantiate`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn reset<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M>(c, "fmi2Reset", masks::ANY, String::new, |instance| {
        instance.model = M::new();
        instance.phase = Phase::Instantiated;
        instance.time = 0.0;
        instance.start_time = 0.0;
        instance.stop_time = None;
        instance.dirty = true;
        instance.strings.clear();
        Ok(Fmi2Status::Ok)
    })
}

// ---------------------------------------------------------------------------------------------
// Getters and setters
// ---------------------------------------------------------------------------------------------

/// An FMI 2.0 scalar type as `fmi2Get*`/`fmi2Set*` move it: the C element type of `value[]`,
/// the function names, and where its accessor sits in the variable table. The getters and
/// setters are one generic body each ([`get_scalars`], [`set_scalars`]) over this trait.
pub trait Scalar {
    /// The C element type of `value[]`.
    type C: Copy;
    /// The `fmi2Get*` function's name.
    const GET: &'static str;
    /// The `fmi2Set*` function's name.
    const SET: &'static str;

    /// Reads `vrs` into `out` (both `nvr` long).
    fn get_into<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        out: &mut [Self::C],
    ) -> CallResult;

    /// Checks, then writes `values` to `vrs` (both `nvr` long).
    ///
    /// # Safety
    /// Each value must be valid per FMI 2.0 (a String NULL or NUL-terminated).
    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[Self::C],
    ) -> CallResult;
}

/// `Real`: non-finite values and values outside `min`/`max` are refused.
pub enum Real {}
/// `Integer`: values outside `min`/`max` are refused.
pub enum Integer {}
/// `Boolean`: any non-zero value is true.
pub enum Boolean {}
/// `String`: NULL strings and invalid UTF-8 are refused; strings got stay valid until the next
/// `fmi2GetString` on the instance.
pub enum Str {}

impl Scalar for Real {
    type C = Fmi2Real;
    const GET: &'static str = "fmi2GetReal";
    const SET: &'static str = "fmi2SetReal";

    fn get_into<M: Model>(instance: &mut Instance<M>, vrs: &[u32], out: &mut [f64]) -> CallResult {
        get_values(
            instance,
            Self::GET,
            vrs,
            out,
            BaseType::Real,
            |a, m| match a {
                Accessor::Real { get, .. } => get(m),
                _ => None,
            },
        )
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[f64],
    ) -> CallResult {
        set_values(
            instance,
            vrs,
            values,
            BaseType::Real,
            |v, x| {
                if !x.is_finite() {
                    return Err(format!(
                        "{} = {x} rejected: not a finite number",
                        describe(v)
                    ));
                }
                match v.accessor {
                    Accessor::Real { min, max, .. } => check_range(|| describe(v), x, min, max),
                    _ => Ok(()),
                }
            },
            |a, m, x| {
                if let Accessor::Real { set: Some(set), .. } = a {
                    set(m, x)
                }
            },
        )
    }
}

impl Scalar for Integer {
    type C = Fmi2Integer;
    const GET: &'static str = "fmi2GetInteger";
    const SET: &'static str = "fmi2SetInteger";

    fn get_into<M: Model>(instance: &mut Instance<M>, vrs: &[u32], out: &mut [i32]) -> CallResult {
        get_values(
            instance,
            Self::GET,
            vrs,
            out,
            BaseType::Integer,
            |a, m| match a {
                Accessor::Integer { get, .. } => get(m),
                _ => None,
            },
        )
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[i32],
    ) -> CallResult {
        set_values(
            instance,
            vrs,
            values,
            BaseType::Integer,
            |v, x| match v.accessor {
                Accessor::Integer { min, max, .. } => check_range(|| describe(v), x, min, max),
                _ => Ok(()),
            },
            |a, m, x| {
                if let Accessor::Integer { set: Some(set), .. } = a {
                    set(m, x)
                }
            },
        )
    }
}

impl Scalar for Boolean {
    type C = Fmi2Boolean;
    const GET: &'static str = "fmi2GetBoolean";
    const SET: &'static str = "fmi2SetBoolean";

    fn get_into<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        out: &mut [Fmi2Boolean],
    ) -> CallResult {
        get_values(
            instance,
            Self::GET,
            vrs,
            out,
            BaseType::Boolean,
            |a, m| match a {
                Accessor::Boolean { get, .. } => get(m).map(fmi_bool),
                _ => None,
            },
        )
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[Fmi2Boolean],
    ) -> CallResult {
        set_values(
            instance,
            vrs,
            values,
            BaseType::Boolean,
            |_, _| Ok(()),
            |a, m, x| {
                if let Accessor::Boolean { set: Some(set), .. } = a {
                    set(m, bool_of(x))
                }
            },
        )
    }
}

impl Scalar for Str {
    type C = Fmi2String;
    const GET: &'static str = "fmi2GetString";
    const SET: &'static str = "fmi2SetString";

    fn get_into<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        out: &mut [Fmi2String],
    ) -> CallResult {
        let mut strings = vec![String::new(); vrs.len()];
        get_values(
            instance,
            Self::GET,
            vrs,
            &mut strings,
            BaseType::String,
            |a, m| match a {
                Accessor::String { get, .. } => get(m),
                _ => None,
            },
        )?;
        instance.strings = strings
            .into_iter()
            .map(|s| CString::new(s.replace('\0', "")).unwrap_or_default())
            .collect();
        for (slot, s) in out.iter_mut().zip(&instance.strings) {
            *slot = s.as_ptr();
        }
        Ok(Fmi2Status::Ok)
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[Fmi2String],
    ) -> CallResult {
        let mut strings = Vec::with_capacity(values.len());
        for (i, p) in values.iter().enumerate() {
            // SAFETY: each string NULL or NUL-terminated, the caller's contract.
            strings.push(unsafe { input_str(*p, &format!("value[{i}]"))? });
        }
        set_values(
            instance,
            vrs,
            &strings,
            BaseType::String,
            |_, _| Ok(()),
            |a, m, s| {
                if let Accessor::String { set: Some(set), .. } = a {
                    set(m, s)
                }
            },
        )
    }
}

/// `fmi2Get{Real,Integer,Boolean,String}`: the one body over [`Scalar`].
///
/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` elements.
pub unsafe fn get_scalars<M: Model, S: Scalar>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut S::C,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        S::GET,
        masks::GET,
        || format!("nvr={nvr}"),
        |instance| {
            // SAFETY: FMI contract on `vr`.
            let vrs = unsafe { input_slice(vr, nvr, "vr[]")? };
            // SAFETY: FMI contract on `value`.
            let out = unsafe { output_slice(value, nvr, "value[]")? };
            S::get_into(instance, vrs, out)
        },
    )
}

/// `fmi2Set{Real,Integer,Boolean,String}`: the one body over [`Scalar`]; every value is checked
/// before any is written.
///
/// # Safety
/// `vr` and `value` must be NULL or valid for `nvr` elements (each String NULL or
/// NUL-terminated).
pub unsafe fn set_scalars<M: Model, S: Scalar>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const S::C,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        S::SET,
        masks::SET,
        || format!("nvr={nvr}"),
        |instance| {
            // SAFETY: FMI contract on `vr`.
            let vrs = unsafe { input_slice(vr, nvr, "vr[]")? };
            // SAFETY: FMI contract on `value`.
            let values = unsafe { input_slice(value, nvr, "value[]")? };
            // SAFETY: FMI contract on each value, passed on.
            unsafe { S::set_from(instance, vrs, values) }
        },
    )
}

/// One `fmi2Get*` / `fmi2Set*` export per scalar type, each the generic body.
macro_rules! scalar_exports {
    ($($get:ident, $set:ident: $scalar:ty;)*) => {
        $(
            #[doc = concat!("`", stringify!($get), "` for [`", stringify!($scalar), "`]: see [`get_scalars`].")]
            ///
            /// # Safety
            /// `vr` and `value` must be NULL or valid for `nvr` elements.
            pub unsafe fn $get<M: Model>(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut <$scalar as Scalar>::C,
            ) -> Fmi2Status {
                // SAFETY: the caller's contract, passed on.
                unsafe { get_scalars::<M, $scalar>(c, vr, nvr, value) }
            }

            #[doc = concat!("`", stringify!($set), "` for [`", stringify!($scalar), "`]: see [`set_scalars`].")]
            ///
            /// # Safety
            /// `vr` and `value` must be NULL or valid for `nvr` elements.
            pub unsafe fn $set<M: Model>(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const <$scalar as Scalar>::C,
            ) -> Fmi2Status {
                // SAFETY: the caller's contract, passed on.
                unsafe { set_scalars::<M, $scalar>(c, vr, nvr, value) }
            }
        )*
    };
}

scalar_exports! {
    get_real, set_real: Real;
    get_integer, set_integer: Integer;
    get_boolean, set_boolean: Boolean;
    get_string, set_string: Str;
}

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// Finds a saved state of this instance.
fn saved_state<M: Model>(
    instance: &Instance<M>,
    state: Fmi2FmuState,
) -> Result<&SavedState<M::Snapshot>, Failure> {
    if state.is_null() {
        return Err(Failure::rejected("argument FMUstate is NULL"));
    }
    instance
        .states
        .get(&(state as usize))
        .map(|b| b.as_ref())
        .ok_or_else(|| {
            Failure::rejected(format!(
                "FMUstate {state:p} is not a live state of this instance (freed, or from \
                 another instance?)"
            ))
        })
}

/// Stores `saved` in `*slot`: into the state it already points to, or a new one.
fn store_state<M: Model>(
    instance: &mut Instance<M>,
    slot: &mut Fmi2FmuState,
    saved: SavedState<M::Snapshot>,
) -> Result<(), Failure> {
    if slot.is_null() {
        let boxed = Box::new(saved);
        let key = &*boxed as *const SavedState<M::Snapshot> as usize;
        instance.states.insert(key, boxed);
        *slot = key as Fmi2FmuState;
        return Ok(());
    }
    match instance.states.get_mut(&(*slot as usize)) {
        Some(existing) => {
            **existing = saved;
            Ok(())
        }
        None => Err(Failure::rejected(format!(
            "*FMUstate = {:p} is neither NULL nor a live state of this instance",
            *slot
        ))),
    }
}

/// `fmi2GetFMUstate`: a new state, or the given one overwritten when `*FMUstate` is non-NULL.
///
/// # Safety
/// `fmu_state` must be NULL or valid for reading and writing one pointer.
pub unsafe fn get_fmu_state<M: Model>(
    c: Fmi2Component,
    fmu_state: *mut Fmi2FmuState,
) -> Fmi2Status {
    with_instance::<M>(c, "fmi2GetFMUstate", masks::ANY, String::new, |instance| {
        // SAFETY: FMI contract on `fmu_state`.
        let slot = unsafe { output_ref(fmu_state, "FMUstate")? };
        let saved = instance.save();
        store_state(instance, slot, saved)?;
        Ok(Fmi2Status::Ok)
    })
}

/// `fmi2SetFMUstate`: the instance continues from the saved state (which stays valid). A state
/// of another kind ([`Model::snapshot_kind`]: the structural parameters changed since it was
/// taken) is `fmi2Error` with a message, and nothing changes.
///
/// # Safety
/// `c` as for every function; `fmu_state` is looked up, not dereferenced.
pub unsafe fn set_fmu_state<M: Model>(c: Fmi2Component, fmu_state: Fmi2FmuState) -> Fmi2Status {
    with_instance::<M>(c, "fmi2SetFMUstate", masks::ANY, String::new, |instance| {
        let saved = saved_state(instance, fmu_state)?.clone();
        instance.load(&saved)?;
        instance.logger.event(&format!(
            "FMU state restored (t = {}, state {:?})",
            instance.time, instance.phase
        ));
        Ok(Fmi2Status::Ok)
    })
}

/// `fmi2FreeFMUstate`: frees `*FMUstate` and sets it to NULL; a NULL `*FMUstate` is ignored.
///
/// # Safety
/// `fmu_state` must be NULL or valid for reading and writing one pointer.
pub unsafe fn free_fmu_state<M: Model>(
    c: Fmi2Component,
    fmu_state: *mut Fmi2FmuState,
) -> Fmi2Status {
    with_instance::<M>(c, "fmi2FreeFMUstate", masks::ANY, String::new, |instance| {
        // SAFETY: FMI contract on `fmu_state`.
        let slot = unsafe { output_ref(fmu_state, "FMUstate")? };
        if slot.is_null() {
            return Ok(Fmi2Status::Ok);
        }
        match instance.states.remove(&(*slot as usize)) {
            Some(_) => {
                *slot = std::ptr::null_mut();
                Ok(Fmi2Status::Ok)
            }
            None => Err(Failure::rejected(format!(
                "*FMUstate = {:p} is not a live state of this instance",
                *slot
            ))),
        }
    })
}

/// The serialized form of a saved state: a [`state_envelope`] (GUID, kind, CRC-32) around the
/// JSON of the state (f64 round-trips exactly).
fn serialize<M: Model>(saved: &SavedState<M::Snapshot>) -> Result<Vec<u8>, Failure> {
    let payload = serde_json::to_vec(saved)
        .map_err(|e| Failure::model(format!("the FMU state cannot be serialized: {e}")))?;
    state_envelope::encode(
        crate::xml::guid::<M>(),
        &M::snapshot_kind(&saved.model),
        &payload,
    )
    .map_err(|e| Failure::model(format!("the FMU state cannot be serialized: {e}")))
}

/// Reads a serialized state for `instance`, checking in order: the envelope (magic, version,
/// checksum, lengths), the GUID, the kind against the instance's, the payload, the payload's
/// own kind against the envelope's, the layer's part, and the model's (by restoring it into a
/// scratch model, which validates every value; then it must be initialized if the phase says
/// so, and every parameter and input within what `fmi2Set*` accepts). Nothing of `instance`
/// changes.
fn deserialize<M: Model>(
    instance: &Instance<M>,
    bytes: &[u8],
) -> Result<SavedState<M::Snapshot>, Failure> {
    let envelope = state_envelope::decode(bytes).map_err(|e| Failure::rejected(e.to_string()))?;
    let guid = crate::xml::guid::<M>();
    if envelope.guid != guid {
        return Err(Failure::rejected(format!(
            "serialized state is for GUID {}, this FMU is {guid}",
            envelope.guid
        )));
    }
    instance.check_kind(envelope.kind)?;
    let saved: SavedState<M::Snapshot> = serde_json::from_slice(envelope.payload)
        .map_err(|e| Failure::rejected(format!("the serialized state is not valid: {e}")))?;
    let payload_kind = M::snapshot_kind(&saved.model);
    if payload_kind != envelope.kind {
        return Err(Failure::rejected(format!(
            "the serialized state's payload is for {} but its envelope says {}",
            describe_kind(&payload_kind),
            describe_kind(envelope.kind)
        )));
    }
    saved.check().map_err(Failure::rejected)?;
    let mut scratch = M::new();
    scratch
        .restore(saved.model.clone())
        .map_err(|e| Failure::rejected(format!("the serialized state cannot be restored: {e}")))?;
    let stepping = matches!(
        saved.phase,
        Phase::StepComplete | Phase::StepFailed | Phase::Terminated
    );
    if stepping && !scratch.is_initialized() {
        return Err(Failure::rejected(format!(
            "the serialized state is in phase {:?} but its model is not initialized",
            saved.phase
        )));
    }
    check_settable_values(&scratch).map_err(|e| {
        Failure::rejected(format!(
            "the serialized state holds a value fmi2Set* refuses: {e}"
        ))
    })?;
    Ok(saved)
}

/// Every parameter and input of `model` holds a value `fmi2Set*` would accept: finite, within
/// its `min`/`max`.
fn check_settable_values<M: Model>(model: &M) -> Result<(), String> {
    for v in M::info().variables.iter().filter(|v| v.accessor.settable()) {
        match v.accessor {
            Accessor::Real { get, min, max, .. } => {
                if let Some(x) = get(model) {
                    if !x.is_finite() {
                        return Err(format!("{} = {x} is not finite", describe(v)));
                    }
                    check_range(|| describe(v), x, min, max)?;
                }
            }
            Accessor::Integer { get, min, max, .. } => {
                if let Some(x) = get(model) {
                    check_range(|| describe(v), x, min, max)?;
                }
            }
            Accessor::Boolean { .. } | Accessor::String { .. } => {}
        }
    }
    Ok(())
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// `size` must be NULL or valid for writing one `size_t`.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Fmi2Component,
    fmu_state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2SerializedFMUstateSize",
        masks::ANY,
        String::new,
        |instance| {
            // SAFETY: FMI contract on `size`.
            let out = unsafe { output_ref(size, "size")? };
            let bytes = serialize::<M>(saved_state(instance, fmu_state)?)?;
            *out = bytes.len();
            Ok(Fmi2Status::Ok)
        },
    )
}

/// `fmi2SerializeFMUstate`: `size` must be what `fmi2SerializedFMUstateSize` reported.
///
/// # Safety
/// `serialized_state` must be NULL or valid for writing `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Fmi2Component,
    fmu_state: Fmi2FmuState,
    serialized_state: *mut Fmi2Byte,
    size: usize,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2SerializeFMUstate",
        masks::ANY,
        || format!("size={size}"),
        |instance| {
            let bytes = serialize::<M>(saved_state(instance, fmu_state)?)?;
            if size != bytes.len() {
                return Err(Failure::rejected(format!(
                    "size = {size} but the serialized state has {} bytes (see \
                     fmi2SerializedFMUstateSize)",
                    bytes.len()
                )));
            }
            // SAFETY: FMI contract on `serialized_state` for `size` bytes.
            let out =
                unsafe { output_slice(serialized_state as *mut u8, size, "serializedState")? };
            if size == 0 {
                return Err(Failure::rejected("argument serializedState is empty"));
            }
            out.copy_from_slice(&bytes);
            Ok(Fmi2Status::Ok)
        },
    )
}

/// `fmi2DeSerializeFMUstate`: a new state of this instance (or `*FMUstate` overwritten). Bytes
/// that are not a state this instance wrote or could have written (another FMU, another kind,
/// a changed byte, an inconsistent value) are `fmi2Error` with a message, and nothing changes.
///
/// # Safety
/// `serialized_state` must be NULL or valid for reading `size` bytes; `fmu_state` NULL or valid
/// for reading and writing one pointer.
pub unsafe fn de_serialize_fmu_state<M: Model>(
    c: Fmi2Component,
    serialized_state: *const Fmi2Byte,
    size: usize,
    fmu_state: *mut Fmi2FmuState,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2DeSerializeFMUstate",
        masks::ANY,
        || format!("size={size}"),
        |instance| {
            if size == 0 {
                return Err(Failure::rejected("size = 0: no serialized state given"));
            }
            // SAFETY: FMI contract on `serialized_state` for `size` bytes.
            let bytes =
                unsafe { input_slice(serialized_state as *const u8, size, "serializedState")? };
            // SAFETY: FMI contract on `fmu_state`.
            let slot = unsafe { output_ref(fmu_state, "FMUstate")? };
            let saved = deserialize(instance, bytes)?;
            store_state(instance, slot, saved)?;
            Ok(Fmi2Status::Ok)
        },
    )
}

/// `fmi2GetDirectionalDerivative`: not provided (`providesDirectionalDerivative = false`).
///
/// # Safety
/// `c` as for every function; the arrays are not read.
pub unsafe fn get_directional_derivative<M: Model>(
    c: Fmi2Component,
    _v_unknown_ref: *const Fmi2ValueReference,
    _n_unknown: usize,
    _v_known_ref: *const Fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const Fmi2Real,
    _dv_unknown: *mut Fmi2Real,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2GetDirectionalDerivative",
        masks::GET,
        String::new,
        |_| {
            Err(Failure::rejected(
                "not provided by this FMU (providesDirectionalDerivative = false)",
            ))
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Co-Simulation functions
// ---------------------------------------------------------------------------------------------

/// `fmi2SetRealInputDerivatives`: not supported (`canInterpolateInputs = false`).
///
/// # Safety
/// `c` as for every function; the arrays are not read.
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *const Fmi2Real,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2SetRealInputDerivatives",
        masks::SET_INPUT_DERIVATIVES,
        String::new,
        |_| {
            Err(Failure::rejected(
                "not supported by this FMU (canInterpolateInputs = false): inputs are held \
                 constant over a communication step",
            ))
        },
    )
}

/// `fmi2GetRealOutputDerivatives`: not supported (`maxOutputDerivativeOrder = 0`).
///
/// # Safety
/// `c` as for every function; the arrays are not read.
pub unsafe fn get_real_output_derivatives<M: Model>(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *mut Fmi2Real,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2GetRealOutputDerivatives",
        masks::GET_OUTPUT_DERIVATIVES,
        String::new,
        |_| {
            Err(Failure::rejected(
                "not supported by this FMU (maxOutputDerivativeOrder = 0)",
            ))
        },
    )
}

/// Largest mismatch between `currentCommunicationPoint` and the instance's time accepted as
/// rounding (relative to max(1, |t|)).
const TIME_TOLERANCE: f64 = 1e-9;

/// `fmi2DoStep`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn do_step<M: Model>(
    c: Fmi2Component,
    current_communication_point: Fmi2Real,
    communication_step_size: Fmi2Real,
    no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        "fmi2DoStep",
        masks::DO_STEP,
        || {
            format!(
                "currentCommunicationPoint={current_communication_point}, \
                 communicationStepSize={communication_step_size}, \
                 noSetFMUStatePriorToCurrentPoint={no_set_fmu_state_prior}"
            )
        },
        |instance| {
            let t = current_communication_point;
            let h = communication_step_size;
            if !t.is_finite() {
                return Err(Failure::rejected(format!(
                    "currentCommunicationPoint = {t} is not finite"
                )));
            }
            if !(h.is_finite() && h > 0.0) {
                return Err(Failure::rejected(format!(
                    "communicationStepSize = {h} must be finite and positive"
                )));
            }
            let tolerance = TIME_TOLERANCE * instance.time.abs().max(1.0);
            if (t - instance.time).abs() > tolerance {
                return Err(Failure::rejected(format!(
                    "currentCommunicationPoint = {t} but the FMU is at t = {}",
                    instance.time
                )));
            }
            if let Some(stop) = instance.stop_time {
                if t + h > stop + TIME_TOLERANCE * stop.abs().max(1.0) {
                    return Err(Failure::rejected(format!(
                        "the step to {} passes stopTime = {stop}",
                        t + h
                    )));
                }
            }
            let mut events = Events::new();
            let result = instance.model.do_step(t, h, &mut events);
            instance.log_events(&events);
            match result {
                Ok(()) => {
                    instance.time = t + h;
                    Ok(Fmi2Status::Ok)
                }
                Err(StepError::Discard {
                    message,
                    last_successful_time,
                }) => {
                    instance.time = last_successful_time;
                    instance.phase = Phase::StepFailed;
                    Err(Failure::discard(format!(
                        "step from t = {t} by {h} stopped at t = {last_successful_time}: {message}"
                    )))
                }
                Err(StepError::Error(message)) => Err(Failure::model(format!(
                    "step from t = {t} by {h} failed: {message}"
                ))),
            }
        },
    )
}

/// `fmi2CancelStep`: steps are synchronous, so there is never a step to cancel.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn cancel_step<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M>(c, "fmi2CancelStep", masks::CANCEL_STEP, String::new, |_| {
        Ok(Fmi2Status::Ok)
    })
}

/// Checks a status kind and an output pointer for the `fmi2Get*Status` functions.
fn status_kind(kind: c_int) -> Result<&'static str, Failure> {
    match kind {
        FMI2_DO_STEP_STATUS => Ok("fmi2DoStepStatus"),
        FMI2_PENDING_STATUS => Ok("fmi2PendingStatus"),
        FMI2_LAST_SUCCESSFUL_TIME => Ok("fmi2LastSuccessfulTime"),
        FMI2_TERMINATED => Ok("fmi2Terminated"),
        _ => Err(Failure::rejected(format!(
            "status kind {kind} is not a fmi2StatusKind (0..=3)"
        ))),
    }
}

fn status_not_provided(kind: &str, which: &str) -> Failure {
    Failure::discard(format!(
        "{kind} is not provided as {which} status (steps are synchronous; see FMI 2.0 \
         section 4.2.3)"
    ))
}

/// The one status kind a `fmi2Get*Status` function reports, and how to read it.
type ProvidedStatus<M, T> = Option<(c_int, fn(&Instance<M>) -> T)>;

/// The body of the five `fmi2Get*Status` functions: `kind` must be a `fmi2StatusKind` and
/// `value` writable; the one kind a type reports (`provided`: the kind and how to read it) is
/// written, every other one is `fmi2Discard` ("not provided as `which` status").
///
/// # Safety
/// `value` must be NULL or valid for writing one `T`.
unsafe fn get_status_value<M: Model, T>(
    c: Fmi2Component,
    function: &'static str,
    kind: c_int,
    value: *mut T,
    which: &'static str,
    provided: ProvidedStatus<M, T>,
) -> Fmi2Status {
    with_instance::<M>(
        c,
        function,
        masks::GET_STATUS,
        || format!("s={kind}"),
        |instance| {
            let name = status_kind(kind)?;
            // SAFETY: FMI contract on `value`, passed on by the caller.
            let out = unsafe { output_ref(value, "value")? };
            match provided {
                Some((reported, read)) if reported == kind => {
                    *out = read(instance);
                    Ok(Fmi2Status::Ok)
                }
                _ => Err(status_not_provided(name, which)),
            }
        },
    )
}

/// `fmi2GetStatus`: `fmi2DoStepStatus` only exists after `fmi2Pending`, so `fmi2Discard`.
///
/// # Safety
/// `value` must be NULL or valid for writing one `fmi2Status`.
pub unsafe fn get_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Status,
) -> Fmi2Status {
    // SAFETY: forwarded contract on `value`.
    unsafe { get_status_value::<M, _>(c, "fmi2GetStatus", kind, value, "an fmi2Status", None) }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is the time the FMU has reached.
///
/// # Safety
/// `value` must be NULL or valid for writing one `fmi2Real`.
pub unsafe fn get_real_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    let time: fn(&Instance<M>) -> Fmi2Real = |instance| instance.time;
    // SAFETY: forwarded contract on `value`.
    unsafe {
        get_status_value::<M, _>(
            c,
            "fmi2GetRealStatus",
            kind,
            value,
            "a Real",
            Some((FMI2_LAST_SUCCESSFUL_TIME, time)),
        )
    }
}

/// `fmi2GetIntegerStatus`: FMI 2.0 defines no Integer status.
///
/// # Safety
/// `value` must be NULL or valid for writing one `fmi2Integer`.
pub unsafe fn get_integer_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    // SAFETY: forwarded contract on `value`.
    unsafe { get_status_value::<M, _>(c, "fmi2GetIntegerStatus", kind, value, "an Integer", None) }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is false (this FMU never asks to stop).
///
/// # Safety
/// `value` must be NULL or valid for writing one `fmi2Boolean`.
pub unsafe fn get_boolean_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    let never: fn(&Instance<M>) -> Fmi2Boolean = |_| FMI2_FALSE;
    // SAFETY: forwarded contract on `value`.
    unsafe {
        get_status_value::<M, _>(
            c,
            "fmi2GetBooleanStatus",
            kind,
            value,
            "a Boolean",
            Some((FMI2_TERMINATED, never)),
        )
    }
}

/// `fmi2GetStringStatus`: `fmi2PendingStatus` only exists while a step is pending.
///
/// # Safety
/// `value` must be NULL or valid for writing one `fmi2String`.
pub unsafe fn get_string_status<M: Model>(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2String,
) -> Fmi2Status {
    // SAFETY: forwarded contract on `value`.
    unsafe { get_status_value::<M, _>(c, "fmi2GetStringStatus", kind, value, "a String", None) }
}
