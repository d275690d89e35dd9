"""The envs' output options (`info_plant`, `episode_statistics`, `reset_info_keys`,
`step_info_keys`: `gimbal_gym._options`) as attributes: an assignment is checked as the
constructor's argument is, a refused one changes nothing, a pickle keeps the options as they are
when pickled, and a remote env requests what its options need from then on, so that it stays the
in-process env's twin (hypothesis: random assignments between steps)."""

from __future__ import annotations

import pickle

import gimbal_gym  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym._outputs import RESET_INFO_KEYS, STEP_INFO_KEYS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ENV = "gimbal_gym/Compensation-v0"
OPTIONS = ("info_plant", "episode_statistics", "reset_info_keys", "step_info_keys")

# (value, the error it raises, or None) per option
BAD = {
    "info_plant": [(1, TypeError), (None, TypeError), ("yes", TypeError)],
    "episode_statistics": [(0, TypeError), (None, TypeError)],
    "reset_info_keys": [("episode_key", TypeError), (["nope"], ValueError), (3, TypeError)],
    "step_info_keys": [("error", TypeError), (["error", "nope"], ValueError), (3, TypeError)],
}


def envs():
    return {
        "single": gym.make(ENV, episode_steps=6).unwrapped,
        "vector": gym.make_vec(ENV, 3, vectorization_mode="vector_entry_point", episode_steps=6).unwrapped,
        "async": gym.make_vec(ENV, 3, vectorization_mode="vector_entry_point", episode_steps=6, batch_size=3).unwrapped,
    }


@pytest.mark.parametrize("kind", ["single", "vector", "async"])
def test_an_assignment_is_checked_and_a_refused_one_changes_nothing(kind):
    env = envs()[kind]
    for option, bad in BAD.items():
        before = getattr(env, option)
        for value, error in bad:
            with pytest.raises(error, match=option):
                setattr(env, option, value)
            assert getattr(env, option) == before, (option, value)
    env.step_info_keys = ["error", "reward_action"]
    assert env.step_info_keys == ("reward_action", "error")  # (the table's order, a tuple)
    env.reset_info_keys = []
    assert env.reset_info_keys == ()
    env.step_info_keys = env.reset_info_keys = None
    assert env.step_info_keys == STEP_INFO_KEYS and env.reset_info_keys == RESET_INFO_KEYS
    env.episode_statistics = np.bool_(False)
    assert env.episode_statistics is False


def test_an_async_env_refuses_info_plant_when_assigned_too():
    env = envs()["async"]
    with pytest.raises(ValueError, match="info_plant=True is not supported with batch_size"):
        env.info_plant = True
    assert env.info_plant is False
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros((3, 2)))
    assert "plant" not in info


class AssignsDuringRecv:
    """A batch whose ``recv_vector`` assigns the env's ``step_info_keys`` after it has waited, as
    another thread might during the wait (the rest is the batch's)."""

    def __init__(self, batch, env, values):
        self._batch, self._env, self._values = batch, env, iter(values)

    def recv_vector(self, *args):
        got = self._batch.recv_vector(*args)
        self._env.step_info_keys = next(self._values)
        return got

    def __getattr__(self, name):
        return getattr(self._batch, name)


def test_an_option_assigned_during_a_recv_applies_from_the_next_call():
    """A recv reads the options once, before its wait: one assigned meanwhile loses none of that
    recv's results (its infos are of the old options) and applies from the next recv, as one
    assigned between the calls. Episodes of 3 steps: some recvs end episodes, which the Python
    assembly reads."""
    values = [None, (), ["error", "reward_action"], None, ()] * 3

    def make():
        return gym.make_vec(
            ENV, 4, vectorization_mode="vector_entry_point", episode_steps=3, batch_size=4, step_info_keys=()
        ).unwrapped

    env, twin = make(), make()
    env._batch = AssignsDuringRecv(env._batch, env, values)
    env.async_reset(seed=5)
    twin.async_reset(seed=5)
    for value in values:
        got, want = env.recv(), twin.recv()
        twin.step_info_keys = value
        for g, w in zip(got[:4] + got[5:], want[:4] + want[5:]):
            np.testing.assert_array_equal(g, w)
        assert list(got[4]) == list(want[4])
        for key in want[4]:
            if key == "episode":  # (but the wall time "t", the only key that differs)
                got[4][key].pop("t"), want[4][key].pop("t")
            np.testing.assert_equal(got[4][key], want[4][key])
        env.send(np.zeros((4, 2)), got[5])
        twin.send(np.zeros((4, 2)), want[5])


