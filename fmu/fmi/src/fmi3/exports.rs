//! The FMI 3.0 Co-Simulation functions, generic over the [`Model`]: argument handling in FMI
//! 3.0's types around the shared bodies of [`crate::calls`]. [`crate::export_fmi3!`] emits the
//! `#[no_mangle] extern "C"` symbols that call these.
//!
//! The FMUs declare no event mode, no clocks, no structural parameters, no intermediate update
//! and no derivatives: those functions exist (an importer may resolve every symbol) and return
//! `fmi3Error` with a message saying so. The table's types map to `Float64`, `Int32`, `Boolean`
//! and `String`; the getters and setters of the other types exist and refuse every value
//! reference (there are no variables of those types).
//!
//! # Safety
//!
//! Every function here is `unsafe` because the environment hands over raw pointers: each one
//! must be NULL or valid for the documented number of elements (the FMI 3.0 contract). NULL is
//! checked and rejected with a log message; so are misaligned pointers, `nValues` other than
//! `nValueReferences` (no variable is an array), and unknown `fmi3Instance`/`fmi3FMUState`
//! handles, which are looked up, never dereferenced.

use super::abi::*;
use super::xml::TIME_VALUE_REFERENCE;
use crate::calls::*;
use crate::instance::{masks, register, unregister, with_instance, CallResult, Failure, Instance};
use crate::logger::{Logger, FMI3_LOG_CATEGORIES};
use crate::model::Model;
use crate::status::Status;
use crate::variables::BaseType;
use std::ffi::{c_char, c_int, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

fn bool_of(b: Fmi3Boolean) -> bool {
    b != FMI3_FALSE
}

fn fmi_bool(b: bool) -> Fmi3Boolean {
    if b {
        FMI3_TRUE
    } else {
        FMI3_FALSE
    }
}

/// A function these FMUs provide only to refuse: `fmi3Error` with `why`, in every state.
fn unsupported<M: Model>(c: Fmi3Instance, function: &'static str, why: &'static str) -> Fmi3Status {
    with_instance::<M, _>(c, function, masks::ANY, String::new, |_| {
        Err(Failure::rejected(why))
    })
}

/// Checks that an output pointer for one `T` may be written (written later with
/// [`std::ptr::write`], so that outputs the caller aliases never become two references).
fn check_out<T>(ptr: *mut T, what: &str) -> Result<(), Failure> {
    if ptr.is_null() {
        return Err(Failure::rejected(format!("argument {what} is NULL")));
    }
    check_array(ptr as *const T, 1, what)
}

// ---------------------------------------------------------------------------------------------
// Common functions
// ---------------------------------------------------------------------------------------------

/// `fmi3GetVersion`.
pub fn get_version<M: Model>() -> *const c_char {
    FMI3_VERSION.as_ptr()
}

/// `fmi3InstantiateCoSimulation`. Returns NULL (after logging why, when a callback was given)
/// for a NULL instance name, a wrong instantiation token, `eventModeUsed = true` (the FMU has no
/// event mode) or required intermediate variables (it provides no intermediate update).
/// `earlyReturnAllowed` is accepted: the FMU never returns early.
///
/// # Safety
/// Pointers must be NULL or valid per FMI 3.0.
#[allow(clippy::too_many_arguments)] // the C signature
pub unsafe fn instantiate_co_simulation<M: Model>(
    instance_name: Fmi3String,
    instantiation_token: Fmi3String,
    _resource_path: Fmi3String,
    _visible: Fmi3Boolean,
    logging_on: Fmi3Boolean,
    event_mode_used: Fmi3Boolean,
    early_return_allowed: Fmi3Boolean,
    _required_intermediate_variables: *const Fmi3ValueReference,
    n_required_intermediate_variables: usize,
    instance_environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
    _intermediate_update: Fmi3IntermediateUpdateCallback,
) -> Fmi3Instance {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let name = if instance_name.is_null() {
            None
        } else {
            // SAFETY: non-NULL, NUL-terminated by the FMI contract.
            Some(unsafe { CStr::from_ptr(instance_name) }.to_owned())
        };
        let logger = Logger::fmi3(
            log_message,
            instance_environment,
            name.clone().unwrap_or_else(|| c"(NULL)".to_owned()),
            bool_of(logging_on),
        );
        let fail = |message: String| {
            logger.status(
                Status::Error,
                &format!("fmi3InstantiateCoSimulation: {message}; no instance created"),
            );
            std::ptr::null_mut()
        };
        if name.is_none() {
            return fail("argument instanceName is NULL".into());
        }
        // SAFETY: NULL or NUL-terminated by the FMI contract.
        let token = match unsafe { input_str(instantiation_token, "instantiationToken") } {
            Ok(t) => t,
            Err(f) => return fail(f.message),
        };
        let expected = super::xml::instantiation_token::<M>();
        if token != expected {
            return fail(format!(
                "instantiationToken = {token} does not match this binary's {expected} \
                 (modelDescription.xml and binary out of step?)"
            ));
        }
        if bool_of(event_mode_used) {
            return fail(
                "eventModeUsed = true, but this FMU has no event mode (hasEventMode = false)"
                    .into(),
            );
        }
        if n_required_intermediate_variables != 0 {
            return fail(format!(
                "nRequiredIntermediateVariables = {n_required_intermediate_variables}, but this \
                 FMU provides no intermediate update (providesIntermediateUpdate = false)"
            ));
        }
        if logger.traces_calls() {
            logger.trace(&format!(
                "fmi3InstantiateCoSimulation(instanceName={}, instantiationToken={token}, \
                 loggingOn={logging_on}, eventModeUsed={event_mode_used}, \
                 earlyReturnAllowed={early_return_allowed} (never returns early))",
                logger.instance_name()
            ));
        }
        register(Instance::<M>::new(logger))
    }));
    outcome.unwrap_or(std::ptr::null_mut())
}

