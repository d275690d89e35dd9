"""Asynchronous stepping of the native vector env (batch_size, send/recv): step equals send+recv,
any send order gives the synchronous trajectories, gymnasium's array semantics, bad input
refused with nothing sent, close with envs in flight."""

import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym._core import FIELDS
from gimbal_gym.bench.async_overlap import markdown, measure, overlap, overlap_markdown
from hypothesis import given, settings
from hypothesis import strategies as st

IDS = ["gimbal_gym/Compensation-v0", "gimbal_gym/Tracking-v0", "gimbal_gym/Stabilization-v0"]
KW = dict(vectorization_mode="vector_entry_point", randomization="wide", episode_steps=5)
# the keys of info["episode"] that are wall times (they differ from run to run)
WALL_TIMES = {f["key"] for f in FIELDS if not f["deterministic"]}


def make(env_id, n, batch_size=None, **kw):
    return gym.make_vec(env_id, num_envs=n, batch_size=batch_size, **{**KW, **kw})


def action(i, k):
    """Env i's action at its k-th step."""
    return np.array([0.9 * np.sin(7 * k + 13 * i), 0.9 * np.cos(5 * k + 3 * i)])


def info_row(infos, j):
    """Row j of a vector info dict: the entries whose mask is set, as bytes (bitwise; of
    ``info["episode"]`` all but the wall times, which differ from run to run)."""
    out = {}
    for key, v in infos.items():
        if key.startswith("_") or not infos["_" + key][j]:
            continue
        if key == "final_info":
            out[key] = info_row(v, j)
        elif isinstance(v, dict):
            out[key] = {
                k: (np.asarray(x[j]).dtype.str, np.asarray(x[j]).tobytes()) for k, x in v.items() if k not in WALL_TIMES
            }
        else:
            out[key] = (np.asarray(v[j]).dtype.str, np.asarray(v[j]).tobytes())
    return out


def rows_of(result, j):
    obs, rew, term, trunc, infos = result[:5]
    return (obs[j].tobytes(), rew[j].tobytes(), bool(term[j]), bool(trunc[j]), info_row(infos, j))


@pytest.mark.parametrize("env_id", IDS)
def test_step_equals_send_all_and_recv_and_the_synchronous_env(env_id):
    n = 6
    sync = make(env_id, n)
    pool = make(env_id, n, batch_size=n)
    split = make(env_id, n, batch_size=n)
    r_sync = sync.reset(seed=3)
    r_pool = pool.reset(seed=3)
    split.async_reset(seed=3)
    got = split.recv()
    ids = got[5]
    assert sorted(ids) == list(range(n))
    for j, i in enumerate(ids):
        assert got[0][j].tobytes() == r_sync[0][i].tobytes()
        assert info_row(got[4], j) == info_row(r_sync[1], i)
    np.testing.assert_array_equal(r_sync[0], r_pool[0])
    ended = False
    for k in range(14):  # episodes of 5 steps: autoresets included
        a = np.stack([action(i, k) for i in range(n)])
        s = sync.step(a)
        p = pool.step(a)
        split.send(a, np.arange(n))
        q = split.recv()
        for i in range(n):
            assert rows_of(s, i) == rows_of(p, i), (k, i)
        for j, i in enumerate(q[5]):
            assert rows_of(q, j) == rows_of(s, i), (k, i)
        ended |= bool(s[3].any())
    assert ended
    for e in (sync, pool, split):
        e.close()


def trajectories_sync(env_id, n, steps, mode):
    env = make(env_id, n, autoreset_mode=mode)
    r = env.reset(seed=77)
    t = [[rows_of((r[0], np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), r[1]), i)] for i in range(n)]
    for k in range(steps):
        s = env.step(np.stack([action(i, k) for i in range(n)]))
        for i in range(n):
            t[i].append(rows_of(s, i))
    env.close()
    return t


