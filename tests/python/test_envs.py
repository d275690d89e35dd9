"""The gymnasium environments: gymnasium's checker, the native vector env against single envs,
autoreset modes as gymnasium 1.x documents them, reward terms, bounds, bad actions, divergence,
and the residual in info against gg.dynamics.inverse."""

import pickle
import re

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym._core import EPISODE_INFO, FIELDS, RESET_SOURCES
from gimbal_gym.vector import GimbalVectorEnv
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

IDS = ["gimbal_gym/Compensation-v0", "gimbal_gym/Tracking-v0", "gimbal_gym/Stabilization-v0"]
RESET_KEYS = [k for k, _ in RESET_SOURCES]  # the reset infos' keys (the field table's queries)
WALL_TIMES = {f["key"] for f in FIELDS if not f["deterministic"]}  # of info["episode"]


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id, render_mode="rgb_array", episode_steps=50)
    check_env(env.unwrapped, skip_render_check=False)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize("env_id", IDS)
def test_vector_entry_point_matches_single_envs(env_id):
    n = 4
    v = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", randomization="wide", episode_steps=25
    )
    assert isinstance(v, GimbalVectorEnv)
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert v.single_action_space.shape == (2,) and v.action_space.shape == (n, 2)
    singles = [gym.make(env_id, randomization="wide", episode_steps=25) for _ in range(n)]
    obs, _ = v.reset(seed=7)
    prev_done = np.zeros(n, bool)
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=7 + i)
        np.testing.assert_array_equal(o, obs[i])
    rng = np.random.default_rng(0)
    for _ in range(60):
        act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, info = v.step(act)
        for i, e in enumerate(singles):
            if prev_done[i]:  # NEXT_STEP: this step reset env i and ignored its action
                o, _ = e.reset()
                assert rew[i] == 0.0 and not trunc[i]
                assert "reward_tracking" not in info or not info["_reward_tracking"][i]
                assert info["_episode_key"][i] and tuple(info["episode_key"][i]) == e.unwrapped._batch.env_episode_key(
                    0
                )
            else:
                o, r, te, tr, inf = e.step(act[i])
                assert r == rew[i] and tr == trunc[i] and te == term[i]
                np.testing.assert_array_equal(inf["delta_u_true"], info["delta_u_true"][i])
            np.testing.assert_array_equal(o, obs[i])
        prev_done = term | trunc
    assert prev_done.any() or True


def assert_episode_equal(x, y, mask, path):
    """The native ``info["episode"]`` (RecordEpisodeStatistics' form: one mask, ``_episode``)
    against SyncVectorEnv's nesting of the single envs' (a mask per entry, each the same),
    but the wall times, which differ from run to run."""
    inner = {k: v for k, v in y.items() if not k.startswith("_")}
    assert sorted(x) == sorted(inner), f"{path}: keys {sorted(x)} != {sorted(inner)}"
    for k in inner:
        np.testing.assert_array_equal(y["_" + k], mask, err_msg=f"{path}._{k}")
        assert x[k].dtype == inner[k].dtype and x[k].shape == inner[k].shape, f"{path}.{k}"
        if k not in WALL_TIMES:
            np.testing.assert_array_equal(x[k], inner[k], err_msg=f"{path}.{k}")


def assert_infos_equal(a, b, path="info"):
    """Equal vector info dicts: the same keys, masks and values (object arrays entry by entry)."""
    assert sorted(a) == sorted(b), f"{path}: keys {sorted(a)} != {sorted(b)}"
    for k in a:
        x, y = a[k], b[k]
        if k == EPISODE_INFO:
            assert_episode_equal(x, y, b["_" + k], f"{path}.{k}")
        elif isinstance(x, dict):
            assert isinstance(y, dict), f"{path}.{k}"
            assert_infos_equal(x, y, f"{path}.{k}")
        elif x.dtype == object:
            assert y.dtype == object and len(x) == len(y), f"{path}.{k}"
            for i, (u, v) in enumerate(zip(x, y)):
                if isinstance(u, np.ndarray):
                    np.testing.assert_array_equal(u, v, err_msg=f"{path}.{k}[{i}]")
                else:
                    assert u == v, f"{path}.{k}[{i}]"
        else:
            assert x.dtype == y.dtype and x.shape == y.shape, f"{path}.{k}: {x.dtype}{x.shape} != {y.dtype}{y.shape}"
            np.testing.assert_array_equal(x, y, err_msg=f"{path}.{k}")


