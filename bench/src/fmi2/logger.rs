//! Per-instance log routing. Each instance owns a boxed `LogEnv` whose address is the
//! `componentEnvironment` of its callbacks; the C trampoline (`logger.c`) formats the variadic
//! message and calls `log_sink`, which records it in the instance's sink and forwards it to the
//! `log` crate (target `fmu`).

use std::ffi::{c_char, c_int, c_void, CStr};
use std::sync::Mutex;

use super::ffi::{
    Fmi2CallbackAllocateMemory, Fmi2CallbackFreeMemory, Fmi2CallbackLogger, Fmi2StatusRaw,
};
use super::Fmi2Status;

extern "C" {
    /// The variadic `fmi2CallbackLogger` implemented in C.
    fn harpoon_bench_fmi2_logger(
        env: *mut c_void,
        instance: *const c_char,
        status: Fmi2StatusRaw,
        category: *const c_char,
        message: *const c_char,
        ...
    );
    fn harpoon_bench_fmi2_calloc(n: usize, size: usize) -> *mut c_void;
    fn harpoon_bench_fmi2_free(p: *mut c_void);
}

/// The C logger trampoline, as the callback pointer handed to the FMU.
pub(crate) fn logger_trampoline() -> Fmi2CallbackLogger {
    Some(harpoon_bench_fmi2_logger)
}

/// calloc/free for the FMU's memory callbacks.
pub(crate) fn memory_callbacks() -> (Fmi2CallbackAllocateMemory, Fmi2CallbackFreeMemory) {
    (
        Some(harpoon_bench_fmi2_calloc),
        Some(harpoon_bench_fmi2_free),
    )
}

/// One message an FMU instance logged.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// The instance name the FMU passed (normally the one given at instantiation).
    pub instance: String,
    /// The status the FMU attached to the message (any integer a foreign FMU passed).
    pub status: Fmi2StatusRaw,
    /// The log category (e.g. `logStatusError`).
    pub category: String,
    /// The formatted message.
    pub message: String,
}

type SinkFn = extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// The component environment of one instance. `repr(C)` with the sink first: the C trampoline
/// reads only that first member.
#[repr(C)]
pub(crate) struct LogEnv {
    sink: SinkFn,
    records: Mutex<std::collections::VecDeque<LogRecord>>,
    echo: bool,
}

/// How many messages an instance keeps (older ones are dropped first).
const MAX_RECORDS: usize = 10_000;

impl LogEnv {
    /// A new environment; with `echo` every message also goes to the `log` crate.
    pub(crate) fn new(echo: bool) -> Box<LogEnv> {
        Box::new(LogEnv {
            sink: log_sink,
            records: Mutex::new(std::collections::VecDeque::new()),
            echo,
        })
    }

    /// Takes the messages recorded so far.
    pub(crate) fn take(&self) -> Vec<LogRecord> {
        std::mem::take(&mut *self.records.lock().unwrap_or_else(|e| e.into_inner())).into()
    }

    /// A copy of the messages recorded so far.
    pub(crate) fn snapshot(&self) -> Vec<LogRecord> {
        self.records
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .cloned()
            .collect()
    }
}

fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: the FMU (or the trampoline) passes NUL-terminated strings valid for this call.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

extern "C" fn log_sink(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    let _ = std::panic::catch_unwind(|| {
        if env.is_null() {
            return;
        }
        // SAFETY: env is the address of a live boxed LogEnv: the instance that owns it frees the
        // FMU instance before dropping the box.
        let env = unsafe { &*(env as *const LogEnv) };
        let record = LogRecord {
            instance: lossy(instance),
            status: Fmi2StatusRaw(status),
            category: lossy(category),
            message: lossy(message),
        };
        if env.echo {
            let level = match record.status.known() {
                Some(Fmi2Status::Ok | Fmi2Status::Pending) => log::Level::Info,
                Some(Fmi2Status::Warning | Fmi2Status::Discard) => log::Level::Warn,
                _ => log::Level::Error,
            };
            log::log!(target: "fmu", level, "[{}] {} {:?}: {}", record.instance, record.category, record.status, record.message);
        }
        let mut records = env.records.lock().unwrap_or_else(|e| e.into_inner());
        if records.len() >= MAX_RECORDS {
            records.pop_front();
        }
        records.push_back(record);
    });
}
