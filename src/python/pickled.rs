//! The pickled form of `Controller` and `Plant`: one JSON text, `{"version": 2, ...}`, holding
//! what rebuilds the object (its configuration) and its state (`Controller::state`,
//! `Plant::state`), whose size does not grow as the object runs.

use pyo3::prelude::*;
use pyo3::types::PyString;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{Map, Value};

use super::errors;

/// The version of the pickled form. Version 1 (gimbal-gym before it, a replay log of every
/// call) is not read.
pub(crate) const PICKLE_VERSION: u64 = 2;

/// `state` as JSON, checked to read back as the same value: a state that would not (a NaN or an
/// infinity, which JSON cannot hold: what absurd inputs or a diverged step leave behind, from
/// which no step succeeds again) is refused here rather than pickled into something that cannot
/// be unpickled.
pub(crate) fn state_value<T: Serialize + DeserializeOwned + PartialEq>(state: &T, what: &str) -> PyResult<Value> {
    let v = serde_json::to_value(state).map_err(|e| errors::invalid_config("state", &e.to_string()))?;
    match serde_json::from_value::<T>(v.clone()) {
        Ok(back) if back == *state => Ok(v),
        _ => Err(pyo3::exceptions::PyValueError::new_err(format!(
            "this {what} cannot be pickled: its state is not finite (NaN or infinite, left by absurd inputs or a diverged step); reset() it first"
        ))),
    }
}

/// The pickled text of `head` (an object; the version is added).
pub(crate) fn dump(mut head: Map<String, Value>) -> String {
    head.insert("version".into(), PICKLE_VERSION.into());
    Value::Object(head).to_string()
}

/// The object of a pickled text `state` of a `what` ("Controller", "Plant"): a JSON object of
/// this version, or a clear error saying what it is instead.
pub(crate) fn load(state: &Bound<'_, PyAny>, what: &str) -> PyResult<Map<String, Value>> {
    let bad = |why: &str| errors::invalid_config("state", &format!("not a pickled {what}: {why}"));
    if !state.is_instance_of::<PyString>() {
        let older = state.cast::<pyo3::types::PyTuple>().is_ok_and(|t| t.len() == 2);
        return Err(bad(if older {
            "a (text, bytes) pair is the replay log of gimbal-gym's pickle version 1, which this version no longer reads"
        } else {
            "expected the JSON text of its state"
        }));
    }
    let text: String = state.extract()?;
    let v: Value = serde_json::from_str(&text).map_err(|e| bad(&format!("not JSON ({e})")))?;
    let Value::Object(head) = v else {
        return Err(bad("not a JSON object"));
    };
    match head.get("version").and_then(Value::as_u64) {
        Some(PICKLE_VERSION) => Ok(head),
        Some(v) => Err(bad(&format!(
            "pickle version {v}; this gimbal-gym reads version {PICKLE_VERSION}"
        ))),
        None => Err(bad("no version")),
    }
}

/// The entry `key` of a pickled object `head`, read as a `T`, or an error naming it.
pub(crate) fn field<T: DeserializeOwned>(head: &Map<String, Value>, key: &str, what: &str) -> PyResult<T> {
    let v = head
        .get(key)
        .ok_or_else(|| errors::invalid_config("state", &format!("not a pickled {what}: no `{key}`")))?;
    serde_path_to_error::deserialize(v).map_err(|e| {
        let at = e.path().to_string();
        let field = if at == "." {
            key.to_string()
        } else {
            format!("{key}.{at}")
        };
        errors::invalid_config(
            &format!("state.{field}"),
            &format!("not a pickled {what}: {}", e.inner()),
        )
    })
}
