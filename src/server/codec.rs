//! The service's gRPC codec: prost's, except that a `Step` response's tensors of fixed-width
//! elements are written in bulk, and a `Step` request's actions read in bulk
//! (`step_request.rs`) (docs/ARCHITECTURE.md §6, "The server").
//!
//! prost writes a packed `repeated float` or `double` element by element, and a `repeated bool`
//! as one varint per element: at 4096 envs a step's 60 k to 250 k elements cost 0.09 to 0.18 ms
//! of the server's time per step, on the path between the world's step and the client. Packed
//! fixed-width values are their little-endian bytes and packed bools are bytes 0 and 1, so here
//! each such array is one copy. The bytes are prost's, field for field and in its order (the
//! tests compare them with `prost::Message::encode`), so any protobuf parser reads them; every
//! other message, and any tensor of another element type, goes through prost.

use std::marker::PhantomData;

use prost::bytes::{Buf, BufMut};
use prost::encoding::{encode_varint, encoded_len_varint};
use prost::Message;
use tonic::codec::{BufferSettings, Codec, DecodeBuf, Decoder, EncodeBuf, Encoder};
use tonic::Status;

use super::proto::environment_response::Payload as Resp;
use super::proto::tensor::Payload;
use super::proto::{EnvironmentRequest, EnvironmentResponse, StepResponse, Tensor};
use super::step_request::read_step_request;
use super::wire::{delimited_len, encode_packed_payload, encode_shape, key, packed_tensor_len, shape_len};

/// The codec of the generated service (`build.rs` names it): encodes `T` with [`Encode`],
/// decodes `U` with [`Decode`].
#[derive(Debug, Clone, Copy)]
pub struct DmCodec<T, U>(PhantomData<(T, U)>);

impl<T, U> Default for DmCodec<T, U> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

/// A message the codec encodes.
pub trait Encode: Send + 'static {
    /// Write the message's protobuf encoding (as `prost::Message::encode` would) into `buf`.
    fn encode_to(&self, buf: &mut impl BufMut);
}

impl Encode for EnvironmentResponse {
    fn encode_to(&self, buf: &mut impl BufMut) {
        match &self.payload {
            Some(Resp::Step(step)) => {
                // field 3 of EnvironmentResponse, length-delimited
                key(3, buf);
                encode_varint(step_len(step) as u64, buf);
                encode_step(step, buf);
            }
            _ => self.encode_raw(buf),
        }
    }
}

/// A message the codec decodes.
pub trait Decode: Message + Default + Send + 'static {
    /// The message in `bytes` (all of them) when it can be read faster than prost reads it, as
    /// prost would read it; `None` to let prost read it.
    fn read_fast(_bytes: &[u8]) -> Option<Self> {
        None
    }
}

impl Decode for EnvironmentRequest {
    fn read_fast(bytes: &[u8]) -> Option<Self> {
        read_step_request(bytes)
    }
}

/// The decoder of [`DmCodec`]: [`Decode::read_fast`], else prost (its error an `INTERNAL`
/// status, as tonic's prost codec gives).
#[derive(Debug, Clone, Copy)]
pub struct DmDecoder<U>(PhantomData<U>);

impl<U: Decode> Decoder for DmDecoder<U> {
    type Item = U;
    type Error = Status;

    fn decode(&mut self, buf: &mut DecodeBuf<'_>) -> Result<Option<U>, Status> {
        // (a message arrives whole in one buffer: its chunk is all of it)
        let len = buf.remaining();
        if buf.chunk().len() == len {
            if let Some(message) = U::read_fast(buf.chunk()) {
                buf.advance(len);
                return Ok(Some(message));
            }
        }
        U::decode(buf).map(Some).map_err(|e| Status::internal(e.to_string()))
    }

    fn buffer_settings(&self) -> BufferSettings {
        BufferSettings::default()
    }
}

/// The encoder of [`DmCodec`].
#[derive(Debug, Clone, Copy)]
pub struct DmEncoder<T>(PhantomData<T>);

impl<T: Encode> Encoder for DmEncoder<T> {
    type Item = T;
    type Error = Status;

