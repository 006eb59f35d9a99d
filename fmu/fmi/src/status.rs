//! What a call reports, in the words both standards share, and which standard a call is made in.

use harpoon_fmi2_abi::Fmi2Status;
use harpoon_fmi3_abi::Fmi3Status;

/// The outcome of a call: the five values `fmi2Status` and `fmi3Status` share (the layer never
/// returns `fmi2Pending`). Converted to the standard's status at the C boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// `fmi2OK` / `fmi3OK`.
    Ok,
    /// `fmi2Warning` / `fmi3Warning`.
    Warning,
    /// `fmi2Discard` / `fmi3Discard`.
    Discard,
    /// `fmi2Error` / `fmi3Error`.
    Error,
    /// `fmi2Fatal` / `fmi3Fatal`.
    Fatal,
}

impl Status {
    /// The log category of a message reporting this status (`logStatusError`, ...).
    #[must_use]
    pub fn category(self) -> &'static str {
        match self {
            Status::Ok => "logAll",
            Status::Warning => "logStatusWarning",
            Status::Discard => "logStatusDiscard",
            Status::Error => "logStatusError",
            Status::Fatal => "logStatusFatal",
        }
    }
}

/// The FMI standard an instance was created in (and its calls must be made in).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Standard {
    /// FMI 2.0 (`fmi2Instantiate`).
    Fmi2,
    /// FMI 3.0 (`fmi3InstantiateCoSimulation`).
    Fmi3,
}

/// A standard's C status type, as the functions of that standard return it.
pub trait StandardStatus: Copy + 'static {
    /// The standard whose functions return this type.
    const STANDARD: Standard;
    /// The C value of `status`.
    fn from_status(status: Status) -> Self;
}

impl StandardStatus for Fmi2Status {
    const STANDARD: Standard = Standard::Fmi2;
    #[inline]
    fn from_status(status: Status) -> Self {
        match status {
            Status::Ok => Fmi2Status::Ok,
            Status::Warning => Fmi2Status::Warning,
            Status::Discard => Fmi2Status::Discard,
            Status::Error => Fmi2Status::Error,
            Status::Fatal => Fmi2Status::Fatal,
        }
    }
}

impl StandardStatus for Fmi3Status {
    const STANDARD: Standard = Standard::Fmi3;
    #[inline]
    fn from_status(status: Status) -> Self {
        match status {
            Status::Ok => Fmi3Status::Ok,
            Status::Warning => Fmi3Status::Warning,
            Status::Discard => Fmi3Status::Discard,
            Status::Error => Fmi3Status::Error,
            Status::Fatal => Fmi3Status::Fatal,
        }
    }
}
