//! Controllers, closed-loop runs, tuning, references and metrics for Python.

use numpy::IntoPyArray;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyString, PyTuple, PyType};

use super::arrays::{output, rows, vector};
use super::convert::{to_json_value, value_to_py, Context};
use super::errors;
use super::progress::{Interrupts, Progress};
use super::randomize::resolve_spec;
use crate::control::closed_loop::run_with as run_loop;
use crate::control::tune::{start_for, tune_regime, TuningProblem, DEFAULT_EVALUATIONS};

const _: () = assert!(DEFAULT_EVALUATIONS == 300, "keep tune()'s default in step");
use crate::control::regime::{preset_value, Regime};
use crate::control::{ControlInput, Controller, ControllerConfig};
use crate::metrics;
use crate::plant::sensors::Measurement;
use crate::plant::{Plant, PlantConfig};
use crate::reference::{AxisReferences, RefSample, Reference};
use crate::seed::{key, Stream};

fn from_py<T: serde::de::DeserializeOwned>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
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
/// pickles (and copies) mid-run: the copy goes on bitwise as the original.
#[pyclass(name = "Controller", module = "gimbal_gym._core", subclass)]
pub struct PyController {
    cfg: ControllerConfig,
    inner: Box<dyn Controller>,
    history: History,
}

/// What made a controller's state since it was built, which a pickle replays (a controller's
/// state is its configuration and the calls it has seen; replaying them is exact).
#[derive(Clone, Debug, Default)]
struct History {
    /// `reset()` was called (at or after the last `run`).
    reset: bool,
    /// The last `run(...)` (it starts with a reset): its reference, duration and plant.
    run: Option<serde_json::Value>,
    /// The `step` calls since: `t, reference (2 x 3), angles (2), rates (2), acc (2)` each.
    steps: Vec<f64>,
    /// Why it cannot be replayed (an interrupted or failed `run`), until the next `reset()`.
    broken: Option<String>,
}

/// Values per recorded `step`.
const STEP_WIDTH: usize = 13;
/// The version of the pickled form.
const PICKLE_VERSION: u64 = 1;

fn step_input(v: &[f64]) -> (f64, [RefSample; 2], Measurement) {
    let refs = [0, 1].map(|k| RefSample {
        pos: v[1 + 3 * k],
        vel: v[2 + 3 * k],
        acc: v[3 + 3 * k],
    });
    let m = Measurement {
        angles: [v[7], v[8]],
        rates: [v[9], v[10]],
        acc: [v[11], v[12]],
        ..Measurement::default()
    };
    (v[0], refs, m)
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

fn measurement(obj: &Bound<'_, PyAny>) -> PyResult<Measurement> {
    let d = obj.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err("`measured` must be a dict with angles, rates and acc (as in Plant signals['measured'])")
    })?;
    let get = |k: &str| -> PyResult<[f64; 2]> {
        let v = d
            .get_item(k)?
            .ok_or_else(|| errors::invalid_config(&format!("measured.{k}"), "missing"))?;
        let r = super::arrays::single(&v, &format!("measured.{k}"), 2)?;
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
        Ok(Self {
            cfg,
            inner,
            history: History::default(),
        })
    }

    /// Pickling: `(_restore_controller, (class, config JSON), state)`, the state being what
    /// made the controller's state (JSON) and its steps (little-endian f64), which
    /// `__setstate__` replays.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.borrow();
        if let Some(why) = &me.history.broken {
            return Err(PyValueError::new_err(format!(
                "this controller cannot be pickled: {why}; reset() it first"
            )));
        }
        let head = serde_json::json!({
            "version": PICKLE_VERSION,
            "reset": me.history.reset,
            "run": me.history.run,
        });
        let bytes: Vec<u8> = me.history.steps.iter().flat_map(|v| v.to_le_bytes()).collect();
        let restore = py.import("gimbal_gym._core")?.getattr("_restore_controller")?;
        let args = PyTuple::new(
            py,
            [
                slf.get_type().into_any(),
                crate::config::to_string(&me.cfg).into_pyobject(py)?.into_any(),
            ],
        )?;
        let state = PyTuple::new(
            py,
            [
                head.to_string().into_pyobject(py)?.into_any(),
                PyBytes::new(py, &bytes).into_any(),
            ],
        )?;
        PyTuple::new(py, [restore, args.into_any(), state.into_any()])
    }

    /// Restore a pickled controller: replay what made its state.
    fn __setstate__(&mut self, py: Python<'_>, state: (String, Bound<'_, PyBytes>)) -> PyResult<()> {
        let bad = |why: &str| errors::invalid_config("state", &format!("not a pickled Controller: {why}"));
        let head: serde_json::Value = serde_json::from_str(&state.0).map_err(|e| bad(&e.to_string()))?;
        if head["version"].as_u64() != Some(PICKLE_VERSION) {
            return Err(bad("unknown version"));
        }
        let raw = state.1.as_bytes();
        if raw.len() % (8 * STEP_WIDTH) != 0 {
            return Err(bad("the step log is not a whole number of steps"));
        }
        let steps: Vec<f64> = raw
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        let mut inner = self.cfg.build().context("config")?;
        let run = match &head["run"] {
            serde_json::Value::Null => None,
            r => Some(r.clone()),
        };
        if let Some(r) = &run {
            let refs: AxisReferences =
                serde_json::from_value(r["reference"].clone()).map_err(|e| bad(&e.to_string()))?;
            let cfg = PlantConfig::from_value(&r["plant"]).context("plant")?;
            let int = |k: &str| r[k].as_u64().ok_or_else(|| bad(k));
            let duration = r["duration"].as_f64().ok_or_else(|| bad("duration"))?;
            let mut p = Plant::new(
                cfg,
                key(int("seed")?, int("env_index")?, int("episode")?, Stream::Noise),
            )?;
            py.detach(|| run_loop(&mut p, inner.as_mut(), &refs, duration, || Ok(())))
                .context("closed loop")?;
        }
        let reset = head["reset"].as_bool().unwrap_or(false);
        if reset {
            inner.reset();
        }
        for v in steps.chunks_exact(STEP_WIDTH) {
            let (t, reference, m) = step_input(v);
            // (a step that failed the first time fails the same way now: replayed as made)
            let _ = inner.step(&ControlInput {
                t,
                reference,
                measured: &m,
            });
        }
        self.inner = inner;
        self.history = History {
            reset,
            run,
            steps,
            broken: None,
        };
        Ok(())
    }

    /// The configuration as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        value_to_py(py, &crate::config::to_value(&self.cfg))
    }

    /// Forget the internal state.
    fn reset(&mut self) {
        self.inner.reset();
        self.history = History {
            reset: true,
            ..History::default()
        };
    }

    /// One control period: `reference` of shape (2, 3) (`[pos, vel, acc]` per axis, rad, rad/s,
    /// rad/s^2) and `measured` a dict with `angles`, `rates`, `acc` (as in `Plant` signals).
    /// Returns the torques `[T_a, T_e]` (N m).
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
        let h = &mut self.history.steps;
        h.push(t);
        h.extend(refs.iter().flat_map(|r| [r.pos, r.vel, r.acc]));
        h.extend(m.angles.iter().chain(&m.rates).chain(&m.acc));
        let u = self
            .inner
            .step(&ControlInput {
                t,
                reference: refs,
                measured: &m,
            })
            .context("controller")?;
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
/// (n, 2) and `saturated` (n, 2) booleans.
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
    let cfg = match plant {
        Some(d) => PlantConfig::from_value(&to_json_value(d.as_any(), "")?).context("plant")?,
        None => resolve_spec(spec)?.sample(seed, env_index, episode).context("sample")?,
    };
    let record = serde_json::json!({
        "reference": crate::config::to_value(&refs),
        "duration": duration,
        "plant": cfg.to_value(),
        "seed": seed,
        "env_index": env_index,
        "episode": episode,
    });
    let mut p = Plant::new(cfg, key(seed, env_index, episode, Stream::Noise))?;
    let inner = &mut controller.inner;
    let mut interrupts = Interrupts::new();
    let tr = py
        .detach(|| run_loop(&mut p, inner.as_mut(), &refs, duration, || interrupts.check()))
        .map_err(|e| errors::to_py(e, "closed loop"));
    let tr = interrupts.finish(tr);
    controller.history = match &tr {
        Ok(_) => History {
            run: Some(record),
            ..History::default()
        },
        Err(_) => History {
            broken: Some("its last run() was interrupted or failed".into()),
            ..History::default()
        },
    };
    let tr = tr?;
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