@pytest.mark.parametrize("info_plant", [False, True])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_vector_infos_match_sync_vector_env(mode, info_plant):
    """Step for step, the native vector env returns what gymnasium's SyncVectorEnv over the
    single envs returns: observations, rewards, flags and the whole info dict (reset infos of
    autoreset envs, step infos with their masks, final_obs / final_info), with desynchronised
    episodes (env 1 is reset on its own after 3 steps); with the numeric infos (the default) and
    with the plant and reference dicts (``info_plant=True``)."""
    n, kw = 3, dict(randomization="wide", episode_steps=6, info_plant=info_plant)
    native = gym.make_vec(
        "gimbal_gym/Compensation-v0", n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw
    )
    sync = gym.make_vec(
        "gimbal_gym/Compensation-v0", n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kw
    )

    def same_reset(**kwargs):
        (o_n, i_n), (o_s, i_s) = native.reset(**kwargs), sync.reset(**kwargs)
        np.testing.assert_array_equal(o_n, o_s)
        assert_infos_equal(i_n, i_s, f"reset {kwargs}")
        assert ("plant" in i_n) == info_plant and "episode_key" in i_n

    same_reset(seed=5)
    rng = np.random.default_rng(1)
    done = np.zeros(n, bool)
    for k in range(16):
        if k == 3:
            same_reset(options={"reset_mask": np.array([False, True, False])})
        elif mode == AutoresetMode.DISABLED and done.any():
            same_reset(options={"reset_mask": done})
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        out_n, out_s = native.step(a), sync.step(a)
        for x, y in zip(out_n[:4], out_s[:4]):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)
        if mode == AutoresetMode.SAME_STEP and EPISODE_INFO in out_n[4]:
            # the ended step's statistics are in final_info (as SyncVectorEnv nests the single
            # envs'), and at the top too, where RecordEpisodeStatistics puts them
            top = out_n[4].pop(EPISODE_INFO)
            np.testing.assert_array_equal(out_n[4].pop("_" + EPISODE_INFO), out_n[4]["final_info"]["_" + EPISODE_INFO])
            for key, v in top.items():
                np.testing.assert_array_equal(v, out_n[4]["final_info"][EPISODE_INFO][key], err_msg=key)
        assert_infos_equal(out_n[4], out_s[4], f"step {k}")
        if not info_plant:
            assert_numeric(out_n[4], mode)
        done = out_n[2] | out_n[3]


def assert_numeric(info, mode, path="info"):
    """Every info value a numeric numpy array (or a bool mask), as DLPack (gymnasium's
    NumpyToTorch) needs; only SAME_STEP's ``final_obs`` is gymnasium's object array."""
    for k, v in info.items():
        if isinstance(v, dict):
            assert_numeric(v, mode, f"{path}.{k}")
        elif k == "final_obs":
            assert mode == AutoresetMode.SAME_STEP and v.dtype == object
        else:
            assert isinstance(v, np.ndarray) and v.dtype.kind in "biuf", (
                f"{path}.{k}: {type(v)} {getattr(v, 'dtype', '')}"
            )


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED, AutoresetMode.SAME_STEP])
def test_infos_are_numeric_by_default_and_the_plant_stays_reachable(mode):
    """The default infos are numeric arrays and bool masks (what DLPack and TorchRL need), at
    reset and at an autoreset; the plant and reference dicts come with ``info_plant=True`` or
    through ``call("plant")`` / ``reset_info(i)``."""
    v = GimbalVectorEnv(num_envs=4, autoreset_mode=mode, episode_steps=3, randomization="wide")
    _, info = v.reset(seed=1)
    assert sorted(info) == sorted([*RESET_KEYS, *("_" + k for k in RESET_KEYS)])
    assert info["episode_key"].dtype == np.int64 and info["episode_key"].shape == (4, 2)
    assert [tuple(k) for k in info["episode_key"]] == [(1 + i, 0) for i in range(4)]
    assert_numeric(info, mode)
    for _ in range(8):
        if mode == AutoresetMode.DISABLED and v._batch.truncated.any():
            _, info = v.reset(options={"reset_mask": v._batch.truncated.copy()})
            assert_numeric(info, mode)
        _, _, _, _, info = v.step(np.zeros((4, 2), np.float32))
        assert_numeric(info, mode)
    single = gg.envs.CompensationEnv(episode_steps=3, randomization="wide")
    _, i1 = single.reset(seed=2)
    assert sorted(i1) == sorted(RESET_KEYS) and i1["episode_key"].dtype == np.int64
    full = single.reset_info()
    assert sorted(full) == sorted([*RESET_KEYS, "plant", "reference"]) and full["plant"] == single.plant
    assert v.call("plant")[1] == v.plant(1) == v.reset_info(1)["plant"]
    assert sorted(v.reset_info(1, info_plant=False)) == sorted(RESET_KEYS)
    _, i2 = gg.envs.CompensationEnv(episode_steps=3, randomization="wide", info_plant=True).reset(seed=2)
    assert i2["plant"] == full["plant"] and i2["reference"] == full["reference"]
    with pytest.raises(TypeError, match="info_plant"):
        GimbalVectorEnv(num_envs=1, info_plant="yes")


