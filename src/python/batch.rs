//! The engine for Python (`gimbal_gym._core.Batch`), the one binding of [`Pool`]: synchronous
//! reset/step into its output numpy arrays (zero copy, the GIL released), EnvPool's `send`,
//! `send_reset` and `recv` when made with a `batch_size`, and the per-env queries. The vector
//! env's common step lends the arrays it wrote as its results instead of copying them (they are
//! the caller's from then on), and the next write goes to new arrays ([`super::slot::Slot`];
//! ARCHITECTURE.md §6, "Outputs"); its `recv` receives into new arrays (`recv_arrays`), which it
//! returns as they are. `recv` waits with the GIL released, in slices, checking for Ctrl-C. The
//! class and what it does with every output field at once are in `batch_arrays.rs`.
//!
//! Threads: the engine sits behind a mutex. A call from a second Python thread while one steps
//! (e.g. `plant_config(i)` during `step`) waits for it, with the GIL released, instead of failing
//! with "Already borrowed"; calls into one batch are therefore serialized. The output arrays'
//! getters (`Batch.reward`, ...) do not wait: during another thread's step they give the array
//! being written, as any numpy buffer shared with running native code.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::MutexGuard;
use std::time::Duration;

use super::arrays::any_rows;
use super::batch_arrays::PyBatch;
use super::batch_info::{
    action_array, all_and_any, autoreset_mode, env_ids, query_array, read_actions, recv_results, reset_option,
    shape_error, single_action, InfoKeys,
};
use super::convert::value_to_py;
use super::errors;

use crate::batch::fields::{self, FieldMask};
use crate::batch::{Batch, Kernel, Pool, RecvFields};
use crate::task::TaskConfig;
use crate::GimbalError;
use pyo3::types::{PyDict, PyTuple};

/// How long `recv` waits between two checks for Ctrl-C.
const WAIT_SLICE: Duration = Duration::from_millis(20);

#[pymethods]
impl PyBatch {
    /// `config`: a task configuration JSON; `autoreset`: "next_step", "same_step" or "disabled";
    /// `batch_size`: None (synchronous stepping) or how many envs `recv` returns (1..=num_envs).
    /// `num_threads`: synchronous, the threads that step it, the calling thread included (None:
    /// rayon's default count, `RAYON_NUM_THREADS` or all cores); with `batch_size`, the worker
    /// threads, started now (None: the available cores, at most num_envs).
    /// `kernel`: "simd" (four envs per instruction stream, AVX2 where the CPU has it), "scalar"
    /// or None (the fastest this CPU supports).
    #[new]
    #[pyo3(signature = (config, num_envs, autoreset="next_step", num_threads=None, batch_size=None, kernel=None))]
    fn new(
        py: Python<'_>,
        config: &str,
        num_envs: usize,
        autoreset: &str,
        num_threads: Option<usize>,
        batch_size: Option<usize>,
        kernel: Option<&str>,
    ) -> PyResult<Self> {
        let cfg = TaskConfig::from_json(config).map_err(|e| errors::to_py(e, ""))?;
        let mode = autoreset_mode(autoreset)?;
        let kernel = kernel
            .map_or(Ok(Kernel::Auto), Kernel::parse)
            .map_err(|e| errors::to_py(e, ""))?;
        let batch = py
            .detach(|| match batch_size {
                None => Batch::with_kernel(&cfg, num_envs, mode, num_threads, kernel).map(Batch::into_pool),
                Some(b) => Pool::with_kernel(&cfg, num_envs, b, mode, num_threads, kernel),
            })
            .map_err(|e| errors::to_py(e, ""))?;
        Ok(Self::with_arrays(py, batch, cfg))
    }