def trajectories_async(env_id, n, steps, mode, batch, rng):
    """Per-env rows through send/recv: after each recv a random part of the idle envs is sent
    back in a random order (all of them when fewer than a batch would be in flight), until
    every env has ``steps`` steps."""
    env = make(env_id, n, batch_size=batch, autoreset_mode=mode, num_threads=2)
    env.async_reset(seed=77)
    t = [[] for _ in range(n)]
    idle: list[int] = []
    while min(map(len, t)) <= steps:
        rng.shuffle(idle)
        m = int(rng.integers(0, len(idle) + 1)) if idle else 0
        if env.in_flight + m < batch:
            m = len(idle)
        go, idle = idle[:m], idle[m:]
        if go:
            env.send(np.stack([action(i, len(t[i]) - 1) for i in go]), go)
        r = env.recv()
        assert len(r[5]) == batch
        for j, i in enumerate(r[5]):
            t[i].append(rows_of(r, j))
            idle.append(int(i))
    env.close()  # (with envs in flight)
    return t


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("batch", [1, 3, 8])
def test_any_send_order_gives_the_synchronous_trajectories(mode, batch):
    env_id, n, steps = "gimbal_gym/Compensation-v0", 8, 12
    want = trajectories_sync(env_id, n, steps, mode)
    got = trajectories_async(env_id, n, steps, mode, batch, np.random.default_rng(batch))
    assert any(w[3] for traj in want for w in traj)  # episodes ended (autoresets compared)
    for i in range(n):
        assert got[i][: steps + 1] == want[i], f"env {i} differs"


def test_returned_arrays_follow_gymnasium():
    n, b = 6, 4
    env = make("gimbal_gym/Tracking-v0", n, batch_size=b)
    assert env.batch_size == b and env.num_envs == n
    env.async_reset(seed=0)
    for _ in range(8):
        obs, rew, term, trunc, infos, ids = env.recv()
        assert obs.dtype == np.float32 and obs.shape == (b, *env.single_observation_space.shape)
        assert all(env.single_observation_space.contains(o) for o in obs)
        assert rew.dtype == np.float64 and rew.shape == (b,)
        assert term.dtype == np.bool_ and trunc.dtype == np.bool_ and term.shape == trunc.shape == (b,)
        assert ids.dtype == np.int64 and ids.shape == (b,) and len(set(ids.tolist())) == b
        for key, v in infos.items():
            assert len(v) == b or (isinstance(v, dict) and all(len(x) == b for x in v.values())), key
        env.send(np.zeros((b, 2), np.float32), ids)
    assert env.in_flight == n
    obs2 = env.recv()[0]
    assert obs2 is not obs  # copy=True: the returned arrays are the caller's
    env.close()


