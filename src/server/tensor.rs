//! Tensors and specs: reading a request's tensors (checked for payload type, shape and
//! finiteness) and writing the outputs and specs of a world.

use std::borrow::Cow;

use serde_json::Value;

use super::error::{RpcError, RpcResult};
use super::proto::tensor::{self, Payload};
use super::proto::tensor_spec::{self, Value as SpecValue};
use super::proto::{DataType, Tensor, TensorSpec};

/// The payload's name as the protocol's `DataType` spells it (for error messages).
pub fn dtype_name(t: &Tensor) -> &'static str {
    match &t.payload {
        None => "no payload",
        Some(Payload::Floats(_)) => "FLOAT",
        Some(Payload::Doubles(_)) => "DOUBLE",
        Some(Payload::Int8s(_)) => "INT8",
        Some(Payload::Int32s(_)) => "INT32",
        Some(Payload::Int64s(_)) => "INT64",
        Some(Payload::Uint8s(_)) => "UINT8",
        Some(Payload::Uint32s(_)) => "UINT32",
        Some(Payload::Uint64s(_)) => "UINT64",
        Some(Payload::Bools(_)) => "BOOL",
        Some(Payload::Strings(_)) => "STRING",
        Some(Payload::Protos(_)) => "PROTO",
    }
}

/// The number of elements in the payload.
pub fn payload_len(t: &Tensor) -> usize {
    match &t.payload {
        None => 0,
        Some(Payload::Floats(a)) => a.array.len(),
        Some(Payload::Doubles(a)) => a.array.len(),
        Some(Payload::Int8s(a)) => a.array.len(),
        Some(Payload::Int32s(a)) => a.array.len(),
        Some(Payload::Int64s(a)) => a.array.len(),
        Some(Payload::Uint8s(a)) => a.array.len(),
        Some(Payload::Uint32s(a)) => a.array.len(),
        Some(Payload::Uint64s(a)) => a.array.len(),
        Some(Payload::Bools(a)) => a.array.len(),
        Some(Payload::Strings(a)) => a.array.len(),
        Some(Payload::Protos(a)) => a.array.len(),
    }
}

/// The tensor's shape with a `-1` dimension resolved, checked against the payload's length.
/// A scalar has shape `[]` and one element; a scalar shape with several elements is refused.
pub fn shape(t: &Tensor, name: &str) -> RpcResult<Vec<usize>> {
    let len = payload_len(t);
    let mut unknown = None;
    let mut known: usize = 1;
    let mut dims = Vec::with_capacity(t.shape.len());
    for (k, &d) in t.shape.iter().enumerate() {
        match d {
            -1 if unknown.is_none() => {
                unknown = Some(k);
                dims.push(0);
            }
            d if d >= 0 => {
                known = known.saturating_mul(d as usize);
                dims.push(d as usize);
            }
            _ => return Err(RpcError::invalid(format!("`{name}`: invalid shape {:?}", t.shape))),
        }
    }
    if let Some(k) = unknown {
        if known == 0 || !len.is_multiple_of(known) {
            return Err(RpcError::invalid(format!(
                "`{name}`: shape {:?} does not fit {len} elements",
                t.shape
            )));
        }
        dims[k] = len / known;
    } else if known != len {
        return Err(RpcError::invalid(format!(
            "`{name}`: shape {:?} needs {known} elements, the payload has {len}",
            t.shape
        )));
    }
    Ok(dims)
}

/// Whether `t` is a broadcast tensor: one element standing for every element of a shape that
/// needs more (the protocol's "broadcastable" tensors). Such a shape has no `-1` dimension.
fn broadcasts(t: &Tensor, expected: &[usize]) -> bool {
    payload_len(t) == 1
        && t.shape.len() == expected.len()
        && t.shape.iter().zip(expected).all(|(&d, &e)| d >= 0 && d as usize == e)
        && expected.iter().product::<usize>() != 1
}

