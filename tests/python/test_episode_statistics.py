"""The episode statistics (``info["episode"]``, computed in the engine, docs/OUTPUTS.md) against a
recomputation from the step infos of the episode: the return, the length and per axis the mean,
maximum and RMS of ``|error|`` in degrees, the RMS of ``torque`` and the fraction of ``saturated``
steps, to 1e-9; in every autoreset mode, stepped synchronously and through ``send``/``recv``, in
the single env, with gymnasium's mask conventions, and beside gymnasium's own
``RecordEpisodeStatistics`` (``episode_statistics=False``)."""

from __future__ import annotations

import time

import gimbal_gym  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from gimbal_gym._core import EPISODE_INFO, EPISODE_SOURCES

KEYS = [k for k, _ in EPISODE_SOURCES]
ENV = "gimbal_gym/Compensation-v0"
# drives that saturate now and then (the actions reach the drive limit), so that the fraction of
# saturated steps is neither always 0 nor always 1
KW = dict(randomization="wide", episode_steps=9)


def recompute(steps: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]) -> dict[str, np.ndarray | float]:
    """The statistics of an episode from its step infos ``(reward, error, torque, saturated)``."""
    reward = np.array([s[0] for s in steps])
    e = np.degrees(np.abs(np.array([s[1] for s in steps])))
    torque = np.array([s[2] for s in steps])
    saturated = np.array([s[3] for s in steps], dtype=float)
    return {
        "r": float(np.sum(reward)),
        "l": len(steps),
        "mean_abs_error_deg": e.mean(axis=0),
        "max_abs_error_deg": e.max(axis=0),
        "rms_error_deg": np.sqrt((e**2).mean(axis=0)),
        "effort_rms_nm": np.sqrt((torque**2).mean(axis=0)),
        "saturation_fraction": saturated.mean(axis=0),
    }


def check(episode: dict, row, steps, t_max: float) -> None:
    """``episode`` (row ``row`` of a vector env's, or the single env's) against the recomputation."""
    want = recompute(steps)
    got = {k: (np.asarray(episode[k])[row] if row is not None else episode[k]) for k in KEYS}
    assert got["l"] == want["l"] and np.asarray(got["l"]).dtype.kind == "i"
    for k, v in want.items():
        np.testing.assert_allclose(got[k], v, rtol=1e-9, atol=1e-9, err_msg=k)
    assert 0.0 <= got["t"] <= t_max


class Tracker:
    """The step infos of each env's current episode, checked against its statistics when it ends."""

    def __init__(self, n: int):
        self.steps: list[list] = [[] for _ in range(n)]
        self.checked = 0
        self.t0 = time.perf_counter()

    def reset(self, i: int) -> None:
        self.steps[i] = []

    def row(self, infos: dict, reward: float, j: int, i: int, ended: bool, episode: dict | None, e_row: int) -> None:
        """Row ``j`` of ``infos`` is env ``i``'s step (``reward``); ``ended``: its episode ended, whose
        statistics are row ``e_row`` of ``episode``."""
        self.steps[i].append((reward, infos["error"][j], infos["torque"][j], infos["saturated"][j]))
        if ended:
            assert episode is not None
            check(episode, e_row, self.steps[i], time.perf_counter() - self.t0)
            self.checked += 1
            self.steps[i] = []


