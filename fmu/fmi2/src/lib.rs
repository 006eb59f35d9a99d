//! The FMI 2.0 Co-Simulation export layer shared by the Harpoon FMUs (the pattern of the
//! Reference FMUs: one shared layer, per model a small variable table).
//!
//! - [`abi`]: the C ABI (crate `harpoon-fmi2-abi`, shared with the importer): types, statuses,
//!   the function list.
//! - [`variables`]: the variable table, the single source of getters/setters and XML.
//! - [`model`]: the [`Model`] trait each FMU implements.
//! - [`instance`]: the state machine, the instance registry, FMU states.
//! - [`state_envelope`]: the serialized FMU state (magic, version, GUID, kind, CRC-32).
//! - [`exports`]: every FMI 2.0 Co-Simulation and common function, generic over the model.
//! - [`logger`]: the environment's logger with the standard categories.
//! - [`xml`]: modelDescription.xml (GUID from its content) and documentation/index.html.
//!
//! A model crate implements [`Model`] and calls [`export_fmi2!`] once; that emits the
//! `#[no_mangle] extern "C"` symbols of the FMU's shared library. Tests drive them in-process
//! through the dev-only crate `harpoon-fmi2-testing`.

pub mod abi;
pub mod exports;
pub mod instance;
pub mod logger;
pub mod model;
pub mod state_envelope;
pub mod variables;
pub mod xml;

pub use abi::Fmi2Status;
pub use model::{Events, Model, ModelError, StepError};
pub use variables::{
    Accessor, Causality, DefaultExperiment, Feedthrough, Initial, ModelInfo, UnitDefinition,
    Variability, Variable,
};

/// Emits every FMI 2.0 Co-Simulation and common function as a `#[no_mangle] extern "C"` symbol
/// for the model type `$model` (one model per shared library): one wrapper per entry of the
/// ABI's function list ([`abi::fmi2_functions!`]), calling the function of the same name in
/// [`exports`], and the table `fmi2_exports::FUNCTIONS` of them all. Each wrapper is assigned to
/// the header's function-pointer type in that table, so a signature drift fails to compile.
///
/// ```text
/// harpoon_fmi2::export_fmi2!(crate::PlantFmu);
/// ```
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        $crate::abi::fmi2_functions!($crate::__export_fmi2_wrappers, $model);
    };
}

/// The expansion of [`export_fmi2!`] for one model over the ABI's function list.
#[doc(hidden)]
#[macro_export]
macro_rules! __export_fmi2_wrappers {
    ([$model:ty] $($name:ident => $field:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?;)*) => {
        /// The exported FMI 2.0 functions of this FMU (see `harpoon_fmi2::exports`).
        #[allow(non_snake_case, clippy::missing_safety_doc)]
        pub mod fmi2_exports {
            use super::*;
            #[allow(unused)]
            type Status = $crate::abi::Fmi2Status;

            $(
                #[doc = concat!("`", stringify!($name), "`.")]
                #[no_mangle]
                #[allow(unused_unsafe)] // fmi2GetTypesPlatform and fmi2GetVersion are safe
                pub unsafe extern "C" fn $name($($arg: $ty),*) $(-> $ret)? {
                    // SAFETY: the environment's pointers come with the FMI 2.0 contract of
                    // this function, which is the contract of `exports::` it forwards to.
                    unsafe { $crate::exports::$field::<$model>($($arg),*) }
                }
            )*

            /// Every exported function as the header's function-pointer type (compiles only
            /// while each signature matches its `fmi2...TYPE`), for tests and benchmarks.
            pub const FUNCTIONS: $crate::abi::Fmi2Functions = $crate::abi::Fmi2Functions {
                $($field: $name,)*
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
    ($model:ty, $name:expr, $vr:expr, $unit:expr, $description:literal, $m:ident => $place:expr) => {
        $crate::real_parameter!($model, $name, $vr, $unit, $description, min = None, $m => $place)
    };
    ($model:ty, $name:expr, $vr:expr, $unit:expr, $description:literal, min = $min:expr,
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
    ($model:ty, $name:expr, $vr:expr, $min:expr, $max:expr, $description:literal,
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
    ($model:ty, $name:expr, $vr:expr, $description:literal, $m:ident => $place:expr) => {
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
    ($model:ty, $name:expr, $vr:expr, $unit:expr, $description:literal, $m:ident => $place:expr) => {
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
    ($model:ty, $name:expr, $vr:expr, $description:literal, $m:ident => $place:expr) => {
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
    ($model:ty, $name:expr, $vr:expr, $variability:ident, $unit:expr, $description:literal,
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
    ($model:ty, $name:expr, $vr:expr, $description:literal, $m:ident => $get:expr) => {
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
