//! Every call into the core: on a worker thread with the GIL released, Ctrl-C forwarded to the
//! core, panics and errors converted (`error::to_py`).

use crate::error::to_py;
use ladder_core::batch::panic_message;
use ladder_core::LadderError;
use pyo3::prelude::*;
use std::panic::AssertUnwindSafe;
use std::sync::{Condvar, Mutex};

/// How often the calling thread looks for a pending signal (Ctrl-C) while the core works.
const SIGNAL_POLL: std::time::Duration = std::time::Duration::from_millis(40);

/// Stack of the worker thread: the integrator keeps a few 26 x 26 (30 x 30) matrices per frame.
const WORKER_STACK: usize = 64 << 20;

/// Every call into the core goes through here. `f` runs with the GIL released on a worker
/// thread while the calling thread waits in slices of SIGNAL_POLL and runs Python's signal
/// handlers in between (they run only on the main thread). A handler's exception (Ctrl-C:
/// KeyboardInterrupt) asks the core to stop (`ladder_core::interrupt`, polled at every step or
/// sample), waits for it and is then raised. A panic in the core (a bug) becomes a
/// SimulationError with its message, core errors their Python classes (`error::to_py`).
pub(crate) fn run_core<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, LadderError> + Send,
) -> PyResult<T> {
    let done = (Mutex::new(false), Condvar::new());
    let outcome = std::thread::scope(|scope| {
        let worker = std::thread::Builder::new()
            .name("ladder-core".into())
            .stack_size(WORKER_STACK)
            .spawn_scoped(scope, || {
                let r = std::panic::catch_unwind(AssertUnwindSafe(f));
                *done.0.lock().unwrap_or_else(|p| p.into_inner()) = true;
                done.1.notify_all();
                r
            });
        let worker = match worker {
            Ok(w) => w,
            Err(e) => {
                return Err(to_py(LadderError::Internal {
                    msg: format!("cannot start the core's thread: {e}"),
                }))
            }
        };
        let mut signal: Option<PyErr> = None;
        loop {
            let finished = py.detach(|| {
                let guard = done.0.lock().unwrap_or_else(|p| p.into_inner());
                let (guard, _) = done
                    .1
                    .wait_timeout_while(guard, SIGNAL_POLL, |d| !*d)
                    .unwrap_or_else(|p| p.into_inner());
                *guard
            });
            if finished {
                break;
            }
            if signal.is_none() {
                if let Err(e) = py.check_signals() {
                    ladder_core::interrupt::request();
                    signal = Some(e);
                }
            }
        }
        let joined = worker.join();
        if let Some(e) = signal {
            ladder_core::interrupt::clear();
            return Err(e);
        }
        Ok(joined)
    })?;
    match outcome {
        Ok(Ok(Ok(v))) => Ok(v),
        Ok(Ok(Err(e))) => Err(to_py(e)),
        Ok(Err(panic)) | Err(panic) => Err(to_py(LadderError::Internal {
            msg: format!(
                "internal error in the core (a bug, please report it): {}",
                panic_message(&*panic)
            ),
        })),
    }
}

/// `run_core` for a core function that cannot fail.
pub(crate) fn run_core_ok<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    run_core(py, || Ok(f()))
}
