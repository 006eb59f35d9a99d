//! The FMI 2.0 Co-Simulation function list, declared once, and what it expands into here.

use crate::{Fmi2Status, Fmi2StatusRaw};

/// Every function an FMI 2.0 Co-Simulation FMU exports (the common functions and the
/// Co-Simulation ones of `fmi2FunctionTypes.h`, in the header's order), declared once: C name,
/// the field name in [`Fmi2Functions`], the parameters (named as in the header) and the result.
/// A status is written `Status`: each expansion decides what that is ([`Fmi2Status`] for an FMU,
/// [`Fmi2StatusRaw`] for an importer).
///
/// `fmi2_functions!(my_macro)` expands to `my_macro! { [] ENTRIES }`, and
/// `fmi2_functions!(my_macro, TOKENS)` to `my_macro! { [TOKENS] ENTRIES }`, where each entry is
///
/// ```text
/// fmi2GetReal => get_real(c: Fmi2Component, vr: *const Fmi2ValueReference, nvr: usize,
///                         value: *mut Fmi2Real) -> Status;
/// ```
///
/// (types as `$crate::` paths). A consumer matches
/// `[$($extra:tt)*] $($name:ident => $field:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?;)*`.
/// This crate expands it into [`function_types`], [`raw_function_types`], [`FUNCTION_NAMES`] and
/// [`Fmi2Functions`]; `harpoon_fmi::export_fmi2!` into the `#[no_mangle]` wrappers.
#[macro_export]
macro_rules! fmi2_functions {
    ($callback:path $(, $($extra:tt)*)?) => {
        $callback! {
            [$($($extra)*)?]
            fmi2GetTypesPlatform => get_types_platform() -> *const ::std::ffi::c_char;
            fmi2GetVersion => get_version() -> *const ::std::ffi::c_char;
            fmi2SetDebugLogging => set_debug_logging(
                c: $crate::Fmi2Component,
                logging_on: $crate::Fmi2Boolean,
                n_categories: usize,
                categories: *const $crate::Fmi2String
            ) -> Status;
            fmi2Instantiate => instantiate(
                instance_name: $crate::Fmi2String,
                fmu_type: ::std::ffi::c_int,
                fmu_guid: $crate::Fmi2String,
                fmu_resource_location: $crate::Fmi2String,
                functions: *const $crate::Fmi2CallbackFunctions<Status>,
                visible: $crate::Fmi2Boolean,
                logging_on: $crate::Fmi2Boolean
            ) -> $crate::Fmi2Component;
            fmi2FreeInstance => free_instance(c: $crate::Fmi2Component);
            fmi2SetupExperiment => setup_experiment(
                c: $crate::Fmi2Component,
                tolerance_defined: $crate::Fmi2Boolean,
                tolerance: $crate::Fmi2Real,
                start_time: $crate::Fmi2Real,
                stop_time_defined: $crate::Fmi2Boolean,
                stop_time: $crate::Fmi2Real
            ) -> Status;
            fmi2EnterInitializationMode => enter_initialization_mode(
                c: $crate::Fmi2Component
            ) -> Status;
            fmi2ExitInitializationMode => exit_initialization_mode(
                c: $crate::Fmi2Component
            ) -> Status;
            fmi2Terminate => terminate(c: $crate::Fmi2Component) -> Status;
            fmi2Reset => reset(c: $crate::Fmi2Component) -> Status;
            fmi2GetReal => get_real(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                value: *mut $crate::Fmi2Real
            ) -> Status;
            fmi2GetInteger => get_integer(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                value: *mut $crate::Fmi2Integer
            ) -> Status;
            fmi2GetBoolean => get_boolean(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                value: *mut $crate::Fmi2Boolean
            ) -> Status;
            fmi2GetString => get_string(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                value: *mut $crate::Fmi2String
            ) -> Status;
            fmi2SetReal => set_real(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                value: *const $crate::Fmi2Real
            ) -> Status;
            fmi2SetInteger => set_integer(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                value: *const $crate::Fmi2Integer
            ) -> Status;
            fmi2SetBoolean => set_boolean(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                value: *const $crate::Fmi2Boolean
            ) -> Status;
            fmi2SetString => set_string(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                value: *const $crate::Fmi2String
            ) -> Status;
            fmi2GetFMUstate => get_fmu_state(
                c: $crate::Fmi2Component,
                fmu_state: *mut $crate::Fmi2FmuState
            ) -> Status;
            fmi2SetFMUstate => set_fmu_state(
                c: $crate::Fmi2Component,
                fmu_state: $crate::Fmi2FmuState
            ) -> Status;
            fmi2FreeFMUstate => free_fmu_state(
                c: $crate::Fmi2Component,
                fmu_state: *mut $crate::Fmi2FmuState
            ) -> Status;
            fmi2SerializedFMUstateSize => serialized_fmu_state_size(
                c: $crate::Fmi2Component,
                fmu_state: $crate::Fmi2FmuState,
                size: *mut usize
            ) -> Status;
            fmi2SerializeFMUstate => serialize_fmu_state(
                c: $crate::Fmi2Component,
                fmu_state: $crate::Fmi2FmuState,
                serialized_state: *mut $crate::Fmi2Byte,
                size: usize
            ) -> Status;
            fmi2DeSerializeFMUstate => de_serialize_fmu_state(
                c: $crate::Fmi2Component,
                serialized_state: *const $crate::Fmi2Byte,
                size: usize,
                fmu_state: *mut $crate::Fmi2FmuState
            ) -> Status;
            fmi2GetDirectionalDerivative => get_directional_derivative(
                c: $crate::Fmi2Component,
                v_unknown_ref: *const $crate::Fmi2ValueReference,
                n_unknown: usize,
                v_known_ref: *const $crate::Fmi2ValueReference,
                n_known: usize,
                dv_known: *const $crate::Fmi2Real,
                dv_unknown: *mut $crate::Fmi2Real
            ) -> Status;
            fmi2SetRealInputDerivatives => set_real_input_derivatives(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                order: *const $crate::Fmi2Integer,
                value: *const $crate::Fmi2Real
            ) -> Status;
            fmi2GetRealOutputDerivatives => get_real_output_derivatives(
                c: $crate::Fmi2Component,
                vr: *const $crate::Fmi2ValueReference,
                nvr: usize,
                order: *const $crate::Fmi2Integer,
                value: *mut $crate::Fmi2Real
            ) -> Status;
            fmi2DoStep => do_step(
                c: $crate::Fmi2Component,
                current_communication_point: $crate::Fmi2Real,
                communication_step_size: $crate::Fmi2Real,
                no_set_fmu_state_prior_to_current_point: $crate::Fmi2Boolean
            ) -> Status;
            fmi2CancelStep => cancel_step(c: $crate::Fmi2Component) -> Status;
            fmi2GetStatus => get_status(
                c: $crate::Fmi2Component,
                s: ::std::ffi::c_int,
                value: *mut Status
            ) -> Status;
            fmi2GetRealStatus => get_real_status(
                c: $crate::Fmi2Component,
                s: ::std::ffi::c_int,
                value: *mut $crate::Fmi2Real
            ) -> Status;
            fmi2GetIntegerStatus => get_integer_status(
                c: $crate::Fmi2Component,
                s: ::std::ffi::c_int,
                value: *mut $crate::Fmi2Integer
            ) -> Status;
            fmi2GetBooleanStatus => get_boolean_status(
                c: $crate::Fmi2Component,
                s: ::std::ffi::c_int,
                value: *mut $crate::Fmi2Boolean
            ) -> Status;
            fmi2GetStringStatus => get_string_status(
                c: $crate::Fmi2Component,
                s: ::std::ffi::c_int,
                value: *mut $crate::Fmi2String
            ) -> Status;
        }
    };
}

