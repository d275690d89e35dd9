//! The native batch for Python: owns its output numpy arrays and writes into them (zero copy)
//! with the GIL released.
//!
//! Threads: the batch sits behind a mutex. A call from a second Python thread while one steps
//! (e.g. `plant_config(i)` during `step`) waits for it, with the GIL released, instead of failing
//! with "Already borrowed"; calls into one batch are therefore serialized.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::arrays::rows;
use super::convert::value_to_py;
use super::errors;
use std::sync::{Mutex, MutexGuard};

use crate::batch::{AutoReset, Batch, OutputsMut};
use crate::task::{TaskConfig, N_TERMS};

/// N environments stepped in Rust (used by the gymnasium classes; see `gimbal_gym.envs`).
#[pyclass(name = "Batch", module = "gimbal_gym._core", frozen)]
pub struct PyBatch {
    batch: Mutex<Batch>,
    num_envs: usize,
    obs_dim: usize,
    cfg: TaskConfig,
    obs: Py<PyArray2<f32>>,
    final_obs: Py<PyArray2<f32>>,
    reward: Py<PyArray1<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    diverged: Py<PyArray1<bool>>,
    stepped: Py<PyArray1<bool>>,
    has_final: Py<PyArray1<bool>>,
    terms: Py<PyArray2<f64>>,
    delta_u_true: Py<PyArray2<f64>>,
    delta_u_measured: Py<PyArray2<f64>>,
    u_d: Py<PyArray2<f64>>,
    torque: Py<PyArray2<f64>>,
    error: Py<PyArray2<f64>>,
    state: Py<PyArray2<f64>>,
    qdd: Py<PyArray2<f64>>,
}

macro_rules! with_outputs {
    ($self:ident, $py:ident, $out:ident, $body:block) => {{
        let mut obs = $self.obs.bind($py).readwrite();
        let mut final_obs = $self.final_obs.bind($py).readwrite();
        let mut reward = $self.reward.bind($py).readwrite();
        let mut terminated = $self.terminated.bind($py).readwrite();
        let mut truncated = $self.truncated.bind($py).readwrite();
        let mut diverged = $self.diverged.bind($py).readwrite();
        let mut stepped = $self.stepped.bind($py).readwrite();
        let mut has_final = $self.has_final.bind($py).readwrite();
        let mut terms = $self.terms.bind($py).readwrite();
        let mut du_t = $self.delta_u_true.bind($py).readwrite();
        let mut du_m = $self.delta_u_measured.bind($py).readwrite();
        let mut u_d = $self.u_d.bind($py).readwrite();
        let mut torque = $self.torque.bind($py).readwrite();
        let mut error = $self.error.bind($py).readwrite();
        let mut state = $self.state.bind($py).readwrite();
        let mut qdd = $self.qdd.bind($py).readwrite();
        let s = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
        let mut $out = OutputsMut {
            obs: obs.as_slice_mut().map_err(s)?,
            reward: reward.as_slice_mut().map_err(s)?,
            terminated: terminated.as_slice_mut().map_err(s)?,
            truncated: truncated.as_slice_mut().map_err(s)?,
            diverged: diverged.as_slice_mut().map_err(s)?,
            stepped: stepped.as_slice_mut().map_err(s)?,
            terms: terms.as_slice_mut().map_err(s)?,
            delta_u_true: du_t.as_slice_mut().map_err(s)?,
            delta_u_measured: du_m.as_slice_mut().map_err(s)?,
            u_d: u_d.as_slice_mut().map_err(s)?,
            torque: torque.as_slice_mut().map_err(s)?,
            error: error.as_slice_mut().map_err(s)?,
            state: state.as_slice_mut().map_err(s)?,
            qdd: qdd.as_slice_mut().map_err(s)?,
            final_obs: final_obs.as_slice_mut().map_err(s)?,
            has_final: has_final.as_slice_mut().map_err(s)?,
        };
        $body
    }};
}

