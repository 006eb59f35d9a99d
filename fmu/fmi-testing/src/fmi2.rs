//! FMI 2.0: drives an FMU's exported functions (an [`Fmi2Functions`] table, e.g. an FMU crate's
//! `fmi2_exports::FUNCTIONS`) from Rust as an FMI master would, capturing every log message.
//!
//! The FMUs' logger callback is variadic in C. It is the bench importer's C trampoline
//! (`bench/src/fmi2/logger.c`, compiled by this crate's build script): it formats the message
//! with `vsnprintf` and hands it to `capture`, a fixed-arity Rust function. No Rust function
//! is ever called through a variadic function-pointer type.

use harpoon_fmi2_abi::*;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::sync::Mutex;

/// One message the FMU logged.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// Status the message reports.
    pub status: Fmi2Status,
    /// Log category.
    pub category: String,
    /// The formatted message.
    pub message: String,
}

/// The fixed-arity sink the C trampoline calls with the formatted message.
type SinkFn = extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// The messages of one instance: its `componentEnvironment`. `repr(C)` with the sink first, the
/// one member the C trampoline reads.
#[repr(C)]
pub struct Log {
    sink: SinkFn,
    records: Mutex<Vec<LogRecord>>,
}

impl Default for Log {
    fn default() -> Self {
        Log {
            sink: capture,
            records: Mutex::new(Vec::new()),
        }
    }
}

impl std::fmt::Debug for Log {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Log")
            .field("records", &self.records)
            .finish()
    }
}

impl Log {
    /// Takes the captured messages.
    pub fn take(&self) -> Vec<LogRecord> {
        std::mem::take(&mut *self.records.lock().unwrap_or_else(|p| p.into_inner()))
    }
}

extern "C" {
    /// The variadic `fmi2CallbackLogger` of `logger.c`. Its `status` is a C `int`; the FMUs pass
    /// an [`Fmi2Status`] (`repr(C)`, an `int`), always one of its values.
    fn harpoon_bench_fmi2_logger(
        env: Fmi2ComponentEnvironment,
        instance: Fmi2String,
        status: Fmi2Status,
        category: Fmi2String,
        message: Fmi2String,
        ...
    );
}

/// The C logger trampoline as the callback an FMU receives.
pub fn capturing_logger() -> Fmi2CallbackLogger {
    Some(harpoon_bench_fmi2_logger)
}

/// Reads a C string, or "" for NULL.
///
/// # Safety
/// `p` must be NULL or NUL-terminated.
unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: NUL-terminated per the caller.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Records one formatted message (called by the C trampoline; never unwinds into C).
extern "C" fn capture(
    environment: *mut c_void,
    _instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    let _ = std::panic::catch_unwind(|| {
        if environment.is_null() {
            return;
        }
        // SAFETY: the environment pointer is the boxed `Log` owned by the `Slave`, alive while
        // its instance is (the instance is freed first).
        let log = unsafe { &*(environment as *const Log) };
        let status = Fmi2StatusRaw(status);
        // SAFETY: the trampoline passes the FMU's category and its own formatted message,
        // NUL-terminated (or NULL) and valid for this call.
        let (category, mut message) = unsafe { (text(category), text(message)) };
        let status = status.known().unwrap_or_else(|| {
            message = format!("({}) {message}", status.name());
            Fmi2Status::Fatal
        });
        let record = LogRecord {
            status,
            category,
            message,
        };
        log.records
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(record);
    });
}

/// One instance of an FMU, freed on drop.
pub struct Slave {
    /// The FMU's functions.
    pub f: Fmi2Functions,
    /// The instance (NULL-checked at creation).
    pub c: Fmi2Component,
    /// Captured log messages.
    pub log: Box<Log>,
    _callbacks: Box<Fmi2CallbackFunctions>,
}

// SAFETY: an instance may be used from any thread, one call at a time (the layer locks it).
unsafe impl Send for Slave {}

