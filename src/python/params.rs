//! `gimbal_gym.Params`: the paper's parameter set (Tables B.I–B.III) as a Python object with dict
//! and JSON forms.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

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

/// Convert a Python value (dict, list, tuple, ndarray, number) into JSON, naming the path of a
/// value that cannot be represented.
pub(crate) fn to_json_value(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    to_json_value_at(obj, path, 0)
}

/// The deepest nesting of dicts and lists a configuration may have (real ones are about 5 deep).
/// The bound also stops a self-referential list or dict, which would otherwise recurse until
/// the stack overflows.
pub(crate) const MAX_DEPTH: usize = 64;

fn to_json_value_at(obj: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<Value> {
    if depth > MAX_DEPTH {
        return Err(errors::invalid_config(
            path_or(path, "value"),
            &format!("nested deeper than {MAX_DEPTH} levels (or self-referential)"),
        ));
    }
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut m = Map::new();
        for (k, v) in d.iter() {
            let key: String = k
                .extract()
                .map_err(|_| errors::invalid_config(path_or(path, "key"), "dict keys must be strings"))?;
            let sub = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            m.insert(key, to_json_value_at(&v, &sub, depth + 1)?);
        }
        return Ok(Value::Object(m));
    }
    if obj.is_instance_of::<PyBool>() {
        // numeric fields reject it when the config is parsed, naming the field
        return Ok(Value::Bool(obj.extract()?));
    }
    let is_float = obj.is_instance_of::<PyFloat>();
    if !is_float && (obj.is_instance_of::<PyInt>() || (obj.hasattr("__index__")? && !obj.hasattr("__len__")?)) {
        // integers stay integers (counts such as accel_window are unsigned integers)
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::Number(i.into()));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::Number(u.into()));
        }
        return Err(errors::invalid_config(path_or(path, "value"), "integer too large"));
    }
    if is_float || obj.hasattr("__float__")? && !obj.is_instance_of::<PyString>() && !obj.hasattr("__len__")? {
        let x: f64 = obj
            .extract()
            .or_else(|_| obj.call_method0("__float__")?.extract())
            .map_err(|e| {
                errors::invalid_config(path_or(path, "value"), &format!("not representable as a float: {e}"))
            })?;
        return Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| errors::non_finite(path_or(path, "value")));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::String(obj.extract()?));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() || obj.hasattr("tolist")? {
        let seq = if obj.hasattr("tolist")? {
            obj.call_method0("tolist")?
        } else {
            obj.clone()
        };
        if !(seq.is_instance_of::<PyList>() || seq.is_instance_of::<PyTuple>()) {
            return to_json_value_at(&seq, path, depth + 1);
        }
        let mut out = Vec::new();
        for (i, item) in seq.try_iter()?.enumerate() {
            out.push(to_json_value_at(&item?, &format!("{path}[{i}]"), depth + 1)?);
        }
        return Ok(Value::Array(out));
    }
    Err(PyTypeError::new_err(format!(
        "`{}`: cannot use a value of type {}",
        path_or(path, "value"),
        obj.get_type().name()?
    )))
}

fn path_or<'a>(path: &'a str, default: &'a str) -> &'a str {
    if path.is_empty() {
        default
    } else {
        path
    }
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

fn json_to_py<'py>(py: Python<'py>, s: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (s,))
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
        Params::from_json(s)
            .map(|inner| Self { inner })
            .map_err(|e| errors::to_py(e, ""))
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
