//! The FMI 3.0 Co-Simulation function list, declared once, and what it expands into here.

use crate::{Fmi3Status, Fmi3StatusRaw};

/// Every function an FMI 3.0 Co-Simulation FMU exports: the common functions and the
/// Co-Simulation ones of `fmi3FunctionTypes.h`, in the header's order (the Model Exchange and
/// Scheduled Execution functions are [`fmi3_other_functions!`](crate::fmi3_other_functions): a Co-Simulation FMU exports
/// them only to refuse them, and an importer of one must not require them), declared once: C
/// name, the field name in [`Fmi3Functions`], the parameters (named as in the header, in snake
/// case) and the result.
/// A status is written `Status`: each expansion decides what that is ([`Fmi3Status`] for an
/// FMU, [`Fmi3StatusRaw`] for an importer).
///
/// `fmi3_functions!(my_macro)` expands to `my_macro! { [] ENTRIES }`, and
/// `fmi3_functions!(my_macro, TOKENS)` to `my_macro! { [TOKENS] ENTRIES }`, where each entry is
///
/// ```text
/// fmi3GetFloat64 => get_float64(instance: Fmi3Instance, value_references: *const
///     Fmi3ValueReference, n_value_references: usize, values: *mut f64, n_values: usize)
///     -> Status;
/// ```
///
/// (types as `$crate::` paths), the same shape as `harpoon_fmi2_abi::fmi2_functions!`. A
/// consumer matches
/// `[$($extra:tt)*] $($name:ident => $field:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?;)*`.
/// This crate expands it into [`function_types`], [`raw_function_types`], [`FUNCTION_NAMES`]
/// and [`Fmi3Functions`]; the export layer into the `#[no_mangle]` wrappers.
#[macro_export]
macro_rules! fmi3_functions {
    ($callback:path $(, $($extra:tt)*)?) => {
        $callback! {
            [$($($extra)*)?]
fmi3GetVersion => get_version() -> *const ::std::ffi::c_char;
            fmi3SetDebugLogging => set_debug_logging(
                instance: $crate::Fmi3Instance,
                logging_on: $crate::Fmi3Boolean,
                n_categories: usize,
                categories: *const $crate::Fmi3String
            ) -> Status;
            fmi3InstantiateCoSimulation => instantiate_co_simulation(
                instance_name: $crate::Fmi3String,
                instantiation_token: $crate::Fmi3String,
                resource_path: $crate::Fmi3String,
                visible: $crate::Fmi3Boolean,
                logging_on: $crate::Fmi3Boolean,
                event_mode_used: $crate::Fmi3Boolean,
                early_return_allowed: $crate::Fmi3Boolean,
                required_intermediate_variables: *const $crate::Fmi3ValueReference,
                n_required_intermediate_variables: usize,
                instance_environment: $crate::Fmi3InstanceEnvironment,
                log_message: $crate::Fmi3LogMessageCallback<Status>,
                intermediate_update: $crate::Fmi3IntermediateUpdateCallback
            ) -> $crate::Fmi3Instance;
            fmi3FreeInstance => free_instance(
                instance: $crate::Fmi3Instance
            );
            fmi3EnterInitializationMode => enter_initialization_mode(
                instance: $crate::Fmi3Instance,
                tolerance_defined: $crate::Fmi3Boolean,
                tolerance: f64,
                start_time: f64,
                stop_time_defined: $crate::Fmi3Boolean,
                stop_time: f64
            ) -> Status;
            fmi3ExitInitializationMode => exit_initialization_mode(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3EnterEventMode => enter_event_mode(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3Terminate => terminate(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3Reset => reset(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3GetFloat32 => get_float32(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut f32,
                n_values: usize
            ) -> Status;
            fmi3GetFloat64 => get_float64(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut f64,
                n_values: usize
            ) -> Status;
            fmi3GetInt8 => get_int8(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut i8,
                n_values: usize
            ) -> Status;
            fmi3GetUInt8 => get_uint8(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut u8,
                n_values: usize
            ) -> Status;
            fmi3GetInt16 => get_int16(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut i16,
                n_values: usize
            ) -> Status;
            fmi3GetUInt16 => get_uint16(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut u16,
                n_values: usize
            ) -> Status;
            fmi3GetInt32 => get_int32(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut i32,
                n_values: usize
            ) -> Status;
            fmi3GetUInt32 => get_uint32(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut u32,
                n_values: usize
            ) -> Status;
            fmi3GetInt64 => get_int64(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut i64,
                n_values: usize
            ) -> Status;
            fmi3GetUInt64 => get_uint64(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut u64,
                n_values: usize
            ) -> Status;
            fmi3GetBoolean => get_boolean(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut $crate::Fmi3Boolean,
                n_values: usize
            ) -> Status;
            fmi3GetString => get_string(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut $crate::Fmi3String,
                n_values: usize
            ) -> Status;
            fmi3GetBinary => get_binary(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                value_sizes: *mut usize,
                values: *mut $crate::Fmi3Binary,
                n_values: usize
            ) -> Status;
            fmi3GetClock => get_clock(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *mut $crate::Fmi3Clock
            ) -> Status;
            fmi3SetFloat32 => set_float32(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const f32,
                n_values: usize
            ) -> Status;
            fmi3SetFloat64 => set_float64(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const f64,
                n_values: usize
            ) -> Status;
            fmi3SetInt8 => set_int8(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const i8,
                n_values: usize
            ) -> Status;
            fmi3SetUInt8 => set_uint8(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const u8,
                n_values: usize
            ) -> Status;
            fmi3SetInt16 => set_int16(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const i16,
                n_values: usize
            ) -> Status;
            fmi3SetUInt16 => set_uint16(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const u16,
                n_values: usize
            ) -> Status;
            fmi3SetInt32 => set_int32(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const i32,
                n_values: usize
            ) -> Status;
            fmi3SetUInt32 => set_uint32(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const u32,
                n_values: usize
            ) -> Status;
            fmi3SetInt64 => set_int64(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const i64,
                n_values: usize
            ) -> Status;
            fmi3SetUInt64 => set_uint64(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const u64,
                n_values: usize
            ) -> Status;
            fmi3SetBoolean => set_boolean(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const $crate::Fmi3Boolean,
                n_values: usize
            ) -> Status;
            fmi3SetString => set_string(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const $crate::Fmi3String,
                n_values: usize
            ) -> Status;
            fmi3SetBinary => set_binary(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                value_sizes: *const usize,
                values: *const $crate::Fmi3Binary,
                n_values: usize
            ) -> Status;
            fmi3SetClock => set_clock(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                values: *const $crate::Fmi3Clock
            ) -> Status;
            fmi3GetNumberOfVariableDependencies => get_number_of_variable_dependencies(
                instance: $crate::Fmi3Instance,
                value_reference: $crate::Fmi3ValueReference,
                n_dependencies: *mut usize
            ) -> Status;
            fmi3GetVariableDependencies => get_variable_dependencies(
                instance: $crate::Fmi3Instance,
                dependent: $crate::Fmi3ValueReference,
                element_indices_of_dependent: *mut usize,
                independents: *mut $crate::Fmi3ValueReference,
                element_indices_of_independents: *mut usize,
                dependency_kinds: *mut ::std::ffi::c_int,
                n_dependencies: usize
            ) -> Status;
            fmi3GetFMUState => get_fmu_state(
                instance: $crate::Fmi3Instance,
                fmustate: *mut $crate::Fmi3FmuState
            ) -> Status;
            fmi3SetFMUState => set_fmu_state(
                instance: $crate::Fmi3Instance,
                fmustate: $crate::Fmi3FmuState
            ) -> Status;
            fmi3FreeFMUState => free_fmu_state(
                instance: $crate::Fmi3Instance,
                fmustate: *mut $crate::Fmi3FmuState
            ) -> Status;
            fmi3SerializedFMUStateSize => serialized_fmu_state_size(
                instance: $crate::Fmi3Instance,
                fmustate: $crate::Fmi3FmuState,
                size: *mut usize
            ) -> Status;
            fmi3SerializeFMUState => serialize_fmu_state(
                instance: $crate::Fmi3Instance,
                fmustate: $crate::Fmi3FmuState,
                serialized_state: *mut u8,
                size: usize
            ) -> Status;
            fmi3DeserializeFMUState => deserialize_fmu_state(
                instance: $crate::Fmi3Instance,
                serialized_state: *const u8,
                size: usize,
                fmustate: *mut $crate::Fmi3FmuState
            ) -> Status;
            fmi3GetDirectionalDerivative => get_directional_derivative(
                instance: $crate::Fmi3Instance,
                unknowns: *const $crate::Fmi3ValueReference,
                n_unknowns: usize,
                knowns: *const $crate::Fmi3ValueReference,
                n_knowns: usize,
                seed: *const f64,
                n_seed: usize,
                sensitivity: *mut f64,
                n_sensitivity: usize
            ) -> Status;
            fmi3GetAdjointDerivative => get_adjoint_derivative(
                instance: $crate::Fmi3Instance,
                unknowns: *const $crate::Fmi3ValueReference,
                n_unknowns: usize,
                knowns: *const $crate::Fmi3ValueReference,
                n_knowns: usize,
                seed: *const f64,
                n_seed: usize,
                sensitivity: *mut f64,
                n_sensitivity: usize
            ) -> Status;
            fmi3EnterConfigurationMode => enter_configuration_mode(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3ExitConfigurationMode => exit_configuration_mode(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3GetIntervalDecimal => get_interval_decimal(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                intervals: *mut f64,
                qualifiers: *mut ::std::ffi::c_int
            ) -> Status;
            fmi3GetIntervalFraction => get_interval_fraction(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                counters: *mut u64,
                resolutions: *mut u64,
                qualifiers: *mut ::std::ffi::c_int
            ) -> Status;
            fmi3GetShiftDecimal => get_shift_decimal(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                shifts: *mut f64
            ) -> Status;
            fmi3GetShiftFraction => get_shift_fraction(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                counters: *mut u64,
                resolutions: *mut u64
            ) -> Status;
            fmi3SetIntervalDecimal => set_interval_decimal(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                intervals: *const f64
            ) -> Status;
            fmi3SetIntervalFraction => set_interval_fraction(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                counters: *const u64,
                resolutions: *const u64
            ) -> Status;
            fmi3SetShiftDecimal => set_shift_decimal(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                shifts: *const f64
            ) -> Status;
            fmi3SetShiftFraction => set_shift_fraction(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                counters: *const u64,
                resolutions: *const u64
            ) -> Status;
            fmi3EvaluateDiscreteStates => evaluate_discrete_states(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3UpdateDiscreteStates => update_discrete_states(
                instance: $crate::Fmi3Instance,
                discrete_states_need_update: *mut $crate::Fmi3Boolean,
                terminate_simulation: *mut $crate::Fmi3Boolean,
                nominals_of_continuous_states_changed: *mut $crate::Fmi3Boolean,
                values_of_continuous_states_changed: *mut $crate::Fmi3Boolean,
                next_event_time_defined: *mut $crate::Fmi3Boolean,
                next_event_time: *mut f64
            ) -> Status;
            fmi3EnterStepMode => enter_step_mode(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3GetOutputDerivatives => get_output_derivatives(
                instance: $crate::Fmi3Instance,
                value_references: *const $crate::Fmi3ValueReference,
                n_value_references: usize,
                orders: *const i32,
                values: *mut f64,
                n_values: usize
            ) -> Status;
            fmi3DoStep => do_step(
                instance: $crate::Fmi3Instance,
                current_communication_point: f64,
                communication_step_size: f64,
                no_set_fmustate_prior_to_current_point: $crate::Fmi3Boolean,
                event_handling_needed: *mut $crate::Fmi3Boolean,
                terminate_simulation: *mut $crate::Fmi3Boolean,
                early_return: *mut $crate::Fmi3Boolean,
                last_successful_time: *mut f64
            ) -> Status;
        }
    };
}

/// The Model Exchange and Scheduled Execution functions of `fmi3FunctionTypes.h` (the 13 of the
/// header's 75 that [`fmi3_functions!`] leaves out), in the header's order, in the same shape.
/// A Co-Simulation FMU need not support them, but it exports them: FMPy (0.3) and other
/// importers look up every function of the header when they load an FMI 3.0 library, so a
/// Co-Simulation-only FMU without these symbols cannot be loaded there. An importer of
/// Co-Simulation FMUs must not require them ([`Fmi3Functions`] does not hold them); an FMU
/// exports them as functions that refuse the call. Expanded here into
/// [`OTHER_FUNCTION_NAMES`], [`Fmi3OtherFunctions`] and the types of [`function_types`] /
/// [`raw_function_types`].
#[macro_export]
macro_rules! fmi3_other_functions {
    ($callback:path $(, $($extra:tt)*)?) => {
        $callback! {
            [$($($extra)*)?]
            fmi3InstantiateModelExchange => instantiate_model_exchange(
                instance_name: $crate::Fmi3String,
                instantiation_token: $crate::Fmi3String,
                resource_path: $crate::Fmi3String,
                visible: $crate::Fmi3Boolean,
                logging_on: $crate::Fmi3Boolean,
                instance_environment: $crate::Fmi3InstanceEnvironment,
                log_message: $crate::Fmi3LogMessageCallback<Status>
            ) -> $crate::Fmi3Instance;
            fmi3InstantiateScheduledExecution => instantiate_scheduled_execution(
                instance_name: $crate::Fmi3String,
                instantiation_token: $crate::Fmi3String,
                resource_path: $crate::Fmi3String,
                visible: $crate::Fmi3Boolean,
                logging_on: $crate::Fmi3Boolean,
                instance_environment: $crate::Fmi3InstanceEnvironment,
                log_message: $crate::Fmi3LogMessageCallback<Status>,
                clock_update: $crate::Fmi3ClockUpdateCallback,
                lock_preemption: $crate::Fmi3LockPreemptionCallback,
                unlock_preemption: $crate::Fmi3UnlockPreemptionCallback
            ) -> $crate::Fmi3Instance;
            fmi3EnterContinuousTimeMode => enter_continuous_time_mode(
                instance: $crate::Fmi3Instance
            ) -> Status;
            fmi3CompletedIntegratorStep => completed_integrator_step(
                instance: $crate::Fmi3Instance,
                no_set_fmustate_prior_to_current_point: $crate::Fmi3Boolean,
                enter_event_mode: *mut $crate::Fmi3Boolean,
                terminate_simulation: *mut $crate::Fmi3Boolean
            ) -> Status;
            fmi3SetTime => set_time(
                instance: $crate::Fmi3Instance,
                time: f64
            ) -> Status;
            fmi3SetContinuousStates => set_continuous_states(
                instance: $crate::Fmi3Instance,
                continuous_states: *const f64,
                n_continuous_states: usize
            ) -> Status;
            fmi3GetContinuousStateDerivatives => get_continuous_state_derivatives(
                instance: $crate::Fmi3Instance,
                derivatives: *mut f64,
                n_continuous_states: usize
            ) -> Status;
            fmi3GetEventIndicators => get_event_indicators(
                instance: $crate::Fmi3Instance,
                event_indicators: *mut f64,
                n_event_indicators: usize
            ) -> Status;
            fmi3GetContinuousStates => get_continuous_states(
                instance: $crate::Fmi3Instance,
                continuous_states: *mut f64,
                n_continuous_states: usize
            ) -> Status;
            fmi3GetNominalsOfContinuousStates => get_nominals_of_continuous_states(
                instance: $crate::Fmi3Instance,
                nominals: *mut f64,
                n_continuous_states: usize
            ) -> Status;
            fmi3GetNumberOfEventIndicators => get_number_of_event_indicators(
                instance: $crate::Fmi3Instance,
                n_event_indicators: *mut usize
            ) -> Status;
            fmi3GetNumberOfContinuousStates => get_number_of_continuous_states(
                instance: $crate::Fmi3Instance,
                n_continuous_states: *mut usize
            ) -> Status;
            fmi3ActivateModelPartition => activate_model_partition(
                instance: $crate::Fmi3Instance,
                clock_reference: $crate::Fmi3ValueReference,
                activation_time: f64
            ) -> Status;
        }
    };
}

/// The function-pointer types as an FMU exports them (statuses [`Fmi3Status`]). The export
/// layer assigns each wrapper to its type, so a signature drift fails to compile.
#[allow(non_camel_case_types)]
pub mod function_types {
    use super::*;
    #[allow(unused)]
    type Status = Fmi3Status;
    crate::fmi3_functions!(harpoon_fmi2_abi::__function_type_aliases, Fmi3Status);
    crate::fmi3_other_functions!(harpoon_fmi2_abi::__function_type_aliases, Fmi3Status);
}

/// The function-pointer types as an importer calls them (statuses [`Fmi3StatusRaw`]).
#[allow(non_camel_case_types)]
pub mod raw_function_types {
    use super::*;
    #[allow(unused)]
    type Status = Fmi3StatusRaw;
    crate::fmi3_functions!(harpoon_fmi2_abi::__function_type_aliases, Fmi3StatusRaw);
    crate::fmi3_other_functions!(harpoon_fmi2_abi::__function_type_aliases, Fmi3StatusRaw);
}
crate::fmi3_functions!(
    harpoon_fmi2_abi::__function_table,
    FUNCTION_NAMES,
    Fmi3Functions,
    Fmi3Status,
    Fmi3StatusRaw,
    "every function an FMI 3.0 Co-Simulation FMU exports"
);
crate::fmi3_other_functions!(
    harpoon_fmi2_abi::__function_table,
    OTHER_FUNCTION_NAMES,
    Fmi3OtherFunctions,
    Fmi3Status,
    Fmi3StatusRaw,
    "the Model Exchange and Scheduled Execution functions (exported by every FMU, required by \
     no Co-Simulation importer)"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_function_is_named_once() {
        assert_eq!(FUNCTION_NAMES.len(), 62);
        assert_eq!(OTHER_FUNCTION_NAMES.len(), 13);
        let mut names = [FUNCTION_NAMES, OTHER_FUNCTION_NAMES].concat();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), 75, "the header's 75 functions, each once");
        assert!(FUNCTION_NAMES.iter().all(|n| n.starts_with("fmi3")));
    }

    /// Resolution looks up every declared name, in order, and stops at the first missing one.
    #[test]
    fn resolve_looks_up_every_declared_function() {
        extern "C" fn placeholder() {}
        for missing in FUNCTION_NAMES {
            let mut asked = Vec::new();
            // SAFETY: the table is never built (a name is missing) and nothing is called.
            let result = unsafe {
                Fmi3Functions::<Fmi3StatusRaw>::resolve(
                    |name| {
                        asked.push(name);
                        if name == *missing {
                            Err(name)
                        } else {
                            Ok(placeholder as *const std::ffi::c_void)
                        }
                    },
                    |name| name,
                )
            };
            assert_eq!(result.err(), Some(*missing));
            let at = FUNCTION_NAMES.iter().position(|n| n == missing).unwrap();
            assert_eq!(asked, FUNCTION_NAMES[..=at]);
        }
        // SAFETY: as above; a NULL address is refused before any function pointer is made.
        let null = unsafe {
            Fmi3Functions::<Fmi3Status>::resolve(|_| Ok::<_, &str>(std::ptr::null()), |n| n)
        };
        assert_eq!(null.err(), Some(FUNCTION_NAMES[0]));
    }
}
