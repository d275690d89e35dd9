//! The tracking metrics for Python: error statistics, frequency responses and the paper's
//! percent decrease (`gimbal_gym.metrics`).

use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::vector;
use super::control::from_py;
use super::convert::value_to_py;
use super::errors;
use crate::metrics;
use crate::reference::Reference;

/// Tracking statistics of the error series `e`: `{"mean_abs", "peak", "rms"}` (units of `e`).
#[pyfunction]
pub(crate) fn tracking<'py>(py: Python<'py>, e: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let m = metrics::tracking(&vector(e, "e")?);
    value_to_py(py, &crate::config::to_value(&m))
}

/// The frequency response of `y` (at times `t`) to the reference spec `reference` (sinusoid,
/// chirp or sweep), in windows of `cycles` reference cycles: `{"freq_hz", "gain", "lag_deg"}`
/// arrays, and `"bandwidth_hz"` (`metrics::bandwidth`: the lowest frequency at which the gain is
/// below 1/sqrt(2), interpolated; None if no point is below it).
#[pyfunction]
#[pyo3(signature = (t, y, reference, cycles=2.0))]
pub(crate) fn frequency_response<'py>(
    py: Python<'py>,
    t: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    reference: &Bound<'py, PyAny>,
    cycles: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let r: Reference = from_py(reference, "reference")?;
    let (ts, ys) = (vector(t, "t")?, vector(y, "y")?);
    if ts.len() != ys.len() {
        return Err(PyValueError::new_err("`t` and `y` must have the same length"));
    }
    if !(cycles.is_finite() && cycles > 0.0) {
        return Err(errors::invalid_config("cycles", "must be finite and > 0"));
    }
    if let Some(i) = ts.iter().position(|v| !v.is_finite()) {
        return Err(errors::to_py(crate::GimbalError::non_finite(format!("t[{i}]")), ""));
    }
    if let Some(i) = ys.iter().position(|v| !v.is_finite()) {
        return Err(errors::to_py(crate::GimbalError::non_finite(format!("y[{i}]")), ""));
    }
    let pts = metrics::frequency_response(&ts, &ys, &r, cycles);
    if pts.iter().any(|p| !(p.gain.is_finite() && p.lag_deg.is_finite())) {
        return Err(errors::invalid_config("reference", "degenerate input: the gain is not finite (a reference amplitude too small for the response, or a response too large to fit)"));
    }
    let d = PyDict::new(py);
    d.set_item(
        "freq_hz",
        pts.iter().map(|p| p.freq_hz).collect::<Vec<_>>().into_pyarray(py),
    )?;
    d.set_item("gain", pts.iter().map(|p| p.gain).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item(
        "lag_deg",
        pts.iter().map(|p| p.lag_deg).collect::<Vec<_>>().into_pyarray(py),
    )?;
    d.set_item("bandwidth_hz", metrics::bandwidth(&pts))?;
    Ok(d)
}

/// Percent decrease of `value` with respect to `base` (positive = better), as in Tables II–III.
#[pyfunction]
pub(crate) fn percent_decrease(base: f64, value: f64) -> PyResult<f64> {
    if !(base.is_finite() && value.is_finite()) {
        return Err(errors::to_py(
            crate::GimbalError::non_finite(if base.is_finite() { "value" } else { "base" }),
            "",
        ));
    }
    if base == 0.0 {
        return Err(errors::invalid_config(
            "base",
            "must be nonzero (the percent decrease is relative to it)",
        ));
    }
    let p = metrics::percent_decrease(base, value);
    if !p.is_finite() {
        return Err(errors::invalid_config(
            "base",
            &format!("too small for value {value}: the percent decrease overflows"),
        ));
    }
    Ok(p)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(tracking, m)?)?;
    m.add_function(wrap_pyfunction!(frequency_response, m)?)?;
    m.add_function(wrap_pyfunction!(percent_decrease, m)?)?;
    Ok(())
}