/// Check the shape; `true` when the one element broadcasts to it.
fn expect_shape(t: &Tensor, name: &str, expected: &[usize]) -> RpcResult<bool> {
    if broadcasts(t, expected) {
        return Ok(true);
    }
    let s = shape(t, name)?;
    if s != expected {
        return Err(RpcError::invalid(format!(
            "`{name}`: expected shape {expected:?}, got {s:?}"
        )));
    }
    Ok(false)
}

/// The elements of `v`, or its one element repeated to `expected`'s size when it broadcasts.
fn expand<'a, T: Clone>(v: &'a [T], broadcast: bool, expected: &[usize]) -> Cow<'a, [T]> {
    if broadcast {
        Cow::Owned(vec![v[0].clone(); expected.iter().product()])
    } else {
        Cow::Borrowed(v)
    }
}

/// The row-major index of flat element `k` in `dims` (for error messages): `[i, j]`.
fn index_of(mut k: usize, dims: &[usize]) -> String {
    let mut idx = vec![0; dims.len()];
    for (slot, d) in idx.iter_mut().zip(dims).rev() {
        if *d > 0 {
            *slot = k % d;
            k /= d;
        }
    }
    format!("{idx:?}")
}

/// A DOUBLE tensor of shape `expected` (or one element that broadcasts to it), every element
/// finite and in `[lo, hi]` (the spec's bounds; the error names the element and the bound).
pub fn bounded_doubles_in<'a>(
    t: &'a Tensor,
    name: &str,
    expected: &[usize],
    (lo, hi): (f64, f64),
) -> RpcResult<Cow<'a, [f64]>> {
    let Some(Payload::Doubles(a)) = &t.payload else {
        return Err(RpcError::invalid(format!(
            "`{name}`: expected dtype DOUBLE, got {}",
            dtype_name(t)
        )));
    };
    let broadcast = expect_shape(t, name, expected)?;
    // (the element's place is formatted only for the error: a per-element string cost more
    // than the step of a large batch's envs)
    let at = |k: usize| {
        if broadcast {
            "every element (broadcast)".to_string()
        } else {
            format!("element {}", index_of(k, expected))
        }
    };
    // one branch-free pass over every element (it vectorizes); the loop finds the first bad
    // one only when there is one
    let all_good = a
        .array
        .iter()
        .fold(true, |ok, &v| ok & v.is_finite() & (v >= lo) & (v <= hi));
    if !all_good {
        for (k, &v) in a.array.iter().enumerate() {
            if v.is_finite() && v >= lo && v <= hi {
                continue;
            }
            let at = at(k);
            if !v.is_finite() {
                return Err(RpcError::invalid(format!("`{name}`: non-finite value {v} at {at}")));
            }
            if v < lo {
                return Err(RpcError::invalid(format!(
                    "`{name}`: {at} is {v}, below the spec's minimum {lo}"
                )));
            }
            if v > hi {
                return Err(RpcError::invalid(format!(
                    "`{name}`: {at} is {v}, above the spec's maximum {hi}"
                )));
            }
        }
    }
    Ok(expand(&a.array, broadcast, expected))
}

/// A DOUBLE tensor of shape `expected` (or one element that broadcasts to it), every element
/// finite.
pub fn finite_doubles<'a>(t: &'a Tensor, name: &str, expected: &[usize]) -> RpcResult<Cow<'a, [f64]>> {
    bounded_doubles_in(t, name, expected, (f64::NEG_INFINITY, f64::INFINITY))
}

