//! Controllers, closed-loop runs, tuning, references and metrics for Python.

use numpy::IntoPyArray;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple, PyType};

use super::arrays::{output, rows};
use super::convert::{to_json_value, value_to_py, Context};
use super::progress::Interrupts;
use super::randomize::resolve_spec;
use super::{errors, pickled};
use crate::control::closed_loop::run_with as run_loop;
use crate::control::regime::{preset_value, Regime};
use crate::control::{ControlInput, Controller, ControllerConfig, ControllerState};
use crate::plant::sensors::Measurement;
use crate::plant::{Plant, PlantConfig};
use crate::reference::{AxisReferences, RefSample};
use crate::seed::{key, Stream};

pub(crate) fn from_py<T: serde::de::DeserializeOwned>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
    let s = if obj.is_instance_of::<PyString>() {
        obj.extract::<String>()?
    } else {
        to_json_value(obj, "")?.to_string()
    };
    crate::config::from_json_named(&s).map_err(|e| match e {
        crate::GimbalError::InvalidConfig { field, reason } if field == "json" => errors::invalid_config(what, &reason),
        crate::GimbalError::InvalidConfig { field, reason } => {
            errors::invalid_config(&format!("{what}.{field}"), &reason)
        }
        e => errors::to_py(e, what),
    })
}

/// A built-in controller (use `gimbal_gym.controllers.PID`, `ADRC` or `InverseModel`). It
/// pickles (and copies) mid-run: the copy goes on bitwise as the original. The pickle holds its
/// configuration and its state (integrators, filters, observer estimates), whose size does not
/// grow with the steps it has taken.
#[pyclass(name = "Controller", module = "gimbal_gym._core", subclass)]
pub struct PyController {
    cfg: ControllerConfig,
    inner: Box<dyn Controller>,
}

/// A controller of class `cls` (`Controller` or a Python subclass) with configuration
/// `config` (JSON), fresh; pickle's constructor, before `__setstate__`.
#[pyfunction]
pub(crate) fn _restore_controller<'py>(
    py: Python<'py>,
    cls: &Bound<'py, PyType>,
    config: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let v: serde_json::Value =
        serde_json::from_str(config).map_err(|e| errors::invalid_config("config", &e.to_string()))?;
    let kind = v["kind"].as_str().unwrap_or_default().to_string();
    py.get_type::<PyController>()
        .getattr("__new__")?
        .call1((cls, kind, config))
}

/// The largest magnitude a measured angle (rad), rate (rad/s) or acceleration (rad/s^2) may have:
/// far above any plant that has not diverged (it diverges at rates of 1e4 rad/s), far below
/// where an observer's state would overflow.
const MAX_MEASURED: f64 = 1e9;

fn measurement(obj: &Bound<'_, PyAny>) -> PyResult<Measurement> {
    let d = obj.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err("`measured` must be a dict with angles, rates and acc (as in Plant signals['measured'])")
    })?;
    let get = |k: &str| -> PyResult<[f64; 2]> {
        let v = d
            .get_item(k)?
            .ok_or_else(|| errors::invalid_config(&format!("measured.{k}"), "missing"))?;
        let r = super::arrays::single(&v, &format!("measured.{k}"), 2)?;
        // (a sensor's reading, far beyond what a plant that has not diverged gives: refused
        // before a controller's observer integrates it into a state it cannot recover from)
        if let Some(i) = (0..2).find(|&i| r[i].abs() > MAX_MEASURED) {
            return Err(errors::invalid_config(
                &format!("measured.{k}[{i}]"),
                &format!("{:e} is out of range (|value| <= {MAX_MEASURED:e})", r[i]),
            ));
        }
        Ok([r[0], r[1]])
    };
    Ok(Measurement {
        angles: get("angles")?,
        rates: get("rates")?,
        acc: get("acc")?,
        ..Measurement::default()
    })
}

