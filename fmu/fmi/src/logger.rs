//! The logger: the environment's logging callback (FMI 2.0's variadic `fmi2CallbackLogger` or
//! FMI 3.0's `fmi3LogMessageCallback`) with the standard log categories and the filter set at
//! instantiation (`loggingOn`) and by `fmi2SetDebugLogging` / `fmi3SetDebugLogging`.
//!
//! Messages with status Discard, Error or Fatal always reach the environment (a call that did
//! not do its job must say why); all others only when their category is enabled.

use crate::status::StandardStatus;
use crate::status::{Standard, Status};
use harpoon_fmi2_abi::{Fmi2CallbackLogger, Fmi2ComponentEnvironment, Fmi2Status};
use harpoon_fmi3_abi::{Fmi3InstanceEnvironment, Fmi3LogMessageCallback, Fmi3Status};
use std::ffi::CString;

/// A log category: its name in modelDescription.xml and what it carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogCategory {
    /// Name (`logEvents`, ...).
    pub name: &'static str,
    /// Description in modelDescription.xml.
    pub description: &'static str,
}

/// The standard categories of FMI 2.0 (section 2.2.4), every one supported; the FMI 2.0
/// modelDescription's list.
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

/// The categories of the FMI 3.0 modelDescription: those of [`LOG_CATEGORIES`] in FMI 3.0's
/// words (FMI 3.0 has no pending status, so no `logStatusPending`).
pub const FMI3_LOG_CATEGORIES: [LogCategory; 6] = [
    LogCategory {
        name: "logEvents",
        description: "Model events: initialization, gear fired, state restored.",
    },
    LogCategory {
        name: "logStatusWarning",
        description: "Calls returning fmi3Warning.",
    },
    LogCategory {
        name: "logStatusDiscard",
        description: "Calls returning fmi3Discard (always logged).",
    },
    LogCategory {
        name: "logStatusError",
        description: "Calls returning fmi3Error (always logged).",
    },
    LogCategory {
        name: "logStatusFatal",
        description: "Calls returning fmi3Fatal (always logged).",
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

/// The environment's callback, as its standard defines it.
#[derive(Clone, Copy)]
enum Sink {
    /// `fmi2CallbackLogger` and the `componentEnvironment` handed back to it.
    Fmi2(Fmi2CallbackLogger, Fmi2ComponentEnvironment),
    /// `fmi3LogMessageCallback` and the `instanceEnvironment` handed back to it.
    Fmi3(Fmi3LogMessageCallback, Fmi3InstanceEnvironment),
}

/// Where one instance's messages go.
pub struct Logger {
    sink: Sink,
    instance_name: CString,
    enabled: [bool; LOG_CATEGORIES.len()],
}

// SAFETY: the environment pointer is only handed back to the environment's own callback; FMI
// requires the callback to be callable from whichever thread calls the instance.
unsafe impl Send for Logger {}

impl Logger {
    /// An FMI 2.0 instance's logger; `logging_on` enables every category (as `fmi2Instantiate`).
    pub fn new(
        callback: Fmi2CallbackLogger,
        environment: Fmi2ComponentEnvironment,
        instance_name: CString,
        logging_on: bool,
    ) -> Self {
        Logger {
            sink: Sink::Fmi2(callback, environment),
            instance_name,
            enabled: [logging_on; LOG_CATEGORIES.len()],
        }
    }

    /// An FMI 3.0 instance's logger (as `fmi3InstantiateCoSimulation`).
    pub fn fmi3(
        callback: Fmi3LogMessageCallback,
        environment: Fmi3InstanceEnvironment,
        instance_name: CString,
        logging_on: bool,
    ) -> Self {
        Logger {
            sink: Sink::Fmi3(callback, environment),
            instance_name,
            enabled: [logging_on; LOG_CATEGORIES.len()],
        }
    }

    /// The standard of the callback (and so of the instance).
    pub fn standard(&self) -> Standard {
        match self.sink {
            Sink::Fmi2(..) => Standard::Fmi2,
            Sink::Fmi3(..) => Standard::Fmi3,
        }
    }

    /// Whether the environment gave a callback at all.
    fn has_callback(&self) -> bool {
        match self.sink {
            Sink::Fmi2(callback, _) => callback.is_some(),
            Sink::Fmi3(callback, _) => callback.is_some(),
        }
    }

    /// The instance name.
    pub fn instance_name(&self) -> &str {
        self.instance_name.to_str().unwrap_or("?")
    }

    /// `fmi2SetDebugLogging` / `fmi3SetDebugLogging`: with no categories, every category is
    /// switched to `on`; otherwise the named ones (of the standard's list). Returns the first
    /// unknown category name.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), String> {
        if categories.is_empty() {
            self.enabled = [on; LOG_CATEGORIES.len()];
            return Ok(());
        }
        let known: &[LogCategory] = match self.standard() {
            Standard::Fmi2 => &LOG_CATEGORIES,
            Standard::Fmi3 => &FMI3_LOG_CATEGORIES,
        };
        let mut indices = Vec::with_capacity(categories.len());
        for name in categories {
            match LOG_CATEGORIES
                .iter()
                .position(|c| c.name == *name)
                .filter(|_| known.iter().any(|c| c.name == *name))
            {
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
        self.enabled[LOG_ALL] && self.has_callback()
    }

    /// Whether a message of `category` would be passed on.
    pub fn is_enabled(&self, status: Status, category: &str) -> bool {
        if !self.has_callback() {
            return false;
        }
        if matches!(status, Status::Discard | Status::Error | Status::Fatal) {
            return true;
        }
        LOG_CATEGORIES
            .iter()
            .position(|c| c.name == category)
            .is_some_and(|i| self.enabled[i])
    }

    /// Passes one message to the environment if its category is enabled.
    pub fn log(&self, status: Status, category: &str, message: &str) {
        if !self.is_enabled(status, category) {
            return;
        }
        let category = CString::new(category).unwrap_or_default();
        // Interior NULs would truncate the message; replace them.
        let message = CString::new(message.replace('\0', "\\0")).unwrap_or_default();
        match self.sink {
            Sink::Fmi2(Some(callback), environment) => {
                // SAFETY: the environment gave us this logger in fmi2Instantiate. All pointers
                // are valid NUL-terminated strings owned by this frame; the variadic part is
                // exactly one C string matching the format "%s", so a printf-style logger
                // reads nothing else.
                unsafe {
                    callback(
                        environment,
                        self.instance_name.as_ptr(),
                        Fmi2Status::from_status(status),
                        category.as_ptr(),
                        c"%s".as_ptr(),
                        message.as_ptr(),
                    );
                }
            }
            Sink::Fmi3(Some(callback), environment) => {
                // SAFETY: the environment gave us this callback in fmi3InstantiateCoSimulation;
                // both strings are valid and NUL-terminated for the duration of the call.
                unsafe {
                    callback(
                        environment,
                        Fmi3Status::from_status(status),
                        category.as_ptr(),
                        message.as_ptr(),
                    );
                }
            }
            Sink::Fmi2(None, _) | Sink::Fmi3(None, _) => {}
        }
    }

    /// Logs a model event (`logEvents`).
    pub fn event(&self, message: &str) {
        self.log(Status::Ok, LOG_CATEGORIES[LOG_EVENTS].name, message);
    }

    /// Logs a call trace line (`logAll`).
    pub fn trace(&self, message: &str) {
        self.log(Status::Ok, LOG_CATEGORIES[LOG_ALL].name, message);
    }

    /// Logs a message reporting `status` in that status's category.
    pub fn status(&self, status: Status, message: &str) {
        self.log(status, status.category(), message);
    }
}