/// A DOUBLE tensor of shape `expected` (or one element that broadcasts to it) whose NaNs mean
/// "not given" (the reset's `plant_params`); infinities are refused.
pub fn doubles_or_nan<'a>(t: &'a Tensor, name: &str, expected: &[usize]) -> RpcResult<Cow<'a, [f64]>> {
    let Some(Payload::Doubles(a)) = &t.payload else {
        return Err(RpcError::invalid(format!(
            "`{name}`: expected dtype DOUBLE, got {}",
            dtype_name(t)
        )));
    };
    let broadcast = expect_shape(t, name, expected)?;
    if let Some(k) = a.array.iter().position(|v| v.is_infinite()) {
        let at = if broadcast {
            "every element".to_string()
        } else {
            format!("element {}", index_of(k, expected))
        };
        return Err(RpcError::invalid(format!(
            "`{name}`: {at} is {} (NaN: as sampled)",
            a.array[k]
        )));
    }
    Ok(expand(&a.array, broadcast, expected))
}

/// A BOOL tensor of shape `expected` (or one element that broadcasts to it).
pub fn bools<'a>(t: &'a Tensor, name: &str, expected: &[usize]) -> RpcResult<Cow<'a, [bool]>> {
    let Some(Payload::Bools(a)) = &t.payload else {
        return Err(RpcError::invalid(format!(
            "`{name}`: expected dtype BOOL, got {}",
            dtype_name(t)
        )));
    };
    let broadcast = expect_shape(t, name, expected)?;
    Ok(expand(&a.array, broadcast, expected))
}

/// Integers of any integer payload, as i128 (exact for every protocol type).
fn integers(t: &Tensor) -> Option<Vec<i128>> {
    Some(match &t.payload {
        Some(Payload::Int8s(a)) => a.array.iter().map(|v| *v as i8 as i128).collect(),
        Some(Payload::Uint8s(a)) => a.array.iter().map(|v| *v as i128).collect(),
        Some(Payload::Int32s(a)) => a.array.iter().map(|v| *v as i128).collect(),
        Some(Payload::Int64s(a)) => a.array.iter().map(|v| *v as i128).collect(),
        Some(Payload::Uint32s(a)) => a.array.iter().map(|v| *v as i128).collect(),
        Some(Payload::Uint64s(a)) => a.array.iter().map(|v| *v as i128).collect(),
        _ => return None,
    })
}

/// Unsigned integers of shape `expected` (any integer payload; negative values refused).
pub fn u64s(t: &Tensor, name: &str, expected: &[usize]) -> RpcResult<Vec<u64>> {
    let Some(v) = integers(t) else {
        return Err(RpcError::invalid(format!(
            "`{name}`: expected an integer dtype, got {}",
            dtype_name(t)
        )));
    };
    let broadcast = expect_shape(t, name, expected)?;
    let v: Vec<u64> = v
        .iter()
        .map(|x| u64::try_from(*x).map_err(|_| RpcError::invalid(format!("`{name}`: {x} is not in [0, 2**64)"))))
        .collect::<RpcResult<_>>()?;
    Ok(expand(&v, broadcast, expected).into_owned())
}

/// One unsigned integer (a scalar, or a one-element tensor).
pub fn u64_scalar(t: &Tensor, name: &str) -> RpcResult<u64> {
    let n = payload_len(t);
    if n != 1 {
        return Err(RpcError::invalid(format!(
            "`{name}`: expected a scalar, got {n} elements"
        )));
    }
    let s = shape(t, name)?;
    u64s(t, name, &s).map(|v| v[0])
}

/// One string (a scalar, or a one-element tensor).
pub fn string_scalar(t: &Tensor, name: &str) -> RpcResult<String> {
    match &t.payload {
        Some(Payload::Strings(a)) if a.array.len() == 1 => {
            shape(t, name)?;
            Ok(a.array[0].clone())
        }
        _ => Err(RpcError::invalid(format!(
            "`{name}`: expected one STRING, got {} elements of {}",
            payload_len(t),
            dtype_name(t)
        ))),
    }
}

