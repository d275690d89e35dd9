//! `gimbal_gym.Params`: the paper's parameter set (Tables B.I–B.III) as a Python object with dict
//! and JSON forms.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::{json_to_py, to_json_value};
use super::errors;
use crate::model::Params;

/// Gimbal parameters in SI units: masses `m_a, m_m` (kg), inertias about the CoGs `J_a, J_m`
/// (3x3, kg m^2), position vectors `r_Ga_a, r_Gm_m, r_m_a, r_a_b` (m), gravity `g` (m/s^2),
/// motors `motor_yaw`, `motor_pitch` (`Kt` N m/A, `Kb` V s/rad, `R` ohm, `L` H, `b` N m s/rad)
/// and `field_of_regard` (rad). Defaults are the paper's Tables B.I–B.III.
#[pyclass(name = "Params", module = "gimbal_gym._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyParams {
    pub(crate) inner: Params,
}

/// `params=` arguments: `None` (the paper's gimbal), a `Params`, or a dict of `Params` keys.
pub(crate) fn resolve(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Params> {
    match obj {
        None => Ok(Params::paper()),
        Some(o) if o.is_none() => Ok(Params::paper()),
        Some(o) => {
            if let Ok(p) = o.cast::<PyParams>() {
                return Ok(p.get().inner.clone());
            }
            if o.cast::<PyDict>().is_ok() {
                return Ok(PyParams::from_dict(o)?.inner);
            }
            Err(PyTypeError::new_err(format!(
                "`params` must be a gimbal_gym.Params, a dict or None, got {}",
                o.get_type().name()?
            )))
        }
    }
}

#[pymethods]
impl PyParams {
    /// The paper's gimbal (Tables B.I–B.III).
    #[new]
    fn new() -> Self {
        Self { inner: Params::paper() }
    }

    /// The paper's gimbal (Tables B.I–B.III).
    #[staticmethod]
    fn default() -> Self {
        Self { inner: Params::paper() }
    }

    /// From a dict of `Params` keys; missing keys take the paper's values, unknown keys and
    /// invalid values raise `InvalidConfigError` naming the field.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        if d.cast::<PyDict>().is_err() {
            return Err(PyTypeError::new_err(format!(
                "Params.from_dict expects a dict, got {}",
                d.get_type().name()?
            )));
        }
        let v = to_json_value(d, "")?;
        let s = serde_json::to_string(&v).map_err(|e| errors::invalid_config("json", &e.to_string()))?;
        Self::from_json(&s)
    }

    /// From a JSON object string of `Params` keys (same rules as `from_dict`).
    #[staticmethod]
    fn from_json(s: &str) -> PyResult<Self> {
        Params::from_json(s).map(|inner| Self { inner }).map_err(PyErr::from)
    }

    /// All keys as a dict of floats and nested lists.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.inner.to_json())
    }

    /// All keys as a JSON object string.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// The controller's ideal model: these parameters with the inertia off-diagonals zeroed.
    fn ideal(&self) -> Self {
        Self {
            inner: self.inner.ideal(),
        }
    }

    /// A copy with some keys replaced, e.g. `p.replace(m_a=0.6)`.
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let d = self.to_dict(py)?.cast_into::<PyDict>()?;
        if let Some(c) = changes {
            d.update(c.as_mapping())?;
        }
        Self::from_dict(d.as_any())
    }

    fn __repr__(&self) -> String {
        format!("Params({})", self.inner.to_json())
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        Ok((py.get_type::<PyParams>().getattr("from_json")?, (self.inner.to_json(),)))
    }
}