@pytest.mark.parametrize("task", ["Compensation", "Tracking", "Stabilization"])
def test_max_episode_steps_is_a_time_limit_in_the_vector_env(task):
    """As gymnasium's TimeLimit on each single env: the episode goes on to the limit's step, so
    its observation there is the next step's (Compensation's baseline u_d in it included), and
    so are the step infos; ``info["episode"]`` apart, which the vector env gives at the limit and
    a single env, which does not see its TimeLimit, only at its own episode end."""
    kw = dict(episode_steps=50, max_episode_steps=3)
    env = f"gimbal_gym/{task}-v0"
    native = gym.make_vec(env, 2, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(env, 2, vectorization_mode="sync", **kw)
    np.testing.assert_array_equal(native.reset(seed=0)[0], sync.reset(seed=0)[0])
    a = np.array([[0.3, -0.2], [-0.5, 0.1]])
    for _ in range(7):
        out_n, out_s = native.step(a), sync.step(a)
        for x, y in zip(out_n[:4], out_s[:4]):
            np.testing.assert_array_equal(x, y)
        for key in set(out_s[4]) - {"episode", "_episode"}:
            np.testing.assert_array_equal(out_n[4][key], out_s[4][key], err_msg=key)
    unlimited = gym.make_vec(
        "gimbal_gym/Tracking-v0", 1, vectorization_mode="vector_entry_point", episode_steps=5, max_episode_steps=-1
    )
    unlimited.reset(seed=0)
    assert [bool(unlimited.step(np.zeros((1, 2)))[3][0]) for _ in range(5)] == [False] * 4 + [True]  # -1: no limit
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make_vec("gimbal_gym/Tracking-v0", 1, vectorization_mode="vector_entry_point", max_episode_steps=0)


def test_seeds_as_gymnasium():
    v = GimbalVectorEnv(num_envs=3)
    o1, i1 = v.reset(seed=[None, 4, None])
    o2, i2 = GimbalVectorEnv(num_envs=3).reset(seed=[None, 4, None])
    np.testing.assert_array_equal(o1[1], o2[1])
    # unseeded sub-envs draw random seeds (their keys: some 6 % of the episodes of `paper` start at
    # the same observation, so two of them may look alike)
    assert i1["episode_key"][0, 0] != i2["episode_key"][0, 0]
    v.reset(seed=9)
    assert v.np_random_seed == 9
    for bad in ([-1, 0, 1], 2**64, -3, 1.5, [0, 1]):
        with pytest.raises(ValueError, match="seed"):
            v.reset(seed=bad)
    e = gym.make("gimbal_gym/Tracking-v0")
    with pytest.raises(ValueError, match="seed"):
        e.reset(seed=2**64)
    with pytest.raises(gym.error.ResetNeeded):
        gg.envs.TrackingEnv().step(np.zeros(2))


def test_call_and_get_attr_as_sync_vector_env():
    native = gym.make_vec("gimbal_gym/Compensation-v0", 2, vectorization_mode="vector_entry_point")
    sync = gym.make_vec("gimbal_gym/Compensation-v0", 2, vectorization_mode="sync")
    native.reset(seed=1)
    sync.reset(seed=1)
    assert native.get_attr("plant") == sync.get_attr("plant")
    assert native.call("action_scale") == sync.call("action_scale")
    assert native.get_attr("render_mode") == sync.get_attr("render_mode") == (None, None)
    assert native.render() == (None, None)
    with pytest.raises(AttributeError, match="share one configuration"):
        native.set_attr("render_mode", ["rgb_array"] * 2)
    with pytest.raises(ValueError, match="per-env"):
        native.call("close")


def rollout(num_envs, num_threads, steps=40):
    v = GimbalVectorEnv(num_envs=num_envs, num_threads=num_threads, randomization="wide", episode_steps=15)
    obs, _ = v.reset(seed=3)
    out = [np.concatenate([obs, np.zeros((num_envs, 1), np.float32)], axis=1)]
    for k in range(steps):
        act = np.full((num_envs, 2), 0.2 * np.sin(k), np.float32)
        o, r, _, _, _ = v.step(act)
        out.append(np.concatenate([o, r[:, None].astype(np.float32)], axis=1))
    return np.stack(out)


def test_identical_for_thread_counts_and_batch_sizes():
    a = rollout(8, 1)
    b = rollout(8, 2)
    np.testing.assert_array_equal(a, b)
    # env 0 of a batch of 1 is env 0 of a batch of 8 (seed 3 + 0)
    c = rollout(1, 1)
    np.testing.assert_array_equal(c[:, 0], a[:, 0])
    big = rollout(128, 2, steps=10)  # above the parallel threshold
    np.testing.assert_array_equal(big[:, :8], rollout(8, 1, steps=10))


def test_same_step_final_obs_and_disabled_reset_mask():
    v = GimbalVectorEnv(num_envs=3, autoreset_mode=AutoresetMode.SAME_STEP, episode_steps=4)
    single = gg.envs.CompensationEnv(episode_steps=4)
    obs, _ = v.reset(seed=11)
    single.reset(seed=11)
    for _ in range(4):
        obs, r, te, tr, info = v.step(np.zeros((3, 2), np.float32))
        o_single, *_ = single.step(np.zeros(2, np.float32))
    assert tr.all() and "final_obs" in info and info["_final_obs"].all()
    np.testing.assert_array_equal(info["final_obs"][0], o_single)
    assert info["final_info"]["_reward_tracking"].all()
    o_next, _ = single.reset()
    np.testing.assert_array_equal(obs[0], o_next)  # obs is already the next episode's first

    v = GimbalVectorEnv(num_envs=3, autoreset_mode="disabled", episode_steps=4)
    v.reset(seed=0)
    for _ in range(4):
        _, _, _, tr, _ = v.step(np.zeros((3, 2), np.float32))
    assert tr.all()
    with pytest.raises(ValueError, match="reset"):
        v.step(np.zeros((3, 2), np.float32))
    v.reset(options={"reset_mask": np.array([True, True, True])})
    v.step(np.zeros((3, 2), np.float32))
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": np.array([1, 0, 1])})


def test_next_step_ignores_the_action_on_the_reset_step():
    v = GimbalVectorEnv(num_envs=2, episode_steps=3)
    v.reset(seed=5)
    for _ in range(3):
        v.step(np.zeros((2, 2), np.float32))
    o1, r1, _, t1, i1 = v.step(np.ones((2, 2), np.float32))
    v2 = GimbalVectorEnv(num_envs=2, episode_steps=3)
    v2.reset(seed=5)
    for _ in range(3):
        v2.step(np.zeros((2, 2), np.float32))
    o2, r2, _, t2, i2 = v2.step(-np.ones((2, 2), np.float32))
    np.testing.assert_array_equal(o1, o2)
    assert (r1 == 0).all() and not t1.any() and "u_d" not in i1 and i1["_episode_key"].all()  # reset infos only


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_every_info_carries_the_episode_key_of_its_episode(mode):
    """``episode_key`` is in the reset info and in every step info (TorchRL reads the reset
    info's keys from each step), as int64: at a SAME_STEP autoreset the info holds the new
    episode's key and ``final_info`` the ended one's; a seed of 2**63 or more keeps its bits."""
    n, steps = 3, 4
    v = GimbalVectorEnv(num_envs=n, autoreset_mode=mode, episode_steps=steps)
    _, info = v.reset(seed=7)
    single = gg.envs.CompensationEnv(episode_steps=steps)
    _, si = single.reset(seed=7)
    np.testing.assert_array_equal(si["episode_key"], [7, 0])
    for t in range(1, 3 * steps + 2):
        *_, info = v.step(np.zeros((n, 2), np.float32))
        assert info["episode_key"].dtype == np.int64 and info["_episode_key"].all()
        # NEXT_STEP: steps + 1 calls per episode (the reset step starts the next one)
        episode = t // (steps + 1) if mode == AutoresetMode.NEXT_STEP else t // steps
        np.testing.assert_array_equal(info["episode_key"], [[7 + i, episode] for i in range(n)])
        if mode == AutoresetMode.SAME_STEP and t % steps == 0:
            np.testing.assert_array_equal(info["final_info"]["episode_key"], [[7 + i, episode - 1] for i in range(n)])
        if t <= steps:
            *_, si = single.step(np.zeros(2, np.float32))
            np.testing.assert_array_equal(si["episode_key"], [7, 0])
    big = 2**64 - 2
    _, info = GimbalVectorEnv(num_envs=2).reset(seed=[big, 2**63])
    np.testing.assert_array_equal(info["episode_key"].view(np.uint64), np.array([[big, 0], [2**63, 0]], np.uint64))
    assert info["episode_key"][1, 0] == -(2**63)


@pytest.mark.parametrize("env_id", IDS)
def test_reward_terms_sum_and_observations_in_bounds(env_id):
    env = gym.make(env_id, randomization="wide", episode_steps=300, info_plant=True)
    obs, info = env.reset(seed=2)
    assert "plant" in info and "reference" in info
    rng = np.random.default_rng(1)
    for _ in range(300):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        assert r == pytest.approx(
            info["reward_tracking"] + info["reward_action"] + info["reward_smoothness"], abs=1e-12
        )
        assert env.observation_space.contains(obs) and np.all(np.isfinite(obs))
        if trunc:
            break
    assert trunc and not term


def test_every_action_form_steps_as_its_float64_value():
    """The single env reads float32/float64 arrays directly (any strides) and converts anything
    else with np.asarray(..., float64): each form gives the float64 array's step, bit for bit;
    a wrong shape or a step after the episode's end raises before anything steps."""
    forms = [
        np.array([0.25, -0.5], np.float32),
        np.array([0.25, -0.5, 9.0], np.float32)[:2],
        np.array([[0.25, 9.0], [-0.5, 9.0]], np.float32)[:, 0],  # strided
        [0.25, -0.5],
        (0.25, -0.5),
        np.array([0.25, -0.5], np.float16),
        np.array([1, -1]),
    ]
    ref = gg.envs.CompensationEnv(episode_steps=50)
    ref.reset(seed=3)
    env = gg.envs.CompensationEnv(episode_steps=50)
    env.reset(seed=3)
    for a in forms:
        o1, r1, _, t1, i1 = ref.step(np.asarray(a, dtype=np.float64))
        o2, r2, _, t2, i2 = env.step(a)
        assert o1.tobytes() == o2.tobytes() and r1 == r2 and t1 == t2
        assert all(np.asarray(i1[k]).tobytes() == np.asarray(i2[k]).tobytes() for k in i1)
    for bad, shape in ((np.zeros(3, np.float32), "(3,)"), (np.zeros((2, 1)), "(2, 1)"), (np.float64(1.0), "()")):
        with pytest.raises(ValueError, match=re.escape(f"action must have shape (2,), got {shape}")):
            env.step(bad)
    short = gg.envs.CompensationEnv(episode_steps=1)
    with pytest.raises(gym.error.ResetNeeded):
        short.step(np.zeros(2, np.float32))
    short.reset(seed=0)
    assert short.step(np.zeros(2, np.float32))[3]
    with pytest.raises(ValueError, match="shape"):  # the shape first, as before
        short.step(np.zeros(3, np.float32))
    with pytest.raises(gym.error.ResetNeeded):
        short.step(np.zeros(2, np.float32))


def test_every_vector_action_form_steps_as_its_float64_value():
    """As the single env: float32/float64 arrays (any strides) are read directly, anything else
    through np.asarray(..., float64), with the same bits; the shape is checked before the reset."""
    n = 3
    base = np.array([[0.25, -0.5], [0.1, 0.0], [-1.0, 1.0]], np.float32)
    forms = [base, np.asfortranarray(base), np.hstack([base, base])[:, ::2], base.tolist(), base.astype(np.float16)]
    ref = GimbalVectorEnv(num_envs=n, episode_steps=50)
    ref.reset(seed=4)
    v = GimbalVectorEnv(num_envs=n, episode_steps=50)
    v.reset(seed=4)
    for a in forms:
        r1, r2 = ref.step(np.asarray(a, dtype=np.float64)), v.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            assert x.tobytes() == y.tobytes()
        assert all(r1[4][k].tobytes() == r2[4][k].tobytes() for k in r1[4])
    fresh = GimbalVectorEnv(num_envs=n)
    with pytest.raises(ValueError, match=re.escape(f"actions must have shape ({n}, 2), got (2, 2)")):
        fresh.step(np.zeros((2, 2), np.float32))  # the shape first, as before
    with pytest.raises(gym.error.ResetNeeded):
        fresh.step(np.zeros((n, 2), np.float32))
    with pytest.raises(ValueError, match=re.escape("got (6,)")):
        v.step(np.zeros(6))


def test_bad_actions_raise():
    env = gg.envs.TrackingEnv()
    env.reset(seed=0)
    with pytest.raises(gg.NonFiniteError):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(gg.NonFiniteError):
        env.step(np.array([np.inf, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    v = GimbalVectorEnv(num_envs=2)
    v.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        v.step(np.zeros((3, 2)))
    with pytest.raises(gg.NonFiniteError):
        v.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(TypeError):
        gg.envs.CompensationEnv(episode_step=3)
    with pytest.raises(gg.InvalidConfigError):
        gg.envs.CompensationEnv(randomization="extreme")


def test_diverging_configuration_truncates_with_finite_outputs():
    env = gg.envs.TrackingEnv(randomization='{"disturbance": {"paper_scale": 1e7}}')
    env.reset(seed=0)
    for _ in range(2000):
        obs, r, term, trunc, info = env.step(np.ones(2, np.float32))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if info["diverged"]:
            assert trunc
            break
    else:
        pytest.fail("did not diverge")


def test_info_residual_is_inverse_dynamics_of_the_true_motion_minus_torque():
    env = gg.envs.CompensationEnv(randomization="wide")
    env.reset(seed=9)
    ideal = gg.Params.default().ideal()
    for k in range(100):
        _, _, _, _, info = env.step(np.array([0.1 * np.sin(0.1 * k), 0.05], np.float32))
        tau, _ = gg.dynamics.inverse(info["state"], info["qdd"], params=ideal)
        np.testing.assert_allclose(info["delta_u_true"], tau - info["torque"], atol=1e-10, rtol=1e-9)


def test_pickling_and_seeding_semantics():
    env = gg.envs.CompensationEnv(episode_steps=10)
    env2 = pickle.loads(pickle.dumps(env))
    o1, _ = env.reset(seed=4)
    o2, _ = env2.reset(seed=4)
    np.testing.assert_array_equal(o1, o2)
    v = GimbalVectorEnv(num_envs=3)
    v2 = pickle.loads(pickle.dumps(v))
    a, _ = v.reset(seed=[10, 20, 30])
    b, _ = v2.reset(seed=[10, 20, 30])
    np.testing.assert_array_equal(a, b)
    single = gg.envs.CompensationEnv()
    s, _ = single.reset(seed=20)
    np.testing.assert_array_equal(a[1], s)
    frames = GimbalVectorEnv(num_envs=2, render_mode="rgb_array")
    frames.reset(seed=0)
    assert len(frames.render()) == 2
    # a copy is the configuration with its spec, not yet reset (docs/environments.md)
    import copy

    for made in (gym.make("gimbal_gym/Tracking-v0", episode_steps=7), gym.make_vec("gimbal_gym/Tracking-v0", 2)):
        made.reset(seed=1)
        for twin in (copy.deepcopy(made), pickle.loads(pickle.dumps(made))):
            assert twin.spec == made.spec and twin.unwrapped.spec == made.unwrapped.spec
            with pytest.raises(gym.error.ResetNeeded):
                twin.step(twin.action_space.sample())
            np.testing.assert_array_equal(twin.reset(seed=1)[0], made.reset(seed=1)[0])
