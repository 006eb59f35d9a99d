//! The bench's error type. Every message says what was wrong (file, variable, value) and what to
//! do about it; [`Error::exit_code`] groups them for the CLI.

use std::path::PathBuf;

/// Everything that can go wrong in the bench.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source} (check that the path exists and is readable/writable)")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The FMU file cannot be opened.
    #[error("{path}: cannot open the FMU: {source}")]
    FmuUnreadable {
        /// The FMU file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The FMU is not a readable zip archive.
    #[error("{path}: not a valid FMU archive (zip): {detail}; an FMU is a zip file with modelDescription.xml at its root")]
    NotAZip {
        /// The FMU file.
        path: PathBuf,
        /// What the zip reader said.
        detail: String,
    },
    /// A zip entry would land outside the extraction directory.
    #[error("{path}: unsafe entry '{entry}' in the archive (absolute path or '..'); refusing to extract it")]
    UnsafeEntry {
        /// The FMU file.
        path: PathBuf,
        /// The offending entry name.
        entry: String,
    },
    /// `modelDescription.xml` is missing from the archive.
    #[error("{path}: no modelDescription.xml at the root of the archive; this is not an FMU")]
    MissingModelDescription {
        /// The FMU file.
        path: PathBuf,
    },
    /// `modelDescription.xml` is malformed.
    #[error("modelDescription.xml: {0}")]
    ModelDescription(String),
    /// An error about one FMU's model description, with the FMU it is in.
    #[error("{}: {source}", path.display())]
    InFmu {
        /// The FMU file.
        path: PathBuf,
        /// What is wrong with its model description.
        source: Box<Error>,
    },
    /// The FMU is of an FMI version the bench does not import.
    #[error("modelDescription.xml: fmiVersion=\"{version}\" is not supported: the bench imports FMI 2.0 and 3.0 Co-Simulation FMUs{hint}")]
    UnsupportedFmiVersion {
        /// The declared version.
        version: String,
        /// A hint on what to do.
        hint: &'static str,
    },
    /// The FMU has no Co-Simulation interface.
    #[error("modelDescription.xml: no <CoSimulation> element; the bench needs a Co-Simulation FMU (export the model for Co-Simulation)")]
    NotCoSimulation,
    /// The FMU ships no binary for this platform.
    #[error("{path}: no binaries/linux64/{model_identifier}.so in the archive; rebuild or re-export the FMU for linux64")]
    MissingBinary {
        /// The FMU file.
        path: PathBuf,
        /// The expected shared library's base name.
        model_identifier: String,
    },
    /// dlopen failed.
    #[error("cannot load {library}: {detail} (a missing dependency library or symbol is named above; provide it, e.g. via LD_LIBRARY_PATH or LD_PRELOAD)")]
    LoadLibrary {
        /// The shared library.
        library: PathBuf,
        /// What the dynamic loader said.
        detail: String,
    },
    /// A function every FMI 2.0 Co-Simulation FMU must export is missing.
    #[error("{library}: missing FMI 2.0 function '{symbol}'; a Co-Simulation FMU must export all fmi2* functions (stub unsupported ones returning fmi2Error)")]
    MissingSymbol {
        /// The shared library.
        library: PathBuf,
        /// The symbol.
        symbol: &'static str,
    },
    /// An FMI 3.0 FMU lacks a function of the common or Co-Simulation API.
    #[error("{library}: missing FMI 3.0 function '{symbol}'; an FMI 3.0 Co-Simulation FMU must export every fmi3* function of the common and Co-Simulation API (stub unsupported ones returning fmi3Error)")]
    MissingSymbol3 {
        /// The shared library.
        library: PathBuf,
        /// The symbol.
        symbol: &'static str,
    },
    /// An FMI 3.0 FMU has no binary for this platform.
    #[error("{path}: no {entry} in the archive (binaries for: {platforms}); rebuild or re-export the FMU for x86_64-linux")]
    MissingBinary3 {
        /// The FMU file.
        path: PathBuf,
        /// The archive path looked for.
        entry: String,
        /// The platforms it has.
        platforms: String,
    },
    /// `fmi3InstantiateCoSimulation` returned NULL.
    #[error("fmi3InstantiateCoSimulation of '{instance}' (instantiationToken {token}) returned NULL; the FMU said: {log} (a token mismatch means modelDescription.xml and the binary come from different builds)")]
    Instantiate3Failed {
        /// The instance name.
        instance: String,
        /// The instantiation token passed.
        token: String,
        /// The messages the FMU logged.
        log: String,
    },
    /// A get/set the importer refused before calling the FMU (a value reference not in the
    /// model description, of another type, or a wrong number of values).
    #[error("{instance}: {function} not called: {detail}")]
    BadAccess {
        /// The instance name.
        instance: String,
        /// The FMI function.
        function: &'static str,
        /// What was wrong.
        detail: String,
    },
    /// The binary's platform/version strings do not match.
    #[error("{library}: {function} returned \"{got}\", expected \"{want}\"")]
    BinaryMismatch {
        /// The shared library.
        library: PathBuf,
        /// The query function.
        function: &'static str,
        /// What it returned.
        got: String,
        /// What FMI 2.0 requires.
        want: &'static str,
    },
    /// fmi2Instantiate returned NULL.
    #[error("fmi2Instantiate of '{instance}' (GUID {guid}) returned NULL; the FMU said: {log} (a GUID mismatch means modelDescription.xml and the binary come from different builds)")]
    InstantiateFailed {
        /// The instance name.
        instance: String,
        /// The GUID passed.
        guid: String,
        /// The messages the FMU logged.
        log: String,
    },
    /// An FMI call returned Error or Fatal (or Discard where not handled).
    #[error("{instance}: {function} returned {status}{log}")]
    FmiCall {
        /// The instance name.
        instance: String,
        /// The FMI function.
        function: &'static str,
        /// The status.
        status: String,
        /// Messages logged by the FMU during the call.
        log: String,
    },
    /// Value references and values differ in length.
    #[error("{function}: {vrs} value references but {values} values; pass slices of equal length")]
    LengthMismatch {
        /// The call.
        function: &'static str,
        /// Number of value references.
        vrs: usize,
        /// Number of values.
        values: usize,
    },
    /// A variable name is not in the unit's model description.
    #[error("unit '{unit}': no variable named '{variable}'{hint}")]
    UnknownVariable {
        /// The unit.
        unit: String,
        /// The requested name.
        variable: String,
        /// Closest names, if any.
        hint: String,
    },
    /// A unit name is not in the system.
    #[error("system: no unit named '{unit}' (units: {known})")]
    UnknownUnit {
        /// The requested unit.
        unit: String,
        /// The known units.
        known: String,
    },
    /// A value cannot be set on a variable of that type.
    #[error("{unit}.{variable}: cannot use value '{value}' for a {kind} variable")]
    BadValue {
        /// The unit.
        unit: String,
        /// The variable.
        variable: String,
        /// The offending value.
        value: String,
        /// The variable's type.
        kind: String,
    },
    /// A start value the model description does not allow (not settable, or out of range).
    #[error("{unit}.{variable}: bad start value: {detail}")]
    BadStart {
        /// The unit.
        unit: String,
        /// The variable.
        variable: String,
        /// What is wrong.
        detail: String,
    },
    /// A connection joins variables of different types, or has wrong causalities.
    #[error("connection {from} -> {to}: {detail}")]
    BadConnection {
        /// Source, `unit.variable`.
        from: String,
        /// Destination, `unit.variable`.
        to: String,
        /// What is wrong.
        detail: String,
    },
    /// Direct-feedthrough connections form a cycle.
    #[error("algebraic loop (in Gauss-Seidel order): {cycle}; break it with a unit without direct feedthrough or a delay")]
    AlgebraicLoop {
        /// The cycle, `a.y -> b.u -> b.y -> a.u`.
        cycle: String,
    },
    /// An output became NaN or infinite.
    #[error("non-finite output {unit}.{variable} = {value} at t = {time} s; check the unit's parameters and inputs (step size, gains)")]
    NonFinite {
        /// The unit.
        unit: String,
        /// The variable.
        variable: String,
        /// The value.
        value: f64,
        /// The time.
        time: f64,
    },
    /// The system file is malformed.
    #[error("{path}: {detail}")]
    SystemFile {
        /// The system file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// Results cannot be written (output directory or file).
    #[error("cannot write results to {path}: {detail}; give a writable --out or --output")]
    Output {
        /// The directory or file.
        path: PathBuf,
        /// What the OS said.
        detail: String,
    },
    /// A results file a command reads back (`compare`'s run directories, a session log) is
    /// missing or malformed.
    #[error("{path}: {detail}")]
    BadResults {
        /// The file or directory.
        path: PathBuf,
        /// What is wrong and what to do.
        detail: String,
    },
    /// A unit kind that this build cannot provide.
    #[error("unit '{unit}': {detail}")]
    UnitUnavailable {
        /// The unit.
        unit: String,
        /// Why.
        detail: String,
    },
    /// Bad CLI input not caught by the argument parser.
    #[error("{0}")]
    Usage(String),
    /// A flight a calibration fit cannot use (exit 4).
    #[error("fit: {0}; nothing was written")]
    FitInput(String),
    /// A calibration fit did not converge (exit 6).
    #[error("fit: {0}; nothing was written")]
    FitFailed(String),
    /// A fit was made and written, but `fit --tune` found no controller tuning (exit 6).
    #[error(
        "the fit is written to {out} (its model.toml holds the fitted model, no tuned gains); \
         tuning the controller failed: {detail}"
    )]
    TuneFailed {
        /// The fit's output directory.
        out: PathBuf,
        /// Why.
        detail: String,
    },
    /// A HIL session could not start or ended by an abort (motor stop was sent).
    #[error("{unit}: {kind}: {detail}")]
    Hil {
        /// The HIL unit.
        unit: String,
        /// What kind of failure (decides the exit code).
        kind: HilFailure,
        /// The reason, as the session logged it.
        detail: String,
    },
    /// A step was discarded and could not be retried.
    #[error("{unit}: fmi2DoStep at t = {time} s returned fmi2Discard and the unit cannot roll back; enable rollback in the system (needs canGetAndSetFMUstate) or reduce the step")]
    Discarded {
        /// The unit.
        unit: String,
        /// The communication point.
        time: f64,
    },
}