#[pymethods]
impl PyController {
    /// `kind`: "pid", "adrc", "inverse" or "pid_mlp"; `config`: a dict or JSON string of that
    /// controller's configuration, merged over the preset of `regime` ("tuned", the default, or
    /// "paper"; missing keys take the preset's values). "pid_mlp" needs `{"mlp": <weights>}`.
    #[new]
    #[pyo3(signature = (kind, config=None, regime="tuned"))]
    fn new(kind: &str, config: Option<&Bound<'_, PyAny>>, regime: &str) -> PyResult<Self> {
        let regime = Regime::parse(regime)?;
        let user = match config.filter(|c| !c.is_none()) {
            None => None,
            Some(c) => {
                let v = if c.is_instance_of::<PyString>() {
                    serde_json::from_str::<serde_json::Value>(&c.extract::<String>()?)
                        .map_err(|e| errors::invalid_config("config", &e.to_string()))?
                } else {
                    to_json_value(c, "")?
                };
                if !v.is_object() {
                    return Err(errors::invalid_config("config", "must be an object"));
                }
                Some(v)
            }
        };
        if kind == "pid_mlp" && user.as_ref().is_none_or(|u| u.get("mlp").is_none()) {
            return Err(errors::invalid_config(
                "config",
                "pid_mlp needs {\"mlp\": <weights>} (and optionally \"pid\")",
            ));
        }
        let mut v = preset_value(kind, regime)?;
        if let Some(u) = &user {
            crate::config::deep_merge(&mut v, u);
        }
        v["kind"] = serde_json::Value::String(kind.into());
        let py = config.map(|c| c.py());
        let cfg: ControllerConfig = match py {
            Some(py) => from_py(&value_to_py(py, &v)?, "config")?,
            None => serde_json::from_value(v).map_err(|e| errors::invalid_config("config", &e.to_string()))?,
        };
        let inner = cfg.build().context("config")?;
        Ok(Self { cfg, inner })
    }

    /// Pickling: `(_restore_controller, (class, config JSON), state)`, the state being the JSON
    /// text `{"version": 2, "state": <the controller's state>}`, which `__setstate__` restores.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.borrow();
        let mut head = serde_json::Map::new();
        head.insert("state".into(), pickled::state_value(&me.inner.state(), "controller")?);
        let restore = py.import("gimbal_gym._core")?.getattr("_restore_controller")?;
        let args = PyTuple::new(
            py,
            [
                slf.get_type().into_any(),
                crate::config::to_string(&me.cfg).into_pyobject(py)?.into_any(),
            ],
        )?;
        let state = pickled::dump(head).into_pyobject(py)?.into_any();
        PyTuple::new(py, [restore, args.into_any(), state])
    }

    /// Restore a pickled controller's state (from `__reduce__`); a malformed state, one of
    /// another kind of controller or of another pickle version is refused, naming what is wrong,
    /// and leaves the controller as it was.
    fn __setstate__(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let head = pickled::load(state, "Controller")?;
        let s: ControllerState = pickled::field(&head, "state", "Controller")?;
        self.inner.set_state(&s).context("not this controller's state")
    }

    /// The configuration as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        value_to_py(py, &crate::config::to_value(&self.cfg))
    }

    /// Forget the internal state.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// One control period: `reference` of shape (2, 3) (`[pos, vel, acc]` per axis, rad, rad/s,
    /// rad/s^2) and `measured` a dict with `angles`, `rates`, `acc` (as in `Plant` signals).
    /// Returns the torques `[T_a, T_e]` (N m). A measured value above 1e9 in magnitude is refused,
    /// naming it; a refused step (also a torque that is not finite, from a reference far out of
    /// range) leaves the controller as it was.
    #[pyo3(signature = (reference, measured, t=0.0))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        reference: &Bound<'py, PyAny>,
        measured: &Bound<'py, PyAny>,
        t: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let r = rows(reference, "reference", 3)?;
        if r.batch != Some(2) {
            return Err(PyValueError::new_err(
                "`reference` must have shape (2, 3): [pos, vel, acc] for azimuth and elevation",
            ));
        }
        let refs = [0, 1].map(|k| RefSample {
            pos: r.row(k)[0],
            vel: r.row(k)[1],
            acc: r.row(k)[2],
        });
        let m = measurement(measured)?;
        if !t.is_finite() {
            return Err(errors::to_py(crate::GimbalError::non_finite("t"), ""));
        }
        // a refused step leaves the controller as it was (its state is written before its output
        // is checked: a torque that is not finite would otherwise stay in its integrators)
        let before = self.inner.state();
        let stepped = self.inner.step(&ControlInput {
            t,
            reference: refs,
            measured: &m,
        });
        let u = match stepped {
            Ok(u) => u,
            Err(e) => {
                self.inner.set_state(&before).context("controller")?;
                return Err(errors::to_py(e, "controller"));
            }
        };
        Ok(vec![u.x, u.y].into_pyarray(py).into_any())
    }

    fn __repr__(&self) -> String {
        format!("Controller({})", serde_json::to_string(&self.cfg).unwrap_or_default())
    }
}

fn references(obj: &Bound<'_, PyAny>) -> PyResult<AxisReferences> {
    let r: AxisReferences = from_py(obj, "reference")?;
    r.validate()?;
    Ok(r)
}

