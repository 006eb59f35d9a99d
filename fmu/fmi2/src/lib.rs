//! The FMI 2.0 Co-Simulation export layer shared by the Harpoon FMUs (the pattern of the
//! Reference FMUs: one shared layer, per model a small variable table).
//!
//! - [`abi`]: the C types of the official headers, written by hand.
//! - [`variables`]: the variable table, the single source of getters/setters and XML.
//! - [`model`]: the [`Model`] trait each FMU implements.
//! - [`instance`]: the state machine, the instance registry, FMU states.
//! - [`state_envelope`]: the serialized FMU state (magic, version, GUID, kind, CRC-32).
//! - [`exports`]: every FMI 2.0 Co-Simulation and common function, generic over the model.
//! - [`logger`]: the environment's logger with the standard categories.
//! - [`xml`]: modelDescription.xml (GUID from its content) and documentation/index.html.
//!
//! A model crate implements [`Model`] and calls [`export_fmi2!`] once; that emits the
//! `#[no_mangle] extern "C"` symbols of the FMU's shared library.

pub mod abi;
pub mod exports;
pub mod instance;
pub mod logger;
pub mod model;
pub mod state_envelope;
pub mod testing;
pub mod variables;
pub mod xml;

pub use abi::Fmi2Status;
pub use model::{Events, Model, ModelError, StepError};
pub use variables::{
    Accessor, Causality, DefaultExperiment, Feedthrough, Initial, ModelInfo, UnitDefinition,
    Variability, Variable,
};

