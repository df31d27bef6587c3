//! Running core calls from Python: the GIL released, panics caught and Ctrl-C honoured.

use crate::prelude::*;
use primcore::interrupt::Interrupt;
use primcore::{PrimError, Result as CoreResult};
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Checks for Ctrl-C from inside a detached computation, at most every 20 ms; keeps the
/// `KeyboardInterrupt` raised by the signal handler to re-raise it afterwards.
pub(crate) struct Signals {
    pub(crate) last: Mutex<Instant>,
    pub(crate) error: Mutex<Option<PyErr>>,
}

impl Signals {
    fn new() -> Self {
        Self {
            last: Mutex::new(Instant::now()),
            error: Mutex::new(None),
        }
    }
}

impl Interrupt for Signals {
    fn interrupted(&self) -> bool {
        match self.last.lock() {
            Ok(mut last) if last.elapsed() >= Duration::from_millis(20) => *last = Instant::now(),
            _ => return false,
        }
        Python::attach(|py| match py.check_signals() {
            Ok(()) => false,
            Err(e) => {
                if let Ok(mut slot) = self.error.lock() {
                    *slot = Some(e);
                }
                true
            }
        })
    }
}

/// [`run`] for long computations that can be interrupted with Ctrl-C: `f` gets the
/// [`Interrupt`] to ask, and an interruption re-raises the `KeyboardInterrupt`.
pub(crate) fn run_interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&dyn Interrupt) -> CoreResult<T> + Send,
) -> PyResult<T> {
    let signals = Signals::new();
    match detached(py, || f(&signals)) {
        Ok(v) => Ok(v),
        Err(Failure::Core(PrimError::Interrupted)) => {
            match signals.error.lock().ok().and_then(|mut s| s.take()) {
                Some(kbd) => Err(kbd),
                None => Err(Failure::Core(PrimError::Interrupted).into()),
            }
        }
        Err(e) => Err(e.into()),
    }
}

/// An interrupt flag worker threads can read; set by the thread that watches the signals.
pub(crate) struct Flag(std::sync::atomic::AtomicBool);

impl Interrupt for Flag {
    fn interrupted(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// [`run_interruptible`] for work spread over threads (primcore::batch): Python handles
/// signals only on the main thread, so `f` runs on a helper thread while this thread checks
/// for Ctrl-C every 10 ms and raises the flag the workers poll.
pub(crate) fn run_watched<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&dyn Interrupt) -> CoreResult<T> + Send,
) -> PyResult<T> {
    let flag = Flag(std::sync::atomic::AtomicBool::new(false));
    let mut kbd: Option<PyErr> = None;
    let out = run(py, || {
        std::thread::scope(|scope| {
            let watcher = std::thread::current();
            let flag = &flag;
            let worker = scope.spawn(move || {
                let r = catch_unwind(AssertUnwindSafe(|| f(flag)));
                watcher.unpark(); // wake the watcher now rather than at its next tick
                r
            });
            while !worker.is_finished() {
                std::thread::park_timeout(Duration::from_millis(10));
                if worker.is_finished() {
                    break;
                }
                if kbd.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        kbd = Some(e);
                        flag.0.store(true, std::sync::atomic::Ordering::Relaxed);
                    }
                }
            }
            match worker.join() {
                Ok(Ok(r)) => r,
                // re-raise the worker's panic here, where `run` catches it
                Ok(Err(p)) | Err(p) => std::panic::resume_unwind(p),
            }
        })
    });
    match (out, kbd) {
        (Err(_), Some(k)) => Err(k),
        (other, _) => other,
    }
}

/// What a detached core call can end with besides a result.
pub(crate) enum Failure {
    Core(PrimError),
    /// A panic of the core, with its message: always a bug of ours.
    Panic(String),
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> PyErr {
        match f {
            Failure::Core(e) => PyPrimError(e).into(),
            Failure::Panic(what) => raise(
                Class::Primitives,
                format!(
                    "internal error in primitives ({what}); this is a bug, please report it \
                     with the call and the data that raised it"
                ),
            ),
        }
    }
}

/// Runs `f` without the GIL, catching a panic.
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> CoreResult<T> + Send,
) -> Result<T, Failure> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(Failure::Core(e)),
        Err(p) => Err(Failure::Panic(
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown".into()),
        )),
    }
}

/// Runs `f` without the GIL and turns both core errors and panics into Python exceptions.
pub(crate) fn run<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> CoreResult<T> + Send,
) -> PyResult<T> {
    detached(py, f).map_err(PyErr::from)
}
