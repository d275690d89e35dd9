"""``step_info_keys``: the step infos an env gives (None: all; ``()``: none), the same in the
single, vector and remote envs, and a remote env that requests only the observations those need
(so a lean training loop moves a fraction of the bytes)."""

from __future__ import annotations

import gimbal_gym  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym._core import INFO_SOURCES, WIRE_OBSERVATIONS
from gimbal_gym._outputs import STEP_INFO_KEYS, info_key_bits, step_info_keys
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ENV = "gimbal_gym/Compensation-v0"
ALL = tuple(k for k, _, _ in INFO_SOURCES)


def step_keys_of(infos):
    """The step info keys (and masks) among ``infos``' keys."""
    return {k for k in infos if k.lstrip("_") in ALL}


def test_the_keys_are_checked_and_kept_in_the_tables_order():
    assert STEP_INFO_KEYS == ALL
    assert step_info_keys(None) == ALL
    assert step_info_keys(()) == ()
    assert step_info_keys(["error", "reward_action"]) == ("reward_action", "error")
    with pytest.raises(ValueError, match="unknown step info 'errors'"):
        step_info_keys(["errors"])
    with pytest.raises(TypeError, match="step_info_keys must be None or a sequence"):
        step_info_keys("error")
    with pytest.raises(ValueError, match="unknown step info"):
        gym.make(ENV, step_info_keys=["nope"])
    with pytest.raises(ValueError, match="unknown step info"):
        gym.make_vec(ENV, 2, vectorization_mode="vector_entry_point", step_info_keys=["nope"])


@pytest.mark.parametrize("keys", [(), ("error", "reward_tracking")])
def test_single_env_gives_only_the_chosen_step_infos(keys):
    env = gym.make(ENV, step_info_keys=keys, episode_steps=5)
    full = gym.make(ENV, episode_steps=5)
    env.reset(seed=3), full.reset(seed=3)
    for t in range(5):
        a = np.full(2, 0.1 * t)
        (o1, r1, _, tr1, i1), (o2, r2, _, tr2, i2) = env.step(a), full.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and tr1 == tr2
        assert set(i1) == set(keys) | ({"episode"} if tr1 else set())
        for k in keys:
            np.testing.assert_array_equal(i1[k], i2[k])
    assert "episode" in i1 and i1["episode"]["r"] == i2["episode"]["r"]


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("keys", [(), ("qdd", "reward_smoothness", "episode_key")])
def test_vector_env_gives_only_the_chosen_step_infos(mode, keys):
    # (the reset infos' episode_key would join the step infos' at the autoresets)
    kw = {"episode_steps": 6, "autoreset_mode": mode, "reset_info_keys": ["plant_params"]}
    env = gym.make_vec(ENV, 3, vectorization_mode="vector_entry_point", step_info_keys=keys, **kw)
    full = gym.make_vec(ENV, 3, vectorization_mode="vector_entry_point", **kw)
    env.reset(seed=1), full.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(14):  # (fast steps, the steps that end episodes and those that autoreset)
        a = rng.uniform(-1, 1, (3, 2))
        r1, r2 = env.step(a), full.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
        i1, i2 = r1[4], r2[4]
        chosen = {p + k for k in keys for p in ("", "_")}
        assert step_keys_of(i1) == step_keys_of(i2) & chosen  # (none where no env stepped)
        assert set(i1) - step_keys_of(i1) == set(i2) - step_keys_of(i2)  # episode, resets, final_*
        for k in step_keys_of(i1):
            np.testing.assert_array_equal(i1[k], i2[k])
        if "final_info" in i2:
            assert step_keys_of(i1["final_info"]) == step_keys_of(i2["final_info"]) & chosen
            for k in step_keys_of(i1["final_info"]):
                np.testing.assert_array_equal(i1["final_info"][k], i2["final_info"][k])


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("keys", [(), ("error", "reward_action")])
def test_remote_env_requests_only_the_chosen_step_infos_and_equals_the_in_process_one(mode, keys):
    pytest.importorskip("grpc")
    pytest.importorskip("dm_env_rpc")
    from gimbal_gym import remote
    from gimbal_gym._core import Server
    from test_server import assert_infos_equal

    s = Server("127.0.0.1", 0, max_worlds=2, max_envs=64)
    kw = {"episode_steps": 6, "autoreset_mode": mode, "step_info_keys": keys}
    try:
        far = remote.make_vec(s.address, ENV, 4, **kw)
        near = gym.make_vec(ENV, 4, vectorization_mode="vector_entry_point", **kw)
        requested = {name for name, uid in far._uids.items() if uid in far._reads[1]}
        info_wire = {o[1] for o in WIRE_OBSERVATIONS if not o[4] and o[3] in {f for _, f, _ in INFO_SOURCES}}
        expected = {"reward_action", "error"} if keys else set()
        assert requested & info_wire == expected
        assert {"observation", "reward", "terminated", "truncated", "stepped"} <= requested
        far.reset(seed=5), near.reset(seed=5)
        rng = np.random.default_rng(2)
        for _ in range(14):
            a = rng.uniform(-1, 1, (4, 2))
            r1, r2 = far.step(a), near.step(a)
            for x, y in zip(r1[:4], r2[:4]):
                np.testing.assert_array_equal(x, y)
            assert_infos_equal(r1[4], r2[4])
        far.close()
    finally:
        s.stop()