/// Emits every FMI 2.0 Co-Simulation and common function as a `#[no_mangle] extern "C"` symbol
/// for the model type `$model` (one model per shared library). Each symbol is assigned to the
/// header's function-pointer type ([`abi::function_types`]), so a signature drift fails to
/// compile.
///
/// ```text
/// harpoon_fmi2::export_fmi2!(crate::PlantFmu);
/// ```
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        /// The exported FMI 2.0 functions of this FMU (see `harpoon_fmi2::exports`).
        #[allow(non_snake_case, clippy::missing_safety_doc)]
        pub mod fmi2_exports {
            use super::*;
            use ::std::ffi::{c_char, c_int};
            use $crate::abi::*;
            use $crate::exports as ex;

            /// `fmi2GetTypesPlatform`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                ex::get_types_platform()
            }
            /// `fmi2GetVersion`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetVersion() -> *const c_char {
                ex::get_version()
            }
            /// `fmi2SetDebugLogging`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Fmi2Component,
                logging_on: Fmi2Boolean,
                n_categories: usize,
                categories: *const Fmi2String,
            ) -> Fmi2Status {
                ex::set_debug_logging::<$model>(c, logging_on, n_categories, categories)
            }
            /// `fmi2Instantiate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                instance_name: Fmi2String,
                fmu_type: c_int,
                fmu_guid: Fmi2String,
                fmu_resource_location: Fmi2String,
                functions: *const Fmi2CallbackFunctions,
                visible: Fmi2Boolean,
                logging_on: Fmi2Boolean,
            ) -> Fmi2Component {
                ex::instantiate::<$model>(
                    instance_name,
                    fmu_type,
                    fmu_guid,
                    fmu_resource_location,
                    functions,
                    visible,
                    logging_on,
                )
            }
            /// `fmi2FreeInstance`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
                ex::free_instance::<$model>(c)
            }
            /// `fmi2SetupExperiment`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Fmi2Component,
                tolerance_defined: Fmi2Boolean,
                tolerance: Fmi2Real,
                start_time: Fmi2Real,
                stop_time_defined: Fmi2Boolean,
                stop_time: Fmi2Real,
            ) -> Fmi2Status {
                ex::setup_experiment::<$model>(
                    c,
                    tolerance_defined,
                    tolerance,
                    start_time,
                    stop_time_defined,
                    stop_time,
                )
            }
            /// `fmi2EnterInitializationMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
                ex::enter_initialization_mode::<$model>(c)
            }
            /// `fmi2ExitInitializationMode`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
                ex::exit_initialization_mode::<$model>(c)
            }
            /// `fmi2Terminate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
                ex::terminate::<$model>(c)
            }
            /// `fmi2Reset`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
                ex::reset::<$model>(c)
            }
            /// `fmi2GetReal`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut Fmi2Real,
            ) -> Fmi2Status {
                ex::get_real::<$model>(c, vr, nvr, value)
            }
            /// `fmi2GetInteger`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut Fmi2Integer,
            ) -> Fmi2Status {
                ex::get_integer::<$model>(c, vr, nvr, value)
            }
            /// `fmi2GetBoolean`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                ex::get_boolean::<$model>(c, vr, nvr, value)
            }
            /// `fmi2GetString`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *mut Fmi2String,
            ) -> Fmi2Status {
                ex::get_string::<$model>(c, vr, nvr, value)
            }
            /// `fmi2SetReal`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const Fmi2Real,
            ) -> Fmi2Status {
                ex::set_real::<$model>(c, vr, nvr, value)
            }
            /// `fmi2SetInteger`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const Fmi2Integer,
            ) -> Fmi2Status {
                ex::set_integer::<$model>(c, vr, nvr, value)
            }
            /// `fmi2SetBoolean`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const Fmi2Boolean,
            ) -> Fmi2Status {
                ex::set_boolean::<$model>(c, vr, nvr, value)
            }
            /// `fmi2SetString`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                nvr: usize,
                value: *const Fmi2String,
            ) -> Fmi2Status {
                ex::set_string::<$model>(c, vr, nvr, value)
            }
            /// `fmi2GetFMUstate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: Fmi2Component,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                ex::get_fmu_state::<$model>(c, state)
            }
            /// `fmi2SetFMUstate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: Fmi2Component,
                state: Fmi2FmuState,
            ) -> Fmi2Status {
                ex::set_fmu_state::<$model>(c, state)
            }
            /// `fmi2FreeFMUstate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: Fmi2Component,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                ex::free_fmu_state::<$model>(c, state)
            }
            /// `fmi2SerializedFMUstateSize`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Fmi2Component,
                state: Fmi2FmuState,
                size: *mut usize,
            ) -> Fmi2Status {
                ex::serialized_fmu_state_size::<$model>(c, state, size)
            }
            /// `fmi2SerializeFMUstate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Fmi2Component,
                state: Fmi2FmuState,
                serialized_state: *mut Fmi2Byte,
                size: usize,
            ) -> Fmi2Status {
                ex::serialize_fmu_state::<$model>(c, state, serialized_state, size)
            }
            /// `fmi2DeSerializeFMUstate`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Fmi2Component,
                serialized_state: *const Fmi2Byte,
                size: usize,
                state: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                ex::de_serialize_fmu_state::<$model>(c, serialized_state, size, state)
            }
            /// `fmi2GetDirectionalDerivative` (not provided: fmi2Error).
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Fmi2Component,
                _v_unknown_ref: *const Fmi2ValueReference,
                _n_unknown: usize,
                _v_known_ref: *const Fmi2ValueReference,
                _n_known: usize,
                _dv_known: *const Fmi2Real,
                _dv_unknown: *mut Fmi2Real,
            ) -> Fmi2Status {
                ex::get_directional_derivative::<$model>(c)
            }
            /// `fmi2SetRealInputDerivatives` (not supported: fmi2Error).
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: Fmi2Component,
                _vr: *const Fmi2ValueReference,
                _nvr: usize,
                _order: *const Fmi2Integer,
                _value: *const Fmi2Real,
            ) -> Fmi2Status {
                ex::set_real_input_derivatives::<$model>(c)
            }
            /// `fmi2GetRealOutputDerivatives` (not supported: fmi2Error).
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: Fmi2Component,
                _vr: *const Fmi2ValueReference,
                _nvr: usize,
                _order: *const Fmi2Integer,
                _value: *mut Fmi2Real,
            ) -> Fmi2Status {
                ex::get_real_output_derivatives::<$model>(c)
            }
            /// `fmi2DoStep`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: Fmi2Component,
                current_communication_point: Fmi2Real,
                communication_step_size: Fmi2Real,
                no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
            ) -> Fmi2Status {
                ex::do_step::<$model>(
                    c,
                    current_communication_point,
                    communication_step_size,
                    no_set_fmu_state_prior_to_current_point,
                )
            }
            /// `fmi2CancelStep` (no step is ever in progress: fmi2Error).
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
                ex::cancel_step::<$model>(c)
            }
            /// `fmi2GetStatus`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: Fmi2Component,
                s: c_int,
                value: *mut Fmi2Status,
            ) -> Fmi2Status {
                ex::get_status::<$model>(c, s, value)
            }
            /// `fmi2GetRealStatus`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: Fmi2Component,
                s: c_int,
                value: *mut Fmi2Real,
            ) -> Fmi2Status {
                ex::get_real_status::<$model>(c, s, value)
            }
            /// `fmi2GetIntegerStatus`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: Fmi2Component,
                s: c_int,
                value: *mut Fmi2Integer,
            ) -> Fmi2Status {
                ex::get_integer_status::<$model>(c, s, value)
            }
            /// `fmi2GetBooleanStatus`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: Fmi2Component,
                s: c_int,
                value: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                ex::get_boolean_status::<$model>(c, s, value)
            }
            /// `fmi2GetStringStatus`.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: Fmi2Component,
                s: c_int,
                value: *mut Fmi2String,
            ) -> Fmi2Status {
                ex::get_string_status::<$model>(c, s, value)
            }

            /// Every exported function as the header's function-pointer type (compiles only
            /// while each signature matches its `fmi2...TYPE`), for tests and benchmarks.
            pub const FUNCTIONS: $crate::abi::Fmi2Functions = $crate::abi::Fmi2Functions {
                get_types_platform: fmi2GetTypesPlatform,
                get_version: fmi2GetVersion,
                set_debug_logging: fmi2SetDebugLogging,
                instantiate: fmi2Instantiate,
                free_instance: fmi2FreeInstance,
                setup_experiment: fmi2SetupExperiment,
                enter_initialization_mode: fmi2EnterInitializationMode,
                exit_initialization_mode: fmi2ExitInitializationMode,
                terminate: fmi2Terminate,
                reset: fmi2Reset,
                get_real: fmi2GetReal,
                get_integer: fmi2GetInteger,
                get_boolean: fmi2GetBoolean,
                get_string: fmi2GetString,
                set_real: fmi2SetReal,
                set_integer: fmi2SetInteger,
                set_boolean: fmi2SetBoolean,
                set_string: fmi2SetString,
                get_fmu_state: fmi2GetFMUstate,
                set_fmu_state: fmi2SetFMUstate,
                free_fmu_state: fmi2FreeFMUstate,
                serialized_fmu_state_size: fmi2SerializedFMUstateSize,
                serialize_fmu_state: fmi2SerializeFMUstate,
                de_serialize_fmu_state: fmi2DeSerializeFMUstate,
                get_directional_derivative: fmi2GetDirectionalDerivative,
                set_real_input_derivatives: fmi2SetRealInputDerivatives,
                get_real_output_derivatives: fmi2GetRealOutputDerivatives,
                do_step: fmi2DoStep,
                cancel_step: fmi2CancelStep,
                get_status: fmi2GetStatus,
                get_real_status: fmi2GetRealStatus,
                get_integer_status: fmi2GetIntegerStatus,
                get_boolean_status: fmi2GetBooleanStatus,
                get_string_status: fmi2GetStringStatus,
            };
        }
    };
}

