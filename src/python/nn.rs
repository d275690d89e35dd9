//! `gimbal_gym.nn`: the MLP, its training and the compensator data sets.

use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::output;
use super::convert::{value_to_py, Context};
use super::errors;
use super::progress::Progress;
use super::randomize::resolve_spec;
use crate::control::mlp::Mlp;
use crate::control::mlp_features::NnInput;
use crate::control::Regime;
use crate::learn::adam::{train_adam, AdamOptions};
use crate::learn::dataset::{generate_with, DatasetConfig, ResidualKind, Rollout};
use crate::learn::lm::{train_lm, LmOptions};
use crate::learn::Dataset;
use crate::plant::residual::InverseModelKind;

/// A dense network: tanh hidden layers, linear output, input/output normalization.
#[pyclass(name = "MLP", module = "gimbal_gym._core", eq)]
#[derive(Clone, PartialEq)]
pub struct PyMlp {
    pub(crate) inner: Mlp,
}

fn matrix(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f64>, usize, usize)> {
    let np = obj.py().import("numpy")?;
    // real numbers only: a bool, complex, string or object array is refused (a cast to float64
    // would take "1" and True as 1.0 and drop an imaginary part)
    let kind: String = np
        .call_method1("asarray", (obj,))?
        .getattr("dtype")?
        .getattr("kind")?
        .extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "`{name}` must hold real numbers, got an array of dtype kind {kind:?}"
        )));
    }
    let a = np.call_method1("ascontiguousarray", (obj, "float64"))?;
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    let (n, w) = match shape.as_slice() {
        [n, w] => (*n, *w),
        _ => {
            return Err(PyValueError::new_err(format!(
                "`{name}` must be 2-D (N, width), got shape {shape:?}"
            )))
        }
    };
    let flat: Vec<f64> = a.call_method0("ravel")?.call_method0("tolist")?.extract()?;
    if let Some(i) = flat.iter().position(|v| !v.is_finite()) {
        return Err(errors::non_finite(&format!(
            "{name}[{}, {}]",
            i / w.max(1),
            i % w.max(1)
        )));
    }
    Ok((flat, n, w))
}

#[pymethods]
impl PyMlp {
    /// `sizes = (inputs, hidden..., outputs)`, Xavier-uniform weights from `seed`.
    #[new]
    #[pyo3(signature = (sizes=vec![6, 20, 20, 2], seed=0))]
    fn new(
        #[pyo3(from_py_with = super::arrays::sizes_arg)] sizes: Vec<usize>,
        #[pyo3(from_py_with = super::arrays::seed_arg)] seed: u64,
    ) -> PyResult<Self> {
        // weights and biases, f64 (and as much again while they are built): fallible, not an abort
        let params: f64 = sizes.windows(2).map(|w| (w[0] as f64 + 1.0) * w[1] as f64).sum();
        crate::limits::check_memory("sizes", params * 16.0, &format!("an MLP of {params} parameters"))?;
        Mlp::new(&sizes, seed).map(|inner| Self { inner }).map_err(PyErr::from)
    }
    /// From the JSON weights.
    #[staticmethod]
    fn from_json(s: &str) -> PyResult<Self> {
        Mlp::from_json(s).map(|inner| Self { inner }).context("mlp")
    }
    /// The JSON weights (floats round-trip exactly).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }
    /// Layer widths.
    #[getter]
    fn sizes(&self) -> Vec<usize> {
        let mut v = vec![self.inner.inputs()];
        v.extend(self.inner.layers.iter().map(|l| l.outputs));
        v
    }
    /// Trainable parameters.
    #[getter]
    fn n_params(&self) -> usize {
        self.inner.n_params()
    }
    /// Predictions for the rows of `x` (N, inputs) -> (N, outputs).
    fn predict<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (flat, n, w) = matrix(x, "x")?;
        if w != self.inner.inputs() {
            return Err(PyValueError::new_err(format!(
                "`x` must have {} columns, got {w}",
                self.inner.inputs()
            )));
        }
        let no = self.inner.outputs();
        let mut out = vec![0.0; n * no];
        for i in 0..n {
            self.inner
                .predict(&flat[i * w..(i + 1) * w], &mut out[i * no..(i + 1) * no]);
        }
        output(py, out, no, Some(n))
    }
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        Ok((py.get_type::<PyMlp>().getattr("from_json")?, (self.inner.to_json(),)))
    }
    fn __repr__(&self) -> String {
        format!("MLP(sizes={:?}, n_params={})", self.sizes(), self.inner.n_params())
    }
}

