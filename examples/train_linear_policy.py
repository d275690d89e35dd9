"""A minimal training loop on ``gymnasium.make_vec``: random-search (an evolution strategy) over
a linear compensation policy ``a = W obs`` on Compensation-v0, with the native vector env.

    python examples/train_linear_policy.py --iterations 20 --num-envs 64

Each iteration samples ``--num-envs / 2`` perturbations of ``W``, runs each as a +/- pair on
two envs of the same seed (the same plant and reference, so that the pair's difference is the
perturbation's) for ``--steps`` control periods, and moves ``W`` along the reward-weighted
perturbations. It prints the mean reward per step of the current ``W`` on fixed evaluation
seeds after each iteration; the
reward is the env's (minus the squared tracking error in degrees, and small action penalties).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import gimbal_gym  # noqa: F401  (registers the environments)
import gymnasium as gym
import numpy as np

EVAL_SEED = 10**6  # the same evaluation plants and references every iteration, so scores compare


def rollout(venv: gym.vector.VectorEnv, weights: np.ndarray, steps: int, seed: int | list[int]) -> np.ndarray:
    """Run ``weights`` (one ``[2, obs_dim]`` matrix per env) for ``steps`` from ``reset(seed=seed)``
    (an int: env ``i`` gets ``seed + i``; a list: a seed per env); mean reward per env."""
    obs, _ = venv.reset(seed=seed)
    total = np.zeros(venv.num_envs)
    for _ in range(steps):
        actions = np.clip(np.einsum("nij,nj->ni", weights, obs), -1.0, 1.0).astype(np.float32)
        obs, reward, _, _, _ = venv.step(actions)
        total += reward
    return total / steps


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Random search over a linear policy on Compensation-v0 (make_vec).")
    ap.add_argument("--iterations", type=int, default=20, help="search iterations (default 20).")
    ap.add_argument("--num-envs", type=int, default=64, help="envs of the vector env, an even number (default 64).")
    ap.add_argument("--steps", type=int, default=500, help="control periods (1 ms) per rollout (default 500).")
    ap.add_argument("--sigma", type=float, default=0.02, help="perturbation size (default 0.02).")
    ap.add_argument("--lr", type=float, default=0.05, help="step size (default 0.05).")
    ap.add_argument("--seed", type=int, default=0, help="seed of the search and the envs (default 0).")
    args = ap.parse_args(argv)
    if args.num_envs < 2 or args.num_envs % 2:
        ap.error("--num-envs must be an even number >= 2 (perturbations come in +/- pairs)")
    venv = gym.make_vec("gimbal_gym/Compensation-v0", num_envs=args.num_envs, vectorization_mode="vector_entry_point")
    obs_dim = venv.single_observation_space.shape[0]
    rng = np.random.default_rng(args.seed)
    w = np.zeros((2, obs_dim))
    half = args.num_envs // 2
    for it in range(args.iterations):
        eps = rng.standard_normal((half, 2, obs_dim))
        weights = np.concatenate([w + args.sigma * eps, w - args.sigma * eps])
        # every iteration sees new plants and references, the two halves of a pair the same ones
        base = args.seed + 1000 * it
        rewards = rollout(venv, weights, args.steps, [base + p for p in range(half)] * 2)
        adv = rewards[:half] - rewards[half:]
        w += args.lr / (half * args.sigma) * np.einsum("p,pij->ij", adv / (np.std(rewards) + 1e-12), eps)
        score = rollout(venv, np.broadcast_to(w, (args.num_envs, 2, obs_dim)), args.steps, EVAL_SEED).mean()
        print(f"iteration {it + 1}: mean reward of W {score:.4f}")
    venv.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
