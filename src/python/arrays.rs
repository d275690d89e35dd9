//! Reading numeric inputs: numpy float64 arrays (C-contiguous) or nested sequences of numbers,
//! one sample `(width,)` or a batch `(N, width)`, checked for shape, dtype, layout and finiteness.
//! Anything but a numpy array goes through the one bounded, cycle-safe converter
//! ([`super::convert::to_json_value`]): lists, tuples, objects with `__array__` or `tolist`.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyString};
use serde_json::Value;

use super::convert::to_json_value;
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

fn not_numbers(name: &str, width: usize, v: &Value) -> PyErr {
    let kind = match v {
        Value::Bool(_) => return PyTypeError::new_err(format!("`{name}` must contain numbers, not bools")),
        Value::Null => "None",
        Value::String(_) => "a string",
        Value::Object(_) => "a dict",
        Value::Array(_) => "a nested sequence",
        Value::Number(_) => "a number",
    };
    PyTypeError::new_err(format!(
        "`{name}` must be a float64 array or a sequence of numbers of shape ({width},) or (N, {width}), got {kind}"
    ))
}

fn number_row(items: &[Value], name: &str, width: usize, out: &mut Vec<f64>) -> PyResult<()> {
    for v in items {
        match v.as_f64() {
            Some(x) if v.is_number() => out.push(x),
            _ => return Err(not_numbers(name, width, v)),
        }
    }
    Ok(())
}

/// The numbers of a converted value: a list of `width` numbers, or a list of such lists.
fn numbers(v: &Value, name: &str, width: usize) -> PyResult<Rows> {
    let Value::Array(items) = v else {
        return Err(not_numbers(name, width, v));
    };
    if items.first().is_some_and(Value::is_array) {
        let mut data = Vec::new();
        for row in items {
            let Value::Array(r) = row else {
                return Err(not_numbers(name, width, row));
            };
            if r.len() != width {
                return Err(shape_error(name, width, &format!("rows of length {}", r.len())));
            }
            number_row(r, name, width, &mut data)?;
        }
        return Ok(Rows {
            data,
            width,
            batch: Some(items.len()),
        });
    }
    let mut data = Vec::with_capacity(items.len());
    number_row(items, name, width, &mut data)?;
    if data.len() != width {
        return Err(shape_error(name, width, &format!("({},)", data.len())));
    }
    Ok(Rows {
        data,
        width,
        batch: None,
    })
}

/// Whether `obj` is read as a sequence (not a scalar): a list, a tuple, or an array-like.
pub(crate) fn is_sequence(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(obj.is_instance_of::<pyo3::types::PyList>()
        || obj.is_instance_of::<pyo3::types::PyTuple>()
        || obj.cast::<PyUntypedArray>().is_ok()
        || (!obj.is_instance_of::<PyString>() && (obj.hasattr("__array__")? || obj.hasattr("tolist")?)))
}

/// Read `obj` as one sample `(width,)` or a batch `(N, width)` of finite float64 values.
pub(crate) fn rows(obj: &Bound<'_, PyAny>, name: &str, width: usize) -> PyResult<Rows> {
    let r = any_rows(obj, name, width)?;
    if let Some(i) = r.data.iter().position(|v| !v.is_finite()) {
        let field = match r.batch {
            None => format!("{name}[{i}]"),
            Some(_) => format!("{name}[{}, {}]", i / width, i % width),
        };
        return Err(errors::non_finite(&field));
    }
    Ok(r)
}

/// As [`rows`], a numpy array's values not checked: a step's actions, which the pool checks (a
/// NaN in the row of an env that the step resets is ignored: `batch/actions.rs`). A sequence's
/// values are checked all the same (its conversion refuses a non-finite number); the envs turn
/// one into an array first.
pub(crate) fn any_rows(obj: &Bound<'_, PyAny>, name: &str, width: usize) -> PyResult<Rows> {
    Ok(if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        let dtype = arr.dtype();
        if !dtype.is_equiv_to(&numpy::dtype::<f64>(obj.py())) {
            return Err(PyTypeError::new_err(format!(
                "`{name}` must have dtype float64, got {}; convert with np.asarray(x, dtype=np.float64)",
                dtype.str()?
            )));
        }
        let batch = match arr.shape() {
            [w] if *w == width => None,
            [n, w] if *w == width => Some(*n),
            // (the shape is formatted only here: a step's actions pass this test at every call)
            shape => return Err(shape_error(name, width, &format!("{shape:?}"))),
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
        if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBool>() || !is_sequence(obj)? {
            return Err(PyTypeError::new_err(format!(
                "`{name}` must be a float64 array or a sequence of numbers, got {}",
                obj.get_type().name()?
            )));
        }
        numbers(&to_json_value(obj, name)?, name, width)?
    })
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
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBool>() || !is_sequence(obj)? {
        return Err(PyTypeError::new_err(format!(
            "`{name}` must be a 1-D float64 array or a sequence of numbers"
        )));
    }
    match to_json_value(obj, name)? {
        Value::Array(items) => {
            let mut v = Vec::with_capacity(items.len());
            number_row(&items, name, items.len(), &mut v)?;
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(errors::non_finite(&format!("{name}[{i}]")));
            }
            Ok(v)
        }
        other => Err(PyTypeError::new_err(format!(
            "`{name}` must be a 1-D float64 array or a sequence of numbers, got {}",
            match other {
                Value::Object(_) => "a dict",
                _ => "a scalar",
            }
        ))),
    }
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