def test_bad_input_is_refused_with_nothing_sent():
    n = 5
    env = make("gimbal_gym/Compensation-v0", n, batch_size=2, episode_steps=50)
    with pytest.raises(gym.error.ResetNeeded):
        env.send(np.zeros((1, 2)), [0])
    with pytest.raises(ValueError, match="no env is in flight"):
        env.recv()
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        env.send(np.zeros((3, 2)), [0, 1])
    with pytest.raises(ValueError, match="non-finite"):
        env.send(np.array([[0.0, np.nan]]), [3])
    with pytest.raises(ValueError, match="out of range"):
        env.send(np.zeros((1, 2)), [5])
    with pytest.raises(ValueError, match="out of range"):
        env.send(np.zeros((1, 2)), [-1])
    with pytest.raises(ValueError, match="appears twice"):
        env.send(np.zeros((2, 2)), [2, 2])
    with pytest.raises(ValueError, match="ints"):
        env.send(np.zeros((1, 2)), [1.5])
    with pytest.raises(ValueError, match="ints"):
        env.send(np.zeros((1, 2)), [True])
    # (int64 ids go to the batch as they are, which checks them; other ints are converted)
    with pytest.raises(ValueError, match=f"env {2**63} is out of range"):
        env.send(np.zeros((1, 2)), np.array([2**63], dtype=np.uint64))
    with pytest.raises(ValueError, match="out of range"):
        env.send(np.zeros((1, 2)), np.array([7], dtype=np.int32))
    with pytest.raises(ValueError, match="appears twice"):
        env.send(np.zeros((2, 2)), np.array([3, 3], dtype=np.uint8))
    for dtype in (np.int64, np.int32):
        with pytest.raises(ValueError, match="empty"):
            env.send(np.zeros((0, 2)), np.array([], dtype=dtype))
    with pytest.raises(ValueError, match="no env ids"):
        env._batch.send(np.zeros((0, 2)), np.array([], dtype=np.int64))
    # a Fortran-ordered action array is not row-major: refused, not misread
    with pytest.raises(ValueError, match="C-contiguous"):
        env._batch.send(np.asfortranarray(np.array([[0.1, 0.2], [0.3, 0.4]])), np.array([0, 1]))
    with pytest.raises(ValueError, match=r"actions\[0, 1\]"):
        env.send(np.array([[0.0, np.inf], [0.0, 0.0]]), np.array([0, 1]))
    with pytest.raises(TypeError, match="float64"):
        env._batch.send(np.zeros((1, 2), dtype=np.float32), np.array([0]))
    assert env.in_flight == 0
    env.send(np.zeros((2, 2)), [0, 1])
    with pytest.raises(ValueError, match="already in flight"):
        env.send(np.zeros((2, 2)), [1, 4])
    with pytest.raises(ValueError, match="in flight"):
        env.step(np.zeros((n, 2)))
    with pytest.raises(ValueError, match="in flight"):
        env.reset()
    with pytest.raises(ValueError, match="in flight"):
        env.plant(0)
    assert env.in_flight == 2
    assert sorted(env.recv()[5].tolist()) == [0, 1]
    env.send(np.zeros((1, 2)), [4])
    with pytest.raises(ValueError, match="only 1 envs are in flight"):
        env.recv()
    env.close()
    with pytest.raises(ValueError, match="closed"):
        env.send(np.zeros((1, 2)), [0])


def test_construction_errors_and_the_synchronous_env():
    with pytest.raises(ValueError, match="batch_size"):
        make("gimbal_gym/Compensation-v0", 4, batch_size=5)
    with pytest.raises(ValueError, match="batch_size"):
        make("gimbal_gym/Compensation-v0", 4, batch_size=0)
    with pytest.raises(ValueError, match="render_mode"):
        make("gimbal_gym/Compensation-v0", 4, batch_size=2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="info_plant"):
        make("gimbal_gym/Compensation-v0", 4, batch_size=2, info_plant=True)
    with pytest.raises(TypeError, match="unexpected keyword argument 'batch_size'"):
        gym.make("gimbal_gym/Compensation-v0", batch_size=2)
    env = make("gimbal_gym/Compensation-v0", 4)
    assert env.batch_size is None and env.in_flight == 0
    with pytest.raises(RuntimeError, match="batch_size"):
        env.recv()
    env.close()


@settings(max_examples=40, deadline=None)
@given(
    ids=st.lists(st.integers(-3, 9), min_size=0, max_size=7),
    rows=st.integers(0, 8),
    value=st.sampled_from([0.3, np.nan, np.inf, -2.0]),
)
def test_fuzzed_sends_are_accepted_whole_or_refused_whole(ids, rows, value):
    n = 6
    env = _FUZZ_ENV
    if env.in_flight:
        while env.in_flight:
            env.unwrapped._batch.recv()
    keys = env.unwrapped._batch.query("episode_key")
    actions = np.full((rows, 2), value)
    valid = (
        len(ids) > 0
        and len(set(ids)) == len(ids)
        and all(0 <= i < n for i in ids)
        and rows == len(ids)
        and np.isfinite(value)
    )
    if valid:
        env.send(actions, ids)
        assert env.in_flight == len(ids)
    else:
        with pytest.raises(ValueError):
            env.send(actions, ids)
        assert env.in_flight == 0
        np.testing.assert_array_equal(env.unwrapped._batch.query("episode_key"), keys)


_FUZZ_ENV = make("gimbal_gym/Compensation-v0", 6, batch_size=1, episode_steps=1000)
_FUZZ_ENV.reset(seed=0)


def _threads() -> int:
    """This process's OS threads (the pool's workers are OS threads, not Python ones)."""
    import os

    return len(os.listdir("/proc/self/task"))


