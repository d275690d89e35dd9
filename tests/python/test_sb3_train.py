"""``python -m gimbal_agents.sb3_train``: tiny PPO and SAC runs train end to end with domain
randomization, write every documented artifact, reload, and are evaluated by the benchmark
suite (paper and robustness) through ``sb3:PATH``."""

import csv
import json

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from gimbal_agents import sb3_train  # noqa: E402
from gimbal_gym import bench, policies  # noqa: E402
from gimbal_gym.bench import robustness  # noqa: E402

TINY = {
    "ppo": {
        "n_envs": 4,
        "env_kwargs": {"episode_steps": 200},
        "algo_kwargs": {"n_steps": 64, "batch_size": 128, "n_epochs": 2},
    },
    "sac": {
        "n_envs": 2,
        "env_kwargs": {"episode_steps": 200},
        "algo_kwargs": {"learning_starts": 100, "buffer_size": 5000, "batch_size": 64},
    },
}


@pytest.fixture(scope="module", params=["ppo", "sac"])
def run_dir(request, tmp_path_factory):
    algo = request.param
    out = tmp_path_factory.mktemp(algo)
    args = [
        "--algo",
        algo,
        "--timesteps",
        "800",
        "--seed",
        "1",
        "--out",
        str(out),
        "--randomization",
        "wide",
        "--hyperparams",
        json.dumps(TINY[algo]),
        "--checkpoint-every",
        "400",
        "--no-progress",
    ]
    assert sb3_train.main(args) == 0
    return algo, out


