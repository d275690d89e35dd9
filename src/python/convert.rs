//! The converters the bindings share: Python values to JSON ([`to_json_value`]) and JSON back to
//! Python objects ([`json_to_py`], [`value_to_py`]), and the conversion of a core error into its
//! Python exception that `?` applies (`impl From<GimbalError> for PyErr`, and [`Context`] for one
//! with a context prefix), both through [`errors::to_py`].

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

use super::errors;
use crate::error::GimbalError;

impl From<GimbalError> for PyErr {
    /// The Python exception of `e` (see [`errors::to_py`]), with no context prefix.
    fn from(e: GimbalError) -> Self {
        errors::to_py(e, "")
    }
}

/// `result.context("sample")?`: a core error as its Python exception, the message prefixed by
/// the context (`"sample: ..."`), as [`errors::to_py`] does.
pub(crate) trait Context<T> {
    /// Map the error with `context` as the message's prefix.
    fn context(self, context: &str) -> PyResult<T>;
}

impl<T> Context<T> for crate::Result<T> {
    fn context(self, context: &str) -> PyResult<T> {
        self.map_err(|e| errors::to_py(e, context))
    }
}

/// JSON text as Python objects (via the json module, so floats round-trip exactly).
pub(crate) fn json_to_py<'py>(py: Python<'py>, s: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (s,))
}

/// A JSON value as Python objects (via the json module, so floats round-trip exactly).
pub(crate) fn value_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    json_to_py(py, &v.to_string())
}

/// Convert a Python value into JSON, naming the path of a value that cannot be represented:
/// the one converter of every Python object the bindings read (configurations, and the nested
/// sequences that [`super::arrays`] reads as numbers). It takes `None`, bools, ints (and
/// `__index__`), floats (and `__float__`), strings, dicts with string keys, lists, tuples, numpy
/// arrays, objects with `__array__` (through `numpy.asarray`) and objects with `tolist`. It is
/// bounded ([`MAX_DEPTH`] levels, [`MAX_ELEMENTS`] values) and cycle-safe (a container that
/// contains itself is an error naming where), so no input can exhaust the stack or the memory.
pub(crate) fn to_json_value(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    Walk::default().value(obj, path, 0)
}

/// The deepest nesting of dicts and lists a value may have (real configurations are about 5
/// deep, arrays 2).
pub(crate) const MAX_DEPTH: usize = 64;

/// The most values (leaves and containers) one conversion reads: larger inputs are numpy
/// arrays, which the array readers take without converting element by element.
pub(crate) const MAX_ELEMENTS: usize = 1 << 24;

/// One conversion's state: the containers on the current path (for cycles) and the count.
#[derive(Default)]
struct Walk {
    open: Vec<usize>,
    elements: usize,
}