#[pymethods]
impl PyBatch {
    /// `config`: a task configuration JSON; `autoreset`: "next_step", "same_step" or "disabled";
    /// `num_threads`: None (rayon's default) or a thread count.
    #[new]
    #[pyo3(signature = (config, num_envs, autoreset="next_step", num_threads=None))]
    fn new(
        py: Python<'_>,
        config: &str,
        num_envs: usize,
        autoreset: &str,
        num_threads: Option<usize>,
    ) -> PyResult<Self> {
        let cfg = TaskConfig::from_json(config).map_err(|e| errors::to_py(e, ""))?;
        let mode = match autoreset {
            "next_step" => AutoReset::NextStep,
            "same_step" => AutoReset::SameStep,
            "disabled" => AutoReset::Disabled,
            other => {
                return Err(errors::invalid_config(
                    "autoreset_mode",
                    &format!("unknown mode {other:?}"),
                ))
            }
        };
        let batch = py
            .detach(|| Batch::new(&cfg, num_envs, mode, num_threads))
            .map_err(|e| errors::to_py(e, ""))?;
        let (n, d) = (num_envs, batch.obs_dim());
        let f2 = |w: usize| PyArray2::<f64>::zeros(py, [n, w], false).unbind();
        let b1 = || PyArray1::<bool>::from_vec(py, vec![false; n]).unbind();
        Ok(Self {
            obs: PyArray2::<f32>::zeros(py, [n, d], false).unbind(),
            final_obs: PyArray2::<f32>::zeros(py, [n, d], false).unbind(),
            reward: PyArray1::<f64>::zeros(py, [n], false).unbind(),
            terminated: b1(),
            truncated: b1(),
            diverged: b1(),
            stepped: b1(),
            has_final: b1(),
            terms: f2(N_TERMS),
            delta_u_true: f2(2),
            delta_u_measured: f2(2),
            u_d: f2(2),
            torque: f2(2),
            error: f2(2),
            state: f2(4),
            qdd: f2(2),
            batch: Mutex::new(batch),
            num_envs: n,
            obs_dim: d,
            cfg,
        })
    }

    /// Reset every env (`seed`: env i gets `seed + i`) or those where `mask` is true.
    #[pyo3(signature = (seed=None, mask=None))]
    fn reset(&self, py: Python<'_>, seed: Option<u64>, mask: Option<Vec<bool>>) -> PyResult<()> {
        let mut guard = self.lock(py);
        let batch = &mut *guard;
        with_outputs!(self, py, out, {
            py.detach(|| batch.reset(seed, mask.as_deref(), &mut out))
                .map_err(|e| errors::to_py(e, "reset"))
        })
    }

    /// Reset with one seed per env (`None`: that env's next episode), only where `mask` is true.
    #[pyo3(signature = (seeds, mask=None))]
    fn reset_each(&self, py: Python<'_>, seeds: Vec<Option<u64>>, mask: Option<Vec<bool>>) -> PyResult<()> {
        let mut guard = self.lock(py);
        let batch = &mut *guard;
        with_outputs!(self, py, out, {
            py.detach(|| batch.reset_each(&seeds, mask.as_deref(), &mut out))
                .map_err(|e| errors::to_py(e, "reset"))
        })
    }

    /// Step with `actions` of shape (num_envs, 2), float64.
    fn step(&self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = rows(actions, "actions", 2)?;
        let n = self.num_envs;
        if a.batch.unwrap_or(1) != n || (a.batch.is_none() && n != 1) {
            return Err(PyValueError::new_err(format!("`actions` must have shape ({n}, 2)")));
        }
        let mut guard = self.lock(py);
        let batch = &mut *guard;
        with_outputs!(self, py, out, {
            py.detach(|| batch.step(&a.data, &mut out))
                .map_err(|e| errors::to_py(e, "step"))
        })
    }