/// Kinds of HIL failure, each with its own exit code (8 to 11, signals 130/143; the README's
/// table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HilFailure {
    /// No answer from the NatNet server or the robot, the rigid body not streamed, or a socket
    /// error before the release (8).
    Connect,
    /// Motion capture stale or lost during the flight (9).
    MocapLost,
    /// The robot link lost, or the robot reports its motor stopped (10).
    RobotLink,
    /// The pose before the release is not the expected release attitude: not released (11).
    PoseRefused,
    /// An operator stop: a signal, so the process exits with the signal's code (SIGINT 130,
    /// SIGTERM 143); 130 if the stop came another way.
    Operator,
}

impl HilFailure {
    /// The process exit code.
    pub fn exit_code(self) -> i32 {
        match self {
            HilFailure::Connect => 8,
            HilFailure::MocapLost => 9,
            HilFailure::RobotLink => 10,
            HilFailure::PoseRefused => 11,
            HilFailure::Operator => 130,
        }
    }
}

impl std::fmt::Display for HilFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            HilFailure::Connect => "HIL connection failed",
            HilFailure::MocapLost => "HIL aborted, motion capture lost",
            HilFailure::RobotLink => "HIL aborted, robot link",
            HilFailure::PoseRefused => "HIL release refused",
            HilFailure::Operator => "HIL aborted by the operator",
        })
    }
}

