//! The native batch for Python: holds its output numpy arrays and writes into them (zero copy)
//! with the GIL released. The vector env's common step lends the arrays it wrote as its results
//! instead of copying them (they are the caller's from then on), and the next write goes to new
//! arrays ([`Slot`]; ARCHITECTURE.md §6, "Outputs").
//!
//! Threads: the batch sits behind a mutex. A call from a second Python thread while one steps
//! (e.g. `plant_config(i)` during `step`) waits for it, with the GIL released, instead of failing
//! with "Already borrowed"; calls into one batch are therefore serialized. The output arrays'
//! getters (`Batch.reward`, ...) do not wait: during another thread's step they give the array
//! being written, as any numpy buffer shared with running native code.

use numpy::{IntoPyArray, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::arrays::rows;
use super::convert::value_to_py;
use super::errors;
use super::slot::{Held, Slot};
use std::sync::{Mutex, MutexGuard};

use crate::batch::fields::{batch_fields, Info, Width};
use crate::batch::{AutoReset, Batch, OutputsMut};
use crate::task::reward::N_TERMS;
use crate::task::reward::TERM_NAMES;
use crate::task::TaskConfig;
use pyo3::types::{PyDict, PyString, PyTuple};

macro_rules! py_batch {
    ($($name:ident: $ty:ty, $width:expr, $info:expr, $src:ident, $doc:literal;)*) => {
        /// N environments stepped in Rust (used by the gymnasium classes; see `gimbal_gym.envs`).
        #[pyclass(name = "Batch", module = "gimbal_gym._core", frozen)]
        pub struct PyBatch {
            batch: Mutex<Batch>,
            num_envs: usize,
            obs_dim: usize,
            cfg: TaskConfig,
            $(#[doc = $doc] #[pyo3(get)] $name: Slot<$ty>,)*
        }

        impl PyBatch {
            /// The batch with its output arrays (zero).
            fn with_arrays(py: Python<'_>, batch: Batch, cfg: TaskConfig) -> Self {
                let (n, d) = (batch.len(), batch.obs_dim());
                Self {
                    $($name: Slot::new(PyArrayDyn::<$ty>::zeros(py, $width.shape(n, d), false)),)*
                    batch: Mutex::new(batch),
                    num_envs: n,
                    obs_dim: d,
                    cfg,
                }
            }

            /// The numeric step infos of a step in which every env stepped, as the vector env
            /// returns them: per info key the array the step wrote, lent (a copied column for the
            /// reward terms), and the key's mask, one all-true array shared by every key
            /// (`_core.INFO_SOURCES` order). (Under the batch's lock, `guard`: see [`super::slot::copied`].)
            #[allow(unsafe_code)]
            fn all_stepped_infos<'py>(&self, py: Python<'py>, guard: &MutexGuard<'_, Batch>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                let mask = numpy::PyArray1::<bool>::from_vec(py, vec![true; self.num_envs]).into_any();
                // SAFETY: the lock is held (`guard`) and so is the GIL
                $(unsafe {
                    let keys = (pyo3::intern!(py, stringify!($name)), pyo3::intern!(py, concat!("_", stringify!($name))));
                    vector_info(py, &d, &mask, keys, $info, &self.$name, guard)?
                };)*
                Ok(d)
            }

            /// Env 0's step info as the single env returns it: a Python float (or bool) per one-value
            /// field and reward term, a new 1-D array per row. (Under the batch's lock, `guard`.)
            #[allow(unsafe_code)]
            fn single_info<'py>(&self, py: Python<'py>, guard: &MutexGuard<'_, Batch>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                // SAFETY: the lock is held (`guard`) and so is the GIL
                $(unsafe {
                    let name = pyo3::intern!(py, stringify!($name));
                    single_info(py, &d, name, ($info, $width, self.obs_dim), self.$name.get(py, guard))?
                };)*
                Ok(d)
            }

            /// `f` of the output arrays as [`OutputsMut`]: each field's [`Slot::target`], the
            /// current array or, where a step lent that, a new one, which becomes current if `f`
            /// succeeds (else it is dropped: see `python/slot.rs` on failed writes).
            ///
            /// The arrays are this batch's own, created C-contiguous and writeable by
            /// `with_arrays` or `Slot::target`, and the batch writes them only here, under its lock
            /// (which every caller holds); lent arrays are never written again. So numpy's
            /// dynamic borrow tracking, whose sixteen borrows cost about 1.5 us a call, is not
            /// needed to keep these slices unique.
            fn with_outputs<R>(
                &self,
                py: Python<'_>,
                guard: &mut MutexGuard<'_, Batch>,
                f: impl FnOnce(&mut Batch, &mut OutputsMut<'_>) -> PyResult<R>,
            ) -> PyResult<R> {
                // SAFETY: the lock is held throughout, and the targets' slices are gone (`out`
                // dropped) before any `install`
                #[allow(unsafe_code)]
                let ($($name,)*) = unsafe { ($(self.$name.target(py, guard)?,)*) };
                let r = {
                    let mut out = OutputsMut { $($name: $name.slice,)* };
                    f(guard, &mut out)?
                };
                $(if let Some(a) = $name.fresh {
                    self.$name.install(a, guard);
                })*
                Ok(r)
            }
        }
    };
}
batch_fields!(py_batch);

/// The `(n, 2)` actions of `x` as float64 values in row-major order (a C-contiguous array is
/// read as a slice; others through an iterator), or its shape if it is another.
fn read_actions<T: numpy::Element + Copy + Into<f64>>(
    x: &Bound<'_, PyArrayDyn<T>>,
    n: usize,
) -> Result<Vec<f64>, Vec<usize>> {
    let r = x.readonly();
    if r.shape() != [n, 2] {
        return Err(r.shape().to_vec());
    }
    if x.is_c_contiguous() {
        if let Ok(s) = r.as_slice() {
            return Ok(s.iter().map(|v| (*v).into()).collect());
        }
    }
    Ok(r.as_array().iter().map(|v| (*v).into()).collect())
}

/// `obj` as a numpy array of `T` (any shape and strides), or an error.
fn action_array<'a, 'py, T: numpy::Element>(obj: &'a Bound<'py, PyAny>) -> PyResult<&'a Bound<'py, PyArrayDyn<T>>> {
    Ok(obj.cast::<PyArrayDyn<T>>()?)
}

/// Column `k` of the output array `src`, whose field has `shape` `(n, w)`, as a new numpy-owned
/// 1-D array (a strided copy: numpy's `from_array` of a column view goes element by element
/// through a dynamic iterator, about twenty times slower); an error if `src` is no longer
/// C-contiguous. The field's shape, not the array's: Python may have reshaped the array in place.
/// SAFETY: as [`super::slot::copied`].
#[allow(unsafe_code)]
unsafe fn column<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    src: &Bound<'py, PyArrayDyn<T>>,
    shape: &[usize],
    k: usize,
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let (n, w) = (shape[0], shape.get(1).copied().unwrap_or(1));
    // SAFETY: see above; the new array is written whole before anything can read it
    unsafe {
        let out = PyArrayDyn::<T>::new(py, numpy::ndarray::IxDyn(&[n]), false);
        let from = src.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?;
        let to = out.as_slice_mut().map_err(|e| PyValueError::new_err(e.to_string()))?;
        // (an in-place reshape keeps the element count: `from` holds n * w values)
        for (v, row) in to.iter_mut().zip(from.chunks_exact(w)) {
            *v = row[k];
        }
        Ok(out)
    }
}

