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
use crate::batch::fields::{Field, Role, Width};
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

/// Add field `name`'s step-info entries (by its [`Role`]) to a vector env's info dict `d`: the
/// field's array, lent, or its columns copied (SAFETY: as [`super::slot::copied`]).
#[allow(unsafe_code)]
pub(crate) unsafe fn vector_info<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    mask: &Bound<'py, PyAny>,
    (name, mask_name): (&Bound<'py, PyString>, &Bound<'py, PyString>),
    role: Role,
    slot: &Slot<T>,
    held: Held<'_, '_>,
) -> PyResult<()> {
    match role {
        Role::Info => {
            d.set_item(name, slot.lend(py, held)?)?;
            d.set_item(mask_name, mask)
        }
        Role::Terms => {
            let arr = slot.get(py, held);
            for (k, (key, mask_key)) in term_keys(py).iter().enumerate() {
                // SAFETY: the caller's
                d.set_item(key.bind(py), unsafe { column(py, arr, slot.shape(), k)? })?;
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
    d: &Bound<'py, PyDict>,
    name: &Bound<'py, PyString>,
    (role, width, obs_dim): (Role, Width, usize),
    arr: &Bound<'py, PyArrayDyn<T>>,
) -> PyResult<()> {
    if !matches!(role, Role::Info | Role::Terms) {
        return Ok(());
    }
    // SAFETY: the caller's; the slice does not outlive this call
    let all = unsafe { arr.as_slice() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    let row = &all[..width.per_env(obs_dim)];
    match (role, width) {
        (Role::Terms, _) => {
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