/// `fmi3FreeInstance`. An unknown or already freed pointer is ignored; an instance of the other
/// standard is not freed.
///
/// # Safety
/// `c` must be NULL or a value returned by `fmi3InstantiateCoSimulation`.
pub unsafe fn free_instance<M: Model>(c: Fmi3Instance) {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let standard = crate::instance::lookup::<M>(c).map(|entry| {
            entry
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .logger
                .standard()
        });
        if standard != Some(crate::Standard::Fmi3) {
            return;
        }
        if let Some(entry) = unregister::<M>(c) {
            let instance = entry
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            if instance.logger.traces_calls() {
                instance.logger.trace("fmi3FreeInstance()");
            }
        }
    }));
    drop(outcome);
}

/// `fmi3SetDebugLogging` (the categories of the FMI 3.0 modelDescription).
///
/// # Safety
/// `categories` must be NULL or valid for `n_categories` strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi3Instance,
    logging_on: Fmi3Boolean,
    n_categories: usize,
    categories: *const Fmi3String,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3SetDebugLogging",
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
                        FMI3_LOG_CATEGORIES
                            .iter()
                            .map(|c| c.name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })?;
            Ok(Status::Ok)
        },
    )
}

/// `fmi3EnterInitializationMode`: the experiment (FMI 2.0's `fmi2SetupExperiment`), then
/// initialization mode.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn enter_initialization_mode<M: Model>(
    c: Fmi3Instance,
    tolerance_defined: Fmi3Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: Fmi3Boolean,
    stop_time: f64,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3EnterInitializationMode",
        masks::INSTANTIATED,
        || {
            format!(
                "toleranceDefined={tolerance_defined}, tolerance={tolerance}, \
                 startTime={start_time}, stopTimeDefined={stop_time_defined}, stopTime={stop_time}"
            )
        },
        |instance| {
            set_up_experiment(
                instance,
                bool_of(tolerance_defined).then_some(tolerance),
                start_time,
                bool_of(stop_time_defined).then_some(stop_time),
            )?;
            instance.phase = crate::instance::Phase::InitializationMode;
            Ok(Status::Ok)
        },
    )
}

/// `fmi3ExitInitializationMode`: builds the model from the parameters (validating them); the
/// instance enters Step Mode (no event mode).
///
/// # Safety
/// `c` as for every function.
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3ExitInitializationMode",
        masks::INITIALIZATION_MODE,
        String::new,
        |instance| crate::calls::exit_initialization_mode(instance, "fmi3ExitInitializationMode"),
    )
}

/// `fmi3EnterEventMode`: this FMU has no event mode.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn enter_event_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    unsupported::<M>(
        c,
        "fmi3EnterEventMode",
        "this FMU has no event mode (hasEventMode = false)",
    )
}

/// `fmi3Terminate`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn terminate<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3Terminate",
        masks::TERMINATE,
        String::new,
        |instance| {
            instance.phase = crate::instance::Phase::Terminated;
            Ok(Status::Ok)
        },
    )
}

/// `fmi3Reset`: back to the start values, as after `fmi3InstantiateCoSimulation`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn reset<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    with_instance::<M, _>(c, "fmi3Reset", masks::ANY, String::new, crate::calls::reset)
}

// ---------------------------------------------------------------------------------------------
// Getters and setters
// ---------------------------------------------------------------------------------------------

/// An FMI 3.0 type as `fmi3Get*`/`fmi3Set*` move it: the C element type of `values[]`, the
/// function names, and how its values are read and written through the variable table. The
/// getters and setters are one generic body each ([`get_values3`], [`set_values3`]).
pub trait Scalar3 {
    /// The C element type of `values[]`.
    type C: Copy;
    /// The FMI 3.0 type name (`Float64`).
    const NAME: &'static str;
    /// The `fmi3Get*` function's name.
    const GET: &'static str;
    /// The `fmi3Set*` function's name.
    const SET: &'static str;

    /// Reads `vrs` into `out` (equally long).
    fn get_into<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        out: &mut [Self::C],
    ) -> CallResult;

    /// Checks, then writes `values` to `vrs` (equally long).
    ///
    /// # Safety
    /// Each value must be valid per FMI 3.0 (a String NULL or NUL-terminated).
    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[Self::C],
    ) -> CallResult;
}

/// `Float64` (the table's `Real`; also the independent variable `time`, read-only).
pub enum Float64 {}
/// `Int32` (the table's `Integer`).
pub enum Int32 {}
/// `Boolean`: a byte other than 0 or 1 is refused.
pub enum Boolean {}
/// `String`: NULL strings and invalid UTF-8 are refused; strings got stay valid until the next
/// `fmi3GetString` on the instance.
pub enum Str {}

/// The independent variable among `vrs` of a type other than `Float64` is refused by name (it
/// is no table variable, so the table's lookup would call it unknown).
fn refuse_time(vrs: &[u32], name: &str) -> Result<(), Failure> {
    if vrs.contains(&TIME_VALUE_REFERENCE) {
        return Err(Failure::rejected(format!(
            "time (vr {TIME_VALUE_REFERENCE}) is of type Float64, not {name}"
        )));
    }
    Ok(())
}

