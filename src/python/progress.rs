//! Progress callbacks of long Rust computations (training, tuning) that run without the GIL:
//! each report re-attaches to Python, checks for signals (so Ctrl-C stops the computation) and
//! calls the user's callback; an exception from either stops the computation and is raised once
//! it has returned. [`Interrupts`] does the signal check alone, for loops with no callback.

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

pub(crate) struct Progress {
    callback: Option<Py<PyAny>>,
    failure: Option<PyErr>,
}

impl Progress {
    /// `callback` must be callable (or None); `name` is the argument's name for the error.
    pub(crate) fn new(callback: Option<Bound<'_, PyAny>>, name: &str) -> PyResult<Self> {
        if let Some(cb) = &callback {
            if !cb.is_callable() {
                return Err(PyTypeError::new_err(format!(
                    "`{name}` must be callable or None, got {}",
                    cb.get_type().name()?
                )));
            }
        }
        Ok(Self {
            callback: callback.map(Bound::unbind),
            failure: None,
        })
    }

    fn report(&mut self, call: impl FnOnce(Python<'_>, &Py<PyAny>) -> PyResult<()>) -> ControlFlow<()> {
        if self.failure.is_some() {
            return ControlFlow::Break(());
        }
        let callback = &self.callback;
        let r = Python::attach(|py| -> PyResult<()> {
            py.check_signals()?;
            match callback {
                Some(f) => call(py, f),
                None => Ok(()),
            }
        });
        match r {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                self.failure = Some(e);
                ControlFlow::Break(())
            }
        }
    }

    /// Report `(iteration, train_loss, val_loss)`.
    pub(crate) fn losses(&mut self, it: usize, train: f64, val: f64) -> ControlFlow<()> {
        self.report(|py, f| f.call1(py, (it, train, val)).map(drop))
    }

    /// Report `(evaluations, best_cost)`; the callback only when `call_back` (signals always).
    pub(crate) fn cost(&mut self, evaluations: usize, best: f64, call_back: bool) -> ControlFlow<()> {
        self.report(|py, f| {
            if call_back {
                f.call1(py, (evaluations, best)).map(drop)
            } else {
                Ok(())
            }
        })
    }

    /// `result`, unless a report failed: then its exception.
    pub(crate) fn finish<T>(self, result: PyResult<T>) -> PyResult<T> {
        match self.failure {
            Some(e) => Err(e),
            None => result,
        }
    }
}

/// How often a long computation checks for signals.
pub(crate) const SIGNAL_INTERVAL: Duration = Duration::from_millis(50);

/// Signal checks for a long loop that runs without the GIL: [`Interrupts::poll`] re-attaches at
/// most every [`SIGNAL_INTERVAL`] and runs Python's signal handlers, so Ctrl-C raises
/// `KeyboardInterrupt` promptly; [`Interrupts::finish`] raises it once the loop has stopped.
pub(crate) struct Interrupts {
    last: Instant,
    failure: Option<PyErr>,
}

impl Interrupts {
    pub(crate) fn new() -> Self {
        Self {
            last: Instant::now(),
            failure: None,
        }
    }

    /// `Break` once a signal handler has raised (then keep returning `Break`).
    pub(crate) fn poll(&mut self) -> ControlFlow<()> {
        if self.failure.is_some() {
            return ControlFlow::Break(());
        }
        if self.last.elapsed() < SIGNAL_INTERVAL {
            return ControlFlow::Continue(());
        }
        self.last = Instant::now();
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                self.failure = Some(e);
                ControlFlow::Break(())
            }
        }
    }

    /// [`Interrupts::poll`] as a `Result` for `?` in a loop: `Err(Interrupted)` on a signal.
    pub(crate) fn check(&mut self) -> crate::Result<()> {
        match self.poll() {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(()) => Err(crate::GimbalError::Interrupted),
        }
    }

    /// `result`, unless a signal handler raised: then its exception.
    pub(crate) fn finish<T>(self, result: PyResult<T>) -> PyResult<T> {
        match self.failure {
            Some(e) => Err(e),
            None => result,
        }
    }
}
