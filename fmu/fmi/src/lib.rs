//! The FMI export layer shared by the Harpoon FMUs, for FMI 2.0 and FMI 3.0 Co-Simulation at
//! once (the pattern of the Reference FMUs: one shared layer, per model a small variable table).
//!
//! Standard-neutral:
//! - [`variables`]: the variable table, the single source of getters/setters and XML.
//! - [`model`]: the [`Model`] trait each FMU implements.
//! - [`instance`]: the state machine, the instance registry, FMU states.
//! - [`calls`]: the bodies both standards' functions share (pointer checks, get/set through the
//!   table, experiment, step, FMU state).
//! - [`state_envelope`]: the serialized FMU state (magic, version, GUID or token, kind, CRC-32).
//! - [`logger`]: the environment's logger with the standard categories.
//! - [`status`]: the call outcome both standards share, and which standard a call is in.
//! - [`xml`]: what both generated modelDescriptions and documentation pages share.
//!
//! Per standard: [`fmi2`] and [`fmi3`], each its C ABI (`abi`), its exported functions
//! (`exports`) and its modelDescription.xml (`xml`).
//!
//! A model crate implements [`Model`] and calls [`export_fmi2!`] and [`export_fmi3!`] once
//! each; they emit the `#[no_mangle] extern "C"` symbols of both standards into the FMU's one
//! shared library. Tests drive them in-process through the dev-only crate
//! `harpoon-fmi-testing`.

pub mod calls;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod logger;
pub mod model;
pub mod state_envelope;
pub mod status;
pub mod variables;
pub mod xml;

pub use model::{Events, Model, ModelError, StepError};
pub use status::{Standard, Status};
pub use variables::{
    Accessor, Causality, DefaultExperiment, Feedthrough, Initial, ModelInfo, UnitDefinition,
    Variability, Variable,
};

/// Emits every FMI 2.0 Co-Simulation and common function as a `#[no_mangle] extern "C"` symbol
/// for the model type `$model` (one model per shared library): one wrapper per entry of the
/// ABI's function list ([`fmi2::abi::fmi2_functions!`]), calling the function of the same name
/// in [`fmi2::exports`], and the table `fmi2_exports::FUNCTIONS` of them all. Each wrapper is
/// assigned to the header's function-pointer type in that table, so a signature drift fails to
/// compile.
///
/// ```text
/// harpoon_fmi::export_fmi2!(crate::PlantFmu);
/// ```
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        $crate::fmi2::abi::fmi2_functions!($crate::__export_fmi2_wrappers, $model);
    };
}

/// The expansion of [`export_fmi2!`] for one model over the ABI's function list.
#[doc(hidden)]
#[macro_export]
macro_rules! __export_fmi2_wrappers {
    ([$model:ty] $($name:ident => $field:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?;)*) => {
        /// The exported FMI 2.0 functions of this FMU (see `harpoon_fmi::fmi2::exports`).
        #[allow(non_snake_case, clippy::missing_safety_doc)]
        pub mod fmi2_exports {
            use super::*;
            #[allow(unused)]
            type Status = $crate::fmi2::abi::Fmi2Status;

            $(
                #[doc = concat!("`", stringify!($name), "`.")]
                #[no_mangle]
                #[allow(unused_unsafe)] // fmi2GetTypesPlatform and fmi2GetVersion are safe
                pub unsafe extern "C" fn $name($($arg: $ty),*) $(-> $ret)? {
                    // SAFETY: the environment's pointers come with the FMI 2.0 contract of
                    // this function, which is the contract of `exports::` it forwards to.
                    unsafe { $crate::fmi2::exports::$field::<$model>($($arg),*) }
                }
            )*

            /// Every exported function as the header's function-pointer type (compiles only
            /// while each signature matches its `fmi2...TYPE`), for tests and benchmarks.
            pub const FUNCTIONS: $crate::fmi2::abi::Fmi2Functions =
                $crate::fmi2::abi::Fmi2Functions {
                    $($field: $name,)*
                };
        }
    };
}

