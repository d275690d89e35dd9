"""Stable-Baselines3: its env checker on every task, the VecEnv adapter's semantics, and a short
PPO run that trains, saves, reloads and is evaluated."""

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402

import gimbal_gym as gg  # noqa: E402
from gimbal_gym.sb3 import make_vec_env  # noqa: E402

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
    for k in range(4):
        obs, rew, dones, infos = venv.step(np.zeros((3, 2), np.float32))
        o, r, _, trunc, _ = single.step(np.zeros(2, np.float32))
        assert rew[1] == pytest.approx(r)
    assert dones.all()
    for info in infos:
        assert "terminal_observation" in info and info["TimeLimit.truncated"] is True
    np.testing.assert_array_equal(infos[1]["terminal_observation"], o)
    o_next, _ = single.reset()
    np.testing.assert_array_equal(obs[1], o_next)
    assert len(venv.get_attr("plant")) == 3 and venv.env_is_wrapped(object) == [False] * 3
    assert venv.seed(9) == [9, 10, 11]
    venv.close()


def test_short_ppo_run_trains_saves_reloads_and_evaluates(tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "log"))  # SB3's default logger dir, not /tmp
    venv = make_vec_env("gimbal_gym/Compensation-v0", n_envs=8, seed=0, episode_steps=200)
    model = sb3.PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=2, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=3072)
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