/// A setting as JSON: a scalar for shape `[]` (or one element), nested arrays otherwise. A
/// string that holds a JSON object or array is parsed when `parse_json` (structured kwargs sent
/// as JSON text).
pub fn to_json(t: &Tensor, name: &str, parse_json: bool) -> RpcResult<Value> {
    let dims = shape(t, name)?;
    let flat: Vec<Value> = match &t.payload {
        None => return Err(RpcError::invalid(format!("`{name}`: the tensor has no payload"))),
        Some(Payload::Floats(a)) => a
            .array
            .iter()
            .map(|v| finite_json(*v as f64, name))
            .collect::<RpcResult<_>>()?,
        Some(Payload::Doubles(a)) => a
            .array
            .iter()
            .map(|v| finite_json(*v, name))
            .collect::<RpcResult<_>>()?,
        Some(Payload::Bools(a)) => a.array.iter().map(|v| Value::Bool(*v)).collect(),
        Some(Payload::Strings(a)) => a
            .array
            .iter()
            .map(|s| {
                let st = s.trim_start();
                if parse_json && (st.starts_with('{') || st.starts_with('[')) {
                    serde_json::from_str(s).map_err(|e| RpcError::invalid(format!("`{name}`: not valid JSON: {e}")))
                } else {
                    Ok(Value::String(s.clone()))
                }
            })
            .collect::<RpcResult<_>>()?,
        Some(Payload::Protos(_)) => {
            return Err(RpcError::invalid(format!("`{name}`: PROTO settings are not supported")))
        }
        _ => integers(t)
            .ok_or_else(|| RpcError::invalid(format!("`{name}`: unsupported payload type")))?
            .into_iter()
            .map(|v| {
                if v < 0 {
                    i64::try_from(v).map(Value::from)
                } else {
                    u64::try_from(v).map(Value::from)
                }
                .map_err(|_| RpcError::invalid(format!("`{name}`: {v} out of range")))
            })
            .collect::<RpcResult<_>>()?,
    };
    if dims.is_empty() {
        return flat
            .into_iter()
            .next()
            .ok_or_else(|| RpcError::invalid(format!("`{name}`: a scalar needs one element")));
    }
    Ok(nest(&flat, &dims))
}

fn finite_json(v: f64, name: &str) -> RpcResult<Value> {
    serde_json::Number::from_f64(v)
        .map(Value::Number)
        .ok_or_else(|| RpcError::invalid(format!("`{name}`: non-finite value {v}")))
}

fn nest(flat: &[Value], dims: &[usize]) -> Value {
    if dims.len() <= 1 {
        return Value::Array(flat.to_vec());
    }
    let stride: usize = dims[1..].iter().product();
    Value::Array(
        (0..dims[0])
            .map(|i| nest(&flat[i * stride..(i + 1) * stride], &dims[1..]))
            .collect(),
    )
}

fn shape_i32(dims: &[usize]) -> Vec<i32> {
    dims.iter().map(|d| *d as i32).collect()
}

/// A FLOAT tensor.
pub fn floats(v: Vec<f32>, dims: &[usize]) -> Tensor {
    Tensor {
        payload: Some(Payload::Floats(tensor::FloatArray { array: v })),
        shape: shape_i32(dims),
    }
}

/// A DOUBLE tensor.
pub fn doubles(v: Vec<f64>, dims: &[usize]) -> Tensor {
    Tensor {
        payload: Some(Payload::Doubles(tensor::DoubleArray { array: v })),
        shape: shape_i32(dims),
    }
}

/// A BOOL tensor.
pub fn bools_tensor(v: Vec<bool>, dims: &[usize]) -> Tensor {
    Tensor {
        payload: Some(Payload::Bools(tensor::BoolArray { array: v })),
        shape: shape_i32(dims),
    }
}

/// An INT64 tensor.
pub fn int64s(v: Vec<i64>, dims: &[usize]) -> Tensor {
    Tensor {
        payload: Some(Payload::Int64s(tensor::Int64Array { array: v })),
        shape: shape_i32(dims),
    }
}

/// A UINT64 tensor.
pub fn uint64s(v: Vec<u64>, dims: &[usize]) -> Tensor {
    Tensor {
        payload: Some(Payload::Uint64s(tensor::Uint64Array { array: v })),
        shape: shape_i32(dims),
    }
}

