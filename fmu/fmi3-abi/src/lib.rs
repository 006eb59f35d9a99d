//! The C ABI of FMI 3.0 Co-Simulation, declared once for both sides: the FMUs' export layer
//! and the bench's importer. Written by hand from the official headers `fmi3PlatformTypes.h`
//! and `fmi3FunctionTypes.h` (FMI 3.0, as FMPy ships them in `fmpy/c-code`); the same shape as
//! `harpoon-fmi2-abi`:
//!
//! - the C types and constants (below);
//! - [`Fmi3Status`], the one status enum, and [`Fmi3StatusRaw`], a status as an importer
//!   receives it (any integer);
//! - [`Causality`] (FMI 3.0 adds `structuralParameter`); `variability` and `initial` have the
//!   same values in both standards and are `harpoon-fmi2-abi`'s [`Variability`] and
//!   [`Initial`];
//! - [`fmi3_functions!`]: every function an FMI 3.0 Co-Simulation FMU exports, each declared
//!   once, and its expansions here: [`function_types`], [`raw_function_types`],
//!   [`FUNCTION_NAMES`] and [`Fmi3Functions`] with [`Fmi3Functions::resolve`].
//! - [`fmi3_other_functions!`]: the 13 Model Exchange and Scheduled Execution functions, which a
//!   Co-Simulation FMU exports as refusals (FMPy looks every function up) and no Co-Simulation
//!   importer requires: [`OTHER_FUNCTION_NAMES`], [`Fmi3OtherFunctions`].
//!
//! `fmi3Boolean` and `fmi3Clock` are C `bool`; they are declared here as `u8` (same size and
//! argument passing), so that a byte other than 0 or 1 from a foreign side is a value to
//! check, not undefined behaviour (a Rust `bool` must be 0 or 1). Enumerations that arrive
//! from the other side (`fmi3DependencyKind`, `fmi3IntervalQualifier`) are plain `c_int` for
//! the same reason, and statuses are generic where they cross.

use std::ffi::{c_char, c_int, c_void};

mod functions;

pub use functions::{
    function_types, raw_function_types, Fmi3Functions, Fmi3OtherFunctions, FUNCTION_NAMES,
    OTHER_FUNCTION_NAMES,
};
pub use harpoon_fmi2_abi::{Initial, Variability};

/// `fmi3Instance`: an opaque pointer to an instance.
pub type Fmi3Instance = *mut c_void;
/// `fmi3InstanceEnvironment`: the environment's opaque pointer, handed back to callbacks.
pub type Fmi3InstanceEnvironment = *mut c_void;
/// `fmi3FMUState`: an opaque pointer to a saved FMU state.
pub type Fmi3FmuState = *mut c_void;
/// `fmi3ValueReference`.
pub type Fmi3ValueReference = u32;
/// `fmi3Boolean`: C `bool`, as a byte (see the crate docs); [`FMI3_TRUE`], [`FMI3_FALSE`].
pub type Fmi3Boolean = u8;
/// `fmi3Clock`: C `bool`, as a byte; [`FMI3_CLOCK_ACTIVE`], [`FMI3_CLOCK_INACTIVE`].
pub type Fmi3Clock = u8;
/// `fmi3Char`.
pub type Fmi3Char = c_char;
/// `fmi3String`: a NUL-terminated UTF-8 string.
pub type Fmi3String = *const c_char;
/// `fmi3Byte`.
pub type Fmi3Byte = u8;
/// `fmi3Binary`: a pointer to bytes whose length travels beside it (`valueSizes`).
pub type Fmi3Binary = *const Fmi3Byte;

/// `fmi3True`.
pub const FMI3_TRUE: Fmi3Boolean = 1;
/// `fmi3False`.
pub const FMI3_FALSE: Fmi3Boolean = 0;
/// `fmi3ClockActive`.
pub const FMI3_CLOCK_ACTIVE: Fmi3Clock = 1;
/// `fmi3ClockInactive`.
pub const FMI3_CLOCK_INACTIVE: Fmi3Clock = 0;
/// `fmi3Version`, returned by `fmi3GetVersion`.
pub const FMI3_VERSION: &std::ffi::CStr = c"3.0";