/// Emits every FMI 3.0 Co-Simulation and common function as a `#[no_mangle] extern "C"` symbol
/// for the model type `$model`, as [`export_fmi2!`] does for FMI 2.0: one wrapper per entry of
/// [`fmi3::abi::fmi3_functions!`], calling the function of the same name in [`fmi3::exports`],
/// and the table `fmi3_exports::FUNCTIONS` (an `Fmi3Functions`, so a signature drift fails to
/// compile); likewise the Model Exchange and Scheduled Execution functions of
/// [`fmi3::abi::fmi3_other_functions!`], which refuse every call, and their table
/// `fmi3_exports::OTHER_FUNCTIONS`.
///
/// ```text
/// harpoon_fmi::export_fmi3!(crate::PlantFmu);
/// ```
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        /// The exported FMI 3.0 functions of this FMU (see `harpoon_fmi::fmi3::exports`).
        #[allow(non_snake_case, clippy::missing_safety_doc)]
        pub mod fmi3_exports {
            use super::*;
            #[allow(unused)]
            type Status = $crate::fmi3::abi::Fmi3Status;

            $crate::fmi3::abi::fmi3_functions!(
                $crate::__export_fmi3_wrappers,
                $model,
                Fmi3Functions,
                FUNCTIONS
            );
            $crate::fmi3::abi::fmi3_other_functions!(
                $crate::__export_fmi3_wrappers,
                $model,
                Fmi3OtherFunctions,
                OTHER_FUNCTIONS
            );
        }
    };
}

/// The expansion of [`export_fmi3!`] for one model over one of the ABI's function lists.
#[doc(hidden)]
#[macro_export]
macro_rules! __export_fmi3_wrappers {
    ([$model:ty, $table:ident, $constant:ident]
     $($name:ident => $field:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?;)*) => {
        $(
            #[doc = concat!("`", stringify!($name), "`.")]
            #[no_mangle]
            #[allow(unused_unsafe)] // fmi3GetVersion is safe
            pub unsafe extern "C" fn $name($($arg: $ty),*) $(-> $ret)? {
                // SAFETY: the environment's pointers come with the FMI 3.0 contract of this
                // function, which is the contract of `exports::` it forwards to.
                unsafe { $crate::fmi3::exports::$field::<$model>($($arg),*) }
            }
        )*

        /// Every function of the list as the header's function-pointer type (compiles only
        /// while each signature matches its `fmi3...TYPE`), for tests and benchmarks.
        pub const $constant: $crate::fmi3::abi::$table = $crate::fmi3::abi::$table {
            $($field: $name,)*
        };
    };
}

/// A `Real` parameter (`fixed`, `initial = exact`) stored at a place in the model:
/// `real_parameter!(Model, "m_body", 10, Some("kg"), "Body mass", m => m.params.m_body)`;
/// `..., "Body mass", min = Some(0.0), m => ...` declares a lower bound, `min = ..., max =
/// Some(1.0), m => ...` both (in the model description, and `fmi2SetReal` refuses values
/// outside them).
#[macro_export]
macro_rules! real_parameter {
    ($model:ty, $name:expr, $vr:expr, $unit:expr, $description:literal, $m:ident => $place:expr) => {
        $crate::real_parameter!($model, $name, $vr, $unit, $description, min = None, $m => $place)
    };
    ($model:ty, $name:expr, $vr:expr, $unit:expr, $description:literal, min = $min:expr,
     $m:ident => $place:expr) => {
        $crate::real_parameter!($model, $name, $vr, $unit, $description, min = $min, max = None,
            $m => $place)
    };
    ($model:ty, $name:expr, $vr:expr, $unit:expr, $description:literal, min = $min:expr,
     max = $max:expr, $m:ident => $place:expr) => {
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
                max: $max,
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
