//! Every call into the core: on a worker thread with the GIL released, Ctrl-C forwarded to the
//! core, panics and errors converted (`error::to_py`).

use crate::error::to_py;
use ladder_core::batch::panic_message;
use ladder_core::LadderError;
use pyo3::prelude::*;
use std::panic::AssertUnwindSafe;
use std::sync::{Arc, Condvar, Mutex};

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
    let pool = match worker_pool() {
        Ok(pool) => pool,
        Err(msg) => return Err(to_py(LadderError::Internal { msg })),
    };
    let done = (Mutex::new(false), Condvar::new());
    let slot: Mutex<Option<std::thread::Result<Result<T, LadderError>>>> = Mutex::new(None);
    let mut signal: Option<PyErr> = None;
    pool.in_place_scope(|scope| {
        scope.spawn(|_| {
            let r = std::panic::catch_unwind(AssertUnwindSafe(f));
            *slot.lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
            *done.0.lock().unwrap_or_else(|p| p.into_inner()) = true;
            done.1.notify_all();
        });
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
    });
    if let Some(e) = signal {
        ladder_core::interrupt::clear();
        return Err(e);
    }
    let outcome = slot.into_inner().unwrap_or_else(|p| p.into_inner());
    match outcome {
        Some(Ok(Ok(v))) => Ok(v),
        Some(Ok(Err(e))) => Err(to_py(e)),
        Some(Err(panic)) => Err(to_py(LadderError::Internal {
            msg: format!(
                "internal error in the core (a bug, please report it): {}",
                panic_message(&*panic)
            ),
        })),
        None => Err(to_py(LadderError::Internal {
            msg: "the core's worker returned no result (a bug, please report it)".into(),
        })),
    }
}

/// The core's worker threads, started once per process: starting a thread (with its 64 MiB
/// stack) for every call cost about 80 us of CPU and 230 us of wall time on a loaded 2-core
/// machine, a quarter of a 145-pose static path. One thread per CPU, so calls from several
/// Python threads (the envelope's bisections) run side by side; a batch inside a call spreads
/// over the same pool. A child made by `fork` inherits the parent's pool without its threads
/// (a job sent there would never run), so a new process id gets a new pool.
fn worker_pool() -> Result<Arc<rayon::ThreadPool>, String> {
    static POOL: Mutex<Option<(u32, Arc<rayon::ThreadPool>)>> = Mutex::new(None);
    let pid = std::process::id();
    let mut slot = POOL.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((owner, pool)) = slot.as_ref() {
        if *owner == pid {
            return Ok(Arc::clone(pool));
        }
    }
    let n = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .max(2);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .stack_size(WORKER_STACK)
        .thread_name(|i| format!("ladder-core-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| format!("cannot start the core's threads: {e}"))?;
    if let Some((_, inherited)) = slot.replace((pid, Arc::clone(&pool))) {
        // the parent's pool: its threads do not exist here, so it is never dropped (dropping
        // would signal threads that are not there)
        std::mem::forget(inherited);
    }
    Ok(pool)
}

/// `run_core` for a core function that cannot fail.
pub(crate) fn run_core_ok<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    run_core(py, || Ok(f()))
}
