//! The asynchronous pool for Python (`gimbal_gym._core.AsyncBatch`): the surface of `Batch`
//! (synchronous reset/step into its output arrays, per-env queries) plus EnvPool's `send`,
//! `send_reset` and `recv`. The pool's workers step without the GIL; `recv` waits with the GIL
//! released, in slices, checking for Ctrl-C between them.
//!
//! Threads: the pool sits behind a mutex, as `Batch` does; calls into one pool are serialized.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use super::arrays::rows;
use super::convert::value_to_py;
use super::errors;

use crate::batch::fields::{batch_fields, Width};
use crate::batch::outputs::episode_key_row;
use crate::batch::{AutoReset, OutputsMut, Pool};
use crate::task::reward::N_TERMS;
use crate::task::TaskConfig;

/// How long `recv` waits between two checks for Ctrl-C.
const WAIT_SLICE: Duration = Duration::from_millis(20);

macro_rules! py_async_batch {
    ($($name:ident: $ty:ty, $width:expr, $info:expr, $src:ident, $doc:literal;)*) => {
        /// N environments stepped by a pool of worker threads (EnvPool-style `send`/`recv`; used
        /// by the vector env with `batch_size`, see `gimbal_gym.vector`).
        #[pyclass(name = "AsyncBatch", module = "gimbal_gym._core", frozen)]
        pub struct PyAsyncBatch {
            pool: Mutex<Pool>,
            num_envs: usize,
            obs_dim: usize,
            batch_size: usize,
            cfg: TaskConfig,
            $(#[doc = $doc] #[pyo3(get)] $name: Py<PyArrayDyn<$ty>>,)*
        }

        impl PyAsyncBatch {
            fn with_arrays(py: Python<'_>, pool: Pool, cfg: TaskConfig) -> Self {
                let (n, d) = (pool.len(), pool.obs_dim());
                Self {
                    $($name: PyArrayDyn::<$ty>::zeros(py, $width.shape(n, d), false).unbind(),)*
                    batch_size: pool.batch_size(),
                    pool: Mutex::new(pool),
                    num_envs: n,
                    obs_dim: d,
                    cfg,
                }
            }

            /// `f` of the output arrays as [`OutputsMut`].
            fn with_outputs<R>(&self, py: Python<'_>, f: impl FnOnce(&mut OutputsMut<'_>) -> PyResult<R>) -> PyResult<R> {
                $(let mut $name = self.$name.bind(py).readwrite();)*
                let s = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
                let mut out = OutputsMut {
                    $($name: $name.as_slice_mut().map_err(s)?,)*
                };
                f(&mut out)
            }
        }
    };
}
batch_fields!(py_async_batch);

/// Env ids from an int64 array (negative ones named as out of range).
fn env_ids(ids: &PyReadonlyArray1<'_, i64>, n: usize) -> PyResult<Vec<usize>> {
    let v = ids.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?;
    v.iter()
        .enumerate()
        .map(|(k, &i)| {
            usize::try_from(i).map_err(|_| {
                PyValueError::new_err(format!(
                    "invalid `env_ids`: env_ids[{k}] = {i} is out of range (num_envs = {n})"
                ))
            })
        })
        .collect()
}

#[pymethods]
impl PyAsyncBatch {
    /// `config`: a task configuration JSON; `batch_size`: how many envs `recv` returns;
    /// `autoreset`: "next_step", "same_step" or "disabled"; `num_threads`: worker threads (None:
    /// the available cores, at most num_envs).
    #[new]
    #[pyo3(signature = (config, num_envs, batch_size, autoreset="next_step", num_threads=None))]
    fn new(
        py: Python<'_>,
        config: &str,
        num_envs: usize,
        batch_size: usize,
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
        let pool = py
            .detach(|| Pool::new(&cfg, num_envs, batch_size, mode, num_threads))
            .map_err(|e| errors::to_py(e, ""))?;
        Ok(Self::with_arrays(py, pool, cfg))
    }