impl Slave {
    /// `fmi2Instantiate` (Co-Simulation, logging as given); `None` if it returned NULL.
    pub fn instantiate(
        f: Fmi2Functions,
        name: &str,
        guid: &str,
        logging_on: bool,
    ) -> Option<Slave> {
        let log = Box::<Log>::default();
        let callbacks = Box::new(Fmi2CallbackFunctions {
            logger: capturing_logger(),
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: &*log as *const Log as Fmi2ComponentEnvironment,
        });
        let name = CString::new(name).ok()?;
        let guid = CString::new(guid).ok()?;
        // SAFETY: valid strings and callbacks that outlive the instance.
        let c = unsafe {
            (f.instantiate)(
                name.as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                std::ptr::null(),
                &*callbacks,
                FMI2_FALSE,
                if logging_on { FMI2_TRUE } else { FMI2_FALSE },
            )
        };
        if c.is_null() {
            return None;
        }
        Some(Slave {
            f,
            c,
            log,
            _callbacks: callbacks,
        })
    }

    /// Takes the captured messages.
    pub fn take_log(&self) -> Vec<LogRecord> {
        self.log.take()
    }

    /// Whether an error message containing `needle` was logged (and clears the log).
    pub fn logged_error(&self, needle: &str) -> bool {
        self.take_log()
            .iter()
            .any(|r| r.status == Fmi2Status::Error && r.message.contains(needle))
    }

    /// `fmi2SetupExperiment(no tolerance, start, no stop time)`.
    pub fn setup(&self, start: f64) -> Fmi2Status {
        // SAFETY: live instance.
        unsafe { (self.f.setup_experiment)(self.c, FMI2_FALSE, 0.0, start, FMI2_FALSE, 0.0) }
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&self) -> Fmi2Status {
        // SAFETY: live instance.
        unsafe { (self.f.enter_initialization_mode)(self.c) }
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&self) -> Fmi2Status {
        // SAFETY: live instance.
        unsafe { (self.f.exit_initialization_mode)(self.c) }
    }

    /// Setup at t = 0, enter and exit initialization mode; panics unless all return OK.
    pub fn initialize(&self) {
        assert_eq!(self.setup(0.0), Fmi2Status::Ok);
        assert_eq!(self.enter_initialization_mode(), Fmi2Status::Ok);
        assert_eq!(
            self.exit_initialization_mode(),
            Fmi2Status::Ok,
            "{:?}",
            self.take_log()
        );
    }

    /// `fmi2DoStep(t, h, true)`.
    pub fn do_step(&self, t: f64, h: f64) -> Fmi2Status {
        // SAFETY: live instance.
        unsafe { (self.f.do_step)(self.c, t, h, FMI2_TRUE) }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&self) -> Fmi2Status {
        // SAFETY: live instance.
        unsafe { (self.f.terminate)(self.c) }
    }

    /// `fmi2Reset`.
    pub fn reset(&self) -> Fmi2Status {
        // SAFETY: live instance.
        unsafe { (self.f.reset)(self.c) }
    }

