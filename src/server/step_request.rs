//! A `Step` request in bulk: written by the client (src/python/remote.rs) straight from the
//! caller's actions, read by the server (the service's codec, `codec.rs`) with its packed doubles
//! in one copy (docs/ARCHITECTURE.md §6, "The server").
//!
//! prost writes and reads a packed `repeated double` element by element: at 4096 envs the
//! actions' 8192 doubles cost about 50 instructions an env-step to write and 150 to read, on the
//! path between the client's `step` and the world's. Packed doubles are their little-endian
//! bytes. The bytes written are prost's, field for field (the tests compare them with
//! `prost::Message::encode`). The reader takes the shape protobuf's encoders write (one `step`
//! payload; action entries of a key and a tensor of doubles with its shape; the requested uids)
//! and gives any other message, or any variation of this one, to prost, so what it decodes is
//! always what prost decodes.

use std::collections::HashMap;

use prost::encoding::{encode_varint, encoded_len_varint};

use super::proto::environment_request::Payload as Req;
use super::proto::tensor::{DoubleArray, Payload};
use super::proto::{EnvironmentRequest, StepRequest, Tensor};
use super::step_view::{fixed, varints, Fields, Value};
use super::wire::{delimited_len, encode_packed_payload, encode_shape, key, packed_tensor_len};

/// The bytes of the `EnvironmentRequest` of a `Step` whose actions are one tensor of doubles,
/// `action_uid` of shape `dims` holding `actions` (row-major; `None`: no action), asking for the
/// observations `requested`: what prost encodes for that message. With `bound`, each action is
/// written clipped to `[-bound, bound]` (`v.max(-bound).min(bound)`, as the in-process envs
/// clip), in the same pass that writes it.
pub fn encode_step_request(action: Option<(u64, &[i32], &[f64])>, requested: &[u64], bound: Option<f64>) -> Vec<u8> {
    let entry = action.map(|(uid, dims, values)| ActionEntry::new(uid, dims, values, bound));
    let requested_len: usize = requested.iter().map(|&u| encoded_len_varint(u)).sum();
    let step = entry.as_ref().map_or(0, |e| delimited_len(1, e.len))
        + if requested.is_empty() {
            0
        } else {
            delimited_len(2, requested_len)
        };
    let mut buf = Vec::with_capacity(delimited_len(3, step));
    key(3, &mut buf);
    encode_varint(step as u64, &mut buf);
    if let Some(e) = entry {
        e.encode(&mut buf);
    }
    if !requested.is_empty() {
        key(2, &mut buf);
        encode_varint(requested_len as u64, &mut buf);
        for &u in requested {
            encode_varint(u, &mut buf);
        }
    }
    buf
}

/// The index of the first NaN or infinite value of `values`, if there is one. The values are
/// looked at in blocks without a branch per value (the check vectorizes); only a block that
/// holds one is searched.
pub fn first_non_finite(values: &[f64]) -> Option<usize> {
    const BLOCK: usize = 256;
    values.chunks(BLOCK).enumerate().find_map(|(j, block)| {
        let finite = block.iter().fold(true, |all, v| all & v.is_finite());
        if finite {
            None
        } else {
            block.iter().position(|v| !v.is_finite()).map(|k| j * BLOCK + k)
        }
    })
}

/// The `StepRequest`'s actions entry: its key `uid`, its value a tensor of doubles.
struct ActionEntry<'a> {
    uid: u64,
    dims: &'a [i32],
    values: &'a [f64],
    /// The values are written clipped to `[-bound, bound]`.
    bound: Option<f64>,
    /// The tensor's encoded length.
    tensor_len: usize,
    /// The entry's encoded length (its key and its tensor field).
    len: usize,
}

impl<'a> ActionEntry<'a> {
    fn new(uid: u64, dims: &'a [i32], values: &'a [f64], bound: Option<f64>) -> Self {
        let tensor_len = packed_tensor_len(2, values.len(), 8, dims);
        // a map entry's key, field 1, is left out when it is the default, 0
        let key_len = if uid == 0 { 0 } else { 1 + encoded_len_varint(uid) };
        Self {
            uid,
            dims,
            values,
            bound,
            tensor_len,
            len: key_len + delimited_len(2, tensor_len),
        }
    }

