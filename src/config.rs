//! Helpers for configurations as JSON data, shared by every layer.

use serde_json::Value;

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