impl Scalar3 for Float64 {
    type C = f64;
    const NAME: &'static str = "Float64";
    const GET: &'static str = "fmi3GetFloat64";
    const SET: &'static str = "fmi3SetFloat64";

    fn get_into<M: Model>(instance: &mut Instance<M>, vrs: &[u32], out: &mut [f64]) -> CallResult {
        // `time` is no table variable: answered where the table has no such reference.
        get_values_with(
            instance,
            Self::GET,
            vrs,
            out,
            BaseType::Real,
            read_real,
            |vr, instance| (vr == TIME_VALUE_REFERENCE).then_some(instance.time),
        )
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[f64],
    ) -> CallResult {
        if vrs.contains(&TIME_VALUE_REFERENCE) {
            return Err(Failure::rejected(format!(
                "time (vr {TIME_VALUE_REFERENCE}) is the independent variable and cannot be set"
            )));
        }
        set_values(
            instance,
            vrs,
            values,
            BaseType::Real,
            check_real,
            write_real,
        )
    }
}

impl Scalar3 for Int32 {
    type C = i32;
    const NAME: &'static str = "Int32";
    const GET: &'static str = "fmi3GetInt32";
    const SET: &'static str = "fmi3SetInt32";

    fn get_into<M: Model>(instance: &mut Instance<M>, vrs: &[u32], out: &mut [i32]) -> CallResult {
        refuse_time(vrs, Self::NAME)?;
        get_values(
            instance,
            Self::GET,
            vrs,
            out,
            BaseType::Integer,
            read_integer,
        )
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[i32],
    ) -> CallResult {
        refuse_time(vrs, Self::NAME)?;
        set_values(
            instance,
            vrs,
            values,
            BaseType::Integer,
            check_integer,
            write_integer,
        )
    }
}

impl Scalar3 for Boolean {
    type C = Fmi3Boolean;
    const NAME: &'static str = "Boolean";
    const GET: &'static str = "fmi3GetBoolean";
    const SET: &'static str = "fmi3SetBoolean";

    fn get_into<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        out: &mut [Fmi3Boolean],
    ) -> CallResult {
        refuse_time(vrs, Self::NAME)?;
        get_values(instance, Self::GET, vrs, out, BaseType::Boolean, |a, m| {
            read_boolean(a, m).map(fmi_bool)
        })
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[Fmi3Boolean],
    ) -> CallResult {
        refuse_time(vrs, Self::NAME)?;
        set_values(
            instance,
            vrs,
            values,
            BaseType::Boolean,
            |v, x| {
                if x > FMI3_TRUE {
                    return Err(format!(
                        "{} = {x} rejected: an fmi3Boolean is 0 (fmi3False) or 1 (fmi3True)",
                        describe(v)
                    ));
                }
                Ok(())
            },
            |a, m, x| write_boolean(a, m, bool_of(x)),
        )
    }
}

impl Scalar3 for Str {
    type C = Fmi3String;
    const NAME: &'static str = "String";
    const GET: &'static str = "fmi3GetString";
    const SET: &'static str = "fmi3SetString";

    fn get_into<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        out: &mut [Fmi3String],
    ) -> CallResult {
        refuse_time(vrs, Self::NAME)?;
        get_strings(instance, Self::GET, vrs, out)
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[Fmi3String],
    ) -> CallResult {
        refuse_time(vrs, Self::NAME)?;
        // SAFETY: the caller's contract on each string, passed on.
        unsafe { set_strings(instance, vrs, values) }
    }
}

/// Every value reference of `vrs` is refused for a type no variable of this FMU has: unknown,
/// or a variable of another type (named with its type).
fn refuse_type<M: Model>(vrs: &[u32], name: &str) -> CallResult {
    let Some(&vr) = vrs.first() else {
        return Ok(Status::Ok);
    };
    if vr == TIME_VALUE_REFERENCE {
        return refuse_time(vrs, name).map(|()| Status::Ok);
    }
    let message = match M::info().variable(vr) {
        Some(v) => format!(
            "{} is of type {}, not {name} (this FMU has no {name} variables)",
            describe(v),
            v.accessor.base_type().fmi3_name()
        ),
        None => format!(
            "unknown value reference {vr} ({} has no such variable)",
            M::info().model_identifier
        ),
    };
    Err(Failure::rejected(message))
}

/// The types of FMI 3.0 this FMU has no variables of: their getters and setters check their
/// arguments, then refuse every value reference ([`refuse_type`]).
macro_rules! absent_types {
    ($($ty:ident: $c:ty, $get:literal, $set:literal;)*) => {
        $(
            #[doc = concat!("`", stringify!($ty), "`: no variable has this type.")]
            pub enum $ty {}

            impl Scalar3 for $ty {
                type C = $c;
                const NAME: &'static str = stringify!($ty);
                const GET: &'static str = $get;
                const SET: &'static str = $set;

                fn get_into<M: Model>(
                    _instance: &mut Instance<M>,
                    vrs: &[u32],
                    _out: &mut [$c],
                ) -> CallResult {
                    refuse_type::<M>(vrs, Self::NAME)
                }

                unsafe fn set_from<M: Model>(
                    _instance: &mut Instance<M>,
                    vrs: &[u32],
                    _values: &[$c],
                ) -> CallResult {
                    refuse_type::<M>(vrs, Self::NAME)
                }
            }
        )*
    };
}

