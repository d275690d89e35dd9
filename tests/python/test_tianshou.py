"""tianshou 2.x on the native batch (gimbal_gym.tianshou): its Collector and AsyncCollector
step subsets of the envs and reset the ended ones themselves; every env's transitions in the
replay buffer are bitwise a single env's, replayed with the same actions."""

import gymnasium as gym
import numpy as np
import pytest

tianshou = pytest.importorskip("tianshou")
import gimbal_gym as gg  # noqa: E402
from tianshou.algorithm.algorithm_base import Policy, RandomActionPolicy  # noqa: E402
from tianshou.data import AsyncCollector, Batch, Collector, VectorReplayBuffer  # noqa: E402

ENV = "gimbal_gym/Compensation-v0"
STEPS = 6


def _replay_matches_single_envs(buf, n, seed, **kw):
    """Each env's transitions in ``buf`` (in insertion order) against a single env reset with
    ``seed + i`` (then reset() at every episode end) and stepped with the recorded actions."""
    total = 0
    for i in range(n):
        b = buf.buffers[i]
        k = len(b)
        assert k > 0 and b.maxsize > k  # nothing overwritten
        env = gym.make(ENV, episode_steps=STEPS, **kw)
        obs, info = env.reset(seed=seed + i)
        for t in range(k):
            assert b.obs[t].tobytes() == obs.tobytes(), (i, t)
            obs, rew, term, trunc, info = env.step(b.act[t])
            assert b.obs_next[t].tobytes() == obs.tobytes(), (i, t)
            assert b.rew[t] == rew and b.terminated[t] == term and b.truncated[t] == trunc, (i, t)
            assert b.info["episode_key"][t].tolist() == info["episode_key"].tolist()
            if trunc:
                obs, info = env.reset()
        total += k
    return total


@pytest.mark.parametrize("n_episode", [None, 7])
def test_collector_transitions_are_the_single_envs(n_episode):
    n = 3
    envs = gg.tianshou.make_vec(ENV, n, episode_steps=STEPS, randomization="wide")
    assert len(envs) == envs.env_num == n and not envs.is_async
    assert envs.action_space == [envs.venv.single_action_space] * n  # BaseVectorEnv's per-env list
    envs.seed(11)
    policy = RandomActionPolicy(envs.action_space[0])
    policy.action_space.seed(0)
    buf = VectorReplayBuffer(1000, n)
    c = Collector(policy, envs, buf)
    c.reset()
    if n_episode is None:
        stats = c.collect(n_step=42, random=True)
    else:  # (the collector steps fewer envs towards the end: subsets)
        stats = c.collect(n_episode=n_episode, random=True)
        assert stats.n_collected_episodes == n_episode
        assert (stats.lens == STEPS).all()
    total = _replay_matches_single_envs(buf, n, 11, randomization="wide")
    assert total == stats.n_collected_steps
    envs.close()
    envs.close()  # idempotent


class _BoxAsyncCollector(AsyncCollector):
    """tianshou's AsyncCollector with its one-line bug fixed: 2.0.1 keeps the actions of all envs
    in ``np.empty(env_num)``, a 1-D array, so that every Box action space (its own Pendulum-v1
    over a ``SubprocVectorEnv`` included) fails at the first step; here the array has the action
    shape. Everything else is tianshou's own."""

    def reset(self, *args, **kwargs):
        out = super().reset(*args, **kwargs)
        self._current_action_in_all_envs_EA = np.empty((self.env_num, *self.env.action_space[0].shape))
        return out


class _ObsPolicy(Policy):
    """A deterministic policy of the observation. It returns a (zero) hidden state: 2.0.1's
    AsyncCollector indexes the hidden-state array of all envs whether the policy has one or
    not, as its own tests' ``MaxActionPolicy`` does."""

    def forward(self, batch, state=None, **kwargs):
        obs = np.asarray(batch.obs)
        return Batch(act=np.tanh(5.0 * obs[:, :2]), state=np.zeros((len(obs), 1)))


def test_async_collector_with_wait_num_collects_each_envs_own_transitions():
    """tianshou's AsyncCollector over ``wait_num=2``: every step returns the first two envs
    that finished, and the collector resets the envs that ended; each env's transitions in the
    buffer are bitwise a single env's replayed with the recorded actions."""
    n, w = 5, 2
    envs = gg.tianshou.make_vec(ENV, n, wait_num=w, num_threads=2, episode_steps=STEPS, randomization="wide")
    assert envs.is_async
    returned = []
    step = envs.step

    def counting_step(action, id=None):
        out = step(action, id)
        returned.append(len(out[0]))
        return out

    envs.step = counting_step
    envs.seed(5)
    buf = VectorReplayBuffer(1000, n)
    c = _BoxAsyncCollector(_ObsPolicy(action_space=envs.action_space[0]), envs, buf)
    c.reset()
    stats = c.collect(n_step=40)
    assert stats.n_collected_steps >= 40 and stats.n_collected_episodes > 0
    assert returned and all(k == w for k in returned)  # the first wait_num envs, each step
    total = _replay_matches_single_envs(buf, n, 5, randomization="wide")
    assert total == stats.n_collected_steps
    envs.close()


