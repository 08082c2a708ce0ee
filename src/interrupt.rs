//! Ctrl-C, SIGTERM and SIGHUP as one stop flag.
//!
//! SIGTERM is what Slurm sends at a time limit or on preemption, and what
//! Kubernetes, Docker and `timeout` send on stop; SIGINT is Ctrl-C. Both set
//! the same flag, which the simulation loops poll every step, so a run stops
//! at a step boundary and every file it writes is closed properly.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static INSTALLED: OnceLock<bool> = OnceLock::new();

/// Exit status of a command stopped by a signal (128 + SIGINT, as shells report Ctrl-C).
pub const EXIT_INTERRUPTED: u8 = 130;

/// Install the handler (once per process) and return the flag it sets.
/// If another handler already owns the signals, the flag still exists but
/// only [`request_stop`] sets it.
pub fn install() -> &'static AtomicBool {
    INSTALLED.get_or_init(|| ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst)).is_ok());
    &STOP
}

/// Has a stop been requested?
pub fn requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Request a stop as a signal would (tests, and callers that stop on their own terms).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// The error of work stopped by the flag: the caller writes nothing and
/// exits with [`EXIT_INTERRUPTED`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interrupted;

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("interrupted (Ctrl-C, SIGTERM or SIGHUP)")
    }
}

impl std::error::Error for Interrupted {}

/// `Err(Interrupted)` if `flag` (when given) is set: a point at which long
/// work gives up, before anything lands under its final name.
pub fn check(flag: Option<&AtomicBool>) -> Result<(), Interrupted> {
    match flag {
        Some(f) if f.load(Ordering::Relaxed) => Err(Interrupted),
        _ => Ok(()),
    }
}

/// Was `e` caused by a stop (an [`Interrupted`] anywhere in its chain, or
/// the process's flag set while the error happened)?
pub fn caused(e: &anyhow::Error) -> bool {
    requested() || e.chain().any(|c| c.is::<Interrupted>())
}