    /// The entry as field 1 of the `StepRequest`.
    fn encode(&self, buf: &mut Vec<u8>) {
        key(1, buf);
        encode_varint(self.len as u64, buf);
        if self.uid != 0 {
            encode_varint(1 << 3, buf);
            encode_varint(self.uid, buf);
        }
        key(2, buf);
        encode_varint(self.tensor_len as u64, buf);
        // `doubles` is the tensor payload oneof's field 2
        match self.bound {
            Some(b) => encode_packed_payload(2, self.values, |v: f64| v.max(-b).min(b).to_le_bytes(), buf),
            None => encode_packed_payload(2, self.values, f64::to_le_bytes, buf),
        }
        encode_shape(self.dims, buf);
    }
}

/// `bytes` read as an `EnvironmentRequest` when they are a `Step` in the shape protobuf's
/// encoders write it (see the module's docs); `None` for anything else, which prost reads.
pub fn read_step_request(bytes: &[u8]) -> Option<EnvironmentRequest> {
    let mut fields = Fields::new(bytes);
    let Ok(Some((3, Value::Bytes(step)))) = fields.next_field() else {
        return None;
    };
    if !fields.at_end() {
        return None;
    }
    let mut actions = HashMap::new();
    let mut requested_observations = Vec::new();
    let mut fields = Fields::new(step);
    while let Some((field, value)) = fields.next_field().ok()? {
        match (field, value) {
            (1, Value::Bytes(entry)) => {
                let (uid, tensor) = read_entry(entry)?;
                actions.insert(uid, tensor);
            }
            (2, Value::Bytes(packed)) => varints(&mut requested_observations, packed, |uid| uid).ok()?,
            (2, Value::Varint(uid)) => requested_observations.push(uid),
            _ => return None,
        }
    }
    Some(EnvironmentRequest {
        payload: Some(Req::Step(StepRequest {
            actions,
            requested_observations,
        })),
    })
}

/// An actions entry of a key (absent: uid 0, which prost leaves out) and then a tensor of
/// doubles.
fn read_entry(bytes: &[u8]) -> Option<(u64, Tensor)> {
    let mut fields = Fields::new(bytes);
    let (uid, tensor) = match fields.next_field().ok()?? {
        (1, Value::Varint(uid)) => match fields.next_field().ok()?? {
            (2, Value::Bytes(tensor)) => (uid, tensor),
            _ => return None,
        },
        (2, Value::Bytes(tensor)) => (0, tensor),
        _ => return None,
    };
    if !fields.at_end() {
        return None;
    }
    Some((uid, read_doubles_tensor(tensor)?))
}

/// A tensor whose payload is `doubles`, once, and its shape.
fn read_doubles_tensor(bytes: &[u8]) -> Option<Tensor> {
    let mut array: Option<Vec<f64>> = None;
    let mut shape = Vec::new();
    let mut fields = Fields::new(bytes);
    while let Some((field, value)) = fields.next_field().ok()? {
        match (field, value) {
            (2, Value::Bytes(doubles)) if array.is_none() => {
                let values = array.insert(Vec::new());
                let mut elements = Fields::new(doubles);
                while let Some((field, value)) = elements.next_field().ok()? {
                    match (field, value) {
                        (1, Value::Bytes(packed)) => fixed(values, packed, f64::from_le_bytes).ok()?,
                        (1, Value::Fixed64(b)) => values.push(f64::from_le_bytes(b)),
                        _ => return None,
                    }
                }
            }
            // int32: the varint's low 32 bits, as prost reads it
            (15, Value::Bytes(packed)) => varints(&mut shape, packed, |d| d as i32).ok()?,
            (15, Value::Varint(d)) => shape.push(d as i32),
            _ => return None,
        }
    }
    let payload = array.map(|array| Payload::Doubles(DoubleArray { array }));
    Some(Tensor { shape, payload })
}

#[cfg(test)]
mod tests {
    use prost::Message;