/// One `type` per function, named as the function (the header's `fmiX...TYPE`): the expansion
/// of a function list into function-pointer types, shared by this crate and
/// `harpoon-fmi3-abi` (a `Status` type must be in scope where it is expanded).
#[doc(hidden)]
#[macro_export]
macro_rules! __function_type_aliases {
    ([$status:ty] $($name:ident => $field:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?;)*) => {
        $(
            #[doc = concat!("`", stringify!($name), "TYPE`.")]
            pub type $name = unsafe extern "C" fn($($arg: $ty),*) $(-> $ret)?;
        )*
    };
}

/// The function-pointer types as an FMU exports them (statuses [`Fmi2Status`]). The export
/// layer assigns each wrapper to its type, so a signature drift fails to compile.
#[allow(non_camel_case_types)]
pub mod function_types {
    use super::*;
    #[allow(unused)]
    type Status = Fmi2Status;
    crate::fmi2_functions!(crate::__function_type_aliases, Fmi2Status);
}

/// The function-pointer types as an importer calls them (statuses [`Fmi2StatusRaw`]).
#[allow(non_camel_case_types)]
pub mod raw_function_types {
    use super::*;
    #[allow(unused)]
    type Status = Fmi2StatusRaw;
    crate::fmi2_functions!(crate::__function_type_aliases, Fmi2StatusRaw);
}