/// Run `controller` (a `Controller`) on `reference` (a dict `{"azimuth": {...}, "elevation":
/// {...}}` of reference specs) for `duration` s against the plant sampled from `spec` for
/// `(seed, env_index, episode)` (or the explicit plant dict `plant`). Returns arrays: `t` (n,),
/// `reference` (n, 2, 3), `state` (n, 4), `measured` (n, 2), `command`, `torque`, `delta_u`
/// (n, 2) and `saturated` (n, 2) booleans. The controller is reset first and left as the run
/// ended it; a run that fails (a non-finite output, an interrupt) leaves it as it was.
#[pyfunction]
#[pyo3(signature = (controller, reference, duration, spec=None, seed=0, env_index=0, episode=0, plant=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn run<'py>(
    py: Python<'py>,
    controller: &mut PyController,
    reference: &Bound<'py, PyAny>,
    duration: f64,
    spec: Option<&Bound<'py, PyAny>>,
    #[pyo3(from_py_with = super::arrays::seed_arg)] seed: u64,
    #[pyo3(from_py_with = super::arrays::env_index_arg)] env_index: u64,
    #[pyo3(from_py_with = super::arrays::episode_arg)] episode: u64,
    plant: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    if !(duration.is_finite() && duration > 0.0 && duration <= 1e5) {
        return Err(errors::invalid_config(
            "duration",
            "must be finite, > 0 and at most 1e5 s",
        ));
    }
    let refs = references(reference)?;
    if plant.is_some() && spec.is_some_and(|s| !s.is_none()) {
        // (as `Plant(spec=..., plant=...)` refuses the pair)
        return Err(errors::invalid_config(
            "spec",
            "a complete plant dict excludes `spec` (it would be ignored): give one of them",
        ));
    }
    let cfg = match plant {
        Some(d) => PlantConfig::from_value(&to_json_value(d.as_any(), "")?).context("plant")?,
        None => resolve_spec(spec)?.sample(seed, env_index, episode).context("sample")?,
    };
    let mut p = Plant::new(cfg, key(seed, env_index, episode, Stream::Noise))?;
    let before = controller.inner.state();
    let inner = &mut controller.inner;
    let mut interrupts = Interrupts::new();
    let tr = py
        .detach(|| run_loop(&mut p, inner.as_mut(), &refs, duration, || interrupts.check()))
        .map_err(|e| errors::to_py(e, "closed loop"));
    let tr = match interrupts.finish(tr) {
        Ok(tr) => tr,
        Err(e) => {
            controller.inner.set_state(&before).context("controller")?;
            return Err(e);
        }
    };
    let n = tr.t.len();
    let d = PyDict::new(py);
    d.set_item("t", tr.t.clone().into_pyarray(py))?;
    let rflat: Vec<f64> = tr
        .reference
        .iter()
        .flat_map(|r| [r[0].pos, r[0].vel, r[0].acc, r[1].pos, r[1].vel, r[1].acc])
        .collect();
    d.set_item(
        "reference",
        output(py, rflat, 6, Some(n))?.call_method1("reshape", ((n, 2usize, 3usize),))?,
    )?;
    d.set_item(
        "state",
        output(py, tr.state.iter().flat_map(|s| s.to_array()).collect(), 4, Some(n))?,
    )?;
    d.set_item(
        "measured",
        output(py, tr.measured.iter().flat_map(|m| *m).collect(), 2, Some(n))?,
    )?;
    d.set_item(
        "command",
        output(py, tr.command.iter().flat_map(|u| [u.x, u.y]).collect(), 2, Some(n))?,
    )?;
    d.set_item(
        "torque",
        output(py, tr.torque.iter().flat_map(|u| [u.x, u.y]).collect(), 2, Some(n))?,
    )?;
    d.set_item(
        "delta_u",
        output(py, tr.delta_u.iter().flat_map(|u| [u.x, u.y]).collect(), 2, Some(n))?,
    )?;
    let sat: Vec<Vec<bool>> = tr.saturated.iter().map(|s| s.to_vec()).collect();
    d.set_item(
        "saturated",
        py.import("numpy")?
            .call_method1("array", (sat,))?
            .call_method1("reshape", ((n, 2usize),))?,
    )?;
    Ok(d)
}

/// The preset configuration of `controller` ("pid", "adrc", "inverse", or "pid_mlp" for its PID
/// part) under `regime` ("tuned" or "paper"), as a dict.
#[pyfunction]
#[pyo3(signature = (controller, regime="tuned"))]
pub(crate) fn preset<'py>(py: Python<'py>, controller: &str, regime: &str) -> PyResult<Bound<'py, PyAny>> {
    let regime = Regime::parse(regime)?;
    value_to_py(py, &preset_value(controller, regime)?)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyController>()?;
    // the built-in controllers' kinds (`Controller(kind)`, `preset(kind)`)
    m.add(
        "CONTROLLERS",
        PyTuple::new(m.py(), crate::control::regime::CONTROLLERS)?,
    )?;
    m.add_function(wrap_pyfunction!(preset, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(_restore_controller, m)?)?;
    Ok(())
}