/// An integer argument `name` in `lo..=hi`: a bool or a non-integer is a `TypeError`, a value
/// out of range an `InvalidConfigError` (a `ValueError`), both naming the argument and the range (pyo3's own conversion
/// raises an `OverflowError` naming neither).
pub(crate) fn int_in(obj: &Bound<'_, PyAny>, name: &str, lo: u64, hi: u64) -> PyResult<u64> {
    let range = format!("an int in [{lo}, {hi}]");
    if obj.is_instance_of::<PyBool>() || !(obj.is_instance_of::<pyo3::types::PyInt>() || obj.hasattr("__index__")?) {
        let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        return Err(PyTypeError::new_err(format!("`{name}` must be {range}, got {kind}")));
    }
    let i: i128 = obj
        .extract()
        .map_err(|_| errors::invalid_config(name, &format!("must be {range}, got {obj}")))?;
    if i < i128::from(lo) || i > i128::from(hi) {
        return Err(errors::invalid_config(name, &format!("must be {range}, got {i}")));
    }
    #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
    Ok(i as u64)
}

/// `from_py_with` readers of the bindings' count arguments, each naming its argument.
macro_rules! count_args {
    ($($(#[$doc:meta])* $f:ident: $name:literal in $lo:literal..=$hi:expr;)*) => {$(
        $(#[$doc])*
        pub(crate) fn $f(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
            #[allow(clippy::cast_possible_truncation)]
            int_in(obj, $name, $lo, $hi as u64).map(|v| v as usize)
        }
    )*};
}

count_args! {
    /// `episodes` of `nn.dataset`.
    episodes_arg: "episodes" in 1..=(1 << 24);
    /// `decimate` of `nn.dataset`.
    decimate_arg: "decimate" in 1..=(1 << 24);
    /// `max_evals` of `controllers.tune`.
    max_evals_arg: "max_evals" in 1..=(1 << 24);
    /// `num_envs` of `raw_throughput`.
    num_envs_arg: "num_envs" in 1..=crate::batch::MAX_ENVS;
    /// `num_threads` of `raw_throughput`.
    num_threads_arg: "num_threads" in 1..=1024;
    /// `steps` of `raw_throughput`.
    steps_arg: "steps" in 1..=(1u64 << 40);
}

/// `episode` of `Plant.reset`: None (the next one) or an int in [0, 2**64).
pub(crate) fn optional_episode_arg(obj: &Bound<'_, PyAny>) -> PyResult<Option<u64>> {
    if obj.is_none() {
        return Ok(None);
    }
    u64_arg(obj, "episode").map(Some)
}

/// `sizes` of `nn.MLP`: a sequence of at least two layer widths, each an int in [1, 2**20].
pub(crate) fn sizes_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    const MAX_WIDTH: u64 = 1 << 20;
    if !is_sequence(obj)? {
        return Err(PyTypeError::new_err(format!(
            "`sizes` must be a sequence of ints in [1, {MAX_WIDTH}], got {}",
            obj.get_type().name()?
        )));
    }
    let Value::Array(items) = to_json_value(obj, "sizes")? else {
        return Err(PyTypeError::new_err("`sizes` must be a sequence of ints"));
    };
    items
        .iter()
        .enumerate()
        .map(|(i, v)| match v.as_u64() {
            Some(w) if (1..=MAX_WIDTH).contains(&w) => Ok(w as usize),
            _ => Err(errors::invalid_config(
                &format!("sizes[{i}]"),
                &format!("must be an int in [1, {MAX_WIDTH}], got {v}"),
            )),
        })
        .collect()
}

/// `coverage_deg` of `nn.dataset`: a sequence of finite amplitudes (degrees).
pub(crate) fn coverage_deg_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    vector(obj, "coverage_deg")
}
