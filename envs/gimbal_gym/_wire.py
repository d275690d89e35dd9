"""dm_env_rpc tensors to and from NumPy arrays without per-element work in Python: the remote
vector env's hot path (``gimbal_gym.remote``).

A tensor's payload is one ``XArray`` message whose field 1 is the packed array. FLOAT and DOUBLE
payloads are little-endian IEEE values: the payload message is serialized back to its wire bytes
(a copy in C) and read with ``np.frombuffer``, three to five times faster than converting
protobuf's repeated container (``np.asarray(t.doubles.array)``, as ``dm_env_rpc``'s
``tensor_utils`` does); the varint payloads (BOOL, the integers) protobuf's container converts in
C already. An action is written the other way: its wire bytes parsed into the payload message,
some 80 times faster than extending the repeated field from a list (8192 doubles: 3 us against
270 us). The bytes on the wire are the protocol's, unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["pack_doubles", "unpack"]

#: Payload kinds whose elements are fixed-width little-endian values.
_FIXED: dict[str, np.dtype[Any]] = {"floats": np.dtype("<f4"), "doubles": np.dtype("<f8")}
#: The other payload kinds read here, and their dtypes (protobuf's own containers convert these
#: in C, without a Python object per element).
_OTHER = {
    "bools": np.dtype(np.bool_),
    "uint64s": np.dtype(np.uint64),
    "uint32s": np.dtype(np.uint32),
    "int64s": np.dtype(np.int64),
    "int32s": np.dtype(np.int32),
}


def _varint(v: int) -> bytes:
    """``v`` (>= 0) as a protobuf varint."""
    out = bytearray()
    while v >= 0x80:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)
    return bytes(out)


def _body(raw: bytes) -> memoryview:
    """The packed array of a serialized ``XArray`` message (tag ``0x0a``, the length, the
    bytes); empty for an empty array (which serializes to nothing)."""
    view = memoryview(raw)
    if not raw:
        return view
    if raw[0] != 0x0A:
        raise ValueError(f"not a packed array payload (tag byte {raw[0]:#04x}, expected 0x0a)")
    i, length, shift = 1, 0, 0
    while True:
        b = raw[i]
        length |= (b & 0x7F) << shift
        i += 1
        if b < 0x80:
            break
        shift += 7
    if i + length != len(raw):
        raise ValueError(f"packed array of {length} bytes in a payload of {len(raw) - i}")
    return view[i:]


def unpack(t: Any, default_shape: tuple[int, ...]) -> np.ndarray:
    """Tensor ``t`` as a writable NumPy array of its shape (``default_shape`` for a tensor that
    states none): FLOAT as float32, DOUBLE as float64, BOOL as bool, the integer types as theirs;
    other payloads through ``dm_env_rpc``'s own unpacking."""
    kind = t.WhichOneof("payload")
    shape = tuple(t.shape) or default_shape
    if kind in _FIXED:
        a = np.frombuffer(_body(getattr(t, kind).SerializeToString()), _FIXED[kind]).astype(
            _FIXED[kind].newbyteorder("="), copy=True
        )
    elif kind in _OTHER:
        a = np.array(getattr(t, kind).array, dtype=_OTHER[kind])
    else:
        from dm_env_rpc.v1 import tensor_utils  # type: ignore[import-untyped]

        return np.array(tensor_utils.unpack_tensor(t)).reshape(shape)
    return a.reshape(shape)


def pack_doubles(t: Any, values: np.ndarray) -> Any:
    """Write ``values`` into tensor ``t`` as its DOUBLE payload and shape (the payload parsed
    from its wire bytes, no element by element copy); returns ``t``."""
    a = np.ascontiguousarray(values, dtype="<f8")
    body = a.tobytes()
    t.Clear()
    t.shape.extend(a.shape)
    t.doubles.MergeFromString(b"\x0a" + _varint(len(body)) + body)
    return t