/// A `Real` parameter (`fixed`, `initial = exact`) stored at a place in the model:
/// `real_parameter!(Model, "m_body", 10, Some("kg"), "Body mass", m => m.params.m_body)`;
/// `..., "Body mass", min = Some(0.0), m => ...` declares a lower bound (in the model
/// description, and `fmi2SetReal` refuses values below it).
#[macro_export]
macro_rules! real_parameter {
    ($model:ty, $name:literal, $vr:expr, $unit:expr, $description:literal, $m:ident => $place:expr) => {
        $crate::real_parameter!($model, $name, $vr, $unit, $description, min = None, $m => $place)
    };
    ($model:ty, $name:literal, $vr:expr, $unit:expr, $description:literal, min = $min:expr,
     $m:ident => $place:expr) => {
        $crate::Variable {
            name: $name,
            value_reference: $vr,
            description: $description,
            causality: $crate::Causality::Parameter,
            variability: $crate::Variability::Fixed,
            initial: Some($crate::Initial::Exact),
            unit: $unit,
            accessor: $crate::Accessor::Real {
                get: |$m: &$model| Some($place),
                set: Some(|$m: &mut $model, x: f64| $place = x),
                min: $min,
                max: None,
            },
        }
    };
}

/// An `Integer` parameter (`fixed`, `initial = exact`) with a `min`/`max` range, converted with
/// `from`/`into` functions: `integer_parameter!(Model, "joint_type", 1, 0, 2, "...",
/// m => get_expr, (m, x) => set_stmt)`.
#[macro_export]
macro_rules! integer_parameter {
    ($model:ty, $name:literal, $vr:expr, $min:expr, $max:expr, $description:literal,
     $m:ident => $get:expr, ($ms:ident, $x:ident) => $set:expr) => {
        $crate::Variable {
            name: $name,
            value_reference: $vr,
            description: $description,
            causality: $crate::Causality::Parameter,
            variability: $crate::Variability::Fixed,
            initial: Some($crate::Initial::Exact),
            unit: None,
            accessor: $crate::Accessor::Integer {
                get: |$m: &$model| Some($get),
                set: Some(|$ms: &mut $model, $x: i32| $set),
                min: Some($min),
                max: Some($max),
            },
        }
    };
}