def _per_env(result):
    """A recv's results by env id: each env's row of the results, and of every info key whose
    mask holds it (``info["episode"]``'s by its mask ``_episode``; its wall time apart)."""
    obs, reward, terminated, truncated, infos, ids = result
    rows = {}
    for j, i in enumerate(ids):
        row = {"obs": obs[j].tobytes(), "reward": reward[j], "flags": (terminated[j], truncated[j])}
        for k, v in infos.items():
            if k == "episode":
                if infos["_episode"][j]:
                    row.update({f"episode.{e}": x[j].tobytes() for e, x in v.items() if e != "t"})
            elif k == "final_obs":
                row[k] = None if v[j] is None else v[j].tobytes()
            elif k == "final_info":
                row.update({f"final.{e}": x[j].tobytes() for e, x in v.items() if e in ALL and v["_" + e][j]})
            elif not k.startswith("_") and k not in ("final_info",) and infos["_" + k][j]:
                row[k] = np.asarray(v[j]).tobytes()
        rows[int(i)] = row
    return rows


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
def test_recv_with_chosen_step_infos_equals_a_full_recv(mode):
    """send/recv in batches of 4 of 8 envs whose episodes are out of step: a recv that copies out
    only what ``step_info_keys`` and the statistics read gives, env by env, what the full one
    gives for the chosen keys (the envs of each batch may differ between the two pools: the
    comparison is per env over both batches of a round)."""
    keys = ("reward_action", "qdd")
    kw = {"episode_steps": 5, "autoreset_mode": mode, "batch_size": 4, "reset_info_keys": ["plant_params"]}
    lean = gym.make_vec(ENV, 8, vectorization_mode="vector_entry_point", step_info_keys=keys, **kw).unwrapped
    full = gym.make_vec(ENV, 8, vectorization_mode="vector_entry_point", **kw).unwrapped
    rng = np.random.default_rng(3)
    ids = np.arange(8, dtype=np.int64)
    for env in (lean, full):
        env.async_reset(seed=7)
    ends = 0
    for t in range(30):
        got = []
        for env in (lean, full):
            rows = {**_per_env(env.recv()), **_per_env(env.recv())}
            got.append(rows)
        assert sorted(got[0]) == sorted(got[1]) == list(range(8))
        for i in range(8):
            r1, r2 = got[0][i], got[1][i]
            chosen = {k: v for k, v in r2.items() if k.split(".")[-1] not in ALL or k.split(".")[-1] in keys}
            assert r1 == chosen, (t, i)
            ends += any(k.startswith("episode.") for k in r2)
        a = rng.uniform(-1, 1, (8, 2))
        ended = np.array([got[1][i]["flags"][0] or got[1][i]["flags"][1] for i in range(8)])
        # env t % 8 starts over now and then (episodes out of step); DISABLED resets the ended
        again = ended if mode == "disabled" else np.zeros(8, bool)
        again[t % 8] |= t % 3 == 0
        for env in (lean, full):
            if again.any():
                env._batch.send_reset(ids[again], [None] * int(again.sum()))
            if (~again).any():
                env.send(a[~again], ids[~again])
    assert ends >= 8
    lean.close()
    full.close()


def test_a_server_whose_rows_differ_from_the_clients_is_refused(monkeypatch):
    """A server of another version may send an observation's rows otherwise (the episode
    statistics were every env's before): the client refuses it at once, naming it."""
    pytest.importorskip("grpc")
    pytest.importorskip("dm_env_rpc")
    from gimbal_gym import remote
    from gimbal_gym._core import Server

    # (this client believes that episode_return carries every env's row)
    older = [o[:6] + ("all",) if o[1] == "episode_return" else o for o in WIRE_OBSERVATIONS]
    monkeypatch.setattr(remote, "WIRE_OBSERVATIONS", older)
    s = Server("127.0.0.1", 0, max_worlds=2, max_envs=64)
    try:
        with pytest.raises(ConnectionError, match=r"'episode_return' with shape \[-1\].*another version"):
            remote.make_vec(s.address, ENV, 2)
    finally:
        s.stop()


