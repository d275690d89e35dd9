//! Reading numeric inputs: numpy float64 arrays (C-contiguous) or nested sequences of numbers,
//! one sample `(width,)` or a batch `(N, width)`, checked for shape, dtype, layout and finiteness.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyString};

use super::errors;

/// Row-major values of one sample or a batch.
#[derive(Clone, Debug)]
pub(crate) struct Rows {
    pub data: Vec<f64>,
    pub width: usize,
    /// `None` for a single sample `(width,)`, `Some(n)` for `(n, width)`.
    pub batch: Option<usize>,
}

impl Rows {
    /// The `k`-th row (a single sample broadcasts to every `k`).
    pub fn row(&self, k: usize) -> &[f64] {
        match self.batch {
            None => &self.data[..self.width],
            Some(_) => &self.data[k * self.width..(k + 1) * self.width],
        }
    }
    /// A single row of zeros.
    pub fn zeros(width: usize) -> Self {
        Self {
            data: vec![0.0; width],
            width,
            batch: None,
        }
    }
}

fn shape_error(name: &str, width: usize, got: &str) -> PyErr {
    PyValueError::new_err(format!(
        "`{name}` must have shape ({width},) or (N, {width}), got {got}"
    ))
}

/// True when a list/tuple (or a list of lists) holds a bool.
fn contains_bool(obj: &Bound<'_, PyAny>) -> bool {
    let Ok(it) = obj.try_iter() else { return false };
    for item in it.flatten() {
        if item.is_instance_of::<PyBool>() {
            return true;
        }
        if (item.is_instance_of::<pyo3::types::PyList>() || item.is_instance_of::<pyo3::types::PyTuple>())
            && contains_bool(&item)
        {
            return true;
        }
    }
    false
}

/// Read `obj` as one sample `(width,)` or a batch `(N, width)` of finite float64 values.
pub(crate) fn rows(obj: &Bound<'_, PyAny>, name: &str, width: usize) -> PyResult<Rows> {
    let r = if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        let dtype = arr.dtype();
        if !dtype.is_equiv_to(&numpy::dtype::<f64>(obj.py())) {
            return Err(PyTypeError::new_err(format!(
                "`{name}` must have dtype float64, got {}; convert with np.asarray(x, dtype=np.float64)",
                dtype.str()?
            )));
        }
        let shape = arr.shape().to_vec();
        let got = format!("{shape:?}");
        let batch = match shape.as_slice() {
            [w] if *w == width => None,
            [n, w] if *w == width => Some(*n),
            _ => return Err(shape_error(name, width, &got)),
        };
        if !arr.is_c_contiguous() {
            return Err(PyValueError::new_err(format!(
                "`{name}` must be C-contiguous (got a Fortran-ordered or strided view); use np.ascontiguousarray"
            )));
        }
        let typed = arr.cast::<PyArrayDyn<f64>>()?;
        let ro = typed.try_readonly()?;
        let data = ro
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("`{name}`: {e}")))?
            .to_vec();
        Rows { data, width, batch }
    } else {
        if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBool>() {
            return Err(PyTypeError::new_err(format!(
                "`{name}` must be a float64 array or a sequence of numbers, got {}",
                obj.get_type().name()?
            )));
        }
        if contains_bool(obj) {
            return Err(PyTypeError::new_err(format!(
                "`{name}` must contain numbers, not bools"
            )));
        }
        if let Ok(v) = obj.extract::<Vec<f64>>() {
            if v.len() != width {
                return Err(shape_error(name, width, &format!("({},)", v.len())));
            }
            Rows {
                data: v,
                width,
                batch: None,
            }
        } else if let Ok(vv) = obj.extract::<Vec<Vec<f64>>>() {
            if let Some(bad) = vv.iter().find(|r| r.len() != width) {
                return Err(shape_error(name, width, &format!("rows of length {}", bad.len())));
            }
            let n = vv.len();
            Rows {
                data: vv.into_iter().flatten().collect(),
                width,
                batch: Some(n),
            }
        } else {
            return Err(PyTypeError::new_err(format!(
                "`{name}` must be a float64 array or a sequence of numbers of shape ({width},) or (N, {width}), got {}",
                obj.get_type().name()?
            )));
        }
    };
    if let Some(i) = r.data.iter().position(|v| !v.is_finite()) {
        let field = match r.batch {
            None => format!("{name}[{i}]"),
            Some(_) => format!("{name}[{}, {}]", i / width, i % width),
        };
        return Err(errors::non_finite(&field));
    }
    Ok(r)
}

/// Read a 1-D float64 array (C-contiguous) or a sequence of numbers of any length.
pub(crate) fn vector(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        let n = arr.shape().to_vec();
        if n.len() != 1 {
            return Err(PyValueError::new_err(format!("`{name}` must be 1-D, got shape {n:?}")));
        }
        return Ok(rows(&obj.call_method1("reshape", ((n[0], 1usize),))?, name, 1)?.data);
    }
    let v: Vec<f64> = obj
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("`{name}` must be a 1-D float64 array or a sequence of numbers")))?;
    Ok(v)
}

/// Read a single sample `(width,)` (a batch is an error).
pub(crate) fn single(obj: &Bound<'_, PyAny>, name: &str, width: usize) -> PyResult<Vec<f64>> {
    let r = rows(obj, name, width)?;
    if r.batch.is_some() {
        return Err(PyValueError::new_err(format!(
            "`{name}` must have shape ({width},) here, got a batch"
        )));
    }
    Ok(r.data)
}

/// The common batch size of several inputs (single samples broadcast); `None` if all are single.
pub(crate) fn common_batch(inputs: &[(&str, &Rows)]) -> PyResult<Option<usize>> {
    let mut n: Option<(usize, &str)> = None;
    for (name, r) in inputs {
        if let Some(b) = r.batch {
            match n {
                None => n = Some((b, name)),
                Some((m, first)) if m != b => {
                    return Err(PyValueError::new_err(format!(
                        "batch sizes differ: `{first}` has {m} rows but `{name}` has {b}"
                    )))
                }
                _ => {}
            }
        }
    }
    Ok(n.map(|(b, _)| b))
}

/// A numpy array of shape `(width,)` for a single sample or `(n, width)` for a batch.
pub(crate) fn output<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    width: usize,
    batch: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    match batch {
        None => Ok(data.into_pyarray(py).into_any()),
        Some(n) => {
            let a = Array2::from_shape_vec((n, width), data).map_err(|e| PyValueError::new_err(e.to_string()))?;
            Ok(a.into_pyarray(py).into_any())
        }
    }
}

/// A non-negative integer argument `name` that fits in 64 bits (seeds, env indices, episodes):
/// a negative or too large one is a `ValueError` that names the argument and the range (pyo3's
/// own conversion raises an `OverflowError` naming neither).
fn u64_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<u64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "`{name}` must be an int in [0, 2**64), got a bool"
        )));
    }
    let i: i128 = obj.extract().map_err(|_| {
        let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        pyo3::exceptions::PyTypeError::new_err(format!("`{name}` must be an int in [0, 2**64), got {kind}"))
    })?;
    u64::try_from(i)
        .map_err(|_| pyo3::exceptions::PyValueError::new_err(format!("`{name}` must be an int in [0, 2**64), got {i}")))
}

/// `seed` (see [`u64_arg`]).
pub(crate) fn seed_arg(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    u64_arg(obj, "seed")
}
/// `env_index` (see [`u64_arg`]).
pub(crate) fn env_index_arg(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    u64_arg(obj, "env_index")
}
/// `episode` (see [`u64_arg`]).
pub(crate) fn episode_arg(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    u64_arg(obj, "episode")
}
