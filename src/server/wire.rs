//! Writing protobuf's wire format by hand: a length-delimited field's key and its encoded length,
//! as prost writes them, for the encoders that write a message's bytes in bulk (`codec.rs`'s
//! `Step` answers, `step_request.rs`'s `Step` requests).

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