/// A spec without bounds.
pub fn spec(name: &str, dims: &[usize], dtype: DataType) -> TensorSpec {
    variable_spec(name, &shape_i32(dims), dtype)
}

/// A spec without bounds whose shape may have a variable (`-1`) dimension.
pub fn variable_spec(name: &str, dims: &[i32], dtype: DataType) -> TensorSpec {
    TensorSpec {
        name: name.into(),
        shape: dims.to_vec(),
        dtype: dtype as i32,
        min: None,
        max: None,
    }
}

/// A DOUBLE spec with scalar bounds.
pub fn bounded_doubles(name: &str, dims: &[usize], lo: f64, hi: f64) -> TensorSpec {
    let b = |x: f64| SpecValue {
        payload: Some(tensor_spec::value::Payload::Doubles(tensor::DoubleArray {
            array: vec![x],
        })),
    };
    TensorSpec {
        min: Some(b(lo)),
        max: Some(b(hi)),
        ..spec(name, dims, DataType::Double)
    }
}

/// A FLOAT spec with scalar bounds.
pub fn bounded_floats(name: &str, dims: &[usize], lo: f32, hi: f32) -> TensorSpec {
    let b = |x: f32| SpecValue {
        payload: Some(tensor_spec::value::Payload::Floats(tensor::FloatArray {
            array: vec![x],
        })),
    };
    TensorSpec {
        min: Some(b(lo)),
        max: Some(b(hi)),
        ..spec(name, dims, DataType::Float)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dbl(v: Vec<f64>, s: Vec<i32>) -> Tensor {
        Tensor {
            payload: Some(Payload::Doubles(tensor::DoubleArray { array: v })),
            shape: s,
        }
    }

    #[test]
    fn shapes_are_checked_and_inferred() {
        assert_eq!(shape(&dbl(vec![1.0; 6], vec![3, 2]), "a").unwrap(), vec![3, 2]);
        assert_eq!(shape(&dbl(vec![1.0; 6], vec![-1, 2]), "a").unwrap(), vec![3, 2]);
        assert_eq!(shape(&dbl(vec![1.0], vec![]), "a").unwrap(), Vec::<usize>::new());
        for bad in [vec![4, 2], vec![-1, 4], vec![-2, 3], vec![-1, -1, 6], vec![]] {
            let e = shape(&dbl(vec![1.0; 6], bad.clone()), "a").unwrap_err();
            assert_eq!(e.code, tonic::Code::InvalidArgument, "{bad:?}");
        }
    }

    #[test]
    fn actions_need_double_finite_and_the_shape() {
        assert_eq!(
            *finite_doubles(&dbl(vec![0.5; 4], vec![2, 2]), "action", &[2, 2]).unwrap(),
            [0.5; 4]
        );
        // one element broadcasts to the shape (not with a -1 dimension, which it cannot fix)
        let t = dbl(vec![0.25], vec![2, 2]);
        let one = finite_doubles(&t, "action", &[2, 2]).unwrap();
        assert!(matches!(one, Cow::Owned(_)) && *one == [0.25; 4]);
        assert!(finite_doubles(&dbl(vec![0.25], vec![-1, 2]), "action", &[2, 2]).is_err());
        let e = bounded_doubles_in(
            &dbl(vec![0.0, 0.0, 0.0, -3.0], vec![2, 2]),
            "action",
            &[2, 2],
            (-1.0, 1.0),
        )
        .unwrap_err();
        assert!(
            e.message.contains("element [1, 1] is -3, below the spec's minimum -1"),
            "{e}"
        );
        let e = bounded_doubles_in(&dbl(vec![2.0], vec![2, 2]), "action", &[2, 2], (-1.0, 1.0)).unwrap_err();
        assert!(e.message.contains("every element (broadcast) is 2, above"), "{e}");
        assert_eq!(
            *bools(&bools_tensor(vec![true], &[3]), "mask", &[3]).unwrap(),
            [true, true, true]
        );
        assert_eq!(u64s(&uint64s(vec![4], &[3]), "seeds", &[3]).unwrap(), vec![4, 4, 4]);
        let e = finite_doubles(&dbl(vec![0.5; 4], vec![4]), "action", &[2, 2]).unwrap_err();
        assert!(e.message.contains("expected shape [2, 2], got [4]"), "{e}");
        let e = finite_doubles(&dbl(vec![0.5, f64::NAN], vec![1, 2]), "action", &[1, 2]).unwrap_err();
        assert!(
            e.message.contains("non-finite") && e.message.contains("element [0, 1]"),
            "{e}"
        );
        let f = floats(vec![0.5; 4], &[2, 2]);
        let e = finite_doubles(&f, "action", &[2, 2]).unwrap_err();
        assert!(e.message.contains("expected dtype DOUBLE, got FLOAT"), "{e}");
    }

    #[test]
    fn integers_and_strings() {
        let t = Tensor {
            payload: Some(Payload::Int64s(tensor::Int64Array { array: vec![7] })),
            shape: vec![],
        };
        assert_eq!(u64_scalar(&t, "seed").unwrap(), 7);
        let neg = Tensor {
            payload: Some(Payload::Int64s(tensor::Int64Array { array: vec![-1] })),
            shape: vec![],
        };
        assert!(u64_scalar(&neg, "seed")
            .unwrap_err()
            .message
            .contains("not in [0, 2**64)"));
        let big = uint64s(vec![u64::MAX], &[]);
        assert_eq!(u64_scalar(&big, "seed").unwrap(), u64::MAX);
        assert!(u64_scalar(&dbl(vec![1.0], vec![]), "seed").is_err());
        let s = Tensor {
            payload: Some(Payload::Strings(tensor::StringArray {
                array: vec!["x".into()],
            })),
            shape: vec![],
        };
        assert_eq!(string_scalar(&s, "env_id").unwrap(), "x");
        assert!(string_scalar(&t, "env_id").is_err());
    }

    #[test]
    fn settings_become_json() {
        let m = dbl(vec![1.0, 2.0, 3.0, 4.0], vec![2, 2]);
        assert_eq!(
            to_json(&m, "m", true).unwrap(),
            serde_json::json!([[1.0, 2.0], [3.0, 4.0]])
        );
        assert_eq!(
            to_json(&dbl(vec![0.5], vec![]), "x", true).unwrap(),
            serde_json::json!(0.5)
        );
        let s = Tensor {
            payload: Some(Payload::Strings(tensor::StringArray {
                array: vec![r#"{"a": 1}"#.into()],
            })),
            shape: vec![],
        };
        assert_eq!(to_json(&s, "r", true).unwrap(), serde_json::json!({"a": 1}));
        assert_eq!(to_json(&s, "r", false).unwrap(), serde_json::json!(r#"{"a": 1}"#));
        let bad = Tensor {
            payload: Some(Payload::Strings(tensor::StringArray {
                array: vec!["{oops".into()],
            })),
            shape: vec![],
        };
        assert!(to_json(&bad, "r", true).unwrap_err().message.contains("not valid JSON"));
        assert!(to_json(&dbl(vec![f64::INFINITY], vec![]), "x", true).is_err());
        let b = bools_tensor(vec![true], &[]);
        assert_eq!(to_json(&b, "p", true).unwrap(), serde_json::json!(true));
    }

    #[test]
    fn specs_carry_bounds() {
        let s = bounded_doubles("action", &[3, 2], -1.0, 1.0);
        assert_eq!(s.shape, vec![3, 2]);
        assert_eq!(s.dtype, DataType::Double as i32);
        assert!(matches!(
            s.min.unwrap().payload,
            Some(tensor_spec::value::Payload::Doubles(ref a)) if a.array == vec![-1.0]
        ));
    }
}
