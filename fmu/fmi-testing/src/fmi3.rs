//! FMI 3.0: drives an FMU's exported functions (an [`Fmi3Functions`] table, e.g. an FMU crate's
//! `fmi3_exports::FUNCTIONS`) from Rust as an FMI 3.0 importer would, capturing every log
//! message. `fmi3LogMessageCallback` has a fixed arity, so [`capture`] is the callback itself.

use harpoon_fmi3_abi::*;
use std::ffi::{c_char, CStr, CString};
use std::sync::Mutex;

/// One message the FMU logged.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// Status the message reports (an invalid one is recorded as `fmi3Fatal`, named in the
    /// message).
    pub status: Fmi3Status,
    /// Log category.
    pub category: String,
    /// The message.
    pub message: String,
}

/// The messages of one instance: its `instanceEnvironment`.
#[derive(Debug, Default)]
pub struct Log {
    records: Mutex<Vec<LogRecord>>,
}

impl Log {
    /// Takes the captured messages.
    pub fn take(&self) -> Vec<LogRecord> {
        std::mem::take(&mut *self.records.lock().unwrap_or_else(|p| p.into_inner()))
    }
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

/// The `fmi3LogMessageCallback` of every [`Slave`]: records one message (never unwinds into the
/// FMU). Its status is received raw, as a foreign FMU's would be.
///
/// # Safety
/// `environment` must be NULL or a live [`Log`]; the strings NULL or NUL-terminated.
pub unsafe extern "C" fn capture(
    environment: Fmi3InstanceEnvironment,
    status: Fmi3StatusRaw,
    category: Fmi3String,
    message: Fmi3String,
) {
    let _ = std::panic::catch_unwind(|| {
        if environment.is_null() {
            return;
        }
        // SAFETY: the environment pointer is the boxed `Log` owned by the `Slave`, alive while
        // its instance is (the instance is freed first).
        let log = unsafe { &*(environment as *const Log) };
        // SAFETY: the FMU's strings, NUL-terminated (or NULL) and valid for this call.
        let (category, mut message) = unsafe { (text(category), text(message)) };
        let status = status.known().unwrap_or_else(|| {
            message = format!("({}) {message}", status.name());
            Fmi3Status::Fatal
        });
        log.records
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(LogRecord {
                status,
                category,
                message,
            });
    });
}

/// [`capture`] as the callback type an FMU receives (its status parameter `Fmi3Status`, which
/// is ABI-compatible with the `int` [`capture`] reads).
pub fn capturing_logger() -> Fmi3LogMessageCallback {
    let f: unsafe extern "C" fn(Fmi3InstanceEnvironment, Fmi3StatusRaw, Fmi3String, Fmi3String) =
        capture;
    // SAFETY: `Fmi3Status` is `repr(C)` (an `int`) and `Fmi3StatusRaw` `repr(transparent)` over
    // `c_int`: the two signatures pass their arguments identically, and every `Fmi3Status` the
    // FMU passes is a valid `Fmi3StatusRaw`.
    Some(unsafe {
        std::mem::transmute::<
            unsafe extern "C" fn(Fmi3InstanceEnvironment, Fmi3StatusRaw, Fmi3String, Fmi3String),
            unsafe extern "C" fn(Fmi3InstanceEnvironment, Fmi3Status, Fmi3String, Fmi3String),
        >(f)
    })
}

/// What `fmi3DoStep` wrote besides its status.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The status.
    pub status: Fmi3Status,
    /// `eventHandlingNeeded` (the raw byte).
    pub event_handling_needed: Fmi3Boolean,
    /// `terminateSimulation`.
    pub terminate_simulation: Fmi3Boolean,
    /// `earlyReturn`.
    pub early_return: Fmi3Boolean,
    /// `lastSuccessfulTime`.
    pub last_successful_time: f64,
}

/// One FMI 3.0 Co-Simulation instance of an FMU, freed on drop.
pub struct Slave {
    /// The FMU's functions.
    pub f: Fmi3Functions,
    /// The instance (NULL-checked at creation).
    pub c: Fmi3Instance,
    /// Captured log messages.
    pub log: Box<Log>,
}

// SAFETY: an instance may be used from any thread, one call at a time (the layer locks it).
unsafe impl Send for Slave {}

/// Sentinel written into `fmi3DoStep`'s outputs before the call, to see which it wrote.
const UNWRITTEN: Fmi3Boolean = 0xAA;