/// Rerun the tuning of "pid" or "adrc" that produced `regime`'s preset (see the docs of
/// `control::tune` and `control::calibrate`): under "tuned" the pulse tuning, under "paper" the
/// PID's fit to the paper's responses and the setpoint-law ADRC's pulse tuning. Returns
/// `{"config", "cost", "initial_cost", "evaluations"}`. `progress(evaluations, best_cost)` is
/// called as it goes when given.
#[pyfunction]
#[pyo3(signature = (controller="pid", max_evals=300, progress=None, regime="tuned"))]
pub(crate) fn tune<'py>(
    py: Python<'py>,
    controller: &str,
    #[pyo3(from_py_with = super::arrays::max_evals_arg)] max_evals: usize,
    progress: Option<Bound<'py, PyAny>>,
    regime: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let regime = Regime::parse(regime)?;
    start_for(controller)?;
    let problem = TuningProblem::default();
    let mut report = Progress::new(progress, "progress")?;
    let mut last = 0;
    let r = py
        .detach(|| {
            tune_regime(&problem, controller, regime, max_evals, |n, c| {
                let call_back = n >= last + 5;
                if call_back {
                    last = n;
                }
                report.cost(n, c, call_back)
            })
        })
        .context("tune");
    let r = report.finish(r)?;
    value_to_py(py, &crate::config::to_value(&r))
}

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

/// The preset configuration of `controller` ("pid", "adrc", "inverse", or "pid_mlp" for its PID
/// part) under `regime` ("tuned" or "paper"), as a dict.
#[pyfunction]
#[pyo3(signature = (controller, regime="tuned"))]
pub(crate) fn preset<'py>(py: Python<'py>, controller: &str, regime: &str) -> PyResult<Bound<'py, PyAny>> {
    let regime = Regime::parse(regime)?;
    value_to_py(py, &preset_value(controller, regime)?)
}

/// The paper regime's calibration points (`control::calibrate`) measured with `controller` on
/// the `paper` plant: a list of `{"id", "axis", "measure", "unit", "paper", "ours", "source"}`.
#[pyfunction]
pub(crate) fn calibration<'py>(py: Python<'py>, controller: &PyController) -> PyResult<Bound<'py, PyAny>> {
    let problem = TuningProblem::default();
    let cfg = controller.cfg.clone();
    let r = py
        .detach(|| crate::control::calibrate::calibration(&problem, &cfg))
        .context("calibration")?;
    value_to_py(py, &crate::config::to_value(&r))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyController>()?;
    m.add_function(wrap_pyfunction!(preset, m)?)?;
    m.add_function(wrap_pyfunction!(calibration, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(_restore_controller, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(tracking, m)?)?;
    m.add_function(wrap_pyfunction!(frequency_response, m)?)?;
    m.add_function(wrap_pyfunction!(percent_decrease, m)?)?;
    Ok(())
}
