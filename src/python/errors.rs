//! Python exceptions for [`GimbalError`]: configuration and non-finite input are `ValueError`
//! subclasses (with a `field` attribute naming the offending field); a singular system is an
//! `ArithmeticError` subclass; a wrong shape is a plain `ValueError`.

use pyo3::create_exception;
use pyo3::exceptions::{PyArithmeticError, PyValueError};
use pyo3::prelude::*;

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

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("InvalidConfigError", py.get_type::<InvalidConfigError>())?;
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
            with_field(
                py,
                InvalidConfigError::new_err(format!("{prefix}{reason}")),
                "reset_mask",
            )
        }),
        GimbalError::Singular { what } => SingularSystemError::new_err(format!("{prefix}singular system: {what}")),
        e @ GimbalError::Shape { .. } => PyValueError::new_err(format!("{prefix}{e}")),
        // normally replaced by the signal handler's exception (see progress::Interrupts)
        GimbalError::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err(format!("{prefix}interrupted")),
    }
}