/// `fmi3Status`. An FMU returns it; an importer receives an [`Fmi3StatusRaw`] and converts it
/// with [`Fmi3StatusRaw::known`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Fmi3Status {
    /// `fmi3OK`.
    Ok = 0,
    /// `fmi3Warning`.
    Warning = 1,
    /// `fmi3Discard`.
    Discard = 2,
    /// `fmi3Error`.
    Error = 3,
    /// `fmi3Fatal`.
    Fatal = 4,
}

impl Fmi3Status {
    /// Every status, in the order of its C value.
    pub const ALL: [Fmi3Status; 5] = [
        Fmi3Status::Ok,
        Fmi3Status::Warning,
        Fmi3Status::Discard,
        Fmi3Status::Error,
        Fmi3Status::Fatal,
    ];

    /// The C name, e.g. `fmi3Discard`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Fmi3Status::Ok => "fmi3OK",
            Fmi3Status::Warning => "fmi3Warning",
            Fmi3Status::Discard => "fmi3Discard",
            Fmi3Status::Error => "fmi3Error",
            Fmi3Status::Fatal => "fmi3Fatal",
        }
    }

    /// The log category of a message reporting this status (`logStatusError`, ...; the
    /// categories the Reference FMUs declare).
    #[must_use]
    pub fn category(self) -> &'static str {
        match self {
            Fmi3Status::Ok => "logAll",
            Fmi3Status::Warning => "logStatusWarning",
            Fmi3Status::Discard => "logStatusDiscard",
            Fmi3Status::Error => "logStatusError",
            Fmi3Status::Fatal => "logStatusFatal",
        }
    }
}

/// `fmi3Status` as an importer receives it from a foreign FMU: the C `int`, which may hold a
/// value no [`Fmi3Status`] has. Same ABI as `int` (`repr(transparent)`).
///
/// ```
/// use harpoon_fmi3_abi::{Fmi3Status, Fmi3StatusRaw};
/// assert_eq!(Fmi3StatusRaw(2).known(), Some(Fmi3Status::Discard));
/// assert_eq!(Fmi3StatusRaw(5).known(), None);
/// assert_eq!(Fmi3StatusRaw(5).name(), "an invalid fmi3Status (5)");
/// assert!(Fmi3StatusRaw(0) == Fmi3Status::Ok);
/// ```
#[repr(transparent)]
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Fmi3StatusRaw(pub c_int);

impl Fmi3StatusRaw {
    /// The status, or `None` for a value that is no `fmi3Status`.
    #[must_use]
    pub fn known(self) -> Option<Fmi3Status> {
        Fmi3Status::ALL.get(usize::try_from(self.0).ok()?).copied()
    }

    /// The C name (`fmi3Discard`), or `an invalid fmi3Status (N)`.
    #[must_use]
    pub fn name(self) -> String {
        match self.known() {
            Some(status) => status.name().to_string(),
            None => format!("an invalid fmi3Status ({})", self.0),
        }
    }
}

impl From<Fmi3Status> for Fmi3StatusRaw {
    fn from(status: Fmi3Status) -> Self {
        Fmi3StatusRaw(status as c_int)
    }
}

impl PartialEq<Fmi3Status> for Fmi3StatusRaw {
    fn eq(&self, other: &Fmi3Status) -> bool {
        self.0 == *other as c_int
    }
}

/// As the variant (`Ok`, `Discard`), or `Unknown(N)` for a value that is no `fmi3Status`.
impl std::fmt::Debug for Fmi3StatusRaw {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.known() {
            Some(status) => status.fmt(f),
            None => write!(f, "Unknown({})", self.0),
        }
    }
}

/// `fmi3LogMessageCallback` (not variadic in FMI 3.0: the message is one finished string).
/// `status` is `S`: [`Fmi3Status`] as an FMU calls it, [`Fmi3StatusRaw`] as an importer's
/// callback receives it.
pub type Fmi3LogMessageCallback<S = Fmi3Status> = Option<
    unsafe extern "C" fn(
        instance_environment: Fmi3InstanceEnvironment,
        status: S,
        category: Fmi3String,
        message: Fmi3String,
    ),
>;
/// `fmi3IntermediateUpdateCallback` (the Harpoon FMUs do not provide intermediate updates).
pub type Fmi3IntermediateUpdateCallback = Option<
    unsafe extern "C" fn(
        instance_environment: Fmi3InstanceEnvironment,
        intermediate_update_time: f64,
        intermediate_variable_set_requested: Fmi3Boolean,
        intermediate_variable_get_allowed: Fmi3Boolean,
        intermediate_step_finished: Fmi3Boolean,
        can_return_early: Fmi3Boolean,
        early_return_requested: *mut Fmi3Boolean,
        early_return_time: *mut f64,
    ),