    /// Reset every env (`seed`: env i gets `seed + i`) or those where `mask` is true (refused
    /// while envs are in flight); `plant_params`: float64 `(num_envs, K)`, set over the sampled
    /// plants (NaN: as sampled; `_core.PLANT_PARAMS`).
    #[pyo3(signature = (seed=None, mask=None, plant_params=None))]
    fn reset(
        &self,
        py: Python<'_>,
        seed: Option<u64>,
        mask: Option<Vec<bool>>,
        plant_params: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<()> {
        let seeds: Vec<Option<u64>> = (0..self.num_envs)
            .map(|i| seed.map(|s| s.wrapping_add(i as u64)))
            .collect();
        self.reset_each(py, seeds, mask, plant_params)
    }

    /// Reset with one seed per env (`None`: that env's next episode), only where `mask` is true;
    /// `plant_params` as `reset`.
    #[pyo3(signature = (seeds, mask=None, plant_params=None))]
    fn reset_each(
        &self,
        py: Python<'_>,
        seeds: Vec<Option<u64>>,
        mask: Option<Vec<bool>>,
        plant_params: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<()> {
        let set = match (&plant_params, fields::reset_options().next()) {
            (Some(p), Some(q)) => Some(reset_option(q, p, self.num_envs, self.obs_dim)?),
            _ => None,
        };
        drop(plant_params);
        let mut guard = self.lock(py);
        self.with_outputs(py, &mut guard, true, |batch, out| {
            py.detach(|| batch.reset_each_with(&seeds, mask.as_deref(), set.as_deref(), out))
                .map_err(|e| errors::to_py(e, "reset"))
        })
    }

    /// Step every env with `actions` of shape (num_envs, 2), float64 (refused while envs are in
    /// flight).
    fn step(&self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = any_rows(actions, "actions", 2)?;
        let n = self.num_envs;
        if a.batch.unwrap_or(1) != n || (a.batch.is_none() && n != 1) {
            return Err(PyValueError::new_err(format!("`actions` must have shape ({n}, 2)")));
        }
        self.step_all(py, &a.data)
    }

    /// The vector env's step in one call: `actions`, a float32 or float64 numpy array of shape
    /// (num_envs, 2) (any strides), steps every env; then the results as
    /// `all_stepped_results(copy, info_keys)` builds them, or `()` when some env did not step or
    /// ended under SAME_STEP (the vector env assembles those with its masks). `None`, with nothing
    /// stepped, when `reset_once` is false (the env raises gymnasium's `ResetNeeded`), once the
    /// shape and `info_keys` have been checked.
    #[pyo3(signature = (actions, reset_once, copy, info_keys=None))]
    fn step_vector<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        reset_once: bool,
        copy: bool,
        info_keys: Option<u64>,
    ) -> PyResult<Option<Bound<'py, PyTuple>>> {
        InfoKeys::new(info_keys)?;
        let n = self.num_envs;
        // (the wanted shape is formatted only for the error)
        let bad = |s: Vec<usize>| shape_error("actions", &format!("({n}, 2)"), &s);
        let a: Vec<f64> = if let Ok(x) = action_array::<f32>(actions) {
            read_actions(x, n).map_err(bad)?
        } else if let Ok(x) = action_array::<f64>(actions) {
            read_actions(x, n).map_err(bad)?
        } else {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "step_vector: actions must be a float32 or float64 numpy array",
            ));
        };
        if !reset_once {
            return Ok(None);
        }
        self.step_all(py, &a)?;
        match self.all_stepped_results(py, copy, info_keys)? {
            Some(t) => Ok(Some(t)),
            None => Ok(Some(PyTuple::empty(py))),
        }
    }

    /// The single env's step in one call: `action`, a 1-D float32 or float64 numpy array of 2
    /// (what `CompensationEnv.step` passes), steps env 0 of a one-env batch and returns
    /// gymnasium's `(obs, reward, terminated, truncated, info)` (`single_results` with
    /// `terminated` false); `None`, with nothing stepped, when `needs_reset` (the env raises
    /// gymnasium's `ResetNeeded` then) once the action's shape has been checked. A TypeError for an
    /// action that is not such an array (the env converts it and calls again). The info holds the
    /// step info keys of `info_keys` (as `all_stepped_results`'), and `info["episode"]` when the
    /// step ended the episode.
    #[pyo3(signature = (action, needs_reset, info_keys=None))]
    fn step_single<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        needs_reset: bool,
        info_keys: Option<u64>,
    ) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let want = InfoKeys::new(info_keys)?;
        if self.num_envs != 1 {
            return Err(PyValueError::new_err(format!(
                "step_single: the batch has {} envs, not 1",
                self.num_envs
            )));
        }
        let a = single_action(action)?;
        if needs_reset {
            return Ok(None);
        }
        // (named as the single env's action is shaped, `action[j]`, not as a batch's row)
        if let Some(j) = a.iter().position(|v| !v.is_finite()) {
            return Err(errors::to_py(GimbalError::non_finite(format!("action[{j}]")), "step"));
        }
        let mut guard = self.lock(py);
        self.with_outputs(py, &mut guard, true, |batch, out| {
            batch.step(&a, out).map_err(|e| errors::to_py(e, "step"))
        })?;
        self.single_tuple(py, &guard, true, want).map(Some)
    }

    /// Env 0's step results as the single env returns it, `(obs, reward, truncated, info)`:
    /// a new observation array, Python scalars and the info dict.
    fn single_results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let guard = self.lock(py);
        self.single_tuple(py, &guard, false, InfoKeys::all())
    }

    /// After a `step` in which every env stepped and none ended under SAME_STEP (the common
    /// case), the vector env's step results `(obs, reward, terminated, truncated, infos)`, built
    /// here in one call; `None` otherwise, and the vector env assembles them with its masks.
    ///
    /// The results are the output arrays the step wrote, lent to the caller: the next reset or
    /// step writes new arrays, so a result is never overwritten (a second call before that gives
    /// copies). `copy` false: the observations are the output array itself, which the next step
    /// overwrites (the vector env's `copy=False`).
    ///
    /// The infos hold the step info keys of `info_keys`: bit `k` for `_core.INFO_KEYS[k]`, None
    /// for every key (a bit past the last key is an error).
    #[allow(unsafe_code)]
    #[pyo3(signature = (copy, info_keys=None))]
    fn all_stepped_results<'py>(
        &self,
        py: Python<'py>,
        copy: bool,
        info_keys: Option<u64>,
    ) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let want = InfoKeys::new(info_keys)?;
        let guard = self.lock(py);
        // SAFETY (the views): as `super::slot::copied`, the lock being held and the GIL too
        let (stepped, has_final) = (self.stepped.get(py, &guard), self.has_final.get(py, &guard));
        let s = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
        let all_stepped = unsafe { all_and_any(stepped.as_slice().map_err(s)?).0 };
        // (an episode that ended: its statistics and masks are assembled by the vector env)
        let ended = unsafe { all_and_any(self.truncated.get(py, &guard).as_slice().map_err(s)?).1 };
        if !all_stepped || ended || unsafe { all_and_any(has_final.as_slice().map_err(s)?).1 } {
            return Ok(None);
        }
        // the arrays the step wrote are lent as its results (the next write goes to new ones);
        // `copy` false: the observations are the output array itself, written again in place
        let obs = if copy {
            self.obs.lend(py, &guard)?
        } else {
            self.obs.get(py, &guard).clone()
        };
        let items = [
            obs.into_any(),
            self.reward.lend(py, &guard)?.into_any(),
            self.terminated.lend(py, &guard)?.into_any(),
            self.truncated.lend(py, &guard)?.into_any(),
            self.all_stepped_infos(py, &guard, want)?.into_any(),
        ];
        Ok(Some(PyTuple::new(py, items)?))
    }

    /// Queue steps of the envs `env_ids` (int64, distinct, not in flight) with `actions` of shape
    /// (len(env_ids), 2); returns at once.
    fn send(&self, py: Python<'_>, actions: &Bound<'_, PyAny>, env_ids: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let ids = self::env_ids(&env_ids, self.num_envs)?;
        // a C-contiguous float64 array of one row per id is read in place (the pool checks its
        // values); anything else is converted by `rows`, which names what is wrong with it
        // (`as_slice` takes a Fortran-ordered array too, whose elements are not row-major)
        if let Ok(arr) = actions.cast::<PyArray2<f64>>() {
            if let (true, Ok(ro)) = (arr.is_c_contiguous(), arr.try_readonly()) {
                if let (Ok(a), [k, 2]) = (ro.as_slice(), ro.shape()) {
                    if *k == ids.len() {
                        return self.lock(py).send(&ids, a).map_err(|e| errors::to_py(e, "send"));
                    }
                }
            }
        }
        let a = any_rows(actions, "actions", 2)?;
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
    /// (the envs stay in flight). `fields` (None: every output): a bit per buffer of `FIELDS`
    /// (in its order, the queries apart), the outputs the caller reads; the results and
    /// `stepped` are always written, the episode statistics among `fields` only when one of the
    /// envs ended its episode, and the rows of the other buffers are left as they were.
    #[pyo3(signature = (count=None, fields=None))]
    fn recv<'py>(
        &self,
        py: Python<'py>,
        count: Option<usize>,
        fields: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let (mut guard, k) = self.wait_for_ready(py, count)?;
        let mut ids = Vec::with_capacity(k);
        self.with_outputs(py, &mut guard, false, |pool, out| {
            pool.recv_fields(k, out, &mut ids, recv_fields_arg(fields))
                .map(|_| ())
                .map_err(|e| errors::to_py(e, "recv"))
        })?;
        drop(guard);
        Ok(ids.into_iter().map(|i| i as i64).collect::<Vec<_>>().into_pyarray(py))
    }

    /// As `recv`, into new arrays of `count` rows instead of the batch's (which stay as they
    /// were): `(ids, arrays)`, `arrays` a dict of the buffers received by name: every buffer
    /// when `fields` is None; with a mask, those of `fields`, the results and `stepped`, and the
    /// episode statistics among `fields` only when one of the envs ended its episode. The arrays
    /// are the caller's: the vector env returns them without copying.
    #[pyo3(signature = (count=None, fields=None))]
    fn recv_arrays<'py>(
        &self,
        py: Python<'py>,
        count: Option<usize>,
        fields: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyDict>)> {
        let (mut guard, k) = self.wait_for_ready(py, count)?;
        let mut ids = Vec::with_capacity(k);
        let arrays = self.recv_new(py, &mut guard, k, recv_fields_arg(fields), &mut ids)?;
        drop(guard);
        let ids = ids.into_iter().map(|i| i as i64).collect::<Vec<_>>().into_pyarray(py);
        Ok((ids, arrays))
    }

    /// The vector env's `recv` in one call: `recv_arrays(count, fields)`, then in the common
    /// case (every env received stepped, none ended) its results as the vector env returns them,
    /// `(obs, reward, terminated, truncated, infos, ids)`, with the step info keys of `info_keys`
    /// (as `all_stepped_results`'); otherwise `(ids, arrays)`, which the vector env assembles
    /// with its masks. `info_keys` is checked before anything is received.
    #[pyo3(signature = (count=None, fields=None, info_keys=None))]
    fn recv_vector<'py>(
        &self,
        py: Python<'py>,
        count: Option<usize>,
        fields: Option<u64>,
        info_keys: Option<u64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let want = InfoKeys::new(info_keys)?;
        let (ids, arrays) = self.recv_arrays(py, count, fields)?;
        let k = ids.len();
        let ids = ids.into_any();
        // (the envs received are no longer in flight: should their results fail to assemble
        // here, the vector env assembles them from `arrays` rather than lose them)
        match recv_results(py, &arrays, k, want) {
            Ok(Some([obs, reward, terminated, truncated, infos])) => {
                PyTuple::new(py, [obs, reward, terminated, truncated, infos, ids])
            }
            Ok(None) | Err(_) => PyTuple::new(py, [ids, arrays.into_any()]),
        }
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
        self.with_outputs(py, &mut guard, false, |pool, out| {
            pool.recv_ids(&ids, out).map_err(|e| errors::to_py(e, "recv"))
        })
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
    /// The threads (see the constructor).
    #[getter]
    fn num_threads(&self, py: Python<'_>) -> usize {
        self.lock(py).num_threads()
    }
    /// The kernel that steps it: "simd" or "scalar" (also "scalar" where the task's envs cannot
    /// use the lanes, e.g. Stabilization's moving base).
    #[getter]
    fn kernel(&self, py: Python<'_>) -> &'static str {
        self.lock(py).kernel().name()
    }
    /// The env-steps the SIMD kernel's lanes have taken (the others stepped in the scalar code).
    #[getter]
    fn lane_steps(&self, py: Python<'_>) -> u64 {
        self.lock(py).lane_steps()
    }
    /// How many envs `recv` returns (num_envs for a synchronous batch).
    #[getter]
    fn batch_size(&self, py: Python<'_>) -> usize {
        self.lock(py).batch_size()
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

    /// Query `name` of the field table (`_core.RESET_SOURCES`: `episode_key`, `plant_params`)
    /// for every env (or `env_ids`, in their order): a new array of shape (len, width), the
    /// reset infos' rows, in one call. Refused for envs in flight.
    #[pyo3(signature = (name, env_ids=None))]
    fn query<'py>(
        &self,
        py: Python<'py>,
        name: &str,
        env_ids: Option<PyReadonlyArray1<'_, i64>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let q = fields::field(name, true).ok_or_else(|| {
            let names: Vec<&str> = fields::QUERIES.iter().map(|q| q.name).collect();
            PyValueError::new_err(format!("unknown query {name:?}; one of {}", names.join(", ")))
        })?;
        let ids = match env_ids {
            Some(a) => self::env_ids(&a, self.num_envs)?,
            None => (0..self.num_envs).collect(),
        };
        query_array(py, &self.lock(py), q, &ids)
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