/// A `Boolean` parameter (`fixed`, `initial = exact`) stored at a place in the model.
#[macro_export]
macro_rules! boolean_parameter {
    ($model:ty, $name:literal, $vr:expr, $description:literal, $m:ident => $place:expr) => {
        $crate::Variable {
            name: $name,
            value_reference: $vr,
            description: $description,
            causality: $crate::Causality::Parameter,
            variability: $crate::Variability::Fixed,
            initial: Some($crate::Initial::Exact),
            unit: None,
            accessor: $crate::Accessor::Boolean {
                get: |$m: &$model| Some($place),
                set: Some(|$m: &mut $model, x: bool| $place = x),
            },
        }
    };
}

/// A continuous `Real` input stored at a place in the model.
#[macro_export]
macro_rules! real_input {
    ($model:ty, $name:literal, $vr:expr, $unit:expr, $description:literal, $m:ident => $place:expr) => {
        $crate::Variable {
            name: $name,
            value_reference: $vr,
            description: $description,
            causality: $crate::Causality::Input,
            variability: $crate::Variability::Continuous,
            initial: None,
            unit: $unit,
            accessor: $crate::Accessor::Real {
                get: |$m: &$model| Some($place),
                set: Some(|$m: &mut $model, x: f64| $place = x),
                min: None,
                max: None,
            },
        }
    };
}

/// A discrete `Boolean` input stored at a place in the model.
#[macro_export]
macro_rules! boolean_input {
    ($model:ty, $name:literal, $vr:expr, $description:literal, $m:ident => $place:expr) => {
        $crate::Variable {
            name: $name,
            value_reference: $vr,
            description: $description,
            causality: $crate::Causality::Input,
            variability: $crate::Variability::Discrete,
            initial: None,
            unit: None,
            accessor: $crate::Accessor::Boolean {
                get: |$m: &$model| Some($place),
                set: Some(|$m: &mut $model, x: bool| $place = x),
            },
        }
    };
}

/// A calculated `Real` output (`continuous` or `discrete`); the getter returns `Option<f64>`
/// (`None` before initialization).
#[macro_export]
macro_rules! real_output {
    ($model:ty, $name:literal, $vr:expr, $variability:ident, $unit:expr, $description:literal,
     $m:ident => $get:expr) => {
        $crate::Variable {
            name: $name,
            value_reference: $vr,
            description: $description,
            causality: $crate::Causality::Output,
            variability: $crate::Variability::$variability,
            initial: Some($crate::Initial::Calculated),
            unit: $unit,
            accessor: $crate::Accessor::Real {
                get: |$m: &$model| $get,
                set: None,
                min: None,
                max: None,
            },
        }
    };
}

/// A calculated discrete `Boolean` output; the getter returns `Option<bool>`.
#[macro_export]
macro_rules! boolean_output {
    ($model:ty, $name:literal, $vr:expr, $description:literal, $m:ident => $get:expr) => {
        $crate::Variable {
            name: $name,
            value_reference: $vr,
            description: $description,
            causality: $crate::Causality::Output,
            variability: $crate::Variability::Discrete,
            initial: Some($crate::Initial::Calculated),
            unit: None,
            accessor: $crate::Accessor::Boolean {
                get: |$m: &$model| $get,
                set: None,
            },
        }
    };
}
