//! The FMI 2.0 Co-Simulation functions, generic over the [`Model`]: argument handling in FMI
//! 2.0's types around the shared bodies of [`crate::calls`]. [`crate::export_fmi2!`] emits the
//! `#[no_mangle] extern "C"` symbols that call these.
//!
//! # Safety
//!
//! Every function here is `unsafe` because the environment hands over raw pointers: each one
//! must be NULL or valid for the documented number of elements (the FMI 2.0 contract). NULL is
//! checked and rejected with a log message; so are misaligned pointers and unknown
//! `fmi2Component`/`fmi2FMUstate` handles, which are looked up, never dereferenced.

use super::abi::*;
use crate::calls::*;
use crate::instance::{
    masks, register, unregister, with_instance, CallResult, Failure, Instance, Phase,
};
use crate::logger::Logger;
use crate::model::Model;
use crate::status::Status;
use crate::variables::BaseType;
use std::ffi::{c_char, c_int, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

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
                Status::Error,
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
        let expected = super::xml::guid::<M>();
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
    with_instance::<M, _>(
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
            Ok(Status::Ok)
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
    with_instance::<M, _>(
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
            set_up_experiment(
                instance,
                bool_of(tolerance_defined).then_some(tolerance),
                start_time,
                bool_of(stop_time_defined).then_some(stop_time),
            )
        },
    )
}

/// `fmi2EnterInitializationMode`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn enter_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M, _>(
        c,
        "fmi2EnterInitializationMode",
        masks::INSTANTIATED,
        String::new,
        |instance| {
            instance.phase = Phase::InitializationMode;
            Ok(Status::Ok)
        },
    )
}

/// `fmi2ExitInitializationMode`: builds the model from the parameters (validating them).
///
/// # Safety
/// `c` as for every function.
pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M, _>(
        c,
        "fmi2ExitInitializationMode",
        masks::INITIALIZATION_MODE,
        String::new,
        |instance| crate::calls::exit_initialization_mode(instance, "fmi2ExitInitializationMode"),
    )
}

/// `fmi2Terminate`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn terminate<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M, _>(
        c,
        "fmi2Terminate",
        masks::TERMINATE,
        String::new,
        |instance| {
            instance.phase = Phase::Terminated;
            Ok(Status::Ok)
        },
    )
}

/// `fmi2Reset`: back to the start values, as after `fmi2Instantiate`.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn reset<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M, _>(c, "fmi2Reset", masks::ANY, String::new, crate::calls::reset)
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
        get_values(instance, Self::GET, vrs, out, BaseType::Real, read_real)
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
            check_real,
            write_real,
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
            read_integer,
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
            check_integer,
            write_integer,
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
        get_values(instance, Self::GET, vrs, out, BaseType::Boolean, |a, m| {
            read_boolean(a, m).map(fmi_bool)
        })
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
            |a, m, x| write_boolean(a, m, bool_of(x)),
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
        get_strings(instance, Self::GET, vrs, out)
    }

    unsafe fn set_from<M: Model>(
        instance: &mut Instance<M>,
        vrs: &[u32],
        values: &[Fmi2String],
    ) -> CallResult {
        // SAFETY: the caller's contract on each string, passed on.
        unsafe { set_strings(instance, vrs, values) }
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
    with_instance::<M, _>(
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
    with_instance::<M, _>(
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

/// `fmi2GetFMUstate`: a new state, or the given one overwritten when `*FMUstate` is non-NULL.
///
/// # Safety
/// `fmu_state` must be NULL or valid for reading and writing one pointer.
pub unsafe fn get_fmu_state<M: Model>(
    c: Fmi2Component,
    fmu_state: *mut Fmi2FmuState,
) -> Fmi2Status {
    with_instance::<M, _>(c, "fmi2GetFMUstate", masks::ANY, String::new, |instance| {
        // SAFETY: FMI contract on `fmu_state`, passed on.
        unsafe { crate::calls::get_fmu_state(instance, fmu_state) }
    })
}

/// `fmi2SetFMUstate`: the instance continues from the saved state (which stays valid). A state
/// of another kind ([`Model::snapshot_kind`]: the structural parameters changed since it was
/// taken) is `fmi2Error` with a message, and nothing changes.
///
/// # Safety
/// `c` as for every function; `fmu_state` is looked up, not dereferenced.
pub unsafe fn set_fmu_state<M: Model>(c: Fmi2Component, fmu_state: Fmi2FmuState) -> Fmi2Status {
    with_instance::<M, _>(c, "fmi2SetFMUstate", masks::ANY, String::new, |instance| {
        crate::calls::set_fmu_state(instance, fmu_state)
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
    with_instance::<M, _>(c, "fmi2FreeFMUstate", masks::ANY, String::new, |instance| {
        // SAFETY: FMI contract on `fmu_state`, passed on.
        unsafe { crate::calls::free_fmu_state(instance, fmu_state) }
    })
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
    with_instance::<M, _>(
        c,
        "fmi2SerializedFMUstateSize",
        masks::ANY,
        String::new,
        |instance| {
            // SAFETY: FMI contract on `size`, passed on.
            unsafe { crate::calls::serialized_fmu_state_size(instance, fmu_state, size) }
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
    with_instance::<M, _>(
        c,
        "fmi2SerializeFMUstate",
        masks::ANY,
        || format!("size={size}"),
        |instance| {
            // SAFETY: FMI contract on `serialized_state`, passed on.
            unsafe {
                crate::calls::serialize_fmu_state(
                    instance,
                    fmu_state,
                    serialized_state as *mut u8,
                    size,
                )
            }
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
    with_instance::<M, _>(
        c,
        "fmi2DeSerializeFMUstate",
        masks::ANY,
        || format!("size={size}"),
        |instance| {
            // SAFETY: FMI contract on both pointers, passed on.
            unsafe {
                crate::calls::deserialize_fmu_state(
                    instance,
                    serialized_state as *const u8,
                    size,
                    fmu_state,
                )
            }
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
    with_instance::<M, _>(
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
    with_instance::<M, _>(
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
    with_instance::<M, _>(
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
    with_instance::<M, _>(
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
            crate::calls::do_step(
                instance,
                current_communication_point,
                communication_step_size,
            )
        },
    )
}

/// `fmi2CancelStep`: steps are synchronous, so there is never a step to cancel.
///
/// # Safety
/// `c` as for every function.
pub unsafe fn cancel_step<M: Model>(c: Fmi2Component) -> Fmi2Status {
    with_instance::<M, _>(c, "fmi2CancelStep", masks::CANCEL_STEP, String::new, |_| {
        Ok(Status::Ok)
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
    with_instance::<M, _>(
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
                    Ok(Status::Ok)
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