absent_types! {
    Float32: f32, "fmi3GetFloat32", "fmi3SetFloat32";
    Int8: i8, "fmi3GetInt8", "fmi3SetInt8";
    UInt8: u8, "fmi3GetUInt8", "fmi3SetUInt8";
    Int16: i16, "fmi3GetInt16", "fmi3SetInt16";
    UInt16: u16, "fmi3GetUInt16", "fmi3SetUInt16";
    UInt32: u32, "fmi3GetUInt32", "fmi3SetUInt32";
    Int64: i64, "fmi3GetInt64", "fmi3SetInt64";
    UInt64: u64, "fmi3GetUInt64", "fmi3SetUInt64";
}

/// `nValues` must equal `nValueReferences`: no variable of these FMUs is an array.
#[inline]
fn check_n_values(n_value_references: usize, n_values: usize) -> Result<(), Failure> {
    if n_values == n_value_references {
        return Ok(());
    }
    Err(n_values_differ(n_value_references, n_values))
}

/// [`check_n_values`]'s refusal.
#[cold]
#[inline(never)]
fn n_values_differ(n_value_references: usize, n_values: usize) -> Failure {
    Failure::rejected(format!(
        "nValues = {n_values} but nValueReferences = {n_value_references}: every variable of \
         this FMU is a scalar, so each value reference takes exactly one value"
    ))
}

/// `fmi3Get{Float64,Int32,Boolean,String,...}`: the one body over [`Scalar3`].
///
/// # Safety
/// `vrs` must be NULL or valid for `nvr` elements, `values` for `n_values`.
pub unsafe fn get_values3<M: Model, S: Scalar3>(
    c: Fmi3Instance,
    vrs: *const Fmi3ValueReference,
    nvr: usize,
    values: *mut S::C,
    n_values: usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        S::GET,
        masks::GET,
        || format!("nValueReferences={nvr}, nValues={n_values}"),
        |instance| {
            check_n_values(nvr, n_values)?;
            // SAFETY: FMI contract on `vrs`.
            let vrs = unsafe { input_slice(vrs, nvr, "valueReferences[]")? };
            // SAFETY: FMI contract on `values`.
            let out = unsafe { output_slice(values, n_values, "values[]")? };
            S::get_into(instance, vrs, out)
        },
    )
}

/// `fmi3Set{Float64,Int32,Boolean,String,...}`: the one body over [`Scalar3`]; every value is
/// checked before any is written.
///
/// # Safety
/// `vrs` must be NULL or valid for `nvr` elements, `values` for `n_values` (each String NULL
/// or NUL-terminated).
pub unsafe fn set_values3<M: Model, S: Scalar3>(
    c: Fmi3Instance,
    vrs: *const Fmi3ValueReference,
    nvr: usize,
    values: *const S::C,
    n_values: usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        S::SET,
        masks::SET,
        || format!("nValueReferences={nvr}, nValues={n_values}"),
        |instance| {
            check_n_values(nvr, n_values)?;
            // SAFETY: FMI contract on `vrs`.
            let vrs = unsafe { input_slice(vrs, nvr, "valueReferences[]")? };
            // SAFETY: FMI contract on `values`.
            let values = unsafe { input_slice(values, n_values, "values[]")? };
            // SAFETY: FMI contract on each value, passed on.
            unsafe { S::set_from(instance, vrs, values) }
        },
    )
}

/// One `fmi3Get*` / `fmi3Set*` export per type, each the generic body.
macro_rules! scalar_exports {
    ($($get:ident, $set:ident: $scalar:ty;)*) => {
        $(
            #[doc = concat!("`fmi3Get", stringify!($scalar), "`: see [`get_values3`].")]
            ///
            /// # Safety
            /// `vrs` must be NULL or valid for `nvr` elements, `values` for `n_values`.
            pub unsafe fn $get<M: Model>(
                c: Fmi3Instance,
                vrs: *const Fmi3ValueReference,
                nvr: usize,
                values: *mut <$scalar as Scalar3>::C,
                n_values: usize,
            ) -> Fmi3Status {
                // SAFETY: the caller's contract, passed on.
                unsafe { get_values3::<M, $scalar>(c, vrs, nvr, values, n_values) }
            }

            #[doc = concat!("`fmi3Set", stringify!($scalar), "`: see [`set_values3`].")]
            ///
            /// # Safety
            /// `vrs` must be NULL or valid for `nvr` elements, `values` for `n_values`.
            pub unsafe fn $set<M: Model>(
                c: Fmi3Instance,
                vrs: *const Fmi3ValueReference,
                nvr: usize,
                values: *const <$scalar as Scalar3>::C,
                n_values: usize,
            ) -> Fmi3Status {
                // SAFETY: the caller's contract, passed on.
                unsafe { set_values3::<M, $scalar>(c, vrs, nvr, values, n_values) }
            }
        )*
    };
}

scalar_exports! {
    get_float32, set_float32: Float32;
    get_float64, set_float64: Float64;
    get_int8, set_int8: Int8;
    get_uint8, set_uint8: UInt8;
    get_int16, set_int16: Int16;
    get_uint16, set_uint16: UInt16;
    get_int32, set_int32: Int32;
    get_uint32, set_uint32: UInt32;
    get_int64, set_int64: Int64;
    get_uint64, set_uint64: UInt64;
    get_boolean, set_boolean: Boolean;
    get_string, set_string: Str;
}

