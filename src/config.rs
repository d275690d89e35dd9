//! Helpers for configurations as JSON data, shared by every layer: parsing with errors that name
//! the offending field, the object-shape check, a named number reader, and the one deep merge.

use serde_json::{Map, Value};

use crate::error::{GimbalError, Result};

/// The JSON value of one of the crate's own types (config structs, specs, results). It cannot
/// fail, so it returns the value itself (see the `reason`). Object keys come out sorted.
pub fn to_value<T: serde::Serialize + ?Sized>(v: &T) -> Value {
    #[allow(
        clippy::expect_used,
        reason = "serde_json fails only on maps with non-string keys and on Serialize impls that \
                  return errors; the crate's types derive Serialize over numbers, strings, sequences \
                  and string-keyed maps (a non-finite float becomes null)"
    )]
    serde_json::to_value(v).expect("the crate's types serialize to JSON")
}

/// [`to_value`] as a JSON string, in the fields' declared order (floats round-trip exactly).
pub fn to_string<T: serde::Serialize + ?Sized>(v: &T) -> String {
    #[allow(clippy::expect_used, reason = "as for to_value: the crate's types always serialize")]
    serde_json::to_string(v).expect("the crate's types serialize to JSON")
}

/// Deep-merge `src` into `dst`: objects key by key (so `{"azimuth": {"kp": 1}}` changes one gain
/// and keeps the rest), anything else (numbers, strings, arrays, null) replaced by `src`'s value.
pub fn deep_merge(dst: &mut Value, src: &Value) {
    match (dst, src) {
        (Value::Object(d), Value::Object(s)) => {
            for (k, v) in s {
                match d.get_mut(k) {
                    Some(dv) if dv.is_object() && v.is_object() => deep_merge(dv, v),
                    _ => {
                        d.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (d, s) => *d = s.clone(),
    }
}

/// Parse JSON text; malformed JSON is an error naming the field `json`.
pub fn parse_json(s: &str) -> Result<Value> {
    serde_json::from_str(s).map_err(|e| GimbalError::config("json", e.to_string()))
}

/// Check that `input` has an object wherever `template` (a serialized default) has one, so that
/// serde's derived structs cannot be fed positional arrays (`[2, 3]` for `{"m_a": 2, "m_m": 3}`),
/// which would bypass the key names.
pub fn require_object_shape(input: &Value, template: &Value, path: &str) -> Result<()> {
    if let Value::Object(t) = template {
        let Value::Object(i) = input else {
            let name = if path.is_empty() { "json" } else { path };
            return Err(GimbalError::config(name, "must be a JSON object with named keys"));
        };
        for (k, v) in i {
            if let Some(tv) = t.get(k) {
                let sub = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                require_object_shape(v, tv, &sub)?;
            }
        }
    }
    Ok(())
}

/// Prefix of a custom deserialization error that names a sub-field of the value being read
/// (`"<marker>low: ..."`); [`from_json_named`] appends it to the path.
pub const SUBFIELD_MARKER: &str = "\u{1}field ";

/// Deserialize JSON into `T`, mapping errors to [`GimbalError::InvalidConfig`] with the dotted
/// path of the offending key (e.g. `motor_yaw.Kt`, or the unknown key itself).
pub fn from_json_named<T: serde::de::DeserializeOwned>(s: &str) -> Result<T> {
    let mut de = serde_json::Deserializer::from_str(s);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let msg = e.inner().to_string();
        // serde reports "unknown field `x`, expected ..." / "missing field `x`": name the key itself.
        let key = msg
            .strip_prefix("unknown field `")
            .or_else(|| msg.strip_prefix("missing field `"))
            .and_then(|rest| rest.split('`').next())
            .map(str::to_string);
        if let Some(rest) = msg.strip_prefix(SUBFIELD_MARKER) {
            if let Some((sub, reason)) = rest.split_once(": ") {
                let field = match path.as_str() {
                    "." | "" => sub.to_string(),
                    p => format!("{p}.{sub}").replace(".[", "["),
                };
                return GimbalError::config(field, reason);
            }
        }
        let field = match (key, path.as_str()) {
            (Some(k), "." | "") => k,
            (Some(k), p) if !p.ends_with(&k) => format!("{p}.{k}"),
            (_, "." | "") => "json".to_string(),
            (_, p) => p.to_string(),
        };
        GimbalError::config(field, msg)
    })
}

/// The number at `key` of the JSON object `m`, with errors naming `field.key` (missing, not a
/// number).
pub fn num(m: &Map<String, Value>, key: &str, field: &str) -> Result<f64> {
    match m.get(key) {
        Some(Value::Number(n)) => n
            .as_f64()
            .ok_or_else(|| GimbalError::config(format!("{field}.{key}"), "not a number")),
        Some(_) => Err(GimbalError::config(format!("{field}.{key}"), "must be a number")),
        None => Err(GimbalError::config(format!("{field}.{key}"), "missing")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn deep_merge_keeps_siblings_and_replaces_leaves() {
        let mut a = json!({"azimuth": {"kp": 1.0, "kv": 2.0}, "dt": 0.001, "l": [1, 2]});
        deep_merge(&mut a, &json!({"azimuth": {"kp": 5.0}, "l": [3], "new": {"x": 1}}));
        assert_eq!(
            a,
            json!({"azimuth": {"kp": 5.0, "kv": 2.0}, "dt": 0.001, "l": [3], "new": {"x": 1}})
        );
        let mut b = json!({"a": 1});
        deep_merge(&mut b, &json!({"a": {"b": 2}}));
        assert_eq!(b, json!({"a": {"b": 2}}));
    }
}
