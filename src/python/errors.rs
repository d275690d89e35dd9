//! Python exceptions for [`GimbalError`]: configuration and non-finite input are `ValueError`
//! subclasses (with a `field` attribute naming the offending field); a singular system is an
//! `ArithmeticError` subclass; a wrong shape is a plain `ValueError`.

use pyo3::create_exception;
use pyo3::exceptions::{PyArithmeticError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

use crate::error::GimbalError;

create_exception!(
    _core,
    InvalidConfigError,
    PyValueError,
    "A configuration value is invalid; `field` names it."
);
create_exception!(
    _core,
    NonFiniteError,
    PyValueError,
    "An input or a result is NaN or infinite; `field` names it."
);
create_exception!(
    _core,
    SingularSystemError,
    PyArithmeticError,
    "A linear system of the dynamics could not be solved."
);

/// `EndedEnvError`: a step of a vector env's sub-env that has ended and was not reset
/// (`autoreset_mode` DISABLED), both an [`InvalidConfigError`] (naming `reset_mask`) and
/// gymnasium's `ResetNeeded`, the error gymnasium raises for a step without a needed reset (only
/// the first when gymnasium cannot be imported). A class of two bases, made by `type`.
fn ended_env_error(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    static TYPE: PyOnceLock<Py<PyType>> = PyOnceLock::new();
    let t = TYPE.get_or_try_init(py, || -> PyResult<Py<PyType>> {
        let mut bases = vec![py.get_type::<InvalidConfigError>().into_any()];
        if let Ok(reset_needed) = py.import("gymnasium.error").and_then(|m| m.getattr("ResetNeeded")) {
            bases.push(reset_needed);
        }
        let namespace = PyDict::new(py);
        namespace.set_item("__module__", "gimbal_gym._core")?;
        namespace.set_item(
            "__doc__",
            "A step of a sub-env that has ended and was not reset (autoreset_mode DISABLED); `field` \
             is `reset_mask`. Also gymnasium's `ResetNeeded`.",
        )?;
        let made = py
            .get_type::<PyType>()
            .call1(("EndedEnvError", PyTuple::new(py, bases)?, namespace))?;
        Ok(made.cast_into::<PyType>()?.unbind())
    })?;
    Ok(t.bind(py))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("InvalidConfigError", py.get_type::<InvalidConfigError>())?;
    m.add("EndedEnvError", ended_env_error(py)?)?;
    m.add("NonFiniteError", py.get_type::<NonFiniteError>())?;
    m.add("SingularSystemError", py.get_type::<SingularSystemError>())?;
    Ok(())
}

fn with_field(py: Python<'_>, err: PyErr, field: &str) -> PyErr {
    let _ = err.value(py).setattr("field", field);
    err
}

/// An [`InvalidConfigError`] naming `field`.
pub(crate) fn invalid_config(field: &str, reason: &str) -> PyErr {
    Python::attach(|py| {
        with_field(
            py,
            InvalidConfigError::new_err(format!("invalid `{field}`: {reason}")),
            field,
        )
    })
}

/// A [`NonFiniteError`] naming `field`.
pub(crate) fn non_finite(field: &str) -> PyErr {
    Python::attach(|py| {
        with_field(
            py,
            NonFiniteError::new_err(format!("non-finite value (NaN or inf) in `{field}`")),
            field,
        )
    })
}

/// Map a core error to its Python exception; `context` prefixes the message (e.g. the sample).
pub(crate) fn to_py(e: GimbalError, context: &str) -> PyErr {
    let prefix = if context.is_empty() {
        String::new()
    } else {
        format!("{context}: ")
    };
    match e {
        GimbalError::InvalidConfig { field, reason } => invalid_config(&field, &format!("{prefix}{reason}")),
        GimbalError::NonFinite { what } => Python::attach(|py| {
            with_field(
                py,
                NonFiniteError::new_err(format!("{prefix}non-finite value (NaN or inf) in {what}")),
                &what,
            )
        }),
        GimbalError::Ended { env } => Python::attach(|py| {
            let reason =
                format!("env {env} has ended: reset it (reset(options={{'reset_mask': ...}})) before stepping");
            let err = match ended_env_error(py) {
                Ok(t) => PyErr::from_type(t.clone(), format!("{prefix}{reason}")),
                Err(e) => e,
            };
            with_field(py, err, "reset_mask")
        }),
        GimbalError::Singular { what } => SingularSystemError::new_err(format!("{prefix}singular system: {what}")),
        e @ GimbalError::Shape { .. } => PyValueError::new_err(format!("{prefix}{e}")),
        // normally replaced by the signal handler's exception (see progress::Interrupts)
        GimbalError::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err(format!("{prefix}interrupted")),
    }
}
