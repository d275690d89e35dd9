//! The unit tests of `step_view.rs` (a file of their own: the reader is near the house's length
//! limit).

use std::collections::HashMap;

use prost::Message;

use super::*;
use crate::server::codec::Encode;
use crate::server::proto::environment_response::Payload as Resp;
use crate::server::proto::tensor::{
    BoolArray, DoubleArray, FloatArray, Int32Array, Int64Array, Payload, Uint32Array, Uint64Array,
};
use crate::server::proto::{self, EnvironmentResponse, StepResponse};

fn tensor(payload: Payload, shape: Vec<i32>) -> proto::Tensor {
    proto::Tensor {
        shape,
        payload: Some(payload),
    }
}

fn step(observations: HashMap<u64, proto::Tensor>) -> EnvironmentResponse {
    EnvironmentResponse {
        payload: Some(Resp::Step(StepResponse { state: 1, observations })),
    }
}

fn expected(t: &proto::Tensor) -> Observation {
    let elements = match t.payload.clone().unwrap() {
        Payload::Floats(a) => Elements::F32(a.array),
        Payload::Doubles(a) => Elements::F64(a.array),
        Payload::Bools(a) => Elements::Bool(a.array),
        Payload::Int32s(a) => Elements::I32(a.array),
        Payload::Int64s(a) => Elements::I64(a.array),
        Payload::Uint32s(a) => Elements::U32(a.array),
        Payload::Uint64s(a) => Elements::U64(a.array),
        Payload::Int8s(a) => Elements::I8(a.array.iter().map(|&x| x as i8).collect()),
        Payload::Uint8s(a) => Elements::U8(a.array),
        other => panic!("{other:?}"),
    };
    let shape = resolve_shape(
        &t.shape.iter().map(|&d| i64::from(d)).collect::<Vec<_>>(),
        elements.len(),
    )
    .unwrap();
    Observation { elements, shape }
}

fn observations() -> HashMap<u64, proto::Tensor> {
    let floats: Vec<f32> = (0..999).map(|k| (k as f32).sin() * 1e3).collect();
    HashMap::from([
        (1, tensor(Payload::Floats(FloatArray { array: floats }), vec![333, 3])),
        (
            2,
            tensor(
                Payload::Doubles(DoubleArray {
                    array: vec![1.5, -2.0, f64::MAX],
                }),
                vec![3],
            ),
        ),
        (
            3,
            tensor(
                Payload::Bools(BoolArray {
                    array: vec![true, false, true, true],
                }),
                vec![-1, 2],
            ),
        ),
        (
            4,
            tensor(
                Payload::Int64s(Int64Array {
                    array: vec![-1, i64::MIN, 7],
                }),
                vec![],
            ),
        ),
        (
            5,
            tensor(
                Payload::Uint64s(Uint64Array {
                    array: vec![u64::MAX, 0, 300],
                }),
                vec![3, 1],
            ),
        ),
        (
            6,
            tensor(
                Payload::Int32s(Int32Array {
                    array: vec![-5, i32::MAX],
                }),
                vec![2],
            ),
        ),
        (
            7,
            tensor(Payload::Uint32s(Uint32Array { array: vec![u32::MAX] }), vec![1]),
        ),
        (8, tensor(Payload::Doubles(DoubleArray { array: vec![] }), vec![0, 2])),
        (
            9,
            tensor(
                Payload::Uint8s(proto::tensor::Uint8Array { array: vec![0, 255] }),
                vec![2],
            ),
        ),
    ])
}

#[test]
fn reads_what_prost_and_the_servers_codec_write() {
    let r = step(observations());
    let by_codec = {
        let mut v = Vec::new();
        r.encode_to(&mut v);
        v
    };
    for bytes in [r.encode_to_vec(), by_codec] {
        let view = read_response(&bytes).unwrap().unwrap();
        assert_eq!(view.state, 1);
        let Some(Resp::Step(s)) = &r.payload else {
            unreachable!()
        };
        assert_eq!(view.observations.len(), s.observations.len());
        for (uid, t) in &s.observations {
            assert_eq!(view.observations[uid], expected(t), "uid {uid}");
        }
    }
}