def test_wait_num_steps_return_the_first_finished_envs_bitwise():
    """``wait_num``: each step sends the ready envs and returns the first ``wait_num`` that
    finished, driven here by hand (fetching with ``step(None, waiting_id)`` as
    ``AsyncCollector.reset_env`` does) and checked against single envs after every step."""
    n, w = 5, 2
    envs = gg.tianshou.make_vec(ENV, n, wait_num=w, num_threads=2, episode_steps=STEPS)
    assert envs.is_async
    envs.seed(5)
    obs, _ = envs.reset()
    rng = np.random.default_rng(0)
    singles = [gym.make(ENV, episode_steps=STEPS) for _ in range(n)]
    last = {i: singles[i].reset(seed=5 + i)[0] for i in range(n)}
    assert all(obs[i].tobytes() == last[i].tobytes() for i in range(n))
    ready = list(range(n))
    pending: dict[int, np.ndarray] = {}  # the action of each env in flight
    seen = 0
    for _ in range(40):
        a = rng.uniform(-1, 1, (len(ready), 2)).astype(np.float32)
        pending.update(zip(ready, a))
        o, r, te, tr, infos = envs.step(a, ready)
        ids = [d["env_id"] for d in infos]
        assert len(ids) == w and set(envs.waiting_id).isdisjoint(ids)
        for k, j in enumerate(ids):
            so, sr, _, st, _ = singles[j].step(pending.pop(j))
            assert o[k].tobytes() == so.tobytes() and r[k] == sr and tr[k] == st
            seen += 1
        done = [j for k, j in enumerate(ids) if tr[k]]
        if done:
            ro, _ = envs.reset(env_id=done)
            for k, j in enumerate(done):
                assert ro[k].tobytes() == singles[j].reset()[0].tobytes()
        ready = ids
    assert seen == 40 * w
    envs.step(None, envs.waiting_id)  # what AsyncCollector.reset_env does first
    envs.close()


def test_step_and_reset_of_subsets_and_bad_input():
    envs = gg.tianshou.make_vec(ENV, 4, episode_steps=3)
    obs, infos = envs.reset(env_id=[2, 0], seed=8)
    assert obs.shape == (2, envs.venv.single_observation_space.shape[0])
    assert [d["env_id"] for d in infos] == [2, 0]
    assert [d["episode_key"].tolist() for d in infos] == [[8, 0], [9, 0]]
    with pytest.raises(gg.InvalidConfigError, match="reset"):  # env 1 never reset
        envs.step(np.zeros((1, 2)), [1])
    envs.reset()
    a = np.full((2, 2), 0.2, np.float32)
    ref = gym.make(ENV, episode_steps=3)
    ref.reset(seed=9)  # env 0 of the first reset: seed 8 + 1 ...
    ref.reset()  # ... and the unseeded reset of every env: its next episode
    for _ in range(3):
        o, r, te, tr, inf = envs.step(a, [3, 0])
        assert [d["env_id"] for d in inf] == [3, 0] and "u_d" in inf[1]
        ro, rr, *_ = ref.step(a[1])
    assert o[1].tobytes() == ro.tobytes() and r[1] == rr and tr.all()
    # an ended env is refused (tianshou resets it), and the refused step changed nothing
    with pytest.raises(gg.InvalidConfigError, match="env 0 has ended"):
        envs.step(np.zeros((2, 2)), [1, 0])
    o1, *_ = envs.step(np.zeros((1, 2)), [1])
    for bad, match in (
        (([0, 0],), "distinct"),
        (([4],), "out of range"),
        (([1.5],), "ints"),
    ):
        with pytest.raises(ValueError, match=match):
            envs.step(np.zeros((len(bad[0]), 2)), bad[0])
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((2, 2)), [1])
    with pytest.raises(gg.NonFiniteError):
        envs.step(np.array([[np.nan, 0.0]]), [1])
    with pytest.raises(TypeError, match="autoreset_mode"):
        gg.tianshou.make_vec(ENV, 2, autoreset_mode="same_step")
    with pytest.raises(ValueError, match="wait_num"):
        gg.tianshou.make_vec(ENV, 2, wait_num=3)
    envs.close()
    with pytest.raises(AssertionError, match="after close"):
        envs.step(np.zeros((1, 2)), [1])
