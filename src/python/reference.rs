//! The references for Python: evaluating one (`evaluate`), building one of a kind with the
//! core's defaults (`reference`), the paper's named ones (`paper_reference`), the jumps of one
//! (`reference_edges`) and the paper's Tables II–III (`PAPER_TABLES`); `gimbal_gym.reference`
//! wraps them.

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};

use super::arrays::vector;
use super::control::from_py;
use super::convert::{json_to_py, to_json_value, Context};
use super::errors;
use crate::reference::paper::{paper_reference as paper, PAPER_TABLES};
use crate::reference::Reference;

/// Position, velocity and acceleration of the reference spec `reference` (a dict such as
/// `{"kind": "sine", "amplitude": 0.087, "freq_hz": 1.0}`) at the times `t`: three arrays.
#[pyfunction]
pub(crate) fn evaluate<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    t: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let r: Reference = from_py(reference, "reference")?;
    r.validate("reference")?;
    let ts = vector(t, "t")?;
    let (mut p, mut v, mut a) = (
        Vec::with_capacity(ts.len()),
        Vec::with_capacity(ts.len()),
        Vec::with_capacity(ts.len()),
    );
    for (i, ti) in ts.iter().enumerate() {
        let s = r.eval(*ti);
        if !(s.pos.is_finite() && s.vel.is_finite() && s.acc.is_finite()) {
            return Err(errors::to_py(
                crate::GimbalError::non_finite(format!("reference at t[{i}] = {ti} s (out of range)")),
                "",
            ));
        }
        p.push(s.pos);
        v.push(s.vel);
        a.push(s.acc);
    }
    Ok((
        p.into_pyarray(py).into_any(),
        v.into_pyarray(py).into_any(),
        a.into_pyarray(py).into_any(),
    ))
}

/// The reference of kind `kind` with the fields `fields` (a dict), the omitted optional fields
/// taking the core's defaults, as the dict the core reads (every field, in the core's order).
/// The fields are type-checked, not range-checked: `evaluate` and the runs validate.
#[pyfunction]
pub(crate) fn reference<'py>(py: Python<'py>, kind: &str, fields: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
    let mut v = to_json_value(fields.as_any(), "reference")?;
    if let serde_json::Value::Object(m) = &mut v {
        if m.contains_key("kind") {
            return Err(errors::invalid_config(
                "reference.kind",
                "is given by `kind`, not as a field",
            ));
        }
        m.insert("kind".into(), kind.into());
    }
    let r: Reference = from_py(PyString::new(py, &v.to_string()).as_any(), "reference")?;
    json_to_py(py, &crate::config::to_string(&r))
}

/// The paper's two-axis reference `name` (`set` with the set's number `arg`, `tuning_pulse`,
/// `chirp`, `fig17b`, `training_sweep` with its duration `arg` in s), as a dict
/// `{"azimuth": ..., "elevation": ...}`.
#[pyfunction]
#[pyo3(signature = (name, arg=None))]
pub(crate) fn paper_reference<'py>(py: Python<'py>, name: &str, arg: Option<f64>) -> PyResult<Bound<'py, PyAny>> {
    let r = paper(name, arg).context("")?;
    json_to_py(py, &crate::config::to_string(&r))
}

/// The jumps of the reference `reference` (one axis) that start in `[0, duration]` s, as
/// `(start, end, jump)` tuples (s, s, rad); see `Reference::edges`.
#[pyfunction]
pub(crate) fn reference_edges(reference: &Bound<'_, PyAny>, duration: f64) -> PyResult<Vec<(f64, f64, f64)>> {
    let r: Reference = from_py(reference, "reference")?;
    r.validate("reference")?;
    let edges = r.edges(duration).context("")?;
    Ok(edges.iter().map(|e| (e.start, e.end, e.jump)).collect())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(reference, m)?)?;
    m.add_function(wrap_pyfunction!(paper_reference, m)?)?;
    m.add_function(wrap_pyfunction!(reference_edges, m)?)?;
    m.add(
        "PAPER_REFERENCES",
        PyTuple::new(py, crate::reference::paper::PAPER_REFERENCES)?,
    )?;
    // the paper's Tables II-III: `(table, set, controller, mean_pct, peak_pct)`
    let rows = PAPER_TABLES
        .iter()
        .map(|d| (d.table, d.set, d.controller, d.mean_pct, d.peak_pct));
    m.add("PAPER_TABLES", PyTuple::new(py, rows)?)?;
    Ok(())
}
