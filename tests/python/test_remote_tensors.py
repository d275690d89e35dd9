"""The remote env's step answers, read from their bytes in Rust (``_core.read_step_response``,
src/server/step_view.rs), equal dm_env_rpc's own unpacking of what protobuf wrote: dtypes,
shapes and special values (hypothesis), a tensor without a shape, and corrupt answers named."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")
from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb  # noqa: E402
from dm_env_rpc.v1 import tensor_utils  # noqa: E402
from gimbal_gym._core import read_step_response  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

_DTYPES = [np.float32, np.float64, np.bool_, np.uint64, np.int64, np.int32, np.uint32, np.int8, np.uint8]
_SHAPES = hnp.array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=9)


@st.composite
def arrays(draw):
    dtype = draw(st.sampled_from(_DTYPES))
    return draw(hnp.arrays(dtype, _SHAPES))


def _answer(tensors: dict[int, pb.Tensor], state: int = 1) -> bytes:
    r = pb.EnvironmentResponse()
    r.step.state = state
    for uid, t in tensors.items():
        r.step.observations[uid].CopyFrom(t)
    return r.SerializeToString()


@settings(max_examples=150, deadline=None)
@given(st.lists(arrays(), min_size=1, max_size=4), st.sampled_from([1, 2, 3]))
def test_a_step_answer_reads_as_the_protocols_unpacking(arrays, state):
    tensors = {uid + 1: tensor_utils.pack_tensor(a) for uid, a in enumerate(arrays)}
    got_state, got = read_step_response(_answer(tensors, state))
    assert got_state == state and set(got) == set(tensors)
    for uid, a in enumerate(arrays, 1):
        want = np.asarray(tensor_utils.unpack_tensor(tensors[uid])).reshape(a.shape)
        g = got[uid]
        assert g.dtype == a.dtype and g.shape == a.shape
        assert g.tobytes() == want.astype(a.dtype).tobytes() == a.tobytes()  # NaN payloads, -0.0 too
        assert g.flags.writeable and g.flags.c_contiguous


def test_a_tensor_without_a_shape_is_one_dimensional_and_other_answers_are_left_alone():
    t = pb.Tensor()
    t.doubles.array.extend([1.0, 2.0, 3.0])
    state, got = read_step_response(_answer({4: t}))
    assert got[4].tolist() == [1.0, 2.0, 3.0] and got[4].shape == (3,)
    t = pb.Tensor(shape=[-1, 2])
    t.floats.array.extend([1.0, 2.0, 3.0, 4.0])
    assert read_step_response(_answer({5: t}))[1][5].shape == (2, 2)
    error = pb.EnvironmentResponse()
    error.error.code = 3
    error.error.message = "no"
    assert read_step_response(error.SerializeToString()) is None
    assert read_step_response(pb.EnvironmentResponse(create_world=pb.CreateWorldResponse()).SerializeToString()) is None


def test_a_corrupt_answer_is_a_clear_error():
    t = pb.Tensor(shape=[2, 2])
    t.floats.array.extend([1.0] * 5)
    with pytest.raises(ValueError, match=r"uid 7: 5 elements for shape \[2, 2\]"):
        read_step_response(_answer({7: t}))
    s = pb.Tensor(shape=[2])
    s.strings.array.extend(["a", "b"])
    with pytest.raises(ValueError, match="strings"):
        read_step_response(_answer({1: s}))
    good = _answer({1: tensor_utils.pack_tensor(np.arange(6, dtype=np.float32))})
    with pytest.raises(ValueError, match="past the end"):
        read_step_response(good[:-3])
    empty = pb.Tensor(shape=[2])
    with pytest.raises(ValueError, match="uid 2 has no payload"):
        read_step_response(_answer({2: empty}))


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
        names = {name for name, uid in env._uids.items() if uid in env._reads[1]}
        # (the ended episodes' observations and their mask only under SAME_STEP)
        expected = set(remote._NEEDED) - ({"final_observation", "has_final"} if mode != "same_step" else set())
        assert names == expected and set(env._uids) == set(remote._NEEDED)
        env.reset(seed=1)
        obs, *_ = env.step(np.zeros((3, 2)))
        lean = remote.make_vec(s.address, "gimbal_gym/Compensation-v0", 3, autoreset_mode=mode, reset_info_keys=[])
        assert {name for name, uid in lean._uids.items() if uid in lean._reads[1]} == expected - {
            "episode_key",
            "plant_params",
        }
        lean.close()
        assert obs.shape == (3, env.single_observation_space.shape[0]) and obs.flags.writeable
        env.close()
    finally:
        s.stop()