>;
/// `fmi3ClockUpdateCallback` (Scheduled Execution).
pub type Fmi3ClockUpdateCallback =
    Option<unsafe extern "C" fn(instance_environment: Fmi3InstanceEnvironment)>;
/// `fmi3LockPreemptionCallback` (Scheduled Execution).
pub type Fmi3LockPreemptionCallback = Option<unsafe extern "C" fn()>;
/// `fmi3UnlockPreemptionCallback` (Scheduled Execution).
pub type Fmi3UnlockPreemptionCallback = Option<unsafe extern "C" fn()>;

/// `fmi3DependencyKind` values, as `fmi3GetVariableDependencies` writes them.
pub mod dependency_kind {
    use std::ffi::c_int;
    /// `fmi3Independent`.
    pub const INDEPENDENT: c_int = 0;
    /// `fmi3Constant`.
    pub const CONSTANT: c_int = 1;
    /// `fmi3Fixed`.
    pub const FIXED: c_int = 2;
    /// `fmi3Tunable`.
    pub const TUNABLE: c_int = 3;
    /// `fmi3Discrete`.
    pub const DISCRETE: c_int = 4;
    /// `fmi3Dependent`.
    pub const DEPENDENT: c_int = 5;
}

/// `fmi3IntervalQualifier` values (clocks).
pub mod interval_qualifier {
    use std::ffi::c_int;
    /// `fmi3IntervalNotYetKnown`.
    pub const NOT_YET_KNOWN: c_int = 0;
    /// `fmi3IntervalUnchanged`.
    pub const UNCHANGED: c_int = 1;
    /// `fmi3IntervalChanged`.
    pub const CHANGED: c_int = 2;
}

/// `causality` of an FMI 3.0 variable; absent means `local`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Causality {
    /// `parameter`: set by the environment before initialization (tunable ones later too).
    Parameter,
    /// `calculatedParameter`: computed from parameters.
    CalculatedParameter,
    /// `structuralParameter`: a parameter that may change array sizes (configuration mode).
    StructuralParameter,
    /// `input`.
    Input,
    /// `output`.
    Output,
    /// `local` (the default).
    #[default]
    Local,
    /// `independent`: the independent variable (time).
    Independent,
}

impl Causality {
    /// Every causality.
    pub const ALL: [Causality; 7] = [
        Causality::Parameter,
        Causality::CalculatedParameter,
        Causality::StructuralParameter,
        Causality::Input,
        Causality::Output,
        Causality::Local,
        Causality::Independent,
    ];

    /// The attribute value in modelDescription.xml.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::StructuralParameter => "structuralParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }

    /// The variant of an attribute value (exact spelling), `None` for any other text.
    #[must_use]
    pub fn from_attribute(value: &str) -> Option<Self> {
        Causality::ALL.into_iter().find(|c| c.as_str() == value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::size_of;

    #[test]
    fn scalar_types_have_the_header_sizes() {
        assert_eq!(size_of::<Fmi3Status>(), size_of::<c_int>());
        assert_eq!(size_of::<Fmi3StatusRaw>(), size_of::<c_int>());
        assert_eq!(size_of::<Fmi3ValueReference>(), 4);
        // C `bool` is one byte on every supported platform.
        assert_eq!(size_of::<Fmi3Boolean>(), 1);
        assert_eq!(size_of::<Fmi3Clock>(), 1);
    }

    #[test]
    fn raw_statuses_convert_both_ways() {
        for status in Fmi3Status::ALL {
            let raw = Fmi3StatusRaw::from(status);
            assert_eq!(raw.known(), Some(status));
            assert_eq!(raw.name(), status.name());
            assert_eq!(format!("{raw:?}"), format!("{status:?}"));
        }
        for invalid in [-1, 5, i32::MAX, i32::MIN] {
            assert_eq!(Fmi3StatusRaw(invalid).known(), None);
        }
    }

    #[test]
    fn causalities_round_trip_their_spelling() {
        for c in Causality::ALL {
            assert_eq!(Causality::from_attribute(c.as_str()), Some(c));
        }
        assert_eq!(Causality::from_attribute("Input"), None);
    }
}