/// The fields one by one (not packed), in reverse order, a tensor's payload in two parts
/// and an unknown field: all as protobuf reads them.
#[test]
fn reads_unpacked_reordered_and_merged_fields() {
    fn key(field: u64, wire: u64, out: &mut Vec<u8>) {
        prost::encoding::encode_varint(field << 3 | wire, out);
    }
    fn delimited(field: u64, body: &[u8], out: &mut Vec<u8>) {
        key(field, 2, out);
        prost::encoding::encode_varint(body.len() as u64, out);
        out.extend_from_slice(body);
    }
    let mut floats = Vec::new();
    for v in [1.0f32, 2.5] {
        key(1, 5, &mut floats);
        floats.extend_from_slice(&v.to_le_bytes());
    }
    let mut more = Vec::new();
    key(1, 5, &mut more);
    more.extend_from_slice(&(-3.0f32).to_le_bytes());
    let mut t = Vec::new();
    key(15, 0, &mut t); // shape, one dim unpacked
    t.push(3);
    delimited(1, &floats, &mut t);
    key(99, 0, &mut t); // unknown
    t.push(7);
    delimited(1, &more, &mut t);
    let mut entry = Vec::new();
    delimited(2, &t, &mut entry);
    key(1, 0, &mut entry);
    entry.push(4);
    let mut s = Vec::new();
    delimited(2, &entry, &mut s);
    key(1, 0, &mut s);
    s.push(2);
    let mut r = Vec::new();
    delimited(3, &s, &mut r);
    let view = read_response(&r).unwrap().unwrap();
    assert_eq!(view.state, 2);
    assert_eq!(
        view.observations[&4],
        Observation {
            elements: Elements::F32(vec![1.0, 2.5, -3.0]),
            shape: vec![3]
        }
    );
}

/// `Int8Array`/`Uint8Array` hold one `bytes` field: a second occurrence, in one array or in
/// a merged tensor, replaces the first (as protobuf's parsers read it).
#[test]
fn a_bytes_array_keeps_its_last_occurrence() {
    let array = |parts: &[&[u8]]| {
        let mut m = Vec::new();
        for p in parts {
            m.push(0x0a);
            prost::encoding::encode_varint(p.len() as u64, &mut m);
            m.extend_from_slice(p);
        }
        m
    };
    let tensor = |payloads: &[Vec<u8>]| {
        let mut t = Vec::new();
        for p in payloads {
            t.push(6 << 3 | 2); // uint8s
            prost::encoding::encode_varint(p.len() as u64, &mut t);
            t.extend_from_slice(p);
        }
        t
    };
    for t in [
        tensor(&[array(&[&[1, 2], &[3]])]),
        tensor(&[array(&[&[1, 2]]), array(&[&[3]])]),
    ] {
        let mut entry = vec![0x08, 0x01, 0x12];
        prost::encoding::encode_varint(t.len() as u64, &mut entry);
        entry.extend_from_slice(&t);
        let mut step = vec![0x12];
        prost::encoding::encode_varint(entry.len() as u64, &mut step);
        step.extend_from_slice(&entry);
        let mut r = vec![0x1a];
        prost::encoding::encode_varint(step.len() as u64, &mut r);
        r.extend_from_slice(&step);
        let view = read_response(&r).unwrap().unwrap();
        assert_eq!(view.observations[&1].elements, Elements::U8(vec![3]));
    }
}

#[test]
fn another_payload_is_left_to_the_caller() {
    let error = EnvironmentResponse {
        payload: Some(Resp::Error(proto::google::rpc::Status {
            code: 3,
            message: "no".into(),
            details: vec![],
        })),
    };
    assert_eq!(read_response(&error.encode_to_vec()).unwrap(), None);
    assert_eq!(read_response(&[]).unwrap(), None);
    // an empty step is a step
    assert_eq!(read_response(&[0x1a, 0x00]).unwrap(), Some(StepView::default()));
}

#[test]
fn bad_bytes_are_named_not_a_panic() {
    let good = step(observations()).encode_to_vec();
    // every truncation either reads (a prefix that ends on a field's end) or names the fault
    for cut in 0..good.len() {
        let _ = read_response(&good[..cut]);
    }
    let mismatched = step(HashMap::from([(
        1,
        tensor(Payload::Floats(FloatArray { array: vec![1.0; 5] }), vec![2, 2]),
    )]));
    let e = read_response(&mismatched.encode_to_vec()).unwrap_err();
    assert!(e.contains("5 elements for shape [2, 2]") && e.contains("uid 1"), "{e}");
    let strings = step(HashMap::from([(
        2,
        tensor(
            Payload::Strings(proto::tensor::StringArray {
                array: vec!["x".into()],
            }),
            vec![],
        ),
    )]));
    assert!(read_response(&strings.encode_to_vec()).unwrap_err().contains("strings"));
    assert!(read_response(&[0x1a, 0x05, 0x12]).unwrap_err().contains("past the end"));
    assert!(read_response(&[0x1b]).unwrap_err().contains("wire type 3"));
}

#[test]
fn shapes_resolve_as_numpy_reshapes() {
    assert_eq!(resolve_shape(&[], 4).unwrap(), vec![4]);
    assert_eq!(resolve_shape(&[-1, 2], 6).unwrap(), vec![3, 2]);
    assert_eq!(resolve_shape(&[0, 2], 0).unwrap(), vec![0, 2]);
    assert!(resolve_shape(&[-1, 0], 0).is_err());
    assert!(resolve_shape(&[-1, -1], 4).is_err());
    assert!(resolve_shape(&[-2], 4).is_err());
    assert!(resolve_shape(&[3], 4).is_err());
    assert!(resolve_shape(&[i64::from(i32::MAX), i64::from(i32::MAX), i64::from(i32::MAX)], 4).is_err());
}