    fn encode(&mut self, item: T, buf: &mut EncodeBuf<'_>) -> Result<(), Status> {
        item.encode_to(buf);
        Ok(())
    }

    fn buffer_settings(&self) -> BufferSettings {
        BufferSettings::default()
    }
}

impl<T: Encode, U: Decode> Codec for DmCodec<T, U> {
    type Encode = T;
    type Decode = U;
    type Encoder = DmEncoder<T>;
    type Decoder = DmDecoder<U>;

    fn encoder(&mut self) -> Self::Encoder {
        DmEncoder(PhantomData)
    }

    fn decoder(&mut self) -> Self::Decoder {
        DmDecoder(PhantomData)
    }
}

/// A tensor's payload that is written in bulk: its oneof member's field number, its element
/// count and the bytes per element; `None` for the other payloads, which prost writes.
fn bulk(payload: &Payload) -> Option<(u32, usize, usize)> {
    match payload {
        Payload::Floats(a) => Some((1, a.array.len(), 4)),
        Payload::Doubles(a) => Some((2, a.array.len(), 8)),
        Payload::Bools(a) => Some((9, a.array.len(), 1)),
        _ => None,
    }
}

/// The encoded length of `t` (as prost's `encoded_len`).
fn tensor_len(t: &Tensor) -> usize {
    match &t.payload {
        None => shape_len(&t.shape),
        Some(p) => match bulk(p) {
            Some((field, n, width)) => packed_tensor_len(field, n, width, &t.shape),
            None => p.encoded_len() + shape_len(&t.shape),
        },
    }
}

/// `t` encoded (as prost's `encode_raw`, fields in tag order: the payload, then the shape).
fn encode_tensor(t: &Tensor, buf: &mut impl BufMut) {
    match &t.payload {
        None => {}
        Some(Payload::Floats(a)) => encode_packed_payload(1, &a.array, f32::to_le_bytes, buf),
        Some(Payload::Doubles(a)) => encode_packed_payload(2, &a.array, f64::to_le_bytes, buf),
        Some(Payload::Bools(a)) => encode_packed_payload(9, &a.array, |b| [u8::from(b)], buf),
        Some(p) => p.encode(buf),
    }
    encode_shape(&t.shape, buf);
}

/// The length of an observations map entry `(uid, t)` (its key field 1, its value field 2).
fn entry_len(uid: u64, t: &Tensor) -> usize {
    let key = if uid == 0 { 0 } else { 1 + encoded_len_varint(uid) };
    let value = if *t == Tensor::default() {
        0
    } else {
        delimited_len(2, tensor_len(t))
    };
    key + value
}

/// The encoded length of `s`.
fn step_len(s: &StepResponse) -> usize {
    let state = if s.state == 0 {
        0
    } else {
        1 + encoded_len_varint(i64::from(s.state) as u64)
    };
    state
        + s.observations
            .iter()
            .map(|(&uid, t)| delimited_len(2, entry_len(uid, t)))
            .sum::<usize>()
}