impl Slave {
    /// `fmi3InstantiateCoSimulation` (no event mode, no early return, logging as given);
    /// `None` if it returned NULL.
    pub fn instantiate(
        f: Fmi3Functions,
        name: &str,
        token: &str,
        logging_on: bool,
    ) -> Option<Slave> {
        Self::instantiate_with(f, name, token, logging_on, false, false).0
    }

    /// `fmi3InstantiateCoSimulation` with `eventModeUsed` and `earlyReturnAllowed` as given;
    /// also returns what it logged when it refused.
    pub fn instantiate_with(
        f: Fmi3Functions,
        name: &str,
        token: &str,
        logging_on: bool,
        event_mode_used: bool,
        early_return_allowed: bool,
    ) -> (Option<Slave>, Vec<LogRecord>) {
        let log = Box::<Log>::default();
        let (Ok(name), Ok(token)) = (CString::new(name), CString::new(token)) else {
            return (None, Vec::new());
        };
        // SAFETY: valid strings and a callback environment that outlives the instance.
        let c = unsafe {
            (f.instantiate_co_simulation)(
                name.as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                FMI3_FALSE,
                Fmi3Boolean::from(logging_on),
                Fmi3Boolean::from(event_mode_used),
                Fmi3Boolean::from(early_return_allowed),
                std::ptr::null(),
                0,
                &*log as *const Log as Fmi3InstanceEnvironment,
                capturing_logger(),
                None,
            )
        };
        if c.is_null() {
            return (None, log.take());
        }
        (Some(Slave { f, c, log }), Vec::new())
    }

    /// Takes the captured messages.
    pub fn take_log(&self) -> Vec<LogRecord> {
        self.log.take()
    }

    /// Whether an error message containing `needle` was logged (and clears the log).
    pub fn logged_error(&self, needle: &str) -> bool {
        self.take_log()
            .iter()
            .any(|r| r.status == Fmi3Status::Error && r.message.contains(needle))
    }

    /// `fmi3EnterInitializationMode(no tolerance, start, no stop time)`.
    pub fn enter_initialization_mode(&self, start: f64) -> Fmi3Status {
        // SAFETY: live instance.
        unsafe {
            (self.f.enter_initialization_mode)(self.c, FMI3_FALSE, 0.0, start, FMI3_FALSE, 0.0)
        }
    }

    /// `fmi3ExitInitializationMode`.
    pub fn exit_initialization_mode(&self) -> Fmi3Status {
        // SAFETY: live instance.
        unsafe { (self.f.exit_initialization_mode)(self.c) }
    }

    /// Enter initialization mode at t = 0 and exit it; panics unless both return OK.
    pub fn initialize(&self) {
        assert_eq!(self.enter_initialization_mode(0.0), Fmi3Status::Ok);
        assert_eq!(
            self.exit_initialization_mode(),
            Fmi3Status::Ok,
            "{:?}",
            self.take_log()
        );
    }