def track_vector_step(tr: Tracker, result: tuple, ids: np.ndarray, same_step: bool) -> np.ndarray:
    """Feed a vector step's (or recv's) rows to ``tr``; the rows whose episode ended."""
    _, reward, terminated, truncated, infos = result[:5]
    ended = terminated | truncated
    episode = infos.get(EPISODE_INFO)
    if ended.any():
        np.testing.assert_array_equal(infos["_" + EPISODE_INFO], ended)
        # the rows of the envs whose episode did not end are zero
        for k in KEYS:
            assert not np.asarray(episode[k])[~infos["_" + EPISODE_INFO]].any(), k
    else:
        assert EPISODE_INFO not in infos and "_" + EPISODE_INFO not in infos
    for j, i in enumerate(ids):
        done = same_step and infos.get("_final_info", np.zeros(len(ids), bool))[j]
        src = infos["final_info"] if done else infos
        if not src.get("_error", np.zeros(len(ids), bool))[j]:
            tr.reset(i)  # an autoreset row: env i begins an episode
            continue
        tr.row(src, float(reward[j]), j, i, bool(ended[j]), episode, j)
    return ended


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
@pytest.mark.parametrize("env_id", [ENV, "gimbal_gym/Stabilization-v0"])
def test_vector_statistics_are_the_recomputation(mode, env_id):
    n = 5
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **KW)
    tr = Tracker(n)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for k in range(40):
        if k == 13:  # env 2 alone starts over
            mask = np.zeros(n, bool)
            mask[2] = True
            env.reset(options={"reset_mask": mask})
            tr.reset(2)
        result = env.step(rng.uniform(-1.5, 1.5, (n, 2)))
        ended = track_vector_step(tr, result, np.arange(n), mode == "same_step")
        if mode == "disabled" and ended.any():
            env.reset(options={"reset_mask": ended})
            for i in np.flatnonzero(ended):
                tr.reset(i)
    assert tr.checked >= 3 * n
    env.close()


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_statistics_through_send_and_recv(mode):
    """Rows in completion order: each env's statistics are its own."""
    n, b = 6, 4
    env = gym.make_vec(
        ENV, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, batch_size=b, **KW
    )
    tr = Tracker(n)
    env.unwrapped.async_reset(seed=1)
    rng = np.random.default_rng(2)
    for _ in range(60):
        *result, ids = env.unwrapped.recv()  # (a reset's row has no step infos: it starts over)
        track_vector_step(tr, tuple(result), ids, mode == "same_step")
        env.unwrapped.send(rng.uniform(-1.5, 1.5, (b, 2)), ids)
    assert tr.checked >= n
    env.close()


def test_single_env_statistics_are_the_recomputation():
    env = gym.make(ENV, **KW)
    t0 = time.perf_counter()
    rng = np.random.default_rng(4)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert EPISODE_INFO not in info
        steps = []
        while True:
            _, reward, terminated, truncated, info = env.step(rng.uniform(-1.5, 1.5, 2).astype(np.float32))
            steps.append((reward, info["error"], info["torque"], info["saturated"]))
            if terminated or truncated:
                break
            assert EPISODE_INFO not in info
        ep = info[EPISODE_INFO]
        assert isinstance(ep["r"], float) and isinstance(ep["l"], int) and isinstance(ep["t"], float)
        assert ep["mean_abs_error_deg"].shape == (2,) and list(ep) == KEYS
        check(ep, None, steps, time.perf_counter() - t0)
    # a saturating drive is counted: 2 N m per unit action is beyond both drives' torque limits
    env = gym.make("gimbal_gym/Tracking-v0", episode_steps=5, action_scale=[2.0, 2.0])
    env.reset(seed=0)
    for _ in range(5):
        info = env.step(np.ones(2, np.float32))[4]
        assert info["saturated"].all()
    np.testing.assert_array_equal(info[EPISODE_INFO]["saturation_fraction"], [1.0, 1.0])


def test_episode_statistics_off_and_gymnasiums_record_episode_statistics():
    """``episode_statistics=False`` leaves them out, and gymnasium's wrappers (which refuse infos
    that have them) then record the same ``r`` and ``l``."""
    n = 3
    ours = gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", **KW)
    theirs = gym.wrappers.vector.RecordEpisodeStatistics(
        gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", episode_statistics=False, **KW)
    )
    ours.reset(seed=5)
    theirs.reset(seed=5)
    seen = 0
    for _ in range(12):
        a = np.full((n, 2), 0.3)
        i1, i2 = ours.step(a)[4], theirs.step(a)[4]
        if EPISODE_INFO in i2:
            np.testing.assert_array_equal(i1["_" + EPISODE_INFO], i2["_" + EPISODE_INFO])
            np.testing.assert_allclose(i1[EPISODE_INFO]["r"], i2[EPISODE_INFO]["r"], rtol=1e-12)
            np.testing.assert_array_equal(i1[EPISODE_INFO]["l"], i2[EPISODE_INFO]["l"])
            seen += 1
        else:
            assert EPISODE_INFO not in i1
    assert seen == 1
    single = gym.wrappers.RecordEpisodeStatistics(gym.make(ENV, episode_statistics=False, episode_steps=4))
    single.reset(seed=0)
    for _ in range(4):
        info = single.step(np.zeros(2, np.float32))[4]
    assert info[EPISODE_INFO]["l"] == 4
    with pytest.raises(TypeError, match="episode_statistics"):
        gym.make(ENV, episode_statistics="no")