/// `s` encoded (its state, then the map entries in the map's order, as prost).
fn encode_step(s: &StepResponse, buf: &mut impl BufMut) {
    if s.state != 0 {
        encode_varint(1 << 3, buf);
        encode_varint(i64::from(s.state) as u64, buf);
    }
    for (&uid, t) in &s.observations {
        key(2, buf);
        encode_varint(entry_len(uid, t) as u64, buf);
        if uid != 0 {
            encode_varint(1 << 3, buf);
            encode_varint(uid, buf);
        }
        if *t != Tensor::default() {
            key(2, buf);
            encode_varint(tensor_len(t) as u64, buf);
            encode_tensor(t, buf);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::super::proto::tensor::{BoolArray, DoubleArray, FloatArray, Int64Array, StringArray, Uint64Array};
    use super::super::proto::{environment_response, CreateWorldResponse};
    use super::*;

    fn tensor(payload: Option<Payload>, shape: Vec<i32>) -> Tensor {
        Tensor { shape, payload }
    }

    fn ours(r: &EnvironmentResponse) -> Vec<u8> {
        let mut v = Vec::new();
        r.encode_to(&mut v);
        v
    }

    #[test]
    fn step_responses_are_prosts_bytes() {
        let big: Vec<f32> = (0..5000).map(|k| (k as f32).sin() * 1e3).collect();
        let obs = HashMap::from([
            (
                1,
                tensor(Some(Payload::Floats(FloatArray { array: big })), vec![500, 10]),
            ),
            (
                2,
                tensor(
                    Some(Payload::Doubles(DoubleArray {
                        array: vec![1.5, -0.0, f64::MAX, f64::MIN_POSITIVE],
                    })),
                    vec![4],
                ),
            ),
            (
                3,
                tensor(
                    Some(Payload::Bools(BoolArray {
                        array: vec![true, false, true],
                    })),
                    vec![3],
                ),
            ),
            (
                23,
                tensor(Some(Payload::Doubles(DoubleArray { array: vec![] })), vec![0]),
            ),
            (
                24,
                tensor(
                    Some(Payload::Int64s(Int64Array {
                        array: vec![-1, 7, i64::MAX],
                    })),
                    vec![3],
                ),
            ),
            (
                19,
                tensor(
                    Some(Payload::Uint64s(Uint64Array {
                        array: vec![u64::MAX, 0, 300],
                    })),
                    vec![3, 1],
                ),
            ),
            (
                9,
                tensor(
                    Some(Payload::Strings(StringArray {
                        array: vec!["a".into()],
                    })),
                    vec![],
                ),
            ),
            (10, tensor(None, vec![2])),
            (11, Tensor::default()),
            (0, tensor(Some(Payload::Bools(BoolArray { array: vec![] })), vec![0, 2])),
            (
                1 << 40,
                tensor(Some(Payload::Floats(FloatArray { array: vec![f32::NAN] })), vec![1, -1]),
            ),
        ]);
        for state in [0, 1, 2, 3] {
            let r = EnvironmentResponse {
                payload: Some(environment_response::Payload::Step(StepResponse {
                    state,
                    observations: obs.clone(),
                })),
            };
            assert_eq!(ours(&r), r.encode_to_vec(), "state {state}");
            let step = StepResponse {
                state,
                observations: HashMap::new(),
            };
            let r = EnvironmentResponse {
                payload: Some(environment_response::Payload::Step(step)),
            };
            assert_eq!(ours(&r), r.encode_to_vec());
        }
    }

    #[test]
    fn random_step_responses_are_prosts_bytes() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for _ in 0..300 {
            let mut observations = HashMap::new();
            for _ in 0..next() % 8 {
                let n = (next() % 3000) as usize * usize::from(next() % 4 != 0);
                let payload = match next() % 5 {
                    0 => Some(Payload::Floats(FloatArray {
                        array: (0..n).map(|_| f32::from_bits(next() as u32)).collect(),
                    })),
                    1 => Some(Payload::Doubles(DoubleArray {
                        array: (0..n).map(|_| f64::from_bits(next())).collect(),
                    })),
                    2 => Some(Payload::Bools(BoolArray {
                        array: (0..n).map(|_| next() % 2 == 0).collect(),
                    })),
                    3 => Some(Payload::Uint64s(Uint64Array {
                        array: (0..n % 50).map(|_| next()).collect(),
                    })),
                    _ => None,
                };
                let shape = (0..next() % 3).map(|_| (next() % 5000) as i32 - 1).collect();
                observations.insert(next() % 40, tensor(payload, shape));
            }
            let state = (next() % 4) as i32;
            let r = EnvironmentResponse {
                payload: Some(environment_response::Payload::Step(StepResponse {
                    state,
                    observations,
                })),
            };
            assert_eq!(ours(&r), r.encode_to_vec());
        }
    }

    #[test]
    fn other_responses_go_through_prost() {
        for r in [
            EnvironmentResponse { payload: None },
            EnvironmentResponse {
                payload: Some(environment_response::Payload::CreateWorld(CreateWorldResponse {
                    world_name: "w".into(),
                })),
            },
        ] {
            assert_eq!(ours(&r), r.encode_to_vec());
        }
    }
}