impl Walk {
    fn value(&mut self, obj: &Bound<'_, PyAny>, path: &str, depth: usize) -> PyResult<Value> {
        if depth > MAX_DEPTH {
            return Err(errors::invalid_config(
                path_or(path, "value"),
                &format!("nested deeper than {MAX_DEPTH} levels"),
            ));
        }
        self.elements += 1;
        if self.elements > MAX_ELEMENTS {
            return Err(errors::invalid_config(
                path_or(path, "value"),
                &format!("more than {MAX_ELEMENTS} values (pass a numpy array)"),
            ));
        }
        if obj.is_none() {
            return Ok(Value::Null);
        }
        if let Ok(d) = obj.cast::<PyDict>() {
            return self.inside(obj, path, |w| {
                let mut m = Map::new();
                for (k, v) in d.iter() {
                    let key: String = k
                        .extract()
                        .map_err(|_| errors::invalid_config(path_or(path, "key"), "dict keys must be strings"))?;
                    let sub = if path.is_empty() {
                        key.clone()
                    } else {
                        format!("{path}.{key}")
                    };
                    m.insert(key, w.value(&v, &sub, depth + 1)?);
                }
                Ok(Value::Object(m))
            });
        }
        if obj.is_instance_of::<PyBool>() {
            // numeric fields reject it when the config is parsed, naming the field
            return Ok(Value::Bool(obj.extract()?));
        }
        if obj.is_instance_of::<PyString>() {
            return Ok(Value::String(obj.extract()?));
        }
        if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
            return self.inside(obj, path, |w| {
                let mut out = Vec::new();
                for (i, item) in obj.try_iter()?.enumerate() {
                    out.push(w.value(&item?, &format!("{path}[{i}]"), depth + 1)?);
                }
                Ok(Value::Array(out))
            });
        }
        let is_array = obj.cast::<numpy::PyUntypedArray>().is_ok();
        let is_float = obj.is_instance_of::<PyFloat>();
        if !is_array && !is_float && obj.hasattr("dtype")? {
            // a numpy scalar: a bool is a bool (not the 1.0 its __float__ gives), a complex refused
            // (its __float__ drops the imaginary part)
            let kind: Option<String> = obj.getattr("dtype")?.getattr("kind")?.extract().ok();
            match kind.as_deref() {
                Some("b") => return Ok(Value::Bool(obj.call_method0("item")?.extract()?)),
                Some("c") => {
                    return Err(PyTypeError::new_err(format!(
                        "`{}`: a complex value cannot be used",
                        path_or(path, "value")
                    )))
                }
                _ => {}
            }
        }
        if !is_array
            && !is_float
            && (obj.is_instance_of::<PyInt>() || (obj.hasattr("__index__")? && !obj.hasattr("__len__")?))
        {
            // integers stay integers (counts such as accel_window are unsigned integers)
            if let Ok(i) = obj.extract::<i64>() {
                return Ok(Value::Number(i.into()));
            }
            if let Ok(u) = obj.extract::<u64>() {
                return Ok(Value::Number(u.into()));
            }
            return Err(errors::invalid_config(path_or(path, "value"), "integer too large"));
        }
        if !is_array && (is_float || obj.hasattr("__float__")? && !obj.hasattr("__len__")?) {
            let x: f64 = obj
                .extract()
                .or_else(|_| obj.call_method0("__float__")?.extract())
                .map_err(|e| {
                    errors::invalid_config(path_or(path, "value"), &format!("not representable as a float: {e}"))
                })?;
            return Number::from_f64(x)
                .map(Value::Number)
                .ok_or_else(|| errors::non_finite(path_or(path, "value")));
        }
        // arrays and array-likes: their values as nested lists (new objects, so no cycle here)
        let listed = if is_array || obj.hasattr("tolist")? {
            obj.call_method0("tolist")?
        } else if obj.hasattr("__array__")? {
            obj.py()
                .import("numpy")?
                .call_method1("asarray", (obj,))?
                .call_method0("tolist")?
        } else {
            return Err(PyTypeError::new_err(format!(
                "`{}`: cannot use a value of type {}",
                path_or(path, "value"),
                obj.get_type().name()?
            )));
        };
        if listed.is(obj) {
            return Err(errors::invalid_config(
                path_or(path, "value"),
                "tolist() returned the object itself",
            ));
        }
        self.inside(obj, path, |w| w.value(&listed, path, depth + 1))
    }

    /// Convert a container with `f`, refusing one already open on the path (a cycle).
    fn inside(
        &mut self,
        obj: &Bound<'_, PyAny>,
        path: &str,
        f: impl FnOnce(&mut Self) -> PyResult<Value>,
    ) -> PyResult<Value> {
        let id = obj.as_ptr() as usize;
        if self.open.contains(&id) {
            return Err(errors::invalid_config(
                path_or(path, "value"),
                &format!("self-referential: it contains itself (so it is nested deeper than {MAX_DEPTH} levels)"),
            ));
        }
        self.open.push(id);
        let r = f(self);
        self.open.pop();
        r
    }
}

fn path_or<'a>(path: &'a str, default: &'a str) -> &'a str {
    if path.is_empty() {
        default
    } else {
        path
    }
}

/// `m`'s guard, waiting with the GIL released (so that a holder on another Python thread can
/// finish) instead of failing; a poisoned lock is recovered, as a batch or a pool changes its
/// state only after its checks pass (a panic cannot leave it half-stepped).
pub(crate) fn lock_waiting<'a, T>(py: pyo3::Python<'_>, m: &'a std::sync::Mutex<T>) -> std::sync::MutexGuard<'a, T> {
    loop {
        match m.try_lock() {
            Ok(g) => return g,
            Err(std::sync::TryLockError::Poisoned(p)) => return p.into_inner(),
            Err(std::sync::TryLockError::WouldBlock) => {
                py.detach(|| std::thread::sleep(std::time::Duration::from_micros(50)))
            }
        }
    }
}

/// An env's true state `[psi, psi_dot, theta, theta_dot]`, time and reference `[az, el]` (zeros
/// before its first reset): what the bindings' `snapshot(i)` returns for rendering.
pub(crate) fn env_snapshot(e: &crate::task::Env) -> (Vec<f64>, f64, Vec<f64>) {
    match e.plant() {
        Some(p) => {
            let s = p.signals();
            let r = e.references().eval(s.t);
            (s.state.to_array().to_vec(), s.t, vec![r[0].pos, r[1].pos])
        }
        None => (vec![0.0; 4], 0.0, vec![0.0; 2]),
    }
}