/// The options of `method` under `preset` with the user's `options` (JSON object text) merged
/// over them, validated.
fn merged_options<T: serde::Serialize + serde::de::DeserializeOwned>(base: T, user: &str) -> PyResult<T> {
    let mut v = serde_json::to_value(base).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let user: serde_json::Value =
        serde_json::from_str(user).map_err(|e| errors::invalid_config("options", &e.to_string()))?;
    crate::config::deep_merge(&mut v, &user);
    crate::config::from_json_named(&v.to_string()).context("options")
}

/// Train a copy of `mlp` on `(x, y)` with "lm" (Levenberg–Marquardt) or "adam"; returns the
/// trained network and `{"history": [...], "best_val_loss", "stop_reason", "options"}`.
/// `options` (merged over `preset`'s): LM `max_iter, mu, mu_inc, mu_dec, mu_max, patience,
/// val_fraction, goal, min_grad, max_seconds` or Adam `epochs, lr, batch_size, val_fraction,
/// patience, seed, max_seconds`. `preset`: "default" (today's LM limits: 100 iterations, no
/// `min_grad`) or, for LM, "trainlm" (MATLAB trainlm's: 1000 epochs, `min_grad` 1e-7).
/// `progress(iteration, train, val)`. A loss that turns non-finite raises `NonFiniteError`.
#[pyfunction]
#[pyo3(signature = (mlp, x, y, method="lm", options=None, progress=None, preset="default"))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn train<'py>(
    py: Python<'py>,
    mlp: &PyMlp,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    method: &str,
    options: Option<&Bound<'py, PyDict>>,
    progress: Option<Bound<'py, PyAny>>,
    preset: &str,
) -> PyResult<(PyMlp, Bound<'py, PyAny>)> {
    match (method, preset) {
        ("lm", "default" | "trainlm") | ("adam", "default") => {}
        ("lm" | "adam", other) => {
            let expected = if method == "lm" {
                "\"default\" or \"trainlm\""
            } else {
                "\"default\""
            };
            return Err(errors::invalid_config(
                "preset",
                &format!("unknown {method} preset {other:?}; expected {expected}"),
            ));
        }
        _ => {}
    }
    let (xs, n, wi) = matrix(x, "x")?;
    let (ys, ny, wo) = matrix(y, "y")?;
    if n != ny {
        return Err(PyValueError::new_err(format!("`x` has {n} rows but `y` has {ny}")));
    }
    let data = Dataset {
        x: xs,
        y: ys,
        n_in: wi,
        n_out: wo,
    };
    let opts_json = match options {
        Some(o) => super::convert::to_json_value(o.as_any(), "")?.to_string(),
        None => "{}".into(),
    };
    let mut m = mlp.inner.clone();
    let mut report = Progress::new(progress, "progress")?;
    let mut cb = |it: usize, tl: f64, vl: f64| report.losses(it, tl, vl);
    let (rep, used) = match method {
        "lm" => {
            let o: LmOptions = merged_options(
                if preset == "trainlm" {
                    LmOptions::trainlm()
                } else {
                    LmOptions::default()
                },
                &opts_json,
            )?;
            o.validate().context("options")?;
            (
                py.detach(|| train_lm(&mut m, &data, &o, &mut cb)),
                serde_json::to_value(o),
            )
        }
        "adam" => {
            let o: AdamOptions = merged_options(AdamOptions::default(), &opts_json)?;
            o.validate().context("options")?;
            (
                py.detach(|| train_adam(&mut m, &data, &o, &mut cb)),
                serde_json::to_value(o),
            )
        }
        other => {
            return Err(errors::invalid_config(
                "method",
                &format!("unknown method {other:?}; expected \"lm\" or \"adam\""),
            ))
        }
    };
    let rep = report.finish(rep.context("train"))?;
    let mut out = serde_json::to_value(&rep).map_err(|e| PyValueError::new_err(e.to_string()))?;
    out["options"] = used.map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((PyMlp { inner: m }, value_to_py(py, &out)?))
}

