//! A `Step` response read straight from its bytes into typed arrays, for the client
//! (src/server/client.rs, bound in src/python/remote.rs).
//!
//! prost decodes a packed array element by element (a bounds check and a push for each), and
//! Python's protobuf copies each payload again on its way to NumPy. A packed fixed-width array
//! is its elements' little-endian bytes, so here it is one copy; a packed varint array (bools,
//! the integers) one pass. What protobuf's encoders write is read, and the variations its
//! parsers accept: packed or not, the fields in any order, unknown fields skipped, a repeated
//! message field merged, a oneof's last member winning. Refused, with the reason: groups, a
//! known field of the wrong wire type, a tensor of strings or protos (this client reads numbers
//! and bools). The server's own encoder is `codec.rs`; the two are tested against each other
//! and against prost.

use std::collections::HashMap;

/// A tensor's elements, by the payload it came in.
#[derive(Clone, Debug, PartialEq)]
pub enum Elements {
    /// `floats`.
    F32(Vec<f32>),
    /// `doubles`.
    F64(Vec<f64>),
    /// `int8s` (bytes).
    I8(Vec<i8>),
    /// `int32s`.
    I32(Vec<i32>),
    /// `int64s`.
    I64(Vec<i64>),
    /// `uint8s` (bytes).
    U8(Vec<u8>),
    /// `uint32s`.
    U32(Vec<u32>),
    /// `uint64s`.
    U64(Vec<u64>),
    /// `bools`.
    Bool(Vec<bool>),
}

impl Elements {
    /// The number of elements.
    pub fn len(&self) -> usize {
        match self {
            Elements::F32(v) => v.len(),
            Elements::F64(v) => v.len(),
            Elements::I8(v) => v.len(),
            Elements::I32(v) => v.len(),
            Elements::I64(v) => v.len(),
            Elements::U8(v) => v.len(),
            Elements::U32(v) => v.len(),
            Elements::U64(v) => v.len(),
            Elements::Bool(v) => v.len(),
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One observation of a step: its elements, in row-major order, and its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// The elements.
    pub elements: Elements,
    /// The shape, a `-1` resolved. A tensor without one is a scalar to the protocol; here it is
    /// one dimension of its element count (one element: `[1]`), as the env's rows read it.
    pub shape: Vec<usize>,
}

/// A step's answer: its state (`EnvironmentStateType`'s number) and its observations by uid.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepView {
    /// The environment's state.
    pub state: i32,
    /// The observations, by uid.
    pub observations: HashMap<u64, Observation>,
}

/// A protobuf field's value, by wire type.
pub(super) enum Value<'a> {
    Varint(u64),
    Fixed64([u8; 8]),
    Bytes(&'a [u8]),
    Fixed32([u8; 4]),
}

/// A protobuf message's fields, in wire order (also read by `step_request.rs`).
pub(super) struct Fields<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    pub(super) fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    /// Whether every byte has been read.
    pub(super) fn at_end(&self) -> bool {
        self.pos == self.buf.len()
    }

    pub(super) fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..70).step_by(7) {
            let Some(&b) = self.buf.get(self.pos) else {
                return Err("a varint runs past the end of the message".into());
            };
            self.pos += 1;
            if shift == 63 && b > 1 {
                return Err("a varint of more than 64 bits".into());
            }
            v |= u64::from(b & 0x7f) << shift;
            if b < 0x80 {
                return Ok(v);
            }
        }
        Err("a varint of more than ten bytes".into())
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        let Some(end) = end else {
            return Err(format!("a field of {n} bytes runs past the end of the message"));
        };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    /// The next field's number and value; `None` at the end.
    pub(super) fn next_field(&mut self) -> Result<Option<(u64, Value<'a>)>, String> {
        if self.at_end() {
            return Ok(None);
        }
        let key = self.varint()?;
        let (field, wire) = (key >> 3, key & 7);
        if field == 0 {
            return Err("a field numbered 0".into());
        }
        let value = match wire {
            0 => Value::Varint(self.varint()?),
            1 => Value::Fixed64(self.array()?),
            2 => {
                let n = usize::try_from(self.varint()?).map_err(|_| "a field's length overflows".to_string())?;
                Value::Bytes(self.take(n)?)
            }
            5 => Value::Fixed32(self.array()?),
            other => return Err(format!("wire type {other} of field {field} (groups are not read)")),
        };
        Ok(Some((field, value)))
    }
}

