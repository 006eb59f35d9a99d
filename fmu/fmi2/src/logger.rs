//! The logger: the environment's `fmi2CallbackLogger` with the standard log categories and the
//! filter set by `fmi2Instantiate(loggingOn)` and `fmi2SetDebugLogging`.
//!
//! Messages with status `fmi2Discard`, `fmi2Error` or `fmi2Fatal` always reach the environment
//! (a call that did not do its job must say why); all others only when their category is
//! enabled.

use crate::abi::{Fmi2CallbackLogger, Fmi2ComponentEnvironment, Fmi2Status};
use std::ffi::CString;

/// A log category: its name in modelDescription.xml and what it carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogCategory {
    /// Name (`logEvents`, ...).
    pub name: &'static str,
    /// Description in modelDescription.xml.
    pub description: &'static str,
}

/// The standard categories of FMI 2.0 (section 2.2.4), every one supported.
pub const LOG_CATEGORIES: [LogCategory; 7] = [
    LogCategory {
        name: "logEvents",
        description: "Model events: initialization, gear fired, state restored.",
    },
    LogCategory {
        name: "logStatusWarning",
        description: "Calls returning fmi2Warning.",
    },
    LogCategory {
        name: "logStatusDiscard",
        description: "Calls returning fmi2Discard (always logged).",
    },
    LogCategory {
        name: "logStatusError",
        description: "Calls returning fmi2Error (always logged).",
    },
    LogCategory {
        name: "logStatusFatal",
        description: "Calls returning fmi2Fatal (always logged).",
    },
    LogCategory {
        name: "logStatusPending",
        description: "Calls returning fmi2Pending (never happens: steps are synchronous).",
    },
    LogCategory {
        name: "logAll",
        description: "Every FMI function call with its arguments.",
    },
];

/// Index of `logAll` in [`LOG_CATEGORIES`].
const LOG_ALL: usize = 6;
/// Index of `logEvents` in [`LOG_CATEGORIES`].
const LOG_EVENTS: usize = 0;

/// Where one instance's messages go.
pub struct Logger {
    callback: Fmi2CallbackLogger,
    environment: Fmi2ComponentEnvironment,
    instance_name: CString,
    enabled: [bool; LOG_CATEGORIES.len()],
}

// SAFETY: the environment pointer is only handed back to the environment's own callback; FMI
// requires the callback to be callable from whichever thread calls the instance.
unsafe impl Send for Logger {}

impl Logger {
    /// A logger for one instance; `logging_on` enables every category (as `fmi2Instantiate`).
    pub fn new(
        callback: Fmi2CallbackLogger,
        environment: Fmi2ComponentEnvironment,
        instance_name: CString,
        logging_on: bool,
    ) -> Self {
        Logger {
            callback,
            environment,
            instance_name,
            enabled: [logging_on; LOG_CATEGORIES.len()],
        }
    }

    /// The instance name.
    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("?")
    }

    /// `fmi2SetDebugLogging`: with no categories, every category is switched to `on`; otherwise
    /// the named ones. Returns the first unknown category name.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), String> {
        if categories.is_empty() {
            self.enabled = [on; LOG_CATEGORIES.len()];
            return Ok(());
        }
        let mut indices = Vec::with_capacity(categories.len());
        for name in categories {
            match LOG_CATEGORIES.iter().position(|c| c.name == *name) {
                Some(i) => indices.push(i),
                None => return Err((*name).to_string()),
            }
        }
        for i in indices {
            self.enabled[i] = on;
        }
        Ok(())
    }

    /// Whether `logAll` (the call trace) is on.
    pub fn traces_calls(&self) -> bool {
        self.enabled[LOG_ALL] && self.callback.is_some()
    }

    /// Whether a message of `category` would be passed on.
    pub fn is_enabled(&self, status: Fmi2Status, category: &str) -> bool {
        if self.callback.is_none() {
            return false;
        }
        if matches!(
            status,
            Fmi2Status::Discard | Fmi2Status::Error | Fmi2Status::Fatal
        ) {
            return true;
        }
        LOG_CATEGORIES
            .iter()
            .position(|c| c.name == category)
            .is_some_and(|i| self.enabled[i])
    }

    /// Passes one message to the environment if its category is enabled.
    pub fn log(&self, status: Fmi2Status, category: &str, message: &str) {
        if !self.is_enabled(status, category) {
            return;
        }
        let Some(callback) = self.callback else {
            return;
        };
        let category = CString::new(category).unwrap_or_default();
        // Interior NULs would truncate the message; replace them.
        let message = CString::new(message.replace('\0', "\\0")).unwrap_or_default();
        // SAFETY: the environment gave us this logger in fmi2Instantiate. All pointers are valid
        // NUL-terminated strings owned by this frame; the variadic part is exactly one C string
        // matching the format "%s", so a printf-style logger reads nothing else.
        unsafe {
            callback(
                self.environment,
                self.instance_name.as_ptr(),
                status,
                category.as_ptr(),
                c"%s".as_ptr(),
                message.as_ptr(),
            );
        }
    }

    /// Logs a model event (`logEvents`).
    pub fn event(&self, message: &str) {
        self.log(Fmi2Status::Ok, LOG_CATEGORIES[LOG_EVENTS].name, message);
    }

    /// Logs a call trace line (`logAll`).
    pub fn trace(&self, message: &str) {
        self.log(Fmi2Status::Ok, LOG_CATEGORIES[LOG_ALL].name, message);
    }

    /// Logs a message reporting `status` in that status's category.
    pub fn status(&self, status: Fmi2Status, message: &str) {
        self.log(status, status.category(), message);
    }
}
