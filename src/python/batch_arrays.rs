//! The native batch's Python class and its output arrays, field by field (`PyBatch`, from the
//! field table: `crate::batch::fields`): the struct with a [`Slot`] per output buffer, and
//! what is done with every field at once (the vector env's lent step infos, the single env's
//! info, a `recv` into new arrays, the arrays as [`OutputsMut`]). Its methods for Python are in
//! `batch.rs`.

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Mutex, MutexGuard};

use super::batch_info::{single_info, step_info_keys, vector_info, InfoKeys};
use super::errors;
use super::slot::Slot;

use crate::batch::fields::{batch_fields, Role, Width, EPISODE_INFO};
use crate::batch::{OutputsMut, Pool, RecvFields};
use crate::task::reward::N_TERMS;
use crate::task::TaskConfig;

macro_rules! py_batch {
    ($($name:ident: $ty:ty, $width:expr, $role:expr, $src:ident, $wire:expr, $doc:literal;)*) => {
        /// N environments stepped in Rust (used by the gymnasium classes; see `gimbal_gym.envs`
        /// and `gimbal_gym.vector`), synchronously or, with a `batch_size`, by `send`/`recv`.
        #[pyclass(name = "Batch", module = "gimbal_gym._core", frozen)]
        pub struct PyBatch {
            pub(super) batch: Mutex<Pool>,
            pub(super) num_envs: usize,
            pub(super) obs_dim: usize,
            pub(super) cfg: TaskConfig,
            $(#[doc = $doc] #[pyo3(get)] pub(super) $name: Slot<$ty>,)*
        }

        impl PyBatch {
            /// The batch with its output arrays (zero).
            pub(super) fn with_arrays(py: Python<'_>, batch: Pool, cfg: TaskConfig) -> Self {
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
            /// returns them: per info key of `want` the array the step wrote, lent (a copied column
            /// for the reward terms), and the key's mask, one all-true array shared by every key
            /// (`_core.INFO_SOURCES` order). A field no key asks for is not lent, and the next step
            /// writes its array in place. (Under the batch's lock, `guard`: see [`super::slot::copied`].)
            #[allow(unsafe_code)]
            pub(super) fn all_stepped_infos<'py>(&self, py: Python<'py>, guard: &MutexGuard<'_, Pool>, mut want: InfoKeys) -> PyResult<Bound<'py, PyDict>> {
                if want.none() {
                    return Ok(PyDict::new(py));
                }
                // (every key: a copy of a dict that has them all, in which setting a key replaces
                // its value in place, where a new dict would grow, and be rehashed, three times)
                let d = if want.every() { step_info_keys(py)?.copy()? } else { PyDict::new(py) };
                let mask = numpy::PyArray1::<bool>::from_vec(py, vec![true; self.num_envs]).into_any();
                // SAFETY: the lock is held (`guard`) and so is the GIL
                $(unsafe {
                    let keys = (pyo3::intern!(py, stringify!($name)), pyo3::intern!(py, concat!("_", stringify!($name))));
                    vector_info(py, &d, (&mask, &mut want), keys, $role, &self.$name, guard)?
                };)*
                Ok(d)
            }

            /// Env 0's step info as the single env returns it: per key of `want`, a Python float
            /// (or bool) per one-value field and reward term, a new 1-D array per row; `ended` (the
            /// step ended the episode): its statistics in `info["episode"]`. (Under the batch's
            /// lock, `guard`.)
            #[allow(unsafe_code)]
            pub(super) fn single_info<'py>(&self, py: Python<'py>, guard: &MutexGuard<'_, Pool>, ended: bool, mut want: InfoKeys) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                let episode = PyDict::new(py);
                // SAFETY: the lock is held (`guard`) and so is the GIL
                $(unsafe {
                    let arr = self.$name.get(py, guard);
                    match $role {
                        Role::Episode(key) if ended => {
                            let key = pyo3::types::PyString::intern(py, key);
                            single_info(py, (&episode, &mut InfoKeys::all()), &key, (Role::Info, $width, self.obs_dim), arr)?
                        }
                        role => single_info(py, (&d, &mut want), pyo3::intern!(py, stringify!($name)), (role, $width, self.obs_dim), arr)?,
                    }
                };)*
                if ended {
                    d.set_item(EPISODE_INFO, episode)?;
                }
                Ok(d)
            }

            /// Receive `k` envs (`fields` as [`Pool::recv_fields`]) into new arrays of `k` rows,
            /// one per buffer received, instead of the batch's own: their ids into `ids`, and
            /// the arrays by field name (the episode statistics only where they were copied,
            /// when one of the envs ended its episode). The batch's arrays are left as they
            /// were. (Under the batch's lock, `guard`.)
            #[allow(unsafe_code)]
            pub(super) fn recv_new<'py>(
                &self,
                py: Python<'py>,
                guard: &mut MutexGuard<'_, Pool>,
                k: usize,
                fields: RecvFields,
                ids: &mut Vec<usize>,
            ) -> PyResult<Bound<'py, PyDict>> {
                let d = self.obs_dim;
                let received = fields.buffers.union(RecvFields::always());
                let mut index = 0;
                // SAFETY: each new array is uninitialized memory of a plain numeric or bool type;
                // `recv_fields` writes rows `0..k` of every buffer it receives, which is all of
                // that buffer's array, before any of them is handed to Python, and an array it
                // did not write (the statistics when no env ended; any on an error) is dropped
                // unread. The slices point into the arrays' heap buffers, alive until the end.
                $(
                    let $name = received.contains(index).then(|| unsafe {
                        PyArrayDyn::<$ty>::new(py, $width.shape(k, d), false)
                    });
                    index += 1;
                )*
                let _ = index;
                let episode_copied = {
                    let mut out = OutputsMut {
                        $($name: match &$name {
                            Some(a) => unsafe { std::slice::from_raw_parts_mut(a.data(), a.len()) },
                            None => &mut [],
                        },)*
                    };
                    guard.recv_fields(k, &mut out, ids, fields).map_err(|e| errors::to_py(e, "recv"))?
                };
                let arrays = PyDict::new(py);
                $(
                    if let Some(a) = $name {
                        if episode_copied || !matches!($role, Role::Episode(_)) {
                            arrays.set_item(pyo3::intern!(py, stringify!($name)), a)?;
                        }
                    }
                )*
                Ok(arrays)
            }

            /// `f` of the output arrays as [`OutputsMut`]: each field's [`Slot::target`], the
            /// current array or, where a step lent that, a new one, which becomes current if `f`
            /// succeeds (else it is dropped: see `python/slot.rs` on failed writes). `whole`:
            /// `f` writes every row (a reset or step; a new array may start uninitialized), else
            /// some rows (a `recv`: a new array starts as a copy of the lent one).
            ///
            /// The arrays are this batch's own, created C-contiguous and writeable by
            /// `with_arrays` or `Slot::target`, and the batch writes them only here, under its lock
            /// (which every caller holds); lent arrays are never written again. So numpy's
            /// dynamic borrow tracking, whose sixteen borrows cost about 1.5 us a call, is not
            /// needed to keep these slices unique.
            pub(super) fn with_outputs<R>(
                &self,
                py: Python<'_>,
                guard: &mut MutexGuard<'_, Pool>,
                whole: bool,
                f: impl FnOnce(&mut Pool, &mut OutputsMut<'_>) -> PyResult<R>,
            ) -> PyResult<R> {
                // SAFETY: the lock is held throughout, and the targets' slices are gone (`out`
                // dropped) before any `install`
                #[allow(unsafe_code)]
                let ($($name,)*) = unsafe { ($(self.$name.target(py, guard, whole)?,)*) };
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