/// Read `response` (a serialized `EnvironmentResponse`): its step, or `None` when its payload is
/// another one (an error, say) or there is none, for the caller to read by other means. An
/// error says what in the bytes is wrong.
pub fn read_response(response: &[u8]) -> Result<Option<StepView>, String> {
    let mut step: Option<StepView> = None;
    let mut other = false;
    let mut fields = Fields::new(response);
    while let Some((field, value)) = fields.next_field()? {
        match (field, value) {
            // a oneof's last member wins; a repeated message field merges into the one before
            (3, Value::Bytes(b)) => {
                let view = step.get_or_insert_with(StepView::default);
                merge_step(view, b)?;
                other = false;
            }
            (3, _) => return Err("EnvironmentResponse.step is not a message".into()),
            (1..=7 | 15 | 16, _) => {
                step = None;
                other = true;
            }
            _ => {}
        }
    }
    Ok(if other { None } else { step })
}

fn merge_step(view: &mut StepView, bytes: &[u8]) -> Result<(), String> {
    let mut fields = Fields::new(bytes);
    while let Some((field, value)) = fields.next_field()? {
        match (field, value) {
            (1, Value::Varint(v)) => view.state = v as i32,
            (2, Value::Bytes(entry)) => {
                let (uid, tensor) = read_entry(entry)?;
                let observation = tensor.finish(uid)?;
                view.observations.insert(uid, observation);
            }
            (1 | 2, _) => return Err(format!("StepResponse field {field} has the wrong wire type")),
            _ => {}
        }
    }
    Ok(())
}

/// A map entry's key and value (the last of each; absent: 0 and an empty tensor).
fn read_entry(bytes: &[u8]) -> Result<(u64, Tensor), String> {
    let (mut uid, mut tensor) = (0, Tensor::default());
    let mut fields = Fields::new(bytes);
    while let Some((field, value)) = fields.next_field()? {
        match (field, value) {
            (1, Value::Varint(v)) => uid = v,
            (2, Value::Bytes(b)) => tensor.merge(b)?,
            (1 | 2, _) => return Err(format!("an observations entry's field {field} has the wrong wire type")),
            _ => {}
        }
    }
    Ok((uid, tensor))
}

/// A tensor as read so far.
#[derive(Default)]
struct Tensor {
    elements: Option<Elements>,
    /// The payload's field number (`None`: no payload).
    kind: Option<u64>,
    shape: Vec<i64>,
}

impl Tensor {
    fn merge(&mut self, bytes: &[u8]) -> Result<(), String> {
        let mut fields = Fields::new(bytes);
        while let Some((field, value)) = fields.next_field()? {
            match (field, value) {
                (15, Value::Bytes(packed)) => varints(&mut self.shape, packed, |d| d as i64 as i32 as i64)?,
                (15, Value::Varint(d)) => self.shape.push(d as i64 as i32 as i64),
                (1..=9, Value::Bytes(array)) => {
                    if self.kind != Some(field) {
                        // a oneof: another member replaces the one before
                        self.kind = Some(field);
                        self.elements = None;
                    }
                    read_array(self.elements.get_or_insert_with(|| empty(field)), array)?;
                }
                (10 | 11, _) => {
                    return Err(format!(
                        "a tensor of {} (this client reads numbers and bools)",
                        if field == 10 { "strings" } else { "protos" }
                    ))
                }
                (1..=9 | 15, _) => return Err(format!("Tensor field {field} has the wrong wire type")),
                _ => {}
            }
        }
        Ok(())
    }

    fn finish(self, uid: u64) -> Result<Observation, String> {
        let Some(elements) = self.elements else {
            return Err(format!("observation uid {uid} has no payload"));
        };
        let count = elements.len();
        let shape = resolve_shape(&self.shape, count).map_err(|e| format!("observation uid {uid}: {e}"))?;
        Ok(Observation { elements, shape })
    }
}