def test_artifacts(run_dir):
    algo, out = run_dir
    meta = json.loads((out / "meta.json").read_text())
    assert meta["algo"] == algo and meta["env_id"] == "gimbal_gym/Compensation-v0" and meta["randomization"] == "wide"
    assert meta["timesteps"] >= 800 and meta["hyperparams"]["n_envs"] == TINY[algo]["n_envs"]
    assert meta["env_kwargs"]["episode_steps"] == 200  # the override, merged over the recipe's
    assert meta["env_kwargs"]["reference"] == sb3_train.recipe(algo)["env_kwargs"]["reference"]
    ckpts = sorted((out / "checkpoints").glob("model_*_steps.zip"))
    assert ckpts  # at least one checkpoint, with the observation statistics of its moment
    runner = policies.load_runner(f"sb3:{ckpts[0]}")
    assert isinstance(runner.policy, policies.NormalizedPolicy)
    st = json.loads(ckpts[0].with_suffix(".obs_normalization.json").read_text())
    np.testing.assert_array_equal(runner.policy.mean, st["mean"])
    with open(out / "progress.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert rows and "time/total_timesteps" in rows[0]
    monitor = (out / "monitor.csv").read_text().splitlines()
    assert monitor[1] == "r,l,t" and len(monitor) > 2  # episodes of 200 steps finished
    assert float(monitor[2].split(",")[1]) == 200
    assert (out / "learning_curve.png").stat().st_size > 1000


def test_reload_and_evaluate_in_the_suite(run_dir):
    algo, out = run_dir
    model = getattr(sb3, algo.upper()).load(out / "model.zip", device="cpu")
    runner = policies.load_runner(f"sb3:{out / 'model.zip'}")
    assert isinstance(runner, policies.PolicyRunner) and runner.env_id == "gimbal_gym/Compensation-v0"
    # the recipes normalize observations; the suite applies the frozen training statistics
    stats = json.loads((out / "obs_normalization.json").read_text())
    assert json.loads((out / "meta.json").read_text())["obs_normalization"] == "obs_normalization.json"
    assert isinstance(runner.policy, policies.NormalizedPolicy)
    obs = np.linspace(-1, 1, 16).astype(np.float32)
    seen = np.clip(
        (obs - np.array(stats["mean"])) / np.sqrt(np.array(stats["var"]) + stats["epsilon"]),
        -stats["clip_obs"],
        stats["clip_obs"],
    ).astype(np.float32)
    assert not np.allclose(seen, obs)
    np.testing.assert_array_equal(runner.act(obs), model.predict(seen, deterministic=True)[0].astype(np.float64))
    res, _ = bench.run_suite("paper", ["pid", f"sb3:{out / 'model.zip'}"], cases=["set1", "set5"], progress=False)
    name = policies.runner_name(f"sb3:{out / 'model.zip'}")
    assert res["controllers"] == ["pid", name]
    rows = [r for r in res["cases"] if r["controller"] == name]
    assert len(rows) == 4 and all(np.isfinite(r["mean_abs_error_deg"]) for r in rows)
    again, _ = bench.run_suite("paper", [f"sb3:{out / 'model.zip'}"], cases=["set1"], progress=False)
    assert [r["mean_abs_error_deg"] for r in again["cases"]] == [
        r["mean_abs_error_deg"] for r in rows if r["reference"] == "set1"
    ]
    rob = robustness.run_robustness(
        [f"sb3:{out / 'model.zip'}"],
        "wide",
        plants=1,
        sweeps=[("friction_scale", (1.0,))],
        cases=["set1"],
        progress=False,
    )
    assert rob["controllers"] == [name] and len(rob["heldout"]["rows"]) == 2


def test_without_meta_the_algorithm_and_env_are_inferred(run_dir, tmp_path):
    algo, out = run_dir
    (tmp_path / "m.zip").write_bytes((out / "model.zip").read_bytes())
    runner = policies.load_runner(f"sb3:{tmp_path / 'm.zip'}")
    assert runner.env_id == "gimbal_gym/Compensation-v0" and type(runner.policy).__name__ == algo.upper()
    (tmp_path / "obs_normalization.json").write_text(json.dumps({"mean": [0.0] * 3, "var": [1.0] * 3}))
    with pytest.raises(ValueError, match="statistics for observations"):
        policies.load_runner(f"sb3:{tmp_path / 'm.zip'}")


def test_retraining_without_normalization_drops_stale_statistics(tmp_path):
    hp = {**TINY["ppo"], "normalize_obs": False}
    (tmp_path / "obs_normalization.json").write_text(json.dumps({"mean": [0.0] * 16, "var": [1.0] * 16}))
    meta = sb3_train.train("ppo", "gimbal_gym/Compensation-v0", 256, 0, str(tmp_path), hyperparams=hp, progress=False)
    assert meta["obs_normalization"] is None and not (tmp_path / "obs_normalization.json").exists()
    runner = policies.load_runner(f"sb3:{tmp_path / 'model.zip'}")
    assert not isinstance(runner.policy, policies.NormalizedPolicy)
    meta_hp = sb3_train.train(
        "ppo",
        "gimbal_gym/Compensation-v0",
        256,
        0,
        str(tmp_path / "b"),
        hyperparams={**hp, "env_kwargs": {"episode_steps": 100, "randomization": "wide"}},
        progress=False,
    )
    assert meta_hp["randomization"] == "wide"  # recorded from the recipe's env kwargs


def test_recipes_and_errors(tmp_path, capsys):
    for algo in sb3_train.ALGOS:
        r = sb3_train.recipe(algo)
        assert {"n_envs", "env_kwargs", "algo_kwargs", "policy_kwargs", "description"} <= set(r)
    merged = sb3_train.merge(sb3_train.recipe("ppo"), {"algo_kwargs": {"learning_rate": 1e-4}})
    assert (
        merged["algo_kwargs"]["learning_rate"] == 1e-4
        and merged["algo_kwargs"]["n_steps"] == sb3_train.recipe("ppo")["algo_kwargs"]["n_steps"]
    )
    with pytest.raises(ValueError, match="unknown section"):
        sb3_train.merge(sb3_train.recipe("ppo"), {"lr": 1})
    base = ["--timesteps", "10", "--out", str(tmp_path / "x"), "--no-progress"]
    assert sb3_train.main(["--algo", "ppo", "--env", "CartPole-v1", *base]) == 2
    assert "not a gimbal_gym environment" in capsys.readouterr().err
    assert sb3_train.main(["--algo", "ppo", "--hyperparams", "{not json", *base]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert (
        sb3_train.main(["--algo", "ppo", "--hyperparams", '{"policy_kwargs": {"activation_fn": "gelu2"}}', *base]) == 2
    )
    assert "activation_fn" in capsys.readouterr().err
    assert sb3_train.main(["--algo", "ppo", "--randomization", "nonexistent_preset", *base]) == 2
    assert "nonexistent_preset" in capsys.readouterr().err


def test_log_tracking_reward_wrapper(tmp_path):
    import gimbal_gym as gg

    venv = sb3_train.LogTrackingReward(
        gg.sb3.make_vec_env("gimbal_gym/Compensation-v0", n_envs=2, seed=3, episode_steps=20), 0.01, 1.0
    )
    venv.reset()
    a = np.array([[0.1, -0.1], [0.0, 0.2]], np.float32)
    for _ in range(3):
        _, rew, _, infos = venv.step(a)
    for i, info in enumerate(infos):
        err_sq = float(np.sum(np.degrees(info["error"]) ** 2))
        assert info["reward_tracking"] == pytest.approx(-err_sq)
        expected = -np.log1p(err_sq / 0.01**2) + info["reward_action"] + info["reward_smoothness"]
        assert rew[i] == pytest.approx(expected, rel=1e-6)
    with pytest.raises(ValueError, match="log_tracking_reward"):
        sb3_train.train(
            "ppo",
            "gimbal_gym/Compensation-v0",
            10,
            0,
            str(tmp_path / "run"),
            hyperparams={"log_tracking_reward": -1},
            progress=False,
        )
    assert not (tmp_path / "run").exists()  # refused before anything is written
