//! Per-instance log routing for FMI 3.0. `fmi3LogMessageCallback` is not variadic (the FMU
//! passes a finished message), so a plain `extern "C"` Rust function receives it: each
//! instance owns a boxed `LogEnv` whose address is its `instanceEnvironment`; the callback
//! records the message there (the callback has no instance name: the environment holds it) and
//! forwards it to the `log` crate (target `fmu`), as the FMI 2.0 logger does.

use std::collections::VecDeque;
use std::ffi::{c_char, c_void, CStr};
use std::sync::Mutex;

use harpoon_fmi3_abi::{Fmi3Status, Fmi3StatusRaw};

/// One message an FMU instance logged.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// The instance it came from (the name given at instantiation).
    pub instance: String,
    /// The status the FMU attached (any integer a foreign FMU passed).
    pub status: Fmi3StatusRaw,
    /// The log category (e.g. `logStatusError`).
    pub category: String,
    /// The message.
    pub message: String,
}

/// The instance environment of one instance.
pub(crate) struct LogEnv {
    instance: String,
    records: Mutex<VecDeque<LogRecord>>,
    echo: bool,
}

/// How many messages an instance keeps (older ones are dropped first).
const MAX_RECORDS: usize = 10_000;

impl LogEnv {
    /// A new environment for `instance`; with `echo` every message also goes to `log`.
    pub(crate) fn new(instance: &str, echo: bool) -> Box<LogEnv> {
        Box::new(LogEnv {
            instance: instance.into(),
            records: Mutex::new(VecDeque::new()),
            echo,
        })
    }

    /// Takes the messages recorded so far.
    pub(crate) fn take(&self) -> Vec<LogRecord> {
        std::mem::take(&mut *self.records.lock().unwrap_or_else(|e| e.into_inner())).into()
    }

    /// A copy of the messages recorded so far.
    pub(crate) fn snapshot(&self) -> Vec<LogRecord> {
        let records = self.records.lock().unwrap_or_else(|e| e.into_inner());
        records.iter().cloned().collect()
    }
}

fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: the FMU passes NUL-terminated strings valid for the duration of the call.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// The `fmi3LogMessageCallback` handed to every instance.
pub(crate) extern "C" fn log_message(
    env: *mut c_void,
    status: Fmi3StatusRaw,
    category: *const c_char,
    message: *const c_char,
) {
    let _ = std::panic::catch_unwind(|| {
        if env.is_null() {
            return;
        }
        // SAFETY: env is the address of a live boxed LogEnv: the instance that owns it frees
        // the FMU instance before dropping the box.
        let env = unsafe { &*(env as *const LogEnv) };
        let record = LogRecord {
            instance: env.instance.clone(),
            status,
            category: lossy(category),
            message: lossy(message),
        };
        if env.echo {
            let level = match status.known() {
                Some(Fmi3Status::Ok) => log::Level::Info,
                Some(Fmi3Status::Warning | Fmi3Status::Discard) => log::Level::Warn,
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