/// A list's names and its table with resolution, `[NAMES, Table, Status, StatusRaw, "what"]`:
/// the expansion of a function list shared by this crate and `harpoon-fmi3-abi`.
#[doc(hidden)]
#[macro_export]
macro_rules! __function_table {
    ([$names:ident, $table:ident, $status:ident, $raw:ident, $what:literal]
     $($name:ident => $field:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)?;)*) => {
        #[doc = concat!("The C names of ", $what, ", in the field order of [`",
                        stringify!($table), "`].")]
        pub const $names: &[&str] = &[$(stringify!($name)),*];

        #[doc = concat!("The table of ", $what, ", typed as the header's function pointers; \
                         `Status` is [`", stringify!($status), "`] for an FMU's own table, [`",
                         stringify!($raw), "`] for an imported one.")]
        #[derive(Clone, Copy)]
        pub struct $table<Status = $status> {
            $(
                #[doc = concat!("`", stringify!($name), "`.")]
                pub $field: unsafe extern "C" fn($($ty),*) $(-> $ret)?,
            )*
        }

        impl<Status> $table<Status> {
            /// Looks up every function by its C name, in the order of the names; the first
            /// error of `lookup` (a missing symbol) is returned.
            ///
            /// # Safety
            /// For each name, a non-NULL address returned by `lookup` must be that of a function
            /// with the header's signature for that name (with `Status` an ABI-compatible
            /// status), and stay valid as long as the table is used (e.g. the library stays
            /// loaded). A NULL address is reported through `null` as an error.
            pub unsafe fn resolve<E>(
                mut lookup: impl FnMut(&'static str) -> Result<*const ::std::ffi::c_void, E>,
                null: impl Fn(&'static str) -> E,
            ) -> Result<Self, E> {
                Ok($table {
                    $(
                        $field: {
                            let address = lookup(stringify!($name))?;
                            if address.is_null() {
                                return Err(null(stringify!($name)));
                            }
                            // SAFETY: non-NULL, and by the caller's contract the address of a
                            // function of this very signature; data and function pointers
                            // have the same size and representation on the supported
                            // platforms (POSIX dlsym relies on it).
                            unsafe {
                                ::std::mem::transmute::<
                                    *const ::std::ffi::c_void,
                                    unsafe extern "C" fn($($ty),*) $(-> $ret)?,
                                >(address)
                            }
                        },
                    )*
                })
            }
        }
    };
}

crate::fmi2_functions!(
    crate::__function_table,
    FUNCTION_NAMES,
    Fmi2Functions,
    Fmi2Status,
    Fmi2StatusRaw,
    "every function an FMI 2.0 Co-Simulation FMU exports"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_function_is_named_once() {
        assert_eq!(FUNCTION_NAMES.len(), 34);
        let mut names = FUNCTION_NAMES.to_vec();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), FUNCTION_NAMES.len());
        assert!(FUNCTION_NAMES.iter().all(|n| n.starts_with("fmi2")));
    }

    /// Resolution looks up every declared name, in order, and stops at the first missing one.
    #[test]
    fn resolve_looks_up_every_declared_function() {
        extern "C" fn placeholder() {}
        for missing in FUNCTION_NAMES {
            let mut asked = Vec::new();
            // SAFETY: the table is never built (a name is missing) and nothing is called.
            let result = unsafe {
                Fmi2Functions::<Fmi2StatusRaw>::resolve(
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
            Fmi2Functions::<Fmi2Status>::resolve(|_| Ok::<_, &str>(std::ptr::null()), |n| n)
        };
        assert_eq!(null.err(), Some(FUNCTION_NAMES[0]));
    }
}