    /// `fmi2GetReal`.
    pub fn get_real(&self, vrs: &[u32]) -> Result<Vec<f64>, Fmi2Status> {
        let mut v = vec![0.0; vrs.len()];
        // SAFETY: arrays of nvr elements.
        let s = unsafe { (self.f.get_real)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        if s == Fmi2Status::Ok {
            Ok(v)
        } else {
            Err(s)
        }
    }

    /// `fmi2SetReal`.
    pub fn set_real(&self, vrs: &[u32], values: &[f64]) -> Fmi2Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: arrays of nvr elements.
        unsafe { (self.f.set_real)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&self, vrs: &[u32]) -> Result<Vec<i32>, Fmi2Status> {
        let mut v = vec![0; vrs.len()];
        // SAFETY: arrays of nvr elements.
        let s = unsafe { (self.f.get_integer)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        if s == Fmi2Status::Ok {
            Ok(v)
        } else {
            Err(s)
        }
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&self, vrs: &[u32], values: &[i32]) -> Fmi2Status {
        assert_eq!(vrs.len(), values.len());
        // SAFETY: arrays of nvr elements.
        unsafe { (self.f.set_integer)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&self, vrs: &[u32]) -> Result<Vec<bool>, Fmi2Status> {
        let mut v = vec![0; vrs.len()];
        // SAFETY: arrays of nvr elements.
        let s = unsafe { (self.f.get_boolean)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        if s == Fmi2Status::Ok {
            Ok(v.into_iter().map(|b| b != 0).collect())
        } else {
            Err(s)
        }
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&self, vrs: &[u32], values: &[bool]) -> Fmi2Status {
        assert_eq!(vrs.len(), values.len());
        let v: Vec<Fmi2Boolean> = values.iter().map(|&b| b as Fmi2Boolean).collect();
        // SAFETY: arrays of nvr elements.
        unsafe { (self.f.set_boolean)(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }

    /// `fmi2GetFMUstate` into a new state.
    pub fn get_state(&self) -> Result<Fmi2FmuState, Fmi2Status> {
        let mut state: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: valid out pointer.
        match unsafe { (self.f.get_fmu_state)(self.c, &mut state) } {
            Fmi2Status::Ok => Ok(state),
            s => Err(s),
        }
    }

    /// `fmi2SetFMUstate`.
    // The layer looks FMU states up by address and never dereferences them.
    #[allow(clippy::not_unsafe_ptr_arg_deref)]
    pub fn set_state(&self, state: Fmi2FmuState) -> Fmi2Status {
        // SAFETY: the state is looked up, not dereferenced.
        unsafe { (self.f.set_fmu_state)(self.c, state) }
    }

    /// `fmi2FreeFMUstate`.
    pub fn free_state(&self, state: &mut Fmi2FmuState) -> Fmi2Status {
        // SAFETY: valid in/out pointer.
        unsafe { (self.f.free_fmu_state)(self.c, state) }
    }

    /// `fmi2SerializedFMUstateSize` + `fmi2SerializeFMUstate`.
    // The layer looks FMU states up by address and never dereferences them.
    #[allow(clippy::not_unsafe_ptr_arg_deref)]
    pub fn serialize(&self, state: Fmi2FmuState) -> Result<Vec<u8>, Fmi2Status> {
        let mut size = 0usize;
        // SAFETY: valid out pointer.
        let s = unsafe { (self.f.serialized_fmu_state_size)(self.c, state, &mut size) };
        if s != Fmi2Status::Ok {
            return Err(s);
        }
        let mut bytes = vec![0u8; size];
        // SAFETY: buffer of `size` bytes.
        let s = unsafe {
            (self.f.serialize_fmu_state)(self.c, state, bytes.as_mut_ptr() as *mut Fmi2Byte, size)
        };
        if s == Fmi2Status::Ok {
            Ok(bytes)
        } else {
            Err(s)
        }
    }

    /// `fmi2DeSerializeFMUstate` into a new state.
    pub fn deserialize(&self, bytes: &[u8]) -> Result<Fmi2FmuState, Fmi2Status> {
        let mut state: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: buffer of `len` bytes, valid out pointer.
        let s = unsafe {
            (self.f.de_serialize_fmu_state)(
                self.c,
                bytes.as_ptr() as *const Fmi2Byte,
                bytes.len(),
                &mut state,
            )
        };
        if s == Fmi2Status::Ok {
            Ok(state)
        } else {
            Err(s)
        }
    }
}

impl Drop for Slave {
    fn drop(&mut self) {
        // SAFETY: the instance is ours; freeing an already freed one is ignored by the layer.
        unsafe { (self.f.free_instance)(self.c) }
    }
}
