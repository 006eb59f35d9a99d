//! Stopping on SIGINT (Ctrl-C) and SIGTERM. The first signal raises a flag that every long loop
//! polls: the master before each step, sweeps before each sample, HIL sessions as an operator
//! stop (motor stop sent, abort logged). The command then ends early, writes what it computed
//! (`ended_early` names the signal), drops its temporary folders, and the process exits with
//! [`Signal::exit_code`] (130 for SIGINT, 143 for SIGTERM). A second signal of the same kind
//! ends the process at once.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// A stop request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "UPPERCASE")]
pub enum Signal {
    /// SIGINT (Ctrl-C).
    Sigint,
    /// SIGTERM.
    Sigterm,
}

impl Signal {
    /// The signal's number.
    pub fn number(self) -> i32 {
        match self {
            Signal::Sigint => signal_hook::consts::SIGINT,
            Signal::Sigterm => signal_hook::consts::SIGTERM,
        }
    }

    /// The shell's exit code for a process ended by the signal: 128 + its number.
    pub fn exit_code(self) -> u8 {
        (128 + self.number()) as u8
    }

    /// How messages name it.
    pub fn name(self) -> &'static str {
        match self {
            Signal::Sigint => "SIGINT (Ctrl-C)",
            Signal::Sigterm => "SIGTERM",
        }
    }
}

/// 0: none; otherwise the number of the signal requested (the last one, if both came).
fn slot() -> &'static Arc<AtomicUsize> {
    static SLOT: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    SLOT.get_or_init(|| Arc::new(AtomicUsize::new(0)))
}

/// Installs the handlers (once, at start-up). A handler only stores the signal's number in an
/// atomic (`signal-hook`'s async-signal-safe flag).
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM] {
        let seen = Arc::new(AtomicBool::new(false));
        // Registered before the flag that this signal sets: the second signal of a kind sees
        // it set and exits at once.
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, seen.clone())?;
        signal_hook::flag::register(sig, seen)?;
        signal_hook::flag::register_usize(sig, slot().clone(), sig as usize)?;
    }
    Ok(())
}

/// The stop requested, if any.
pub fn requested() -> Option<Signal> {
    match slot().load(Ordering::SeqCst) {
        0 => None,
        n if n == signal_hook::consts::SIGTERM as usize => Some(Signal::Sigterm),
        _ => Some(Signal::Sigint),
    }
}

/// Requests a stop as the signal would (tests, embedding programs).
pub fn request(signal: Signal) {
    slot().store(signal.number() as usize, Ordering::SeqCst);
}
