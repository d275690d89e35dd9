//! What the native batch's bindings build from its output arrays, by the field table's roles
//! (`batch/fields.rs`): the actions read from numpy, the vector env's and the single env's step
//! infos and `info["episode"]`, the queries' arrays (the reset infos), the reset's
//! `plant_params`, the env ids of `send`/`recv` (`python/batch_arrays.rs` holds the class,
//! `python/batch.rs` its methods).

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use super::errors;
use super::slot::{Held, Slot};
use crate::batch::fields::{Field, Role, Width, RESULT_ROLES};
use crate::batch::outputs::QueryRow;
use crate::batch::{AutoReset, Pool};
use crate::task::reward::{N_TERMS, TERM_NAMES};

/// The autoreset mode named `name`.
pub(crate) fn autoreset_mode(name: &str) -> PyResult<AutoReset> {
    match name {
        "next_step" => Ok(AutoReset::NextStep),
        "same_step" => Ok(AutoReset::SameStep),
        "disabled" => Ok(AutoReset::Disabled),
        other => Err(errors::invalid_config(
            "autoreset_mode",
            &format!("unknown mode {other:?}"),
        )),
    }
}

/// Env ids from an int64 array (negative ones named as out of range).
pub(crate) fn env_ids(ids: &PyReadonlyArray1<'_, i64>, n: usize) -> PyResult<Vec<usize>> {
    let v = ids.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?;
    // (a plain loop into a vector of the right size: a collect of results grows its vector)
    let mut out = Vec::with_capacity(v.len());
    for (k, &i) in v.iter().enumerate() {
        let Ok(i) = usize::try_from(i) else {
            return Err(PyValueError::new_err(format!(
                "invalid `env_ids`: env_ids[{k}] = {i} is out of range (num_envs = {n})"
            )));
        };
        out.push(i);
    }
    Ok(out)
}

/// The error of actions of another shape than `(n, 2)` (`what`: "actions" or "action").
pub(crate) fn shape_error(what: &str, want: &str, shape: &[usize]) -> PyErr {
    let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
    let tail = if dims.len() == 1 { "," } else { "" };
    PyValueError::new_err(format!(
        "{what} must have shape {want}, got ({}{tail})",
        dims.join(", ")
    ))
}

/// The `(n, 2)` actions of `x` as float64 values in row-major order (a C-contiguous array is
/// read as a slice; others through an iterator), or its shape if it is another.
pub(crate) fn read_actions<T: numpy::Element + Copy + Into<f64>>(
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

/// The single env's action: a 1-D float32 or float64 numpy array of 2 (a ValueError naming its
/// shape otherwise), or a TypeError for anything else.
pub(crate) fn single_action(action: &Bound<'_, PyAny>) -> PyResult<[f64; 2]> {
    fn two<T: numpy::Element + Copy + Into<f64>>(x: &Bound<'_, PyArrayDyn<T>>) -> PyResult<[f64; 2]> {
        let r = x.readonly();
        let v = r.as_array();
        if v.shape() != [2] {
            return Err(shape_error("action", "(2,)", v.shape()));
        }
        Ok([v[[0]].into(), v[[1]].into()])
    }
    if let Ok(x) = action.cast::<PyArrayDyn<f32>>() {
        two(x)
    } else if let Ok(x) = action.cast::<PyArrayDyn<f64>>() {
        two(x)
    } else {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "step_single: action must be a float32 or float64 numpy array",
        ))
    }
}

/// `obj` as a numpy array of `T` (any shape and strides), or an error.
pub(crate) fn action_array<'a, 'py, T: numpy::Element>(
    obj: &'a Bound<'py, PyAny>,
) -> PyResult<&'a Bound<'py, PyArrayDyn<T>>> {
    Ok(obj.cast::<PyArrayDyn<T>>()?)
}