/// `fmi3GetBinary`: no variable is a Binary; the arguments are checked, then every value
/// reference refused.
///
/// # Safety
/// `vrs` must be NULL or valid for `nvr` elements, `value_sizes` and `values` for `n_values`.
pub unsafe fn get_binary<M: Model>(
    c: Fmi3Instance,
    vrs: *const Fmi3ValueReference,
    nvr: usize,
    value_sizes: *mut usize,
    values: *mut Fmi3Binary,
    n_values: usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3GetBinary",
        masks::GET,
        || format!("nValueReferences={nvr}, nValues={n_values}"),
        |_| {
            check_n_values(nvr, n_values)?;
            // SAFETY: FMI contract on the arrays.
            let vrs = unsafe { input_slice(vrs, nvr, "valueReferences[]")? };
            check_array(value_sizes as *const usize, n_values, "valueSizes[]")?;
            check_array(values as *const Fmi3Binary, n_values, "values[]")?;
            refuse_type::<M>(vrs, "Binary")
        },
    )
}

/// `fmi3SetBinary`: as [`get_binary`].
///
/// # Safety
/// `vrs` must be NULL or valid for `nvr` elements, `value_sizes` and `values` for `n_values`.
pub unsafe fn set_binary<M: Model>(
    c: Fmi3Instance,
    vrs: *const Fmi3ValueReference,
    nvr: usize,
    value_sizes: *const usize,
    values: *const Fmi3Binary,
    n_values: usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3SetBinary",
        masks::SET,
        || format!("nValueReferences={nvr}, nValues={n_values}"),
        |_| {
            check_n_values(nvr, n_values)?;
            // SAFETY: FMI contract on the arrays.
            let vrs = unsafe { input_slice(vrs, nvr, "valueReferences[]")? };
            check_array(value_sizes, n_values, "valueSizes[]")?;
            check_array(values, n_values, "values[]")?;
            refuse_type::<M>(vrs, "Binary")
        },
    )
}

const NO_CLOCKS: &str = "this FMU has no clocks (and no event mode)";

/// `fmi3GetClock`: this FMU has no clocks.
///
/// # Safety
/// `c` as for every function; the arrays are not read.
pub unsafe fn get_clock<M: Model>(
    c: Fmi3Instance,
    _vrs: *const Fmi3ValueReference,
    _nvr: usize,
    _values: *mut Fmi3Clock,
) -> Fmi3Status {
    unsupported::<M>(c, "fmi3GetClock", NO_CLOCKS)
}

/// `fmi3SetClock`: this FMU has no clocks.
///
/// # Safety
/// `c` as for every function; the arrays are not read.
pub unsafe fn set_clock<M: Model>(
    c: Fmi3Instance,
    _vrs: *const Fmi3ValueReference,
    _nvr: usize,
    _values: *const Fmi3Clock,
) -> Fmi3Status {
    unsupported::<M>(c, "fmi3SetClock", NO_CLOCKS)
}

const NO_DEPENDENCIES: &str =
    "not provided by this FMU (providesPerElementDependencies = false; the dependencies are \
     in ModelStructure)";

/// `fmi3GetNumberOfVariableDependencies`: not provided.
///
/// # Safety
/// `c` as for every function; the pointer is not written.
pub unsafe fn get_number_of_variable_dependencies<M: Model>(
    c: Fmi3Instance,
    _value_reference: Fmi3ValueReference,
    _n_dependencies: *mut usize,
) -> Fmi3Status {
    unsupported::<M>(c, "fmi3GetNumberOfVariableDependencies", NO_DEPENDENCIES)
}

/// `fmi3GetVariableDependencies`: not provided.
///
/// # Safety
/// `c` as for every function; the arrays are not written.
#[allow(clippy::too_many_arguments)] // the C signature
pub unsafe fn get_variable_dependencies<M: Model>(
    c: Fmi3Instance,
    _dependent: Fmi3ValueReference,
    _element_indices_of_dependent: *mut usize,
    _independents: *mut Fmi3ValueReference,
    _element_indices_of_independents: *mut usize,
    _dependency_kinds: *mut c_int,
    _n_dependencies: usize,
) -> Fmi3Status {
    unsupported::<M>(c, "fmi3GetVariableDependencies", NO_DEPENDENCIES)
}

// ---------------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------------

/// `fmi3GetFMUState`: a new state, or the given one overwritten when `*FMUState` is non-NULL.
///
/// # Safety
/// `fmu_state` must be NULL or valid for reading and writing one pointer.
pub unsafe fn get_fmu_state<M: Model>(c: Fmi3Instance, fmu_state: *mut Fmi3FmuState) -> Fmi3Status {
    with_instance::<M, _>(c, "fmi3GetFMUState", masks::ANY, String::new, |instance| {
        // SAFETY: FMI contract on `fmu_state`, passed on.
        unsafe { crate::calls::get_fmu_state(instance, fmu_state) }
    })
}

/// `fmi3SetFMUState`: the instance continues from the saved state (which stays valid); a state
/// of another kind is `fmi3Error` with a message, and nothing changes.
///
/// # Safety
/// `c` as for every function; `fmu_state` is looked up, not dereferenced.
pub unsafe fn set_fmu_state<M: Model>(c: Fmi3Instance, fmu_state: Fmi3FmuState) -> Fmi3Status {
    with_instance::<M, _>(c, "fmi3SetFMUState", masks::ANY, String::new, |instance| {
        crate::calls::set_fmu_state(instance, fmu_state)
    })
}