def _settled_threads() -> int:
    """The thread count once the worker threads of earlier envs have exited (a synchronous
    batch's workers exit after it is dropped without being joined)."""
    import gc
    import time

    gc.collect()
    last = _threads()
    for _ in range(200):
        time.sleep(0.005)
        now = _threads()
        if now == last:
            return now
        last = now
    return last


@pytest.mark.skipif(not __import__("os").path.isdir("/proc/self/task"), reason="counts threads in /proc")
def test_close_with_envs_in_flight_joins_the_workers():
    """close() with 400 resets queued stops and joins the workers (it returns, and the threads are
    gone once it has), and the env then refuses every call; dropping a pool in flight joins them
    too."""
    before = _settled_threads()
    env = make("gimbal_gym/Compensation-v0", 400, batch_size=10, num_threads=2)
    assert _threads() == before + 2
    env.async_reset(seed=0)
    assert env.in_flight == 400
    env.close()
    assert _threads() == before
    pool = env.unwrapped._batch
    assert pool.closed
    for call in (
        lambda: pool.recv(),
        lambda: pool.send(np.zeros((1, 2)), np.array([0], dtype=np.int64)),
        lambda: pool.reset(0),
    ):
        with pytest.raises(ValueError, match="closed"):
            call()
    env2 = make("gimbal_gym/Compensation-v0", 400, batch_size=10, num_threads=2)
    env2.async_reset(seed=0)
    assert _threads() == before + 2
    del env2  # dropped in flight
    assert _settled_threads() == before


def test_pickle_keeps_batch_size():
    import pickle

    env = make("gimbal_gym/Compensation-v0", 4, batch_size=2)
    env2 = pickle.loads(pickle.dumps(env))
    assert env2.batch_size == 2
    env.close()
    env2.close()


def test_overlap_bench_rows_and_table():
    rows = measure([(4, 0.05)], seconds=0.02, warmup=1, num_threads=1, episode_steps=20)
    assert len(rows) == 1
    r = rows[0]
    assert r["batch"] == 4 and r["latency_ms"] == 0.05
    for key in ("sync_steps_per_s", "async_steps_per_s", "halves_steps_per_s"):
        assert r[key] > 0
    assert r["async_gain"] == pytest.approx(r["async_steps_per_s"] / r["sync_steps_per_s"])
    table = markdown(rows)
    assert table.count("\n") == 2 and "| 4 | 0.05 | busy |" in table
    assert measure([(2, 0.0)], seconds=0.01, warmup=1, wait="sleep")[0]["wait"] == "sleep"
    with pytest.raises(ValueError, match="wait"):
        measure([(2, 0.0)], wait="nap")