/// The compensator's training data (Fig. 13): `(x, y)` with `x` = `[r_az, r_el, r_dot_az,
/// r_dot_el, u_d_az, u_d_el]` (rad, rad/s, N m; `u_d` by `nn_input`: "desired_inverse", the
/// ideal inverse torque of the desired motion, or "pid_torque", the PID's torque) and `y` =
/// `delta_u` (N m), from zero-action rollouts of Compensation-v0 with `regime`'s PID (and
/// `controller`, a partial PID configuration, merged over it) over the paper's training sweep
/// (`duration` s per episode) on `episodes` plants sampled from `randomization`, plus
/// constant-amplitude sweeps at `coverage_deg`; or over `references` (a list of two-axis
/// references, `duration` s each) instead (see `learn::dataset::DatasetConfig`). `rollout`:
/// "closed_loop" (the PID drives the plant) or "open_loop" (Fig. 13 as drawn: the ideal inverse
/// torque of the reference drives it, no controller).
#[pyfunction]
#[pyo3(signature = (randomization=None, episodes=1, seed=0, duration=20.0, residual="true", inverse_model="ideal", decimate=1, reference=None, coverage_deg=vec![2.0, 5.0, 8.0], regime="tuned", controller=None, references=None, nn_input="desired_inverse", rollout="closed_loop"))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn dataset<'py>(
    py: Python<'py>,
    randomization: Option<&Bound<'py, PyAny>>,
    #[pyo3(from_py_with = super::arrays::episodes_arg)] episodes: usize,
    #[pyo3(from_py_with = super::arrays::seed_arg)] seed: u64,
    duration: f64,
    residual: &str,
    inverse_model: &str,
    #[pyo3(from_py_with = super::arrays::decimate_arg)] decimate: usize,
    reference: Option<&Bound<'py, PyAny>>,
    #[pyo3(from_py_with = super::arrays::coverage_deg_arg)] coverage_deg: Vec<f64>,
    regime: &str,
    controller: Option<&Bound<'py, PyAny>>,
    references: Option<&Bound<'py, PyAny>>,
    nn_input: &str,
    rollout: &str,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let regime = Regime::parse(regime)?;
    let rollout = match rollout {
        "closed_loop" => Rollout::ClosedLoop,
        "open_loop" => Rollout::OpenLoop,
        other => {
            return Err(errors::invalid_config(
                "rollout",
                &format!("unknown rollout {other:?}; expected \"closed_loop\" or \"open_loop\""),
            ))
        }
    };
    let nn_input = NnInput::parse(nn_input)?;
    let controller = match controller {
        Some(c) if !c.is_none() => Some(super::convert::to_json_value(c, "controller")?),
        _ => None,
    };
    let references: Vec<crate::reference::AxisReferences> = match references {
        Some(r) if !r.is_none() => {
            let v = super::convert::to_json_value(r, "references")?;
            let items = v.as_array().ok_or_else(|| {
                errors::invalid_config(
                    "references",
                    "must be a list of two-axis references {\"azimuth\": ..., \"elevation\": ...}",
                )
            })?;
            if items.is_empty() {
                return Err(errors::invalid_config(
                    "references",
                    "must not be empty (None: the training sweep and coverage sweeps)",
                ));
            }
            let mut out = Vec::with_capacity(items.len());
            for (i, item) in items.iter().enumerate() {
                out.push(
                    crate::config::from_json_named(&item.to_string())
                        .map_err(|e| errors::to_py(e, &format!("references[{i}]")))?,
                );
            }
            out
        }
        _ => Vec::new(),
    };
    let spec = match randomization {
        None => resolve_spec(Some(&pyo3::types::PyString::new(py, "paper").into_any()))?,
        Some(r) => resolve_spec(Some(r))?,
    };
    let residual = match residual {
        "true" => ResidualKind::True,
        "measured" => ResidualKind::Measured,
        other => {
            return Err(errors::invalid_config(
                "residual",
                &format!("unknown residual {other:?}; expected \"true\" or \"measured\""),
            ))
        }
    };
    let inverse_model = match inverse_model {
        "ideal" | "proposed" => InverseModelKind::Ideal,
        "simple" => InverseModelKind::Simple,
        "detailed" => InverseModelKind::Detailed,
        other => {
            return Err(errors::invalid_config(
                "inverse_model",
                &format!("unknown inverse model {other:?}; expected \"proposed\", \"simple\" or \"detailed\""),
            ))
        }
    };
    let reference = match reference {
        Some(r) if !r.is_none() => Some(
            crate::config::from_json_named(&super::convert::to_json_value(r, "")?.to_string()).context("reference")?,
        ),
        _ => None,
    };
    let cfg = DatasetConfig {
        randomization: spec,
        episodes,
        seed,
        duration,
        reference,
        references,
        coverage_deg,
        residual,
        inverse_model,
        decimate,
        regime,
        controller,
        nn_input,
        rollout,
    };
    let mut interrupts = super::progress::Interrupts::new();
    let d = py
        .detach(|| generate_with(&cfg, || interrupts.check()))
        .context("dataset");
    let d = interrupts.finish(d)?;
    let n = d.len();
    let x = Array2::from_shape_vec((n, d.n_in), d.x).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let y = Array2::from_shape_vec((n, d.n_out), d.y).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((x.into_pyarray(py).into_any(), y.into_pyarray(py).into_any()))
}