/// `fmi3FreeFMUState`: frees `*FMUState` and sets it to NULL; a NULL `*FMUState` is ignored.
///
/// # Safety
/// `fmu_state` must be NULL or valid for reading and writing one pointer.
pub unsafe fn free_fmu_state<M: Model>(
    c: Fmi3Instance,
    fmu_state: *mut Fmi3FmuState,
) -> Fmi3Status {
    with_instance::<M, _>(c, "fmi3FreeFMUState", masks::ANY, String::new, |instance| {
        // SAFETY: FMI contract on `fmu_state`, passed on.
        unsafe { crate::calls::free_fmu_state(instance, fmu_state) }
    })
}

/// `fmi3SerializedFMUStateSize`.
///
/// # Safety
/// `size` must be NULL or valid for writing one `size_t`.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Fmi3Instance,
    fmu_state: Fmi3FmuState,
    size: *mut usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3SerializedFMUStateSize",
        masks::ANY,
        String::new,
        |instance| {
            // SAFETY: FMI contract on `size`, passed on.
            unsafe { crate::calls::serialized_fmu_state_size(instance, fmu_state, size) }
        },
    )
}

/// `fmi3SerializeFMUState`: `size` must be what `fmi3SerializedFMUStateSize` reported. The
/// bytes are the [`crate::state_envelope`] with the instantiation token.
///
/// # Safety
/// `serialized_state` must be NULL or valid for writing `size` bytes.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Fmi3Instance,
    fmu_state: Fmi3FmuState,
    serialized_state: *mut Fmi3Byte,
    size: usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3SerializeFMUState",
        masks::ANY,
        || format!("size={size}"),
        |instance| {
            // SAFETY: FMI contract on `serialized_state`, passed on.
            unsafe {
                crate::calls::serialize_fmu_state(instance, fmu_state, serialized_state, size)
            }
        },
    )
}

/// `fmi3DeserializeFMUState`: a new state of this instance (or `*FMUState` overwritten). Bytes
/// that are not a state this instance wrote or could have written are `fmi3Error` with a
/// message, and nothing changes.
///
/// # Safety
/// `serialized_state` must be NULL or valid for reading `size` bytes; `fmu_state` NULL or valid
/// for reading and writing one pointer.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Fmi3Instance,
    serialized_state: *const Fmi3Byte,
    size: usize,
    fmu_state: *mut Fmi3FmuState,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3DeserializeFMUState",
        masks::ANY,
        || format!("size={size}"),
        |instance| {
            // SAFETY: FMI contract on both pointers, passed on.
            unsafe {
                crate::calls::deserialize_fmu_state(instance, serialized_state, size, fmu_state)
            }
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Derivatives, configuration, clocks, discrete states: not provided
// ---------------------------------------------------------------------------------------------

/// `fmi3GetDirectionalDerivative`: not provided (`providesDirectionalDerivatives = false`).
///
/// # Safety
/// `c` as for every function; the arrays are not read.
#[allow(clippy::too_many_arguments)] // the C signature
pub unsafe fn get_directional_derivative<M: Model>(
    c: Fmi3Instance,
    _unknowns: *const Fmi3ValueReference,
    _n_unknowns: usize,
    _knowns: *const Fmi3ValueReference,
    _n_knowns: usize,
    _seed: *const f64,
    _n_seed: usize,
    _sensitivity: *mut f64,
    _n_sensitivity: usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3GetDirectionalDerivative",
        masks::GET,
        String::new,
        |_| {
            Err(Failure::rejected(
                "not provided by this FMU (providesDirectionalDerivatives = false)",
            ))
        },
    )
}

/// `fmi3GetAdjointDerivative`: not provided (`providesAdjointDerivatives = false`).
///
/// # Safety
/// `c` as for every function; the arrays are not read.
#[allow(clippy::too_many_arguments)] // the C signature
pub unsafe fn get_adjoint_derivative<M: Model>(
    c: Fmi3Instance,
    _unknowns: *const Fmi3ValueReference,
    _n_unknowns: usize,
    _knowns: *const Fmi3ValueReference,
    _n_knowns: usize,
    _seed: *const f64,
    _n_seed: usize,
    _sensitivity: *mut f64,
    _n_sensitivity: usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3GetAdjointDerivative",
        masks::GET,
        String::new,
        |_| {
            Err(Failure::rejected(
                "not provided by this FMU (providesAdjointDerivatives = false)",
            ))
        },
    )
}

const NO_CONFIGURATION: &str = "this FMU has no structural parameters, so no configuration mode";

/// `fmi3EnterConfigurationMode`: no structural parameters.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn enter_configuration_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    unsupported::<M>(c, "fmi3EnterConfigurationMode", NO_CONFIGURATION)
}

/// `fmi3ExitConfigurationMode`: no structural parameters.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn exit_configuration_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    unsupported::<M>(c, "fmi3ExitConfigurationMode", NO_CONFIGURATION)
}

/// The eight clock interval and shift functions: this FMU has no clocks.
macro_rules! clock_functions {
    ($($field:ident => $name:literal($($arg:ident: $ty:ty),*);)*) => {
        $(
            #[doc = concat!("`", $name, "`: this FMU has no clocks.")]
            ///
            /// # Safety
            /// `c` as for every function; the arrays are not touched.
            pub unsafe fn $field<M: Model>(
                c: Fmi3Instance,
                _vrs: *const Fmi3ValueReference,
                _nvr: usize,
                $($arg: $ty),*
            ) -> Fmi3Status {
                let _ = ($($arg),*);
                unsupported::<M>(c, $name, NO_CLOCKS)
            }
        )*
    };
}