impl Error {
    /// The process exit code for this error: 2 usage, 3 bad FMU file, 4 bad system/CSV input,
    /// 5 FMU call failure, 6 simulation problem (loop, non-finite value, discard), 7 results not
    /// writable, 8-11 HIL failures by kind ([`HilFailure::exit_code`]).
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::FmuUnreadable { .. }
            | Error::NotAZip { .. }
            | Error::UnsafeEntry { .. }
            | Error::MissingModelDescription { .. }
            | Error::ModelDescription(_)
            | Error::UnsupportedFmiVersion { .. }
            | Error::NotCoSimulation
            | Error::MissingBinary { .. }
            | Error::LoadLibrary { .. }
            | Error::MissingSymbol { .. }
            | Error::MissingSymbol3 { .. }
            | Error::MissingBinary3 { .. }
            | Error::BinaryMismatch { .. } => 3,
            Error::Io { .. }
            | Error::UnknownVariable { .. }
            | Error::UnknownUnit { .. }
            | Error::BadValue { .. }
            | Error::BadStart { .. }
            | Error::BadConnection { .. }
            | Error::SystemFile { .. }
            | Error::BadResults { .. }
            | Error::FitInput(_)
            | Error::UnitUnavailable { .. } => 4,
            Error::Usage(_) => 2,
            Error::InstantiateFailed { .. }
            | Error::Instantiate3Failed { .. }
            | Error::BadAccess { .. }
            | Error::FmiCall { .. }
            | Error::LengthMismatch { .. } => 5,
            Error::AlgebraicLoop { .. }
            | Error::NonFinite { .. }
            | Error::Discarded { .. }
            | Error::FitFailed(_)
            | Error::TuneFailed { .. } => 6,
            Error::Output { .. } => 7,
            Error::InFmu { source, .. } => source.exit_code(),
            Error::Hil { kind, .. } => kind.exit_code(),
        }
    }

    /// A write to `path` failed (exit 7).
    pub fn output(path: impl Into<PathBuf>, e: std::io::Error) -> Error {
        Error::Output {
            path: path.into(),
            detail: e.to_string(),
        }
    }

    /// Wraps an I/O error with its path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Error {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// The bench's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
