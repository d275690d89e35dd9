"""RLlib (issue 15): ``gimbal_gym.rllib.register_envs()`` makes the plain ids work on a remote env
runner, which steps the native vector env; ``python -m gimbal_agents.rllib_train`` trains a tiny
PPO run on a local Ray with one remote env runner, writes its checkpoint and learning curve, and
the benchmark suite evaluates the checkpoint through ``rllib:PATH``.

ray[rllib] pins an older gymnasium than the core is tested on, so these run in their own venv
(``bash scripts/setup.sh rllib``; ``scripts/test.sh`` runs
``.venv-rllib/bin/python -m pytest -q tests/python/test_rllib.py``). In a venv without Ray only
the missing-extra messages are tested."""

from __future__ import annotations

import csv
import importlib.util
import json
import math

import gimbal_gym  # noqa: F401 - registers the gymnasium ids
import gymnasium as gym
import numpy as np
import pytest
from gimbal_agents import rllib_train
from gimbal_gym import policies
from gimbal_gym import rllib as gg_rllib

HAVE_RLLIB = importlib.util.find_spec("ray") is not None and importlib.util.find_spec("ray.rllib") is not None
needs_rllib = pytest.mark.skipif(not HAVE_RLLIB, reason="ray[rllib] is not installed (bash scripts/setup.sh rllib)")
without_rllib = pytest.mark.skipif(HAVE_RLLIB, reason="ray[rllib] is installed")

EPISODE_STEPS = 10
ENVS = 4
BATCH = 64  # env steps per iteration: 16 per env, so every env finishes an episode
TINY = {
    "training": {"train_batch_size_per_learner": BATCH, "minibatch_size": 32, "num_epochs": 1},
    "model": {"fcnet_hiddens": [16, 16]},
    "env_kwargs": {"episode_steps": EPISODE_STEPS},
}


def test_env_ids_are_the_registered_tasks():
    assert set(gg_rllib.ENV_IDS) == {k for k in gym.registry if k.startswith("gimbal_gym/")}


def test_the_creator_makes_the_native_vector_env_or_one_env():
    # what an env runner calls: env_config (+ num_envs in vector_entry_point mode)
    vec = gg_rllib.make_env("gimbal_gym/Tracking-v0", {"episode_steps": 5, "num_envs": 3})
    assert type(vec.unwrapped).__module__ == "gimbal_gym.vector" and vec.num_envs == 3
    one = gg_rllib.make_env("gimbal_gym/Tracking-v0", {"episode_steps": 5})
    assert isinstance(one, gym.Env) and one.observation_space == vec.single_observation_space
    vec.close()
    one.close()