impl PyBatch {
    /// The batch, locked once the `k` envs a `recv` takes have finished, and `k`: `count`, or
    /// the batch size (None), in `1..=num_envs` and no more than are in flight. The wait
    /// releases the GIL, in slices, and Ctrl-C interrupts it (the envs stay in flight).
    fn wait_for_ready(&self, py: Python<'_>, count: Option<usize>) -> PyResult<(MutexGuard<'_, Pool>, usize)> {
        let guard = self.lock(py);
        let k = count.unwrap_or(guard.batch_size());
        if k == 0 || k > self.num_envs {
            return Err(PyValueError::new_err(format!(
                "recv: count must be in 1..={} (num_envs), got {k}",
                self.num_envs
            )));
        }
        guard.check_recv(k).map_err(|e| errors::to_py(e, "recv"))?;
        let pool = &*guard;
        while !py.detach(|| pool.wait_ready(k, WAIT_SLICE)) {
            py.check_signals()?;
        }
        Ok((guard, k))
    }

    /// Env 0's results from the output arrays: `(obs, reward, truncated, info)`, or with
    /// `terminated` (false) before `truncated` when `gymnasium` (the single env's step); the info
    /// holds the step info keys of `want`. (Under the batch's lock, `guard`.)
    #[allow(unsafe_code)]
    fn single_tuple<'py>(
        &self,
        py: Python<'py>,
        guard: &MutexGuard<'_, Pool>,
        gymnasium: bool,
        want: InfoKeys,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let s = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
        // SAFETY: as `super::slot::copied`, the lock being held and the GIL too; the slices end
        // here (row 0 of a C-contiguous array is its first elements)
        let (obs, reward, truncated) = unsafe {
            (
                numpy::PyArray1::from_slice(py, &self.obs.get(py, guard).as_slice().map_err(s)?[..self.obs_dim]),
                self.reward.get(py, guard).as_slice().map_err(s)?[0],
                self.truncated.get(py, guard).as_slice().map_err(s)?[0],
            )
        };
        let info = self.single_info(py, guard, truncated, want)?.into_any();
        let truncated = pyo3::types::PyBool::new(py, truncated).to_owned().into_any();
        let (obs, reward) = (obs.into_any(), reward.into_pyobject(py)?.into_any());
        if gymnasium {
            let terminated = pyo3::types::PyBool::new(py, false).to_owned().into_any();
            PyTuple::new(py, [obs, reward, terminated, truncated, info])
        } else {
            PyTuple::new(py, [obs, reward, truncated, info])
        }
    }

    /// The engine, waiting (with the GIL released, so that the holder can finish) while another
    /// thread uses it.
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Pool> {
        super::convert::lock_waiting(py, &self.batch)
    }

    /// Step every env with `a` (`n x 2`, checked by the caller's shape check): a small batch
    /// steps in microseconds, with the GIL held (releasing it would cost more than it frees).
    fn step_all(&self, py: Python<'_>, a: &[f64]) -> PyResult<()> {
        let mut guard = self.lock(py);
        self.with_outputs(py, &mut guard, true, |batch, out| {
            if self.num_envs < crate::batch::PARALLEL_THRESHOLD {
                batch.step(a, out)
            } else {
                py.detach(|| batch.step(a, out))
            }
            .map_err(|e| errors::to_py(e, "step"))
        })
    }

    /// `f` of env `i` (in range, not in flight), under the engine's lock.
    fn with_env<T>(&self, py: Python<'_>, i: usize, f: impl FnOnce(&crate::task::Env) -> T) -> PyResult<T> {
        if i >= self.num_envs {
            return Err(PyValueError::new_err(format!(
                "env index {i} out of range (num_envs = {})",
                self.num_envs
            )));
        }
        self.lock(py).with_env(i, f).map_err(|e| errors::to_py(e, ""))
    }
}

/// A `recv`'s `fields` argument (a bit per buffer of `FIELDS`; None: every output) as
/// [`RecvFields`]: with a mask, the episode statistics only when one of the envs ended.
fn recv_fields_arg(fields: Option<u64>) -> RecvFields {
    fields.map_or(RecvFields::ALL, |m| RecvFields {
        buffers: FieldMask(m),
        episode_if_ended: true,
    })
}
