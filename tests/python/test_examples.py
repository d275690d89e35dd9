"""The examples in examples/ run as their docstrings say."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
from gimbal_gym import bench

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXAMPLES = os.path.join(ROOT, "examples")


def test_py_policy_example_beats_pid_on_set1(tmp_path):
    policy = f"py:{os.path.join(EXAMPLES, 'viscous_compensation_policy.py')}:ViscousCompensation"
    assert (
        bench.main(
            ["--controllers", f"pid,{policy}", "--cases", "set1", "--out", str(tmp_path), "--no-plots", "--no-progress"]
        )
        == 0
    )
    with open(tmp_path / "results.json", encoding="utf-8") as f:
        rows = json.load(f)["cases"]
    err = {(r["controller"], r["axis"]): r["mean_abs_error_deg"] for r in rows}
    # cancelling Eqns 18-19's viscous terms roughly halves the PID's Set 1 errors
    for axis in ("azimuth", "elevation"):
        assert err[("py:ViscousCompensation", axis)] < 0.7 * err[("pid", axis)], err


def test_make_vec_training_loop_runs():
    out = subprocess.run(
        [
            sys.executable,
            os.path.join(EXAMPLES, "train_linear_policy.py"),
            "--iterations",
            "2",
            "--num-envs",
            "8",
            "--steps",
            "100",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ},
    )
    assert out.returncode == 0, out.stderr
    scores = [float(line.rsplit(" ", 1)[1]) for line in out.stdout.splitlines() if line.startswith("iteration")]
    assert len(scores) == 2 and np.all(np.isfinite(scores)), out.stdout
    bad = subprocess.run(
        [sys.executable, os.path.join(EXAMPLES, "train_linear_policy.py"), "--num-envs", "3"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "even" in bad.stderr


def test_the_linear_policy_examples_pairs_share_their_plant_and_reference():
    # (the two halves of a +/- pair run on envs of the same seed; the same weights on both
    # halves then earn the same rewards, under `wide` plants too)
    import importlib.util

    import gymnasium as gym

    spec = importlib.util.spec_from_file_location(
        "train_linear_policy", os.path.join(EXAMPLES, "train_linear_policy.py")
    )
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    venv = gym.make_vec("gimbal_gym/Compensation-v0", 4, vectorization_mode="vector_entry_point", randomization="wide")
    weights = np.random.default_rng(0).normal(0, 0.02, (2, 2, venv.single_observation_space.shape[0]))
    rewards = example.rollout(venv, np.concatenate([weights, weights]), 50, [7, 8] * 2)
    np.testing.assert_array_equal(rewards[:2], rewards[2:])
    assert rewards[0] != rewards[1]
    venv.close()