    /// Reset every env (`seed`: env i gets `seed + i`) or those where `mask` is true, waiting for
    /// them (refused while envs are in flight).
    #[pyo3(signature = (seed=None, mask=None))]
    fn reset(&self, py: Python<'_>, seed: Option<u64>, mask: Option<Vec<bool>>) -> PyResult<()> {
        let mut guard = self.lock(py);
        let pool = &mut *guard;
        self.with_outputs(py, |out| {
            py.detach(|| pool.reset(seed, mask.as_deref(), out))
                .map_err(|e| errors::to_py(e, "reset"))
        })
    }

    /// Reset with one seed per env (`None`: that env's next episode), only where `mask` is true.
    #[pyo3(signature = (seeds, mask=None))]
    fn reset_each(&self, py: Python<'_>, seeds: Vec<Option<u64>>, mask: Option<Vec<bool>>) -> PyResult<()> {
        let mut guard = self.lock(py);
        let pool = &mut *guard;
        self.with_outputs(py, |out| {
            py.detach(|| pool.reset_each(&seeds, mask.as_deref(), out))
                .map_err(|e| errors::to_py(e, "reset"))
        })
    }

    /// Step every env with `actions` of shape (num_envs, 2), waiting for them (refused while envs
    /// are in flight).
    fn step(&self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = rows(actions, "actions", 2)?;
        let n = self.num_envs;
        if a.batch.unwrap_or(1) != n || (a.batch.is_none() && n != 1) {
            return Err(PyValueError::new_err(format!("`actions` must have shape ({n}, 2)")));
        }
        let mut guard = self.lock(py);
        let pool = &mut *guard;
        self.with_outputs(py, |out| {
            py.detach(|| pool.step(&a.data, out))
                .map_err(|e| errors::to_py(e, "step"))
        })
    }

    /// Queue steps of the envs `env_ids` (int64, distinct, not in flight) with `actions` of shape
    /// (len(env_ids), 2); returns at once.
    fn send(&self, py: Python<'_>, actions: &Bound<'_, PyAny>, env_ids: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let ids = self::env_ids(&env_ids, self.num_envs)?;
        let a = rows(actions, "actions", 2)?;
        if a.batch != Some(ids.len()) {
            return Err(PyValueError::new_err(format!(
                "`actions` must have shape ({}, 2): one row per env id",
                ids.len()
            )));
        }
        self.lock(py).send(&ids, &a.data).map_err(|e| errors::to_py(e, "send"))
    }

    /// Queue resets of the envs `env_ids`, env `env_ids[k]` with `seeds[k]` (None: its next
    /// episode); returns at once.
    fn send_reset(&self, py: Python<'_>, env_ids: PyReadonlyArray1<'_, i64>, seeds: Vec<Option<u64>>) -> PyResult<()> {
        let ids = self::env_ids(&env_ids, self.num_envs)?;
        self.lock(py)
            .send_reset(&ids, &seeds)
            .map_err(|e| errors::to_py(e, "async_reset"))
    }