    use super::super::proto::tensor::{FloatArray, Int64Array};
    use super::super::proto::{environment_request, ResetRequest};
    use super::*;

    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
    }

    fn step_request(action: Option<(u64, Vec<i32>, Vec<f64>)>, requested: Vec<u64>) -> EnvironmentRequest {
        let actions = action
            .into_iter()
            .map(|(uid, shape, array)| {
                let payload = Some(Payload::Doubles(DoubleArray { array }));
                (uid, Tensor { shape, payload })
            })
            .collect();
        EnvironmentRequest {
            payload: Some(Req::Step(StepRequest {
                actions,
                requested_observations: requested,
            })),
        }
    }

    /// What the server's codec decodes: the bulk reader's answer where it gives one, else prost's.
    fn decoded(bytes: &[u8]) -> Result<EnvironmentRequest, prost::DecodeError> {
        read_step_request(bytes).map_or_else(|| EnvironmentRequest::decode(bytes), Ok)
    }

    #[test]
    fn the_bulk_request_is_prosts_bytes_and_reads_back_in_bulk() {
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        for case in 0..400 {
            let n = (rng.next() % 300) as usize * usize::from(case % 5 != 0);
            let values: Vec<f64> = (0..n).map(|_| f64::from_bits(rng.next())).collect();
            let dims: Vec<i32> = (0..rng.next() % 3).map(|_| (rng.next() % 5000) as i32 - 1).collect();
            let uid = rng.next() % 4;
            let requested: Vec<u64> = (0..rng.next() % 6).map(|_| rng.next() >> (rng.next() % 64)).collect();
            let action = (case % 7 != 0).then(|| (uid, dims.clone(), values.clone()));
            let message = step_request(action.clone(), requested.clone());
            let bytes = encode_step_request(action.as_ref().map(|(u, d, v)| (*u, &d[..], &v[..])), &requested, None);
            assert_eq!(bytes, message.encode_to_vec(), "case {case}");
            // clipped as it is written: prost's bytes of the clipped values
            let b = [0.0, 1.0, 1e300][case % 3];
            let clipped = action
                .as_ref()
                .map(|(u, d, v)| (*u, d.clone(), v.iter().map(|x| x.max(-b).min(b)).collect()));
            let bytes_clipped = encode_step_request(
                action.as_ref().map(|(u, d, v)| (*u, &d[..], &v[..])),
                &requested,
                Some(b),
            );
            assert_eq!(
                bytes_clipped,
                step_request(clipped, requested.clone()).encode_to_vec(),
                "case {case}"
            );
            let read = read_step_request(&bytes).unwrap_or_else(|| panic!("case {case}: not read in bulk"));
            // (bit patterns: NaNs compare unequal)
            assert_eq!(format!("{read:?}"), format!("{message:?}"), "case {case}");
        }
    }

    #[test]
    fn the_first_non_finite_value_is_found_in_any_block() {
        assert_eq!(first_non_finite(&[]), None);
        for n in [1, 255, 256, 257, 1000] {
            let mut v: Vec<f64> = (0..n).map(|k| k as f64 - 300.0).collect();
            assert_eq!(first_non_finite(&v), None, "{n}");
            for (k, bad) in [(n - 1, f64::NAN), (n / 2, f64::INFINITY), (0, f64::NEG_INFINITY)] {
                v[k] = bad;
                assert_eq!(first_non_finite(&v), Some(k), "{n} {k}");
            }
        }
    }

    #[test]
    fn every_other_request_is_read_by_prost() {
        let reset = EnvironmentRequest {
            payload: Some(environment_request::Payload::Reset(ResetRequest::default())),
        };
        let float_action = EnvironmentRequest {
            payload: Some(Req::Step(StepRequest {
                actions: HashMap::from([(
                    1,
                    Tensor {
                        shape: vec![2],
                        payload: Some(Payload::Floats(FloatArray { array: vec![0.5, 1.0] })),
                    },
                )]),
                requested_observations: vec![1],
            })),
        };
        let int_action = EnvironmentRequest {
            payload: Some(Req::Step(StepRequest {
                actions: HashMap::from([(
                    1,
                    Tensor {
                        shape: vec![],
                        payload: Some(Payload::Int64s(Int64Array { array: vec![3] })),
                    },
                )]),
                requested_observations: vec![],
            })),
        };
        for m in [reset, float_action, int_action, EnvironmentRequest::default()] {
            let bytes = m.encode_to_vec();
            assert!(read_step_request(&bytes).is_none(), "{m:?}");
            assert_eq!(decoded(&bytes).ok(), Some(m));
        }
    }

    #[test]
    fn variations_protobuf_accepts_decode_as_prost_decodes_them() {
        // a step of one action entry, written by hand in the ways a parser must accept
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let doubles: Vec<u8> = [0.25f64, -1.0, 0.5].iter().flat_map(|v| v.to_le_bytes()).collect();
        let packed_array = [&[0x0a, 24][..], &doubles].concat();
        let unpacked_array: Vec<u8> = doubles.chunks(8).flat_map(|c| [&[0x09][..], c].concat()).collect();
        let shape_packed = [0x7a, 2, 3, 1];
        let shape_unpacked = [0x78, 3, 0x78, 1];
        let tensors = [
            [&[0x12, packed_array.len() as u8][..], &packed_array, &shape_packed].concat(),
            [
                &[0x12, unpacked_array.len() as u8][..],
                &unpacked_array,
                &shape_unpacked,
            ]
            .concat(),
            // the shape first, then the payload
            [&shape_packed[..], &[0x12, packed_array.len() as u8], &packed_array].concat(),
            // a payload twice (protobuf merges them), an unknown field, another payload type
            [
                &[0x12, packed_array.len() as u8][..],
                &packed_array,
                &[0x12, packed_array.len() as u8],
                &packed_array,
            ]
            .concat(),
            [&[0x12, packed_array.len() as u8][..], &packed_array, &[0xa0, 0x01, 7]].concat(),
            [&[0x0a, 4][..], &1.5f32.to_le_bytes()].concat(),
            // a packed array whose length is no multiple of 8, and a truncated one
            [&[0x12, 6, 0x0a, 4][..], &[0, 0, 0, 0]].concat(),
            vec![0x12, 10, 0x0a, 24, 0, 0],
        ];
        for (k, tensor) in tensors.iter().enumerate() {
            let entries = [
                [&[0x08, 1, 0x12, tensor.len() as u8][..], tensor].concat(),
                // the value before the key, and the key missing
                [&[0x12, tensor.len() as u8][..], tensor, &[0x08, 1]].concat(),
                [&[0x12, tensor.len() as u8][..], tensor].concat(),
            ];
            for entry in &entries {
                let requested = [[0x12, 2, 1, 3], [0x10, 1, 0x10, 3]][(rng.next() % 2) as usize];
                let step = [&[0x0a, entry.len() as u8][..], entry, &requested].concat();
                let request = [&[0x1a, step.len() as u8][..], &step].concat();
                let theirs = EnvironmentRequest::decode(&request[..]);
                assert_eq!(format!("{:?}", decoded(&request)), format!("{theirs:?}"), "tensor {k}");
                // the message twice: protobuf merges the two steps
                let twice = [&request[..], &request].concat();
                let theirs = EnvironmentRequest::decode(&twice[..]);
                assert_eq!(
                    format!("{:?}", decoded(&twice)),
                    format!("{theirs:?}"),
                    "tensor {k} twice"
                );
            }
        }
    }

    #[test]
    fn random_bytes_decode_as_prost_decodes_them() {
        let mut rng = Rng(0xdead_beef_cafe_f00d);
        let good = encode_step_request(Some((1, &[2, 2], &[0.1, 0.2, 0.3, 0.4])), &[1, 2, 3], None);
        for case in 0..20_000 {
            let mut bytes = good.clone();
            for _ in 0..1 + rng.next() % 3 {
                let at = (rng.next() as usize) % bytes.len();
                match rng.next() % 3 {
                    0 => bytes[at] = rng.next() as u8,
                    1 => bytes.truncate(at.max(1)),
                    _ => bytes.insert(at, rng.next() as u8),
                }
            }
            let theirs = EnvironmentRequest::decode(&bytes[..]);
            let ours = decoded(&bytes);
            assert_eq!(ours.is_ok(), theirs.is_ok(), "case {case}: {bytes:?}");
            if let (Ok(a), Ok(b)) = (ours, theirs) {
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "case {case}: {bytes:?}");
            }
        }
    }
}