@without_rllib
def test_missing_ray_is_one_clear_line(tmp_path, capsys):
    with pytest.raises(ImportError, match="install the rllib extra: bash scripts/setup.sh rllib"):
        gg_rllib.register_envs()
    rc = rllib_train.main(["--algo", "ppo", "--iterations", "1", "--out", str(tmp_path / "run"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "install the rllib extra: bash scripts/setup.sh rllib" in err[0]
    (tmp_path / "module").mkdir()
    (tmp_path / "module" / "class_and_ctor_args.pkl").write_bytes(b"")  # looks like an RLModule dir
    with pytest.raises(ValueError, match="ray\\[rllib\\] is not installed"):
        policies.load_runner(f"rllib:{tmp_path / 'module'}")


def test_bad_arguments_fail_before_ray_starts(tmp_path, capsys):
    assert rllib_train.main(["--algo", "ppo", "--iterations", "1", "--env", "CartPole-v1", "--out", str(tmp_path)]) == 2
    assert "is not a gimbal_gym task" in capsys.readouterr().err
    bad = ["--algo", "ppo", "--iterations", "1", "--out", str(tmp_path), "--hyperparams", '{"algo_kwargs": {}}']
    assert rllib_train.main(bad) == 2
    assert "unknown section 'algo_kwargs'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="no checkpoint directory"):
        policies.load_runner(f"rllib:{tmp_path / 'nothing'}")
    with pytest.raises(ValueError, match="not an RLlib checkpoint"):
        policies.load_runner(f"rllib:{tmp_path}")


def test_runner_names():
    assert policies.runner_name("rllib:runs/ppo") == "rllib:ppo"
    assert policies.runner_name("rllib:runs/ppo/checkpoint") == "rllib:ppo"
    assert policies.runner_name("rllib:runs/ppo/checkpoint/learner_group/learner/rl_module/default_policy") == (
        "rllib:ppo"
    )


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    if not HAVE_RLLIB:
        pytest.skip("ray[rllib] is not installed")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def run_dir(local_ray, tmp_path_factory):
    out = tmp_path_factory.mktemp("rllib_ppo")
    args = [
        "--algo",
        "ppo",
        "--env",
        "gimbal_gym/Compensation-v0",
        "--iterations",
        "2",
        "--num-env-runners",
        "1",
        "--envs-per-runner",
        str(ENVS),
        "--seed",
        "3",
        "--out",
        str(out),
        "--hyperparams",
        json.dumps(TINY),
        "--no-progress",
    ]
    assert rllib_train.main(args) == 0
    return out


@needs_rllib
def test_tiny_run_on_a_remote_env_runner(run_dir):
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["algo"] == "ppo" and meta["env_id"] == "gimbal_gym/Compensation-v0" and meta["seed"] == 3
    assert meta["num_env_runners"] == 1 and meta["envs_per_runner"] == ENVS
    # the remote env runner stepped the native vector env (not a SyncVectorEnv of single envs)
    assert meta["vector_env"] == ["gimbal_gym.vector.CompensationVectorEnv"]
    assert meta["env_kwargs"] == {"episode_steps": EPISODE_STEPS} and meta["randomization"] == "paper"
    assert meta["timesteps"] == 2 * BATCH and meta["normalize_actions"] is True and meta["clip_actions"] is False
    rows = json.loads((run_dir / "learning_curve.json").read_text())
    assert [r["iteration"] for r in rows] == [1, 2]
    assert [r["env_steps"] for r in rows] == [BATCH, 2 * BATCH]
    # every episode is EPISODE_STEPS long; at least one per env per iteration (16 steps per env)
    assert all(r["episode_len_mean"] == EPISODE_STEPS for r in rows)
    assert rows[0]["episodes"] >= ENVS and rows[1]["episodes"] >= rows[0]["episodes"] + ENVS
    # the reward is a penalty (tracking error, action, smoothness): returns are finite and <= 0
    assert all(math.isfinite(r["episode_return_mean"]) and r["episode_return_mean"] <= 0 for r in rows)
    with open(run_dir / "progress.csv", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    assert [float(t["episode_return_mean"]) for t in table] == [r["episode_return_mean"] for r in rows]
    assert (run_dir / "learning_curve.png").stat().st_size > 1000
    assert (run_dir / meta["module"] / "module_state.pkl").is_file()


@needs_rllib
def test_the_checkpoint_evaluates_in_the_suite(run_dir):
    import torch
    from gimbal_gym import bench
    from ray.rllib.core.rl_module.rl_module import RLModule

    runner = policies.load_runner(f"rllib:{run_dir}")
    assert isinstance(runner, policies.PolicyRunner) and runner.env_id == "gimbal_gym/Compensation-v0"
    assert runner.name == "rllib:" + run_dir.name
    # deterministic: the Gaussian's mean, clipped to the action space [-1, 1] (RLlib's unsquash
    # of a [-1, 1] box), computed here from the module's raw outputs
    module = RLModule.from_checkpoint(str(run_dir / "checkpoint/learner_group/learner/rl_module/default_policy"))
    obs = np.linspace(-1, 1, 16).astype(np.float32)
    with torch.no_grad():
        logits = module.forward_inference({"obs": torch.as_tensor(obs[None])})["action_dist_inputs"][0].numpy()
    mean = logits[:2]  # [mean, log_std] per action
    np.testing.assert_allclose(runner.act(obs), np.clip(mean, -1, 1), rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(runner.act(obs), runner.act(obs))
    for spec in (f"rllib:{run_dir / 'checkpoint'}", f"rllib:{run_dir / meta_module(run_dir)}"):
        np.testing.assert_array_equal(policies.load_runner(spec).act(obs), runner.act(obs))
    res, _ = bench.run_suite("paper", ["pid", f"rllib:{run_dir}"], cases=["set1"], progress=False)
    assert res["controllers"] == ["pid", runner.name]
    rows = [r for r in res["cases"] if r["controller"] == runner.name]
    assert len(rows) == 2 and all(np.isfinite(r["mean_abs_error_deg"]) for r in rows)


def meta_module(run_dir) -> str:
    return json.loads((run_dir / "meta.json").read_text())["module"]


@needs_rllib
def test_both_documented_ids_work_with_a_user_config(local_ray):
    """The README's user config: register_envs() then the plain id, and the ``gimbal_gym:`` id
    without registration, each on one remote env runner in vector_entry_point mode."""
    from ray.rllib.algorithms.ppo import PPOConfig

    gg_rllib.register_envs()
    for env_id in ("gimbal_gym/Tracking-v0", "gimbal_gym:gimbal_gym/Tracking-v0"):
        config = (
            PPOConfig()
            .environment(env_id, env_config={"episode_steps": EPISODE_STEPS})
            .env_runners(num_env_runners=1, num_envs_per_env_runner=2, gym_env_vectorize_mode="vector_entry_point")
            .training(train_batch_size_per_learner=32, minibatch_size=32, num_epochs=1)
        )
        algo = config.build_algo()
        try:
            envs = algo.env_runner_group.foreach_env_runner(
                lambda r: (type(r.env.unwrapped).__name__, r.num_envs), local_env_runner=False
            )
            assert envs == [("TrackingVectorEnv", 2)], env_id
        finally:
            algo.stop()