    /// `fmi3DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)` and what it wrote (outputs
    /// it did not write read `UNWRITTEN`, `lastSuccessfulTime` NaN).
    pub fn step(&self, t: f64, h: f64) -> StepOutcome {
        let (mut event, mut terminate, mut early, mut last) =
            (UNWRITTEN, UNWRITTEN, UNWRITTEN, f64::NAN);
        // SAFETY: live instance, four valid out pointers.
        let status = unsafe {
            (self.f.do_step)(
                self.c,
                t,
                h,
                FMI3_TRUE,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        StepOutcome {
            status,
            event_handling_needed: event,
            terminate_simulation: terminate,
            early_return: early,
            last_successful_time: last,
        }
    }

    /// `fmi3DoStep`'s status only.
    pub fn do_step(&self, t: f64, h: f64) -> Fmi3Status {
        self.step(t, h).status
    }

    /// `fmi3Terminate`.
    pub fn terminate(&self) -> Fmi3Status {
        // SAFETY: live instance.
        unsafe { (self.f.terminate)(self.c) }
    }

    /// `fmi3Reset`.
    pub fn reset(&self) -> Fmi3Status {
        // SAFETY: live instance.
        unsafe { (self.f.reset)(self.c) }
    }

    /// `fmi3GetFloat64`.
    pub fn get_float64(&self, vrs: &[u32]) -> Result<Vec<f64>, Fmi3Status> {
        let mut v = vec![0.0; vrs.len()];
        // SAFETY: arrays of nvr elements.
        let s = unsafe {
            (self.f.get_float64)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr(), v.len())
        };
        if s == Fmi3Status::Ok {
            Ok(v)
        } else {
            Err(s)
        }
    }

    /// `fmi3SetFloat64`.
    pub fn set_float64(&self, vrs: &[u32], values: &[f64]) -> Fmi3Status {
        // SAFETY: arrays of the lengths announced.
        unsafe {
            (self.f.set_float64)(
                self.c,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    /// `fmi3GetInt32`.
    pub fn get_int32(&self, vrs: &[u32]) -> Result<Vec<i32>, Fmi3Status> {
        let mut v = vec![0; vrs.len()];
        // SAFETY: arrays of nvr elements.
        let s =
            unsafe { (self.f.get_int32)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr(), v.len()) };
        if s == Fmi3Status::Ok {
            Ok(v)
        } else {
            Err(s)
        }
    }

    /// `fmi3SetInt32`.
    pub fn set_int32(&self, vrs: &[u32], values: &[i32]) -> Fmi3Status {
        // SAFETY: arrays of the lengths announced.
        unsafe {
            (self.f.set_int32)(
                self.c,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    /// `fmi3GetBoolean`.
    pub fn get_boolean(&self, vrs: &[u32]) -> Result<Vec<bool>, Fmi3Status> {
        let mut v = vec![UNWRITTEN; vrs.len()];
        // SAFETY: arrays of nvr elements.
        let s = unsafe {
            (self.f.get_boolean)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr(), v.len())
        };
        if s != Fmi3Status::Ok {
            return Err(s);
        }
        assert!(
            v.iter().all(|&b| b <= FMI3_TRUE),
            "not an fmi3Boolean: {v:?}"
        );
        Ok(v.into_iter().map(|b| b == FMI3_TRUE).collect())
    }

    /// `fmi3SetBoolean`.
    pub fn set_boolean(&self, vrs: &[u32], values: &[bool]) -> Fmi3Status {
        let v: Vec<Fmi3Boolean> = values.iter().map(|&b| Fmi3Boolean::from(b)).collect();
        // SAFETY: arrays of the lengths announced.
        unsafe { (self.f.set_boolean)(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr(), v.len()) }
    }

    /// `fmi3GetFMUState` into a new state.
    pub fn get_state(&self) -> Result<Fmi3FmuState, Fmi3Status> {
        let mut state: Fmi3FmuState = std::ptr::null_mut();
        // SAFETY: valid out pointer.
        match unsafe { (self.f.get_fmu_state)(self.c, &mut state) } {
            Fmi3Status::Ok => Ok(state),
            s => Err(s),
        }
    }

    /// `fmi3SetFMUState`.
    // The layer looks FMU states up by address and never dereferences them.
    #[allow(clippy::not_unsafe_ptr_arg_deref)]
    pub fn set_state(&self, state: Fmi3FmuState) -> Fmi3Status {
        // SAFETY: the state is looked up, not dereferenced.
        unsafe { (self.f.set_fmu_state)(self.c, state) }
    }

    /// `fmi3FreeFMUState`.
    pub fn free_state(&self, state: &mut Fmi3FmuState) -> Fmi3Status {
        // SAFETY: valid in/out pointer.
        unsafe { (self.f.free_fmu_state)(self.c, state) }
    }

    /// `fmi3SerializedFMUStateSize` + `fmi3SerializeFMUState`.
    // The layer looks FMU states up by address and never dereferences them.
    #[allow(clippy::not_unsafe_ptr_arg_deref)]
    pub fn serialize(&self, state: Fmi3FmuState) -> Result<Vec<u8>, Fmi3Status> {
        let mut size = 0usize;
        // SAFETY: valid out pointer.
        let s = unsafe { (self.f.serialized_fmu_state_size)(self.c, state, &mut size) };
        if s != Fmi3Status::Ok {
            return Err(s);
        }
        let mut bytes = vec![0u8; size];
        // SAFETY: buffer of `size` bytes.
        let s = unsafe { (self.f.serialize_fmu_state)(self.c, state, bytes.as_mut_ptr(), size) };
        if s == Fmi3Status::Ok {
            Ok(bytes)
        } else {
            Err(s)
        }
    }

    /// `fmi3DeserializeFMUState` into a new state.
    pub fn deserialize(&self, bytes: &[u8]) -> Result<Fmi3FmuState, Fmi3Status> {
        let mut state: Fmi3FmuState = std::ptr::null_mut();
        // SAFETY: buffer of `len` bytes, valid out pointer.
        let s = unsafe {
            (self.f.deserialize_fmu_state)(self.c, bytes.as_ptr(), bytes.len(), &mut state)
        };
        if s == Fmi3Status::Ok {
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