/// Add field `name`'s step-info entries (by its [`Info`]) to a vector env's info dict `d`: the
/// field's array, lent, or its columns copied (SAFETY: as [`super::slot::copied`]).
#[allow(unsafe_code)]
unsafe fn vector_info<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    mask: &Bound<'py, PyAny>,
    (name, mask_name): (&Bound<'py, PyString>, &Bound<'py, PyString>),
    info: Info,
    slot: &Slot<T>,
    held: Held<'_, '_>,
) -> PyResult<()> {
    match info {
        Info::No => Ok(()),
        Info::Key => {
            d.set_item(name, slot.lend(py, held)?)?;
            d.set_item(mask_name, mask)
        }
        Info::Terms => {
            let arr = slot.get(py, held);
            for (k, (key, mask_key)) in term_keys(py).iter().enumerate() {
                // SAFETY: the caller's
                d.set_item(key.bind(py), unsafe { column(py, arr, slot.shape(), k)? })?;
                d.set_item(mask_key.bind(py), mask)?;
            }
            Ok(())
        }
    }
}

/// Add field `name`'s entries for env 0 to a single env's info dict `d`: a Python float (or
/// bool) per one-value field and reward term, a new 1-D array of the row otherwise (row 0 of the
/// C-contiguous array is its first `width` elements; SAFETY: as [`super::slot::copied`]).
#[allow(unsafe_code)]
unsafe fn single_info<'py, T: numpy::Element + Copy + IntoPyObject<'py>>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    name: &Bound<'py, PyString>,
    (info, width, obs_dim): (Info, Width, usize),
    arr: &Bound<'py, PyArrayDyn<T>>,
) -> PyResult<()> {
    if info == Info::No {
        return Ok(());
    }
    // SAFETY: the caller's; the slice does not outlive this call
    let all = unsafe { arr.as_slice() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    let row = &all[..width.per_env(obs_dim)];
    match (info, width) {
        (Info::Terms, _) => {
            for (k, (key, _)) in term_keys(py).iter().enumerate() {
                d.set_item(key.bind(py), row[k])?;
            }
            Ok(())
        }
        (_, Width::One) => d.set_item(name, row[0]),
        _ => d.set_item(name, numpy::PyArray1::from_slice(py, row)),
    }
}

/// The reward terms' info keys and their vector-env mask keys (`reward_tracking`,
/// `_reward_tracking`, ...), made once per process: a Python string made per key and step costs
/// more than the value it names.
fn term_keys(py: Python<'_>) -> &[(Py<PyString>, Py<PyString>); N_TERMS] {
    static KEYS: pyo3::sync::PyOnceLock<[(Py<PyString>, Py<PyString>); N_TERMS]> = pyo3::sync::PyOnceLock::new();
    KEYS.get_or_init(py, || {
        TERM_NAMES.map(|t| {
            (
                PyString::intern(py, &format!("reward_{t}")).unbind(),
                PyString::intern(py, &format!("_reward_{t}")).unbind(),
            )
        })
    })
}

#[pymethods]
impl PyBatch {
    /// `config`: a task configuration JSON; `autoreset`: "next_step", "same_step" or "disabled";
    /// `num_threads`: the threads that step it, the calling thread included (None: rayon's default
    /// count, `RAYON_NUM_THREADS` or all cores).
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
        Ok(Self::with_arrays(py, batch, cfg))
    }

    /// Reset every env (`seed`: env i gets `seed + i`) or those where `mask` is true.
    #[pyo3(signature = (seed=None, mask=None))]
    fn reset(&self, py: Python<'_>, seed: Option<u64>, mask: Option<Vec<bool>>) -> PyResult<()> {
        let mut guard = self.lock(py);
        self.with_outputs(py, &mut guard, |batch, out| {
            py.detach(|| batch.reset(seed, mask.as_deref(), out))
                .map_err(|e| errors::to_py(e, "reset"))
        })
    }

    /// Reset with one seed per env (`None`: that env's next episode), only where `mask` is true.
    #[pyo3(signature = (seeds, mask=None))]
    fn reset_each(&self, py: Python<'_>, seeds: Vec<Option<u64>>, mask: Option<Vec<bool>>) -> PyResult<()> {
        let mut guard = self.lock(py);
        self.with_outputs(py, &mut guard, |batch, out| {
            py.detach(|| batch.reset_each(&seeds, mask.as_deref(), out))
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
        self.with_outputs(py, &mut guard, |batch, out| {
            // a small batch steps in microseconds: releasing the GIL would cost more than it frees
            if n < crate::batch::PARALLEL_THRESHOLD {
                batch.step(&a.data, out)
            } else {
                py.detach(|| batch.step(&a.data, out))
            }
            .map_err(|e| errors::to_py(e, "step"))
        })
    }

    /// The vector env's step in one call: `actions`, a float32 or float64 numpy array of shape
    /// (num_envs, 2) (any strides), steps every env; then the results as
    /// `all_stepped_results(copy)` builds them, or `()` when some env did not step or ended under
    /// SAME_STEP (the vector env assembles those with its masks). `None`, with nothing stepped,
    /// when `reset_once` is false (the env raises gymnasium's `ResetNeeded`), once the shape has
    /// been checked.
    fn step_vector<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        reset_once: bool,
        copy: bool,
    ) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let n = self.num_envs;
        let shape_error = |shape: &[usize]| {
            let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
            let tail = if dims.len() == 1 { "," } else { "" };
            PyValueError::new_err(format!(
                "actions must have shape ({n}, 2), got ({}{tail})",
                dims.join(", ")
            ))
        };
        let a: Vec<f64> = if let Ok(x) = action_array::<f32>(actions) {
            read_actions(x, n).map_err(|s| shape_error(&s))?
        } else if let Ok(x) = action_array::<f64>(actions) {
            read_actions(x, n).map_err(|s| shape_error(&s))?
        } else {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "step_vector: actions must be a float32 or float64 numpy array",
            ));
        };
        if !reset_once {
            return Ok(None);
        }
        {
            let mut guard = self.lock(py);
            self.with_outputs(py, &mut guard, |batch, out| {
                if n < crate::batch::PARALLEL_THRESHOLD {
                    batch.step(&a, out)
                } else {
                    py.detach(|| batch.step(&a, out))
                }
                .map_err(|e| errors::to_py(e, "step"))
            })?;
        }
        match self.all_stepped_results(py, copy)? {
            Some(t) => Ok(Some(t)),
            None => Ok(Some(PyTuple::empty(py))),
        }
    }

    /// The single env's step in one call: `action`, a 1-D float32 or float64 numpy array of 2
    /// (what `CompensationEnv.step` passes), steps env 0 of a one-env batch and the results come
    /// back as `single_results` gives them; `None`, with nothing stepped, when `needs_reset`
    /// (the env raises gymnasium's `ResetNeeded` then) once the action's shape has been checked.
    fn step_single<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        needs_reset: bool,
    ) -> PyResult<Option<Bound<'py, PyTuple>>> {
        if self.num_envs != 1 {
            return Err(PyValueError::new_err(format!(
                "step_single: the batch has {} envs, not 1",
                self.num_envs
            )));
        }
        let shape_error = |shape: &[usize]| {
            let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
            let tail = if dims.len() == 1 { "," } else { "" };
            PyValueError::new_err(format!("action must have shape (2,), got ({}{tail})", dims.join(", ")))
        };
        let a: [f64; 2] = if let Ok(x) = action.cast::<numpy::PyArrayDyn<f32>>() {
            let r = x.readonly();
            let v = r.as_array();
            if v.shape() != [2] {
                return Err(shape_error(v.shape()));
            }
            [f64::from(v[[0]]), f64::from(v[[1]])]
        } else if let Ok(x) = action.cast::<numpy::PyArrayDyn<f64>>() {
            let r = x.readonly();
            let v = r.as_array();
            if v.shape() != [2] {
                return Err(shape_error(v.shape()));
            }
            [v[[0]], v[[1]]]
        } else {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "step_single: action must be a float32 or float64 numpy array",
            ));
        };
        if needs_reset {
            return Ok(None);
        }
        {
            let mut guard = self.lock(py);
            self.with_outputs(py, &mut guard, |batch, out| {
                batch.step(&a, out).map_err(|e| errors::to_py(e, "step"))
            })?;
        }
        self.single_results(py).map(Some)
    }

    /// After a `step` in which every env stepped and none ended under SAME_STEP (the common
    /// case), the vector env's step results `(obs, reward, terminated, truncated, infos)`, built
    /// here in one call; `None` otherwise, and the vector env assembles them with its masks.
    ///
    /// The results are the output arrays the step wrote, lent to the caller: the next reset or
    /// step writes new arrays, so a result is never overwritten (a second call before that gives
    /// copies). `copy` false: the observations are the output array itself, which the next step
    /// overwrites (the vector env's `copy=False`).
    #[allow(unsafe_code)]
    fn all_stepped_results<'py>(&self, py: Python<'py>, copy: bool) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let guard = self.lock(py);
        // SAFETY (the views): as `super::slot::copied`, the lock being held and the GIL too
        let (stepped, has_final) = (self.stepped.get(py, &guard), self.has_final.get(py, &guard));
        let s = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
        let all_stepped = unsafe { stepped.as_slice().map_err(s)?.iter().all(|s| *s) };
        if !all_stepped || unsafe { has_final.as_slice().map_err(s)?.iter().any(|s| *s) } {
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
            self.all_stepped_infos(py, &guard)?.into_any(),
        ];
        Ok(Some(PyTuple::new(py, items)?))
    }

    /// Env 0's step results as the single env returns it, `(obs, reward, truncated, info)`:
    /// a new observation array, Python scalars and the info dict.
    #[allow(unsafe_code)]
    fn single_results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let guard = self.lock(py);
        let s = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
        // SAFETY: as `super::slot::copied`, the lock being held and the GIL too; the slices end
        // here (row 0 of a C-contiguous array is its first elements)
        let (obs, reward, truncated) = unsafe {
            (
                numpy::PyArray1::from_slice(py, &self.obs.get(py, &guard).as_slice().map_err(s)?[..self.obs_dim]),
                self.reward.get(py, &guard).as_slice().map_err(s)?[0],
                self.truncated.get(py, &guard).as_slice().map_err(s)?[0],
            )
        };
        let items = [
            obs.into_any(),
            reward.into_pyobject(py)?.into_any(),
            pyo3::types::PyBool::new(py, truncated).to_owned().into_any(),
            self.single_info(py, &guard)?.into_any(),
        ];
        PyTuple::new(py, items)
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

    /// `(seed, episode)` of every env: a new int64 array of shape (num_envs, 2), the
    /// `episode_key` rows' form (the vector env's numeric reset info, in one call).
    fn episode_keys<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let guard = self.lock(py);
        let flat: Vec<i64> = (0..self.num_envs)
            .flat_map(|i| crate::batch::outputs::episode_key_row(guard.env(i)))
            .collect();
        drop(guard);
        let a = numpy::ndarray::Array2::from_shape_vec((self.num_envs, 2), flat)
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

impl PyBatch {
    /// The batch, waiting (with the GIL released, so that the holder can finish) while another
    /// thread uses it.
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, Batch> {
        super::convert::lock_waiting(py, &self.batch)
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
    #[pyo3(from_py_with = super::arrays::num_envs_arg)] num_envs: usize,
    #[pyo3(from_py_with = super::arrays::num_threads_arg)] num_threads: usize,
    #[pyo3(from_py_with = super::arrays::steps_arg)] steps: usize,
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