def test_overlap_measures_halves_against_step_and_policy():
    rows = overlap(8, num_threads=2, seconds=0.02, rounds=1, warmup=1, episode_steps=20)
    assert [r["wait"] for r in rows] == ["sleep", "busy"]
    for r in rows:
        assert r["batch_size"] == 4 and r["num_envs"] == 8
        assert r["sync_steps_per_s"] > 0 and r["halves_steps_per_s"] > 0
        assert r["gain"] == r["halves_steps_per_s"] / r["sync_steps_per_s"]
        assert r["latency_ms"] == 0.5 * r["step_ms"]
        assert r["halves_alone"] > 0  # (the halves without a policy against the step without one)
    assert rows[0]["ideal"] == 1.5 and rows[1]["ideal"] == 1.0
    assert "halves" in overlap_markdown(rows)
    with pytest.raises(ValueError, match="even"):
        overlap(7)
    with pytest.raises(ValueError, match="wait"):
        overlap(8, waits=("nap",))


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
@pytest.mark.parametrize("lean", [False, True, None])
def test_recv_into_new_arrays_equals_recv_into_the_batchs(mode, lean):
    """``Batch.recv_arrays`` (what the vector env's ``recv`` uses) against ``Batch.recv`` on a
    twin pool, two receives of 4 of 8 envs a round: env by env, per buffer received, the rows
    ``recv`` wrote into the batch's arrays, bitwise (the episode statistics of the envs that
    ended); in each call, with a mask (``lean`` True or False) exactly the buffers of the mask
    and those always received, the episode statistics only where an env ended, and without one
    (None) every buffer; the batch's own arrays left as they were. (The twins may complete their
    envs in other orders: a worker's share is stepped in env order.)"""
    from gimbal_gym._core import Batch
    from gimbal_gym._outputs import EPISODE_SOURCES, STEP_INFO_KEYS, buffer_mask, buffers_read
    from gimbal_gym.envs import task_config

    cfg = task_config("compensation", "wide", episode_steps=3)
    keys = ("qdd", "reward_action") if lean else STEP_INFO_KEYS
    read = buffers_read(mode == "same_step", True, keys)
    mask = None if lean is None else buffer_mask(read)
    new, old = (Batch(cfg, 8, mode, num_threads=2, batch_size=4) for _ in range(2))
    buffers = [f["name"] for f in FIELDS if not f["query"]]
    episode = {field for _, field in EPISODE_SOURCES}
    always = {"obs", "reward", "terminated", "truncated", "stepped"}
    wall = {f["name"] for f in FIELDS if not f["deterministic"]}
    ids = np.arange(8, dtype=np.int64)
    for b in (new, old):
        b.send_reset(ids, [11 + i for i in range(8)])
    ends = 0
    for t in range(12):
        rows_new, rows_old = {}, {}  # env -> {buffer: bytes}
        for _ in range(2):
            before = {name: getattr(new, name).copy() for name in buffers}
            got, arrays = new.recv_arrays(None, mask)
            ended = bool(np.any(arrays["stepped"] & (arrays["terminated"] | arrays["truncated"])))
            expected = ((read - episode) | always | (episode if ended else set())) & set(buffers)
            assert set(arrays) == (set(buffers) if mask is None else expected), t
            for name in buffers:
                assert getattr(new, name).tobytes() == before[name].tobytes(), (t, name)
            for j, i in enumerate(got.tolist()):
                rows_new[i] = {name: (a.dtype.str, a.shape[1:], a[j].tobytes()) for name, a in arrays.items()}
            want = old.recv(None, mask)
            for j, i in enumerate(want.tolist()):
                rows_old[i] = {
                    name: (getattr(old, name).dtype.str, getattr(old, name).shape[1:], getattr(old, name)[j].tobytes())
                    for name in rows_new.get(i, buffers)
                }
        assert sorted(rows_new) == sorted(rows_old) == list(range(8)), t
        done = np.zeros(8, bool)
        for i in range(8):
            r = rows_new[i]
            stepped, terminated, truncated = (bool(r[name][2][0]) for name in ("stepped", "terminated", "truncated"))
            done[i] = stepped and (terminated or truncated)
            for name, row in r.items():
                if name in wall or (name in episode and not done[i]):
                    continue  # (a wall time differs between the twins; the statistics of an env that did not end are not read)
                assert row == rows_old[i][name], (t, i, name)
        ends += int(done.sum())
        a = np.stack([action(i, t) for i in range(8)])
        for b in (new, old):
            if mode == "disabled" and done.any():
                b.send_reset(ids[done], [None] * int(done.sum()))
            keep = ~done if mode == "disabled" else np.ones(8, bool)
            if keep.any():
                b.send(np.ascontiguousarray(a[keep]), ids[keep])
    assert ends >= 8
    with pytest.raises(ValueError, match="count"):
        new.recv_arrays(0)
    new.close()
    old.close()


def _same_infos(got, want, where, wall=()):
    """Two infos (nested dicts of arrays) alike: the keys in the same order, the values of the
    same type, dtype and shape, and the same bytes but for the wall times (keys ``wall`` of
    ``info["episode"]``: the twins' clocks differ)."""
    assert list(got) == list(want), where
    for k, w in want.items():
        g = got[k]
        if isinstance(w, dict):
            _same_infos(g, w, (*where, k), wall)
        else:
            assert type(g) is type(w) and g.dtype == w.dtype and g.shape == w.shape, (*where, k)
            if w.dtype == object:  # (final_obs: an array per env that ended, else None)
                assert [x is None for x in g] == [x is None for x in w], (*where, k)
                for x, y in zip(g, w):
                    np.testing.assert_array_equal(x, y, err_msg=str((*where, k)))
            elif not (k in wall and "episode" in where):
                np.testing.assert_array_equal(g, w, err_msg=str((*where, k)))