/// `dims` (at most one `-1`, the rest >= 0) for `count` elements; `[count]` for no dims.
fn resolve_shape(dims: &[i64], count: usize) -> Result<Vec<usize>, String> {
    if dims.is_empty() {
        return Ok(vec![count]);
    }
    if dims.iter().filter(|&&d| d == -1).count() > 1 || dims.iter().any(|&d| d < -1) {
        return Err(format!("shape {dims:?} (one -1 at most, the rest >= 0)"));
    }
    let known: Option<usize> = dims
        .iter()
        .filter(|&&d| d >= 0)
        .try_fold(1usize, |p, &d| p.checked_mul(d as usize));
    let bad = || format!("{count} elements for shape {dims:?}");
    let known = known.ok_or_else(bad)?;
    let free = if dims.contains(&-1) {
        if known == 0 || !count.is_multiple_of(known) {
            return Err(bad());
        }
        count / known
    } else if known == count {
        0
    } else {
        return Err(bad());
    };
    Ok(dims.iter().map(|&d| if d == -1 { free } else { d as usize }).collect())
}

fn empty(kind: u64) -> Elements {
    match kind {
        1 => Elements::F32(Vec::new()),
        2 => Elements::F64(Vec::new()),
        3 => Elements::I8(Vec::new()),
        4 => Elements::I32(Vec::new()),
        5 => Elements::I64(Vec::new()),
        6 => Elements::U8(Vec::new()),
        7 => Elements::U32(Vec::new()),
        8 => Elements::U64(Vec::new()),
        _ => Elements::Bool(Vec::new()),
    }
}

/// Append an `XArray` message's elements (its field 1, packed or one by one) to `out`.
fn read_array(out: &mut Elements, bytes: &[u8]) -> Result<(), String> {
    let mut fields = Fields::new(bytes);
    while let Some((field, value)) = fields.next_field()? {
        if field != 1 {
            continue;
        }
        match (&mut *out, value) {
            (Elements::F32(v), Value::Bytes(b)) => fixed(v, b, f32::from_le_bytes)?,
            (Elements::F32(v), Value::Fixed32(b)) => v.push(f32::from_le_bytes(b)),
            (Elements::F64(v), Value::Bytes(b)) => fixed(v, b, f64::from_le_bytes)?,
            (Elements::F64(v), Value::Fixed64(b)) => v.push(f64::from_le_bytes(b)),
            // singular `bytes` fields: the bytes are the elements, and the last occurrence wins
            (Elements::I8(v), Value::Bytes(b)) => *v = b.iter().map(|&x| x as i8).collect(),
            (Elements::U8(v), Value::Bytes(b)) => *v = b.to_vec(),
            (Elements::Bool(v), Value::Bytes(b)) => varints(v, b, |x| x != 0)?,
            (Elements::Bool(v), Value::Varint(x)) => v.push(x != 0),
            (Elements::I32(v), Value::Bytes(b)) => varints(v, b, |x| x as i32)?,
            (Elements::I32(v), Value::Varint(x)) => v.push(x as i32),
            (Elements::I64(v), Value::Bytes(b)) => varints(v, b, |x| x as i64)?,
            (Elements::I64(v), Value::Varint(x)) => v.push(x as i64),
            (Elements::U32(v), Value::Bytes(b)) => varints(v, b, |x| x as u32)?,
            (Elements::U32(v), Value::Varint(x)) => v.push(x as u32),
            (Elements::U64(v), Value::Bytes(b)) => varints(v, b, |x| x)?,
            (Elements::U64(v), Value::Varint(x)) => v.push(x),
            _ => return Err("a tensor's array has the wrong wire type".into()),
        }
    }
    Ok(())
}

/// Packed little-endian values of `W` bytes each.
pub(super) fn fixed<T, const W: usize>(
    out: &mut Vec<T>,
    bytes: &[u8],
    from: impl Fn([u8; W]) -> T,
) -> Result<(), String> {
    let (values, []) = bytes.as_chunks::<W>() else {
        return Err(format!(
            "a packed array of {} bytes, not a multiple of {W}",
            bytes.len()
        ));
    };
    out.extend(values.iter().map(|&b| from(b)));
    Ok(())
}

/// Packed varints, each converted by `from` (protobuf's truncation for the narrower types).
pub(super) fn varints<T>(out: &mut Vec<T>, bytes: &[u8], from: impl Fn(u64) -> T) -> Result<(), String> {
    if bytes.iter().all(|&b| b < 0x80) {
        // one byte each (bools, small numbers): no loop-carried position
        out.extend(bytes.iter().map(|&b| from(u64::from(b))));
        return Ok(());
    }
    let mut values = Fields::new(bytes);
    while !values.at_end() {
        out.push(from(values.varint()?));
    }
    Ok(())
}

#[cfg(test)]
#[path = "step_view_tests.rs"]
mod tests;