@pytest.mark.parametrize("kind", ["single", "vector"])
def test_a_pickle_keeps_the_options_as_they_are_when_pickled(kind):
    env = envs()[kind]
    env.step_info_keys = ["error"]
    env.reset_info_keys = ["episode_key"]
    env.episode_statistics = False
    env.info_plant = True
    twin = pickle.loads(pickle.dumps(env))
    for option in OPTIONS:
        assert getattr(twin, option) == getattr(env, option), option
    a = np.zeros(env.action_space.shape)
    (_, i1), (_, i2) = env.reset(seed=4), twin.reset(seed=4)
    assert list(i1) == list(i2)
    for _ in range(7):  # (past an episode's end: the single env is reset there)
        r1, r2 = env.step(a), twin.step(a)
        assert list(r1[4]) == list(r2[4])
        np.testing.assert_array_equal(r1[0], r2[0])
        if kind == "single" and (r1[2] or r1[3]):
            (_, i1), (_, i2) = env.reset(), twin.reset()
            assert list(i1) == list(i2)


# ---- the remote env ------------------------------------------------------------------------
KEY_SETS = st.one_of(
    st.none(),
    st.lists(st.sampled_from(STEP_INFO_KEYS), max_size=4),
)
ASSIGNMENTS = st.one_of(
    st.tuples(st.just("step_info_keys"), KEY_SETS),
    st.tuples(st.just("reset_info_keys"), st.one_of(st.none(), st.lists(st.sampled_from(RESET_INFO_KEYS)))),
    st.tuples(st.just("episode_statistics"), st.booleans()),
    st.tuples(st.sampled_from(["step_info_keys", "reset_info_keys", "episode_statistics"]), st.sampled_from(["x", 2])),
    st.tuples(st.just("info_plant"), st.sampled_from([False, 1])),
)


def test_a_remote_env_refuses_info_plant_when_assigned(loopback_server):
    from gimbal_gym import remote

    far = remote.make_vec(loopback_server.address, ENV, 2)
    try:
        with pytest.raises(ValueError, match="info_plant=True is not available for a remote vector env"):
            far.info_plant = True
        assert far.info_plant is False
    finally:
        far.close()


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(plan=st.lists(st.tuples(ASSIGNMENTS, st.integers(1, 3)), min_size=1, max_size=5))
def test_a_remote_env_follows_its_options_as_the_in_process_env_does(loopback_server, mode, plan):
    from gimbal_gym import remote
    from test_server import assert_infos_equal

    n, kw = 3, {"episode_steps": 4, "autoreset_mode": mode}
    start = {"step_info_keys": (), "episode_statistics": False, "reset_info_keys": []}
    far = remote.make_vec(loopback_server.address, ENV, n, **kw, **start)
    near = gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", **kw, **start).unwrapped
    try:
        (o1, i1), (o2, i2) = far.reset(seed=9), near.reset(seed=9)
        np.testing.assert_array_equal(o1, o2)
        assert_infos_equal(i1, i2)
        rng = np.random.default_rng(0)
        for (option, value), steps in plan:
            outcomes = []
            for env in (far, near):
                try:
                    setattr(env, option, value)
                    outcomes.append(None)
                except (TypeError, ValueError) as e:
                    outcomes.append(type(e))
            assert outcomes[0] == outcomes[1], (option, value, outcomes)
            for o in OPTIONS:
                assert getattr(far, o) == getattr(near, o), o
            for _ in range(steps):
                a = rng.uniform(-1, 1, (n, 2))
                r1, r2 = far.step(a), near.step(a)
                for x, y in zip(r1[:4], r2[:4]):
                    np.testing.assert_array_equal(x, y)
                assert_infos_equal(r1[4], r2[4])
    finally:
        far.close()
        near.close()