clock_functions! {
    get_interval_decimal => "fmi3GetIntervalDecimal"(intervals: *mut f64, qualifiers: *mut c_int);
    get_interval_fraction => "fmi3GetIntervalFraction"(
        counters: *mut u64, resolutions: *mut u64, qualifiers: *mut c_int);
    get_shift_decimal => "fmi3GetShiftDecimal"(shifts: *mut f64);
    get_shift_fraction => "fmi3GetShiftFraction"(counters: *mut u64, resolutions: *mut u64);
    set_interval_decimal => "fmi3SetIntervalDecimal"(intervals: *const f64);
    set_interval_fraction => "fmi3SetIntervalFraction"(
        counters: *const u64, resolutions: *const u64);
    set_shift_decimal => "fmi3SetShiftDecimal"(shifts: *const f64);
    set_shift_fraction => "fmi3SetShiftFraction"(counters: *const u64, resolutions: *const u64);
}

const NO_EVENT_MODE: &str = "only in Event Mode, which this FMU has not (hasEventMode = false)";

/// `fmi3EvaluateDiscreteStates`: no event mode.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn evaluate_discrete_states<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    unsupported::<M>(c, "fmi3EvaluateDiscreteStates", NO_EVENT_MODE)
}

/// `fmi3UpdateDiscreteStates`: no event mode.
///
/// # Safety
/// `c` as for every function; the pointers are not written.
pub unsafe fn update_discrete_states<M: Model>(
    c: Fmi3Instance,
    _discrete_states_need_update: *mut Fmi3Boolean,
    _terminate_simulation: *mut Fmi3Boolean,
    _nominals_changed: *mut Fmi3Boolean,
    _values_changed: *mut Fmi3Boolean,
    _next_event_time_defined: *mut Fmi3Boolean,
    _next_event_time: *mut f64,
) -> Fmi3Status {
    unsupported::<M>(c, "fmi3UpdateDiscreteStates", NO_EVENT_MODE)
}

// ---------------------------------------------------------------------------------------------
// Co-Simulation functions
// ---------------------------------------------------------------------------------------------

/// `fmi3EnterStepMode`: only from Event Mode; this FMU enters Step Mode at
/// `fmi3ExitInitializationMode`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn enter_step_mode<M: Model>(c: Fmi3Instance) -> Fmi3Status {
    unsupported::<M>(
        c,
        "fmi3EnterStepMode",
        "only from Event Mode, which this FMU has not (hasEventMode = false): it is in Step \
         Mode from fmi3ExitInitializationMode on",
    )
}

/// `fmi3GetOutputDerivatives`: not supported (`maxOutputDerivativeOrder = 0`).
///
/// # Safety
/// `c` as for every function; the arrays are not read.
pub unsafe fn get_output_derivatives<M: Model>(
    c: Fmi3Instance,
    _vrs: *const Fmi3ValueReference,
    _nvr: usize,
    _orders: *const i32,
    _values: *mut f64,
    _n_values: usize,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3GetOutputDerivatives",
        masks::GET_OUTPUT_DERIVATIVES,
        String::new,
        |_| {
            Err(Failure::rejected(
                "not supported by this FMU (maxOutputDerivativeOrder = 0)",
            ))
        },
    )
}