    /// The sampled plant of env `i`'s current episode, as a dict.
    fn plant_config<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        let v = self.with_env(py, i, |env| env.plant().map(|p| p.config().to_value()))?;
        match v {
            Some(v) => value_to_py(py, &v),
            None => Ok(py.None().into_bound(py)),
        }
    }

    /// The references of env `i`'s current episode, as a dict.
    fn references<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        value_to_py(
            py,
            &self.with_env(py, i, |env| serde_json::to_value(env.references()).expect("serializes"))?,
        )
    }

    /// `(seed, episode)` of env `i`.
    fn episode_key(&self, py: Python<'_>, i: usize) -> PyResult<(u64, u64)> {
        self.with_env(py, i, |env| env.episode_key())
    }

    /// True state `[psi, psi_dot, theta, theta_dot]`, time and reference `[az, el]` of env `i`.
    fn snapshot(&self, py: Python<'_>, i: usize) -> PyResult<(Vec<f64>, f64, Vec<f64>)> {
        self.with_env(py, i, |e| match e.plant() {
            Some(p) => {
                let s = p.signals();
                let r = e.references().eval(s.t);
                (s.state.to_array().to_vec(), s.t, vec![r[0].pos, r[1].pos])
            }
            None => (vec![0.0; 4], 0.0, vec![0.0; 2]),
        })
    }

    /// The task configuration (JSON).
    #[getter]
    fn config(&self) -> String {
        serde_json::to_string(&self.cfg).expect("serializes")
    }
    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }
    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    #[getter]
    fn action_scale(&self) -> Vec<f64> {
        self.cfg.action_scale().to_vec()
    }
    #[getter]
    fn obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.obs.bind(py).clone()
    }
    #[getter]
    fn final_obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.final_obs.bind(py).clone()
    }
    #[getter]
    fn reward<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.reward.bind(py).clone()
    }
    #[getter]
    fn terminated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.terminated.bind(py).clone()
    }
    #[getter]
    fn truncated<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.truncated.bind(py).clone()
    }
    #[getter]
    fn diverged<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.diverged.bind(py).clone()
    }
    #[getter]
    fn stepped<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.stepped.bind(py).clone()
    }
    #[getter]
    fn has_final<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.has_final.bind(py).clone()
    }
    #[getter]
    fn terms<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.terms.bind(py).clone()
    }
    #[getter]
    fn delta_u_true<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.delta_u_true.bind(py).clone()
    }
    #[getter]
    fn delta_u_measured<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.delta_u_measured.bind(py).clone()
    }
    #[getter]
    fn u_d<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.u_d.bind(py).clone()
    }
    #[getter]
    fn torque<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.torque.bind(py).clone()
    }
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.state.bind(py).clone()
    }
    #[getter]
    fn qdd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.qdd.bind(py).clone()
    }
    #[getter]
    fn error<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.error.bind(py).clone()
    }
}

impl PyBatch {
    /// The batch, waiting (with the GIL released, so that the holder can finish) while another
    /// thread uses it.
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Batch> {
        loop {
            match self.batch.try_lock() {
                Ok(g) => return g,
                // a panic cannot leave a batch half-stepped (steps prepare before they change)
                Err(std::sync::TryLockError::Poisoned(p)) => return p.into_inner(),
                Err(std::sync::TryLockError::WouldBlock) => {
                    py.detach(|| std::thread::sleep(std::time::Duration::from_micros(50)))
                }
            }
        }
    }

    /// `f` of env `i` (checked), under the batch's lock.
    fn with_env<T>(&self, py: Python<'_>, i: usize, f: impl FnOnce(&crate::task::Env) -> T) -> PyResult<T> {
        if i >= self.num_envs {
            return Err(PyValueError::new_err(format!(
                "env index {i} out of range (num_envs = {})",
                self.num_envs
            )));
        }
        let guard = self.lock(py);
        Ok(f(guard.env(i)))
    }
}

/// Raw Rust throughput (no Python in the loop): env-steps/s of `steps` batch steps of
/// `num_envs` envs of `config` with zero actions.
#[pyfunction]
#[pyo3(signature = (config, num_envs, num_threads, steps))]
pub(crate) fn raw_throughput(
    py: Python<'_>,
    config: &str,
    num_envs: usize,
    num_threads: usize,
    steps: usize,
) -> PyResult<f64> {
    let cfg = TaskConfig::from_json(config).map_err(|e| errors::to_py(e, ""))?;
    py.detach(|| -> crate::Result<f64> {
        let mut b = Batch::new(&cfg, num_envs, AutoReset::NextStep, Some(num_threads))?;
        let mut out = crate::batch::Outputs::new(num_envs, b.obs_dim());
        b.reset(Some(0), None, &mut out.view())?;
        let a = vec![0.0; 2 * num_envs];
        for _ in 0..(steps / 10).max(1) {
            b.step(&a, &mut out.view())?;
        }
        let t0 = std::time::Instant::now();
        for _ in 0..steps {
            b.step(&a, &mut out.view())?;
        }
        Ok((steps * num_envs) as f64 / t0.elapsed().as_secs_f64())
    })
    .map_err(|e| errors::to_py(e, ""))
}

#[allow(dead_code)]
fn _assert_contiguous(a: &Bound<'_, PyArray2<f32>>) -> bool {
    a.is_c_contiguous()
}
