"""gimbal_gym._wire: the remote env's tensors read and written from their bytes equal dm_env_rpc's
own element-by-element packing, on the wire and as arrays (hypothesis over dtypes, shapes and
special values)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")
from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb  # noqa: E402
from dm_env_rpc.v1 import tensor_utils  # noqa: E402
from gimbal_gym import _wire  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

_DTYPES = [np.float32, np.float64, np.bool_, np.uint64, np.int64, np.int32, np.uint32]
_SHAPES = hnp.array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=9)


@st.composite
def arrays(draw):
    dtype = draw(st.sampled_from(_DTYPES))
    return draw(hnp.arrays(dtype, _SHAPES))


@settings(max_examples=150, deadline=None)
@given(arrays())
def test_unpack_equals_the_protocols_unpacking(a):
    t = tensor_utils.pack_tensor(a)
    got = _wire.unpack(t, a.shape)
    want = np.asarray(tensor_utils.unpack_tensor(t)).reshape(a.shape)
    assert got.dtype == a.dtype and got.shape == a.shape
    assert got.tobytes() == want.astype(a.dtype).tobytes() == a.tobytes()  # NaN payloads, -0.0 too
    assert got.flags.writeable
    got[...] = 0  # a fresh array: writing it leaves the tensor as it was
    assert np.asarray(tensor_utils.unpack_tensor(t)).tobytes() == a.tobytes()


@settings(max_examples=150, deadline=None)
@given(hnp.arrays(np.float64, _SHAPES))
def test_pack_doubles_writes_the_protocols_bytes(a):
    want = pb.Tensor(shape=list(a.shape))
    want.doubles.array.extend(a.ravel().tolist())
    t = pb.Tensor(shape=[7])
    t.floats.array.extend([1.0])  # what was there before is replaced
    got = _wire.pack_doubles(t, a)
    assert got is t and t.WhichOneof("payload") == "doubles"
    assert t.SerializeToString() == want.SerializeToString()


def test_pack_doubles_converts_and_keeps_an_empty_payload():
    t = _wire.pack_doubles(pb.Tensor(), np.array([[1, 2]], dtype=np.int64))
    assert list(t.shape) == [1, 2] and list(t.doubles.array) == [1.0, 2.0]
    e = _wire.pack_doubles(pb.Tensor(), np.zeros((0, 2)))
    assert e.WhichOneof("payload") == "doubles" and list(e.shape) == [0, 2]


def test_a_tensor_without_a_shape_takes_the_default_and_other_payloads_fall_back():
    t = pb.Tensor()
    t.doubles.array.extend([1.0, 2.0, 3.0])
    assert _wire.unpack(t, (3,)).tolist() == [1.0, 2.0, 3.0]
    s = pb.Tensor(shape=[2])
    s.strings.array.extend(["a", "b"])
    assert _wire.unpack(s, (2,)).tolist() == ["a", "b"]


def test_a_corrupt_payload_is_a_clear_error():
    with pytest.raises(ValueError, match="packed array"):
        _wire._body(b"\x12\x00")
    with pytest.raises(ValueError, match="packed array of 16 bytes"):
        _wire._body(b"\x0a\x10" + bytes(8))


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
def test_the_remote_env_requests_only_what_it_reads(mode):
    """The ended episodes' observations travel only under SAME_STEP (the only mode that returns
    them); everything a step returns is requested, and nothing else; a reset info left out is
    not requested either."""
    pytest.importorskip("grpc")
    from gimbal_gym import remote
    from gimbal_gym._core import Server

    s = Server("127.0.0.1", 0, max_worlds=2, max_envs=64)
    try:
        env = remote.make_vec(s.address, "gimbal_gym/Compensation-v0", 3, autoreset_mode=mode)
        names = {name for name, uid in env._uids.items() if uid in env._requested}
        # (the ended episodes' observations and their mask only under SAME_STEP)
        expected = set(remote._NEEDED) - ({"final_observation", "has_final"} if mode != "same_step" else set())
        assert names == expected and set(env._uids) == set(remote._NEEDED)
        env.reset(seed=1)
        obs, *_ = env.step(np.zeros((3, 2)))
        lean = remote.make_vec(s.address, "gimbal_gym/Compensation-v0", 3, autoreset_mode=mode, reset_info_keys=[])
        assert {name for name, uid in lean._uids.items() if uid in lean._requested} == expected - {
            "episode_key",
            "plant_params",
        }
        lean.close()
        assert obs.shape == (3, env.single_observation_space.shape[0]) and obs.flags.writeable
        env.close()
    finally:
        s.stop()
