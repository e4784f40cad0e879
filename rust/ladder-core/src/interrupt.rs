//! Ctrl-C for long core calls: a process-wide flag that the caller sets and long loops poll.
//!
//! The Python binding watches for a pending signal while the core works on another thread and
//! calls `request()`; the integrator, the static paths, the lift-off search and the batches call
//! `check()` at every step or sample (well under 0.2 s apart) and stop with
//! `LadderError::Interrupted`. The caller that requested the stop clears the flag once its call
//! has returned. Polling is one relaxed atomic load.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{LadderError, Result};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Ask every running core call to stop.
pub fn request() {
    REQUESTED.store(true, Ordering::Relaxed);
}

/// Withdraw the request (after the interrupted call has returned).
pub fn clear() {
    REQUESTED.store(false, Ordering::Relaxed);
}

/// Whether a stop has been requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// `Err(LadderError::Interrupted)` when a stop has been requested.
pub fn check() -> Result<()> {
    if requested() {
        Err(LadderError::Interrupted { at: None })
    } else {
        Ok(())
    }
}