/// `fmi3DoStep`. On `fmi3OK` and `fmi3Discard` it writes `eventHandlingNeeded = false`,
/// `terminateSimulation = false`, `earlyReturn = false` and `lastSuccessfulTime` (the time
/// reached: the step's end, or where a discarded step stopped). All four pointers must be
/// non-NULL; a rejected call writes none of them.
///
/// # Safety
/// The four output pointers must be NULL or valid for writing one value each.
#[allow(clippy::too_many_arguments)] // the C signature
pub unsafe fn do_step<M: Model>(
    c: Fmi3Instance,
    current_communication_point: f64,
    communication_step_size: f64,
    no_set_fmu_state_prior: Fmi3Boolean,
    event_handling_needed: *mut Fmi3Boolean,
    terminate_simulation: *mut Fmi3Boolean,
    early_return: *mut Fmi3Boolean,
    last_successful_time: *mut f64,
) -> Fmi3Status {
    with_instance::<M, _>(
        c,
        "fmi3DoStep",
        masks::DO_STEP,
        || {
            format!(
                "currentCommunicationPoint={current_communication_point}, \
                 communicationStepSize={communication_step_size}, \
                 noSetFMUStatePriorToCurrentPoint={no_set_fmu_state_prior}"
            )
        },
        |instance| {
            check_out(event_handling_needed, "eventHandlingNeeded")?;
            check_out(terminate_simulation, "terminateSimulation")?;
            check_out(early_return, "earlyReturn")?;
            check_out(last_successful_time, "lastSuccessfulTime")?;
            let result = crate::calls::do_step(
                instance,
                current_communication_point,
                communication_step_size,
            );
            let completed = match &result {
                Ok(_) => true,
                Err(failure) => failure.status == Status::Discard,
            };
            if completed {
                // SAFETY: each pointer checked non-NULL and aligned above, valid for one value
                // by the FMI contract; written through the raw pointer, so outputs the caller
                // passed as the same address never become two references.
                unsafe {
                    event_handling_needed.write(FMI3_FALSE);
                    terminate_simulation.write(FMI3_FALSE);
                    early_return.write(FMI3_FALSE);
                    last_successful_time.write(instance.time);
                }
            }
            result
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Model Exchange and Scheduled Execution functions: exported (importers look every function of
// the header up), never supported
// ---------------------------------------------------------------------------------------------

/// `fmi3InstantiateModelExchange`: this FMU is Co-Simulation only; returns NULL after logging
/// why (when a callback is given).
///
/// # Safety
/// `instance_name` must be NULL or NUL-terminated.
pub unsafe fn instantiate_model_exchange<M: Model>(
    instance_name: Fmi3String,
    _instantiation_token: Fmi3String,
    _resource_path: Fmi3String,
    _visible: Fmi3Boolean,
    _logging_on: Fmi3Boolean,
    instance_environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
) -> Fmi3Instance {
    // SAFETY: the caller's contract on `instance_name`.
    unsafe {
        refuse_instantiation(
            instance_name,
            instance_environment,
            log_message,
            "fmi3InstantiateModelExchange",
        )
    }
}

/// `fmi3InstantiateScheduledExecution`: this FMU is Co-Simulation only; returns NULL after
/// logging why.
///
/// # Safety
/// `instance_name` must be NULL or NUL-terminated.
#[allow(clippy::too_many_arguments)] // the C signature
pub unsafe fn instantiate_scheduled_execution<M: Model>(
    instance_name: Fmi3String,
    _instantiation_token: Fmi3String,
    _resource_path: Fmi3String,
    _visible: Fmi3Boolean,
    _logging_on: Fmi3Boolean,
    instance_environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
    _clock_update: Fmi3ClockUpdateCallback,
    _lock_preemption: Fmi3LockPreemptionCallback,
    _unlock_preemption: Fmi3UnlockPreemptionCallback,
) -> Fmi3Instance {
    // SAFETY: the caller's contract on `instance_name`.
    unsafe {
        refuse_instantiation(
            instance_name,
            instance_environment,
            log_message,
            "fmi3InstantiateScheduledExecution",
        )
    }
}

/// Logs that `function` is not supported (the FMU is Co-Simulation only) and returns NULL.
///
/// # Safety
/// `instance_name` must be NULL or NUL-terminated.
unsafe fn refuse_instantiation(
    instance_name: Fmi3String,
    instance_environment: Fmi3InstanceEnvironment,
    log_message: Fmi3LogMessageCallback,
    function: &str,
) -> Fmi3Instance {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let name = if instance_name.is_null() {
            c"(NULL)".to_owned()
        } else {
            // SAFETY: non-NULL, NUL-terminated by the FMI contract.
            unsafe { CStr::from_ptr(instance_name) }.to_owned()
        };
        Logger::fmi3(log_message, instance_environment, name, false).status(
            Status::Error,
            &format!(
                "{function}: this FMU supports only Co-Simulation \
                 (fmi3InstantiateCoSimulation); no instance created"
            ),
        );
    }));
    drop(outcome);
    std::ptr::null_mut()
}

const NOT_MODEL_EXCHANGE: &str = "a Model Exchange function: this FMU supports only Co-Simulation";

/// The Model Exchange and Scheduled Execution functions on an instance: each refuses the call.
macro_rules! refused_functions {
    ($($field:ident => $name:literal($($arg:ident: $ty:ty),*) $why:expr;)*) => {
        $(
            #[doc = concat!("`", $name, "`: not supported (Co-Simulation only).")]
            ///
            /// # Safety
            /// `c` as for every function; the other arguments are not touched.
            pub unsafe fn $field<M: Model>(c: Fmi3Instance, $($arg: $ty),*) -> Fmi3Status {
                let _ = ($($arg),*);
                unsupported::<M>(c, $name, $why)
            }
        )*
    };
}

refused_functions! {
    enter_continuous_time_mode => "fmi3EnterContinuousTimeMode"() NOT_MODEL_EXCHANGE;
    completed_integrator_step => "fmi3CompletedIntegratorStep"(
        no_set_prior: Fmi3Boolean, enter_event_mode: *mut Fmi3Boolean,
        terminate_simulation: *mut Fmi3Boolean) NOT_MODEL_EXCHANGE;
    set_time => "fmi3SetTime"(time: f64) NOT_MODEL_EXCHANGE;
    set_continuous_states => "fmi3SetContinuousStates"(states: *const f64, n: usize)
        NOT_MODEL_EXCHANGE;
    get_continuous_state_derivatives => "fmi3GetContinuousStateDerivatives"(
        derivatives: *mut f64, n: usize) NOT_MODEL_EXCHANGE;
    get_event_indicators => "fmi3GetEventIndicators"(indicators: *mut f64, n: usize)
        NOT_MODEL_EXCHANGE;
    get_continuous_states => "fmi3GetContinuousStates"(states: *mut f64, n: usize)
        NOT_MODEL_EXCHANGE;
    get_nominals_of_continuous_states => "fmi3GetNominalsOfContinuousStates"(
        nominals: *mut f64, n: usize) NOT_MODEL_EXCHANGE;
    get_number_of_event_indicators => "fmi3GetNumberOfEventIndicators"(n: *mut usize)
        NOT_MODEL_EXCHANGE;
    get_number_of_continuous_states => "fmi3GetNumberOfContinuousStates"(n: *mut usize)
        NOT_MODEL_EXCHANGE;
    activate_model_partition => "fmi3ActivateModelPartition"(
        clock_reference: Fmi3ValueReference, activation_time: f64)
        "a Scheduled Execution function: this FMU supports only Co-Simulation";
}