/// The `W` columns of the output array `src`, whose field has `shape` `(n, W)`, as new
/// numpy-owned 1-D arrays of `n` (strided copies, a pass per column over the rows as `[T; W]`:
/// numpy's `from_array` of a column view goes element by element through a dynamic iterator,
/// about twenty times slower); an error if `src` is no longer C-contiguous. The field's shape,
/// not the array's: Python may have reshaped the array in place, which keeps its `n * W`
/// elements in order.
/// SAFETY: as [`super::slot::copied`].
#[allow(unsafe_code)]
unsafe fn columns<'py, T: numpy::Element + Copy, const W: usize>(
    py: Python<'py>,
    src: &Bound<'py, PyArrayDyn<T>>,
    shape: &[usize],
) -> PyResult<[Bound<'py, PyArrayDyn<T>>; W]> {
    let n = shape[0];
    // SAFETY: see above; the slice does not outlive this call
    let from = unsafe { src.as_slice() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    let (rows, []) = from.as_chunks::<W>() else {
        return Err(PyValueError::new_err(format!(
            "an output array of {} elements has no {W} columns",
            from.len()
        )));
    };
    if shape.get(1) != Some(&W) || rows.len() != n {
        return Err(PyValueError::new_err(format!(
            "an output array of shape {shape:?} has no {W} columns"
        )));
    }
    // SAFETY: uninitialized memory of a plain numeric or bool type, written whole below before
    // anything can read it (the arrays are new: this is the one view of their elements)
    let out: [Bound<'py, PyArrayDyn<T>>; W] =
        std::array::from_fn(|_| unsafe { PyArrayDyn::<T>::new(py, numpy::ndarray::IxDyn(&[n]), false) });
    for (k, column) in out.iter().enumerate() {
        // SAFETY: as above: a new C-contiguous array of `n` elements
        let to = unsafe { std::slice::from_raw_parts_mut(column.data(), n) };
        for (v, row) in to.iter_mut().zip(rows) {
            *v = row[k];
        }
    }
    Ok(out)
}

/// Which step info keys a step's infos hold: bit `k` for key `k` of `fields::info_keys`
/// (`_core.INFO_KEYS`), read in that order by [`vector_info`] and [`single_info`], which go
/// through the fields in the table's order. Python passes the bits as an int, None for every key.
#[derive(Clone, Copy, Debug)]
pub(crate) struct InfoKeys {
    /// The keys' bits.
    bits: u64,
    /// The key the next [`InfoKeys::take`] answers for.
    next: usize,
}

/// How many keys the step infos have (`fields::info_keys`'s length, counted once).
fn n_info_keys() -> usize {
    static N: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *N.get_or_init(|| crate::batch::fields::info_keys().len())
}

impl InfoKeys {
    /// The keys of `bits` (None: every key), or an error naming a bit past the last key.
    pub(crate) fn new(bits: Option<u64>) -> PyResult<Self> {
        let n = n_info_keys();
        let every = (1u64 << n) - 1;
        let bits = bits.unwrap_or(every);
        if bits & !every != 0 {
            return Err(PyValueError::new_err(format!(
                "`info_keys`: bit {} names no step info key (there are {n})",
                (bits & !every).trailing_zeros()
            )));
        }
        Ok(Self { bits, next: 0 })
    }

    /// Every key (also for a dict of some fields' entries of their own: `info["episode"]`).
    pub(crate) fn all() -> Self {
        Self {
            bits: u64::MAX,
            next: 0,
        }
    }

    /// Every key is held.
    pub(crate) fn every(self) -> bool {
        let every = (1u64 << n_info_keys()) - 1;
        self.bits & every == every
    }

    /// No key is held.
    pub(crate) fn none(self) -> bool {
        self.bits == 0
    }

    /// Whether the next key is held (and on to the key after it).
    fn take(&mut self) -> bool {
        let held = self.bits >> self.next & 1 == 1;
        self.next += 1;
        held
    }
}

/// Add field `name`'s step-info entries (by its [`Role`]) to a vector env's info dict `d`: the
/// field's array, lent, or its columns copied (SAFETY: as [`super::slot::copied`]).
#[allow(unsafe_code)]
pub(crate) unsafe fn vector_info<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    (mask, want): (&Bound<'py, PyAny>, &mut InfoKeys),
    (name, mask_name): (&Bound<'py, PyString>, &Bound<'py, PyString>),
    role: Role,
    slot: &Slot<T>,
    held: Held<'_, '_>,
) -> PyResult<()> {
    match role {
        // (the guard reads the field's one key: it runs only for a field of role Info)
        Role::Info if want.take() => {
            d.set_item(name, slot.lend(py, held)?)?;
            d.set_item(mask_name, mask)
        }
        Role::Terms => {
            let held_terms: [bool; N_TERMS] = std::array::from_fn(|_| want.take());
            if !held_terms.contains(&true) {
                return Ok(());
            }
            // SAFETY: the caller's
            let cols = unsafe { columns::<T, N_TERMS>(py, slot.get(py, held), slot.shape())? };
            for (((key, mask_key), col), _) in term_keys(py).iter().zip(cols).zip(held_terms).filter(|t| t.1) {
                d.set_item(key.bind(py), col)?;
                d.set_item(mask_key.bind(py), mask)?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// Add field `name`'s entries for env 0 to a single env's info dict `d`: a Python float (or
/// bool) per one-value field and reward term, a new 1-D array of the row otherwise (row 0 of the
/// C-contiguous array is its first `width` elements; SAFETY: as [`super::slot::copied`]).
#[allow(unsafe_code)]
pub(crate) unsafe fn single_info<'py, T: numpy::Element + Copy + IntoPyObject<'py>>(
    py: Python<'py>,
    (d, want): (&Bound<'py, PyDict>, &mut InfoKeys),
    name: &Bound<'py, PyString>,
    (role, width, obs_dim): (Role, Width, usize),
    arr: &Bound<'py, PyArrayDyn<T>>,
) -> PyResult<()> {
    let held: [bool; N_TERMS] = match role {
        Role::Info => std::array::from_fn(|k| k == 0 && want.take()),
        Role::Terms => std::array::from_fn(|_| want.take()),
        _ => return Ok(()),
    };
    if !held.contains(&true) {
        return Ok(());
    }
    // SAFETY: the caller's; the slice does not outlive this call
    let all = unsafe { arr.as_slice() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    let row = &all[..width.per_env(obs_dim)];
    match (role, width) {
        (Role::Terms, _) => {
            for (k, (key, _)) in term_keys(py).iter().enumerate().filter(|(k, _)| held[*k]) {
                d.set_item(key.bind(py), row[k])?;
            }
            Ok(())
        }
        (_, Width::One) => d.set_item(name, row[0]),
        _ => d.set_item(name, numpy::PyArray1::from_slice(py, row)),
    }
}

/// Whether every flag of `v` is set, and whether any is: branch-free folds, which the compiler
/// vectorizes (`all` and `any` stop at the first answer and test one bool at a time, and the
/// common case reads every element anyway).
pub(crate) fn all_and_any(v: &[bool]) -> (bool, bool) {
    (v.iter().fold(true, |a, &b| a & b), v.iter().fold(false, |a, &b| a | b))
}

/// A dict of the vector env's step info keys and their masks (`fields::info_keys`, each key
/// followed by its mask, the order in which [`vector_info`] sets them), each holding None, made
/// once per process: the step's infos are a copy of it, whose values are then set. The values
/// are None, never a step's arrays: a held array would keep its slot's spare from being reused.
pub(crate) fn step_info_keys(py: Python<'_>) -> PyResult<&Bound<'_, PyDict>> {
    static KEYS: pyo3::sync::PyOnceLock<Py<PyDict>> = pyo3::sync::PyOnceLock::new();
    KEYS.get_or_try_init(py, || {
        let keys = PyDict::new(py);
        for (key, mask_key, _, _) in info_key_names(py) {
            keys.set_item(key.bind(py), py.None())?;
            keys.set_item(mask_key.bind(py), py.None())?;
        }
        Ok::<_, PyErr>(keys.unbind())
    })
    .map(|k| k.bind(py))
}

/// The step info keys, their masks' keys and where each key's value is (`fields::info_keys`:
/// the field's name, and the column of its row or the whole row), as Python strings made once
/// per process (a string made from a `&str` at every lookup is decoded and hashed each time).
type InfoKey = (Py<PyString>, Py<PyString>, Py<PyString>, Option<usize>);

fn info_key_names(py: Python<'_>) -> &[InfoKey] {
    static KEYS: pyo3::sync::PyOnceLock<Vec<InfoKey>> = pyo3::sync::PyOnceLock::new();
    KEYS.get_or_init(py, || {
        crate::batch::fields::info_keys()
            .into_iter()
            .map(|(key, field, column)| {
                let mask = PyString::intern(py, &format!("_{key}")).unbind();
                (
                    PyString::intern(py, &key).unbind(),
                    mask,
                    PyString::intern(py, field).unbind(),
                    column,
                )
            })
            .collect()
    })
}

/// The names of the fields of `fields::RESULT_ROLES`, in its order, as Python strings made once
/// per process.
fn result_names(py: Python<'_>) -> &[Py<PyString>; RESULT_ROLES.len()] {
    use crate::batch::fields::FIELDS;
    static NAMES: pyo3::sync::PyOnceLock<[Py<PyString>; RESULT_ROLES.len()]> = pyo3::sync::PyOnceLock::new();
    NAMES.get_or_init(py, || {
        // (every role has one field: the field table's test)
        RESULT_ROLES.map(|r| PyString::intern(py, FIELDS.iter().find(|f| f.role == r).map_or("", |f| f.name)).unbind())
    })
}

/// The vector env's results of a `recv` into new arrays (`Batch.recv_arrays`'s `arrays`, `k`
/// rows) in the common case, every env received having stepped and none having ended (nor,
/// under SAME_STEP, having a final observation): `[obs, reward, terminated, truncated, infos]`,
/// the infos of the keys of `want` being the received arrays themselves (the caller's), a reward
/// term a copied column, and one all-true mask shared by every key, as `_outputs.step_infos`
/// builds them from the same arrays. `None` otherwise (the vector env assembles those with its
/// masks), or when a key's array was not received.
pub(crate) fn recv_results<'py>(
    py: Python<'py>,
    arrays: &Bound<'py, PyDict>,
    k: usize,
    mut want: InfoKeys,
) -> PyResult<Option<[Bound<'py, PyAny>; 5]>> {
    let get = |name: &Bound<'py, PyString>| arrays.get_item(name);
    let flags = |name: &Bound<'py, PyString>| -> PyResult<Option<(bool, bool)>> {
        let Some(a) = get(name)? else { return Ok(None) };
        let a = a.cast_into::<PyArrayDyn<bool>>()?;
        // SAFETY: a new array of `recv_arrays`, which nothing but `arrays` holds yet, read with
        // the GIL held and no Python code run meanwhile (numpy's borrow tracking, which a
        // `readonly` view takes, costs more than the read)
        #[allow(unsafe_code)]
        let v = unsafe { a.as_slice() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Some(all_and_any(v)))
    };
    let all = |name| flags(name).map(|f| f.map(|f| f.0));
    let any = |name| flags(name).map(|f| f.is_some_and(|f| f.1));
    let [obs, reward, terminated, truncated, stepped, has_final, _] = result_names(py).each_ref().map(|k| k.bind(py));
    if all(stepped)? != Some(true) || any(terminated)? || any(truncated)? || any(has_final)? {
        return Ok(None);
    }
    let (Some(obs), Some(reward), Some(terminated), Some(truncated)) =
        (get(obs)?, get(reward)?, get(terminated)?, get(truncated)?)
    else {
        return Ok(None);
    };
    // (every key: a copy of the dict that has them all, as `all_stepped_infos`')
    let infos = if want.every() {
        step_info_keys(py)?.copy()?
    } else {
        PyDict::new(py)
    };
    if !want.none() {
        let mask = numpy::PyArray1::<bool>::from_vec(py, vec![true; k]).into_any();
        let mut terms: Option<[Bound<'py, PyArrayDyn<f64>>; N_TERMS]> = None;
        for (key, mask_key, field, column) in info_key_names(py) {
            if !want.take() {
                continue;
            }
            let Some(a) = get(field.bind(py))? else { return Ok(None) };
            let value = match column {
                None => a,
                Some(c) => {
                    if terms.is_none() {
                        let a = a.cast_into::<PyArrayDyn<f64>>()?;
                        // SAFETY: the array is new and the caller's; nothing writes it while the
                        // GIL is held
                        #[allow(unsafe_code)]
                        let cols = unsafe { columns::<f64, N_TERMS>(py, &a, &[k, N_TERMS])? };
                        terms = Some(cols);
                    }
                    match terms.as_ref().and_then(|t| t.get(*c)) {
                        Some(col) => col.clone().into_any(),
                        None => return Ok(None),
                    }
                }
            };
            infos.set_item(key.bind(py), value)?;
            infos.set_item(mask_key.bind(py), &mask)?;
        }
    }
    Ok(Some([obs, reward, terminated, truncated, infos.into_any()]))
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

/// The array of query `q` (`Batch.query`): the rows of the envs `ids` (none in flight), shape
/// `(len(ids), width)`, int64 or float64 as the query's dtype.
pub(crate) fn query_array<'py>(py: Python<'py>, pool: &Pool, q: &Field, ids: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    let w = q.width.per_env(pool.obs_dim());
    let (mut ints, mut floats) = (Vec::new(), Vec::new());
    for &i in ids {
        let row = pool.query_row(q, i).map_err(|e| errors::to_py(e, "query"))?;
        match row {
            Some(QueryRow::I64(r)) => ints.extend(r),
            Some(QueryRow::F64(r)) => floats.extend(r),
            None => return Err(PyValueError::new_err(format!("`{}` is not a query", q.name))),
        }
    }
    let shape = (ids.len(), w);
    let err = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
    Ok(if q.dtype == "int64" {
        numpy::PyArray2::from_owned_array(py, numpy::ndarray::Array2::from_shape_vec(shape, ints).map_err(err)?)
            .into_any()
    } else {
        numpy::PyArray2::from_owned_array(py, numpy::ndarray::Array2::from_shape_vec(shape, floats).map_err(err)?)
            .into_any()
    })
}

/// A reset's option `q` (`plant_params`) as `n x width` values in row-major order, or an error
/// naming it if the array has another shape.
pub(crate) fn reset_option(
    q: &Field,
    values: &PyReadonlyArray2<'_, f64>,
    n: usize,
    obs_dim: usize,
) -> PyResult<Vec<f64>> {
    let w = q.width.per_env(obs_dim);
    if values.shape() != [n, w] {
        return Err(PyValueError::new_err(format!(
            "`{}` must have shape ({n}, {w}), got {:?}",
            q.name,
            values.shape()
        )));
    }
    Ok(values.as_array().iter().copied().collect())
}
