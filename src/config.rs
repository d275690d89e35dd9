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
        let msg = data_error_message(e.inner(), matches!(path.as_str(), "." | ""));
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

/// A serde_json error's message as a user reads it: for a value of the wrong type or range, the
/// key names the place, so the text's position (a line and column of JSON that is often written
/// by the caller's code, not by the user) is left out, and Rust's type names are said in words
/// ("expected usize": "expected a non-negative integer"). A syntax error keeps its position,
/// but for the one serde_json reports for an array longer than a fixed-length one (`[f64; 2]`)
/// inside the value (`at_root` false).
fn data_error_message(e: &serde_json::Error, at_root: bool) -> String {
    let msg = e.to_string();
    if !at_root && e.classify() == serde_json::error::Category::Syntax && msg.starts_with("trailing characters") {
        // (what serde_json says, inside a value, of an array longer than a fixed-length one)
        return "has more elements than it takes".into();
    }
    if e.classify() != serde_json::error::Category::Data {
        return msg;
    }
    let at = format!(" at line {} column {}", e.line(), e.column());
    let msg = msg.strip_suffix(&at).unwrap_or(&msg);
    const WORDS: [(&str, &str); 10] = [
        ("usize", "a non-negative integer"),
        ("u64", "a non-negative integer"),
        ("u32", "a non-negative integer"),
        ("u16", "a non-negative integer"),
        ("u8", "a non-negative integer"),
        ("i64", "an integer"),
        ("i32", "an integer"),
        ("f64", "a number"),
        ("f32", "a number"),
        ("bool", "a boolean"),
    ];
    for (rust, words) in WORDS {
        if let Some(head) = msg.strip_suffix(&format!("expected {rust}")) {
            return format!("{head}expected {words}");
        }
    }
    msg.to_string()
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

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)] // (read only to be refused)
    struct Steps {
        steps: usize,
        scale: Vec<f64>,
    }

    #[test]
    fn a_value_of_the_wrong_type_is_named_by_its_key_in_words_without_the_text_position() {
        let said = |s: &str| {
            from_json_named::<Steps>(s)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        let negative = said(r#"{"steps": -3, "scale": []}"#);
        assert!(negative.contains("`steps`"), "{negative}");
        assert!(negative.contains("expected a non-negative integer"), "{negative}");
        assert!(!negative.contains("line 1"), "{negative}");
        let word = said(r#"{"steps": 1, "scale": [1.0, "x"]}"#);
        assert!(
            word.contains("`scale[1]`") && word.ends_with("expected a number"),
            "{word}"
        );
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)] // (read only to be refused)
        struct Pair {
            scale: [f64; 2],
        }
        let long = from_json_named::<Pair>(r#"{"scale": [1.0, 2.0, 3.0]}"#)
            .err()
            .map(|e| e.to_string());
        assert_eq!(
            long.as_deref(),
            Some("invalid `scale`: has more elements than it takes")
        );
        // a syntax error (here a NaN, which JSON lacks) keeps its position in the text
        let nan = said(r#"{"steps": 1, "scale": [NaN]}"#);
        assert!(nan.contains("line 1 column"), "{nan}");
    }
}