def _chosen(keys):
    """The step info keys and masks of ``keys`` in the order the infos hold them: the table's,
    each key followed by its mask."""
    return [p + k for k in ALL if k in keys for p in ("", "_")]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(chosen=st.lists(st.sampled_from(ALL), unique=True), n=st.integers(1, 5))
def test_the_batch_builds_exactly_the_chosen_step_infos_in_the_tables_order(chosen, n):
    """``Batch.step_vector`` and ``step_single`` with a key subset's bits (``info_key_bits``)
    build the infos that the full ones hold for those keys, no other, in the table's order."""
    keys = step_info_keys(chosen)
    bits = info_key_bits(keys)
    assert (bits is None) == (keys == ALL)
    lean = gym.make_vec(ENV, n, vectorization_mode="vector_entry_point", step_info_keys=keys).unwrapped
    full = gym.make_vec(ENV, n, vectorization_mode="vector_entry_point").unwrapped
    lean.reset(seed=5), full.reset(seed=5)
    a = np.linspace(-0.5, 0.5, 2 * n).reshape(n, 2)
    (*r1, i1), (*r2, i2) = lean._batch.step_vector(a, True, True, bits), full._batch.step_vector(a, True, True)
    for x, y in zip(r1, r2):
        np.testing.assert_array_equal(x, y)
    assert list(i1) == _chosen(keys)
    assert list(i2) == _chosen(ALL)
    for k in i1:
        np.testing.assert_array_equal(i1[k], i2[k])
    one, one_full = gym.make(ENV, step_info_keys=keys).unwrapped, gym.make(ENV).unwrapped
    one.reset(seed=2), one_full.reset(seed=2)
    s1 = one._batch.step_single(a[0], False, bits)
    s2 = one_full._batch.step_single(a[0], False)
    assert list(s1[4]) == [k for k in ALL if k in keys]
    for k in s1[4]:
        np.testing.assert_array_equal(s1[4][k], s2[4][k])


def test_info_key_bits_past_the_last_key_are_refused_before_anything_steps():
    env = gym.make_vec(ENV, 2, vectorization_mode="vector_entry_point").unwrapped
    env.reset(seed=1)
    b, a = env._batch, np.full((2, 2), 0.3)
    before = b.obs.copy()
    for bit in (len(ALL), 63):
        bad = (1 << bit) | 1
        with pytest.raises(
            ValueError, match=rf"`info_keys`: bit {bit} names no step info key \(there are {len(ALL)}\)"
        ):
            b.step_vector(a, True, False, bad)
        with pytest.raises(ValueError, match="`info_keys`"):
            b.all_stepped_results(False, bad)
    np.testing.assert_array_equal(b.obs, before)  # (nothing stepped)
    one = gym.make(ENV).unwrapped
    one.reset(seed=1)
    with pytest.raises(ValueError, match="`info_keys`"):
        one._batch.step_single(a[0], False, 1 << len(ALL))
    ref = gym.make_vec(ENV, 2, vectorization_mode="vector_entry_point").unwrapped
    ref.reset(seed=1)
    np.testing.assert_array_equal(env.step(a)[0], ref.step(a)[0])


def test_a_field_no_chosen_key_reads_is_written_in_place():
    """A step lends the arrays of the chosen keys' fields only (they are the caller's, and the
    next step writes new ones); a field no key reads keeps its array, written again in place."""
    env = gym.make_vec(ENV, 3, vectorization_mode="vector_entry_point", step_info_keys=("error",)).unwrapped
    env.reset(seed=1)
    b, a = env._batch, np.zeros((3, 2))
    infos = [env.step(a)[4] for _ in range(3)]
    assert infos[0]["error"] is not infos[1]["error"]
    assert "qdd" not in infos[0]
    qdd = b.qdd
    env.step(a)
    assert b.qdd is qdd


def test_rebinding_step_info_keys_checks_them_and_changes_the_next_steps_infos():
    for env in (
        gym.make(ENV).unwrapped,
        gym.make_vec(ENV, 2, vectorization_mode="vector_entry_point").unwrapped,
    ):
        env.reset(seed=1)
        a = np.zeros(env.action_space.shape)
        assert step_keys_of(env.step(a)[4]) >= set(ALL)
        env.step_info_keys = ["error"]
        assert env.step_info_keys == ("error",)
        assert step_keys_of(env.step(a)[4]) <= {"error", "_error"}
        assert "error" in env.step(a)[4]
        env.step_info_keys = None
        assert env.step_info_keys == ALL and step_keys_of(env.step(a)[4]) >= set(ALL)
        with pytest.raises(ValueError, match="unknown step info 'nope'"):
            env.step_info_keys = ["nope"]
        assert env.step_info_keys == ALL  # (a refused assignment leaves the keys as they were)
