"""Stable-Baselines3: its env checker on every task, the VecEnv adapter's semantics, and a short
PPO run that trains, saves, reloads and is evaluated."""

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")
import gimbal_gym as gg  # noqa: E402
from gimbal_gym._core import EPISODE_SOURCES  # noqa: E402
from gimbal_gym.sb3 import make_vec_env  # noqa: E402
from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402

IDS = ["gimbal_gym/Compensation-v0", "gimbal_gym/Tracking-v0", "gimbal_gym/Stabilization-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id):
    import gymnasium as gym

    sb3_check_env(gym.make(env_id, episode_steps=50).unwrapped, warn=True)


def test_vec_env_adapter_semantics():
    venv = make_vec_env("gimbal_gym/Compensation-v0", n_envs=3, seed=5, episode_steps=4)
    obs = venv.reset()
    assert obs.shape == (3, 16) and obs.dtype == np.float32
    single = gg.envs.CompensationEnv(episode_steps=4)
    o, _ = single.reset(seed=6)
    np.testing.assert_array_equal(obs[1], o)  # env i seeded seed + i
    for _ in range(4):
        obs, rew, dones, infos = venv.step(np.zeros((3, 2), np.float32))
        o, r, _, trunc, _ = single.step(np.zeros(2, np.float32))
        assert rew[1] == pytest.approx(r)
    assert dones.all()
    for info in infos:
        assert "terminal_observation" in info and info["TimeLimit.truncated"] is True
    np.testing.assert_array_equal(infos[1]["terminal_observation"], o)
    o_next, _ = single.reset()
    np.testing.assert_array_equal(obs[1], o_next)
    assert len(venv.get_attr("plant")) == 3
    from stable_baselines3.common.monitor import Monitor

    assert venv.env_is_wrapped(Monitor) == [True] * 3  # episode statistics, as SB3's make_vec_env
    assert make_vec_env("gimbal_gym/Compensation-v0", n_envs=1, monitor=False).env_is_wrapped(Monitor) == [False]
    assert all(info["episode"]["l"] == 4 for info in infos)
    # the native control metrics of the episode pass through beside Monitor's r, l, t
    metrics = [k for k, _ in EPISODE_SOURCES if k not in ("r", "l", "t")]
    assert all(info["episode"][k].shape == (2,) for info in infos for k in metrics)
    assert venv.seed(9) == [9, 10, 11]
    venv.close()


@pytest.mark.parametrize("info_plant", [False, True])
def test_vec_env_adapter_matches_dummy_vec_env(info_plant):
    """Infos (with Monitor's episode statistics), reset infos and per-env methods as SB3's
    DummyVecEnv over the Monitor-wrapped single envs (what SB3's make_vec_env builds)."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    env_id, n, kw = "gimbal_gym/Tracking-v0", 3, dict(episode_steps=3, randomization="wide", info_plant=info_plant)
    native = make_vec_env(env_id, n_envs=n, seed=2, **kw)
    dummy = DummyVecEnv([lambda: Monitor(gym.make(env_id, **kw)) for _ in range(n)])
    dummy.seed(2)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    assert native.env_is_wrapped(Monitor) == dummy.env_is_wrapped(Monitor) == [True] * n

    def same_info(a, b):
        assert sorted(a) == sorted(b)
        for k in a:
            if k == "episode":  # Monitor's: the same return and length; "t" is wall-clock time
                assert sorted(b[k]) == ["l", "r", "t"] and sorted(a[k]) == sorted(key for key, _ in EPISODE_SOURCES)
                assert a[k]["r"] == b[k]["r"] and a[k]["l"] == b[k]["l"] and type(a[k]["l"]) is type(b[k]["l"])
            elif isinstance(a[k], np.ndarray):
                np.testing.assert_array_equal(a[k], b[k])
            else:
                assert a[k] == b[k] and type(a[k]) is type(b[k]), k

    for i in range(n):
        same_info(native.reset_infos[i], dummy.reset_infos[i])
    rng = np.random.default_rng(0)
    for _ in range(7):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = native.step(a), dummy.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(r1, r2, rtol=1e-6)
        for x, y in zip(i1, i2):
            same_info(x, y)
        for i in range(n):
            same_info(native.reset_infos[i], dummy.reset_infos[i])
    # per-env methods act on the selected envs only
    before = native.get_attr("plant")
    ((obs0, info0),) = native.env_method("reset", indices=[0], seed=123)
    o_single, i_single = gym.make(env_id, **kw).reset(seed=123)
    assert ("plant" in info0) == info_plant
    np.testing.assert_array_equal(obs0, o_single)
    same_info(info0, i_single)
    after = native.get_attr("plant")
    assert after[1:] == before[1:]
    assert len(native.env_method("plant", indices=[2])) == 1
    with pytest.raises(ValueError, match="whole native batch"):
        native.env_method("close", indices=[1])
    with pytest.raises(AttributeError, match="render_mode"):
        native.set_attr("render_mode", "rgb_array")


def test_short_ppo_run_trains_saves_reloads_and_evaluates(tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "log"))  # SB3's default logger dir, not /tmp
    venv = make_vec_env("gimbal_gym/Compensation-v0", n_envs=8, seed=0, episode_steps=200)
    model = sb3.PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=2, seed=0, device="cpu", verbose=0)
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(str(tmp_path / "log"), ["csv"]))
    model.learn(total_timesteps=3072)
    # the episode statistics reach SB3 without a VecMonitor: ep_rew_mean is logged
    assert len(model.ep_info_buffer) >= 8 and all(e["l"] == 200 for e in model.ep_info_buffer)
    header = (tmp_path / "log" / "progress.csv").read_text().splitlines()[0].split(",")
    assert "rollout/ep_rew_mean" in header and "rollout/ep_len_mean" in header
    path = tmp_path / "ppo.zip"
    model.save(path)
    loaded = sb3.PPO.load(path, device="cpu")
    eval_env = make_vec_env("gimbal_gym/Compensation-v0", n_envs=2, seed=100, episode_steps=200)
    mean, std = evaluate_policy(loaded, eval_env, n_eval_episodes=2, deterministic=True)
    assert np.isfinite(mean) and np.isfinite(std)


def test_lazy_attribute():
    assert gg.sb3.make_vec_env is make_vec_env


def test_not_a_gimbal_env():
    with pytest.raises(ValueError):
        make_vec_env("CartPole-v1", n_envs=2)


def test_plant_params_through_set_options_and_env_method():
    """SB3's per-env options: ``set_options`` rows set each env's plant parameters at the next
    ``reset()`` (once: the reset after samples again), ``env_method("reset", options=...)`` gives
    the row to each selected env; ``reset_infos`` report them, the other parameters as sampled."""
    col = gg._core.PLANT_PARAM_NAMES.index("m_m")
    k = len(gg._core.PLANT_PARAM_NAMES)
    venv = make_vec_env("gimbal_gym/Compensation-v0", n_envs=3, seed=2, episode_steps=4)
    masses = [1.1, 1.2, 1.3]
    rows = [{"plant_params": np.where(np.arange(k) == col, m, np.nan)} for m in masses]
    venv.set_options(rows)
    venv.reset()
    got = np.array([info["plant_params"] for info in venv.reset_infos])
    assert got.shape == (3, k)
    np.testing.assert_array_equal(got[:, col], masses)
    venv.reset()  # the options were used once: the masses are sampled again
    assert [info["plant_params"][col] for info in venv.reset_infos] != masses
    out = venv.env_method("reset", indices=[0, 2], options=rows[0])
    assert [o[1]["plant_params"][col] for o in out] == [1.1, 1.1]
    assert venv.reset_infos[0]["plant_params"][col] == venv.reset_infos[2]["plant_params"][col] == 1.1
    assert venv.reset_infos[1]["plant_params"][col] != 1.1