    /// Wait for the first `count` (None: `batch_size`) envs that finish and write their rows
    /// into rows `0..count` of the output arrays, in completion order; returns their ids
    /// (int64). Raises when fewer than `count` envs are in flight; Ctrl-C interrupts the wait
    /// (the envs stay in flight).
    #[pyo3(signature = (count=None))]
    fn recv<'py>(&self, py: Python<'py>, count: Option<usize>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let k = count.unwrap_or(self.batch_size);
        if k == 0 || k > self.num_envs {
            return Err(PyValueError::new_err(format!(
                "recv: count must be in 1..={} (num_envs), got {k}",
                self.num_envs
            )));
        }
        let mut guard = self.lock(py);
        guard.check_recv(k).map_err(|e| errors::to_py(e, "recv"))?;
        let pool = &*guard;
        while !py.detach(|| pool.wait_ready(k, WAIT_SLICE)) {
            py.check_signals()?;
        }
        let pool = &mut *guard;
        let mut ids = Vec::with_capacity(k);
        self.with_outputs(py, |out| {
            pool.recv(k, out, &mut ids).map_err(|e| errors::to_py(e, "recv"))
        })?;
        drop(guard);
        Ok(ids.into_iter().map(|i| i as i64).collect::<Vec<_>>().into_pyarray(py))
    }

    /// Wait for the envs `env_ids` (in flight, distinct) and write env `env_ids[j]`'s rows into
    /// row `j` of the output arrays; the other finished envs stay ready for `recv`. Ctrl-C
    /// interrupts the wait (the envs stay in flight).
    fn recv_ids(&self, py: Python<'_>, env_ids: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let ids = self::env_ids(&env_ids, self.num_envs)?;
        let mut guard = self.lock(py);
        guard.check_recv_ids(&ids).map_err(|e| errors::to_py(e, "recv"))?;
        let pool = &*guard;
        while !py.detach(|| pool.wait_ids(&ids, WAIT_SLICE)) {
            py.check_signals()?;
        }
        let pool = &mut *guard;
        self.with_outputs(py, |out| pool.recv_ids(&ids, out).map_err(|e| errors::to_py(e, "recv")))
    }

    /// Stop and join the worker threads (envs in flight are dropped); idempotent.
    fn close(&self, py: Python<'_>) {
        let mut guard = self.lock(py);
        let pool = &mut *guard;
        py.detach(|| pool.close());
    }

    /// Envs sent and not yet received.
    #[getter]
    fn in_flight(&self, py: Python<'_>) -> usize {
        self.lock(py).in_flight()
    }
    /// Envs finished and waiting for `recv`.
    #[getter]
    fn ready(&self, py: Python<'_>) -> usize {
        self.lock(py).ready()
    }
    /// Whether `close` was called.
    #[getter]
    fn closed(&self, py: Python<'_>) -> bool {
        self.lock(py).is_closed()
    }
    /// Worker threads.
    #[getter]
    fn num_threads(&self, py: Python<'_>) -> usize {
        self.lock(py).num_threads()
    }
    #[getter]
    fn batch_size(&self) -> usize {
        self.batch_size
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
            &self.with_env(py, i, |env| crate::config::to_value(env.references()))?,
        )
    }

    /// `(seed, episode)` of env `i`.
    fn env_episode_key(&self, py: Python<'_>, i: usize) -> PyResult<(u64, u64)> {
        self.with_env(py, i, |env| env.episode_key())
    }

    /// `(seed, episode)` of every env (or of `env_ids`, in their order): a new int64 array of
    /// shape (len, 2), the `episode_key` rows' form. Refused for envs in flight.
    #[pyo3(signature = (env_ids=None))]
    fn episode_keys<'py>(
        &self,
        py: Python<'py>,
        env_ids: Option<PyReadonlyArray1<'_, i64>>,
    ) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let ids = match env_ids {
            Some(a) => self::env_ids(&a, self.num_envs)?,
            None => (0..self.num_envs).collect(),
        };
        let guard = self.lock(py);
        let mut flat = Vec::with_capacity(2 * ids.len());
        for &i in &ids {
            let row = guard
                .with_env(i, episode_key_row)
                .map_err(|e| errors::to_py(e, "episode_keys"))?;
            flat.extend(row);
        }
        drop(guard);
        let a = numpy::ndarray::Array2::from_shape_vec((ids.len(), 2), flat)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// True state `[psi, psi_dot, theta, theta_dot]`, time and reference `[az, el]` of env `i`.
    fn snapshot(&self, py: Python<'_>, i: usize) -> PyResult<(Vec<f64>, f64, Vec<f64>)> {
        self.with_env(py, i, super::convert::env_snapshot)
    }

    /// The task configuration (JSON).
    #[getter]
    fn config(&self) -> String {
        crate::config::to_string(&self.cfg)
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
}

impl PyAsyncBatch {
    /// The pool, waiting (with the GIL released) while another thread uses it.
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Pool> {
        super::convert::lock_waiting(py, &self.pool)
    }

    /// `f` of env `i` (in range, not in flight), under the pool's lock.
    fn with_env<T>(&self, py: Python<'_>, i: usize, f: impl FnOnce(&crate::task::Env) -> T) -> PyResult<T> {
        self.lock(py).with_env(i, f).map_err(|e| errors::to_py(e, ""))
    }
}