def _in_env_order(ids, results, infos):
    """``results`` and ``infos`` (nested dicts of arrays) of a recv of ``ids`` with their rows in
    env order (the masks too)."""
    order = np.argsort(ids)

    def rows(v):
        return {k: rows(x) for k, x in v.items()} if isinstance(v, dict) else v[order]

    return ids[order], [r[order] for r in results], rows(infos)


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
@pytest.mark.parametrize("keys", [None, (), ("reward_tracking", "qdd", "reward_smoothness", "error")])
def test_recv_results_built_in_rust_equal_the_python_assembly(mode, keys):
    """``Batch.recv_vector`` builds the common recv's results (every env stepped, none ended) in
    Rust: they equal what the vector env assembles from ``recv_arrays`` on a twin (``_results``),
    keys in the same order, the same types and bytes; the other recvs come back as
    ``(ids, arrays)``. Each round sends one half of the envs and receives it back, so both twins
    receive the same envs (the engine does not promise their order: rows are compared in env
    order)."""
    from gimbal_gym._core import EPISODE_SOURCES
    from gimbal_gym._outputs import info_key_bits

    timed = {f["name"] for f in FIELDS if not f["deterministic"]}
    wall = {key for key, field in EPISODE_SOURCES if field in timed}

    kw = {"episode_steps": 4, "autoreset_mode": mode, "batch_size": 3, "num_threads": 1, "step_info_keys": keys}
    new, old = (
        gym.make_vec("gimbal_gym/Compensation-v0", 6, vectorization_mode="vector_entry_point", **kw).unwrapped
        for _ in range(2)
    )
    for env in (new, old):
        env.async_reset(seed=4)
        env.recv(), env.recv()  # (every env received)
    bits, mask = info_key_bits(new.step_info_keys), new._recv_outputs[0]
    rng = np.random.default_rng(1)
    paths = {2: 0, 6: 0}
    ended = np.zeros(6, bool)
    for t in range(40):
        half = np.arange(3) + 3 * (t % 2)
        a = rng.uniform(-1, 1, (3, 2))
        for env in (new, old):
            if mode == "disabled" and ended[half].any():
                env._batch.send_reset(half[ended[half]], [None] * int(ended[half].sum()))
            if (~ended[half]).any() or mode != "disabled":
                go = half if mode != "disabled" else half[~ended[half]]
                env.send(a[: len(go)], go)
        if mode == "disabled":
            ended[half] = False
        got = new._batch.recv_vector(None, mask, bits)
        paths[len(got)] += 1
        *results, ids = got if len(got) == 6 else (*new._results(*got), got[0])
        want_ids, arrays = old._batch.recv_arrays(None, mask)
        *want, want_infos = old._results(want_ids, arrays)
        assert sorted(ids) == sorted(want_ids) == list(half), t
        ids, results, infos = _in_env_order(ids, results[:4], results[4])
        want_ids, want, want_infos = _in_env_order(want_ids, want, want_infos)
        for g, w in zip(results, want):
            assert g.dtype == w.dtype and g.shape == w.shape
            np.testing.assert_array_equal(g, w)
        _same_infos(infos, want_infos, (t,), wall)
        if len(got) == 6 and got[4]:  # (one mask array, all true, shared by every key)
            masks = [v for k, v in got[4].items() if k.startswith("_")]
            assert all(m is masks[0] for m in masks) and masks[0].all()
        ended[ids] = want[2] | want[3]
    assert paths[6] >= 10 and paths[2] >= 3, paths  # (both paths taken)
    for env in (new, old):
        env.send(np.zeros((3, 2)), np.arange(3))
    with pytest.raises(ValueError, match="`info_keys`"):
        new._batch.recv_vector(None, mask, 1 << 20)
    assert new._batch.in_flight == 3  # (nothing received)
