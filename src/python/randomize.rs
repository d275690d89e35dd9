//! `gimbal_gym.RandomizationSpec`, `randomize.sample` and `disturbance.paper_torques`.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use super::arrays::{output, rows};
use super::convert::{to_json_value, value_to_py, Context};
use super::errors;
use crate::math::State;
use crate::plant::disturbance::paper_torques as paper_eqns;
use crate::randomize::{RandomizationSpec, PRESETS};

/// A domain-randomization spec (ARCHITECTURE.md §5): distributions over the gimbal's parameters,
/// disturbances, base motion and sensors, sampled per `(seed, env_index, episode)`.
#[pyclass(name = "RandomizationSpec", module = "gimbal_gym._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PySpec {
    pub(crate) inner: RandomizationSpec,
}

/// `randomization=` / `spec=` arguments: a `RandomizationSpec`, a preset name, a JSON string, a
/// dict, or `None` (the `none` preset).
pub(crate) fn resolve_spec(obj: Option<&Bound<'_, PyAny>>) -> PyResult<RandomizationSpec> {
    let Some(o) = obj.filter(|o| !o.is_none()) else {
        return RandomizationSpec::preset("none").map_err(PyErr::from);
    };
    if let Ok(s) = o.cast::<PySpec>() {
        return Ok(s.get().inner.clone());
    }
    if o.is_instance_of::<PyString>() {
        let s: String = o.extract()?;
        let t = s.trim_start();
        return if t.starts_with('{') {
            RandomizationSpec::from_json(&s)
        } else {
            RandomizationSpec::preset(&s)
        }
        .map_err(PyErr::from);
    }
    if o.cast::<PyDict>().is_ok() {
        let v = to_json_value(o, "")?;
        return RandomizationSpec::from_json(&v.to_string()).map_err(PyErr::from);
    }
    Err(PyTypeError::new_err(format!(
        "a randomization spec must be a RandomizationSpec, a preset name ({}), a JSON string or a dict, got {}",
        PRESETS.join(", "),
        o.get_type().name()?
    )))
}

#[pymethods]
impl PySpec {
    /// The `none` preset.
    #[new]
    fn new() -> PyResult<Self> {
        Self::preset("none")
    }

    /// A preset: "none" (the nominal plant, no disturbances), "paper" (the nominal plant with
    /// Eqns 18–19) or "wide" (a range for randomization studies).
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        RandomizationSpec::preset(name)
            .map(|inner| Self { inner })
            .map_err(PyErr::from)
    }

    /// From JSON; unknown keys, malformed JSON and invalid distributions raise
    /// `InvalidConfigError` naming the field.
    #[staticmethod]
    fn from_json(s: &str) -> PyResult<Self> {
        RandomizationSpec::from_json(s)
            .map(|inner| Self { inner })
            .map_err(PyErr::from)
    }

    /// From a dict (same rules as `from_json`).
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>) -> PyResult<Self> {
        if d.cast::<PyDict>().is_err() {
            return Err(PyTypeError::new_err("RandomizationSpec.from_dict expects a dict"));
        }
        Self::from_json(&to_json_value(d, "")?.to_string())
    }

    /// The JSON form.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// The dict form.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        value_to_py(py, &crate::config::to_value(&self.inner))
    }

    /// The sampled plant of `(seed, env_index, episode)` as a JSON-able dict.
    #[pyo3(signature = (seed, env_index=0, episode=0))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        #[pyo3(from_py_with = super::arrays::seed_arg)] seed: u64,
        #[pyo3(from_py_with = super::arrays::env_index_arg)] env_index: u64,
        #[pyo3(from_py_with = super::arrays::episode_arg)] episode: u64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cfg = self.inner.sample(seed, env_index, episode).context("sample")?;
        value_to_py(py, &cfg.to_value())
    }

    fn __repr__(&self) -> String {
        format!("RandomizationSpec({})", self.inner.to_json())
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        Ok((py.get_type::<PySpec>().getattr("from_json")?, (self.inner.to_json(),)))
    }
}

/// The sampled plant of `(seed, env_index, episode)` under `spec` (a `RandomizationSpec`, preset
/// name, JSON string or dict): a JSON-able dict of the `Params` keys plus `disturbance`,
/// `base_motion`, `sensors`, `actuator` and `options`.
#[pyfunction]
#[pyo3(signature = (spec, seed, env_index=0, episode=0))]
pub(crate) fn sample<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = super::arrays::seed_arg)] seed: u64,
    #[pyo3(from_py_with = super::arrays::env_index_arg)] env_index: u64,
    #[pyo3(from_py_with = super::arrays::episode_arg)] episode: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let s = resolve_spec(Some(spec))?;
    let cfg = s.sample(seed, env_index, episode).context("sample")?;
    value_to_py(py, &cfg.to_value())
}

/// Eqns 18–19: `[T_da, T_dm]` (N m, added to the drives) at `state = [psi_a, psi_a_dot,
/// theta_m, theta_m_dot]` (rad, rad/s); `(4,)` gives `(2,)`, `(N, 4)` gives `(N, 2)`.
#[pyfunction]
pub(crate) fn paper_torques<'py>(py: Python<'py>, state: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let x = rows(state, "state", 4)?;
    let n = x.batch.unwrap_or(1);
    let mut out = Vec::with_capacity(2 * n);
    for k in 0..n {
        let r = x.row(k);
        let d = paper_eqns(&State {
            psi: r[0],
            psi_dot: r[1],
            theta: r[2],
            theta_dot: r[3],
        });
        if !d.iter().all(|v| v.is_finite()) {
            return Err(errors::non_finite(&format!("paper_torques result (row {k}, overflow)")));
        }
        out.extend_from_slice(d.as_slice());
    }
    output(py, out, 2, x.batch)
}
