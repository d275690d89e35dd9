//! Writing protobuf's wire format by hand, as prost writes it, for the encoders that write a
//! message's bytes in bulk (`codec.rs`'s `Step` answers, `step_request.rs`'s `Step` requests):
//! a length-delimited field's key and length, and a dm_env_rpc `Tensor` whose payload is a packed
//! array of fixed-width elements, over a borrowed slice.
//!
//! A `Tensor`'s fields go in tag order, as prost writes them: the payload (a oneof member, an
//! array message whose field 1 is the packed elements, absent when empty), then the shape
//! (field 15, packed `int32`s, absent when empty).

use prost::bytes::BufMut;
use prost::encoding::{encode_varint, encoded_len_varint};

/// The key of length-delimited field `field`.
pub fn key(field: u32, buf: &mut impl BufMut) {
    encode_varint(u64::from(field << 3 | 2), buf);
}

/// The length of a length-delimited field `field` holding `len` bytes, key and length included.
pub fn delimited_len(field: u32, len: usize) -> usize {
    encoded_len_varint(u64::from(field << 3 | 2)) + encoded_len_varint(len as u64) + len
}

/// The encoded length of a tensor whose payload is oneof member `field` holding `n` elements of
/// `width` bytes, of shape `shape`.
pub fn packed_tensor_len(field: u32, n: usize, width: usize, shape: &[i32]) -> usize {
    let elements = if n == 0 { 0 } else { delimited_len(1, n * width) };
    delimited_len(field, elements) + shape_len(shape)
}

/// The encoded length of a tensor's shape field (0 when `shape` is empty).
pub fn shape_len(shape: &[i32]) -> usize {
    if shape.is_empty() {
        0
    } else {
        delimited_len(15, dims_len(shape))
    }
}

/// A tensor's payload, oneof member `field`: `values`, each as its `W` little-endian `bytes`.
pub fn encode_packed_payload<T: Copy, const W: usize>(
    field: u32,
    values: &[T],
    bytes: impl Fn(T) -> [u8; W],
    buf: &mut impl BufMut,
) {
    key(field, buf);
    if values.is_empty() {
        encode_varint(0, buf);
        return;
    }
    let len = values.len() * W;
    encode_varint(delimited_len(1, len) as u64, buf);
    key(1, buf);
    encode_varint(len as u64, buf);
    let mut block = [0u8; 4096];
    for chunk in values.chunks(4096 / W) {
        for (b, &v) in block.as_chunks_mut::<W>().0.iter_mut().zip(chunk) {
            *b = bytes(v);
        }
        buf.put_slice(&block[..chunk.len() * W]);
    }
}

/// A tensor's shape field (nothing when `shape` is empty).
pub fn encode_shape(shape: &[i32], buf: &mut impl BufMut) {
    if shape.is_empty() {
        return;
    }
    key(15, buf);
    encode_varint(dims_len(shape) as u64, buf);
    for &d in shape {
        encode_varint(i64::from(d) as u64, buf);
    }
}

/// The packed `int32`s' bytes (a negative one is ten, sign-extended as prost writes it).
fn dims_len(shape: &[i32]) -> usize {
    shape.iter().map(|&d| encoded_len_varint(i64::from(d) as u64)).sum()
}
