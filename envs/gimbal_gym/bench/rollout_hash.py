"""``gimbal-gym bench rollout-hash``: one hash of rollouts of all three tasks in both autoreset
modes with resets (NEXT_STEP, SAME_STEP) and both randomizations (vector env of 70 envs, 2
threads, 37-step episodes, 120 steps of seeded random actions). ``tests/python/test_golden.py``
pins it (key ``gimbal-gym bench rollout-hash`` of ``tests/golden/rollouts.json``) for both kernels:
a refactor must print the same hash with ``--kernel scalar`` and ``--kernel simd``."""

from __future__ import annotations

import argparse
import hashlib

import numpy as np

#: The key of the hash in ``tests/golden/rollouts.json``.
GOLDEN_KEY = "gimbal-gym bench rollout-hash"
HELP = "Print the hash of seeded rollouts of every task that tests/golden/rollouts.json pins."


def rollout_hash(kernel: str | None = None) -> str:
    """The SHA-256 hex digest of the rollouts (module docs), stepped by ``kernel`` (``"scalar"``,
    ``"simd"``, or None: the fastest this CPU supports)."""
    import gymnasium as gym

    import gimbal_gym  # noqa: F401  (registers the environments)

    h = hashlib.sha256()
    for task in ("Compensation", "Tracking", "Stabilization"):
        for mode in ("next_step", "same_step"):
            for rnd in ("paper", "wide"):
                v = gym.make_vec(
                    f"gimbal_gym/{task}-v0",
                    num_envs=70,
                    vectorization_mode="vector_entry_point",
                    num_threads=2,
                    autoreset_mode=mode,
                    episode_steps=37,
                    randomization=rnd,
                    kernel=kernel,
                )
                obs, _ = v.reset(seed=5)
                h.update(obs.tobytes())
                rng = np.random.default_rng(0)
                for _ in range(120):
                    a = rng.uniform(-0.3, 0.3, (70, 2)).astype(np.float32)
                    obs, r, te, tr, info = v.step(a)
                    for x in (obs, r, te, tr, info.get("state", b"-"), info.get("delta_u_measured", b"-")):
                        h.update(x if isinstance(x, bytes) else np.ascontiguousarray(x).tobytes())
                v.close()
    return h.hexdigest()


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``gimbal-gym bench rollout-hash``."""
    p.add_argument(
        "--kernel",
        choices=("simd", "scalar"),
        default=None,
        help="the kernel that steps the envs (default: the fastest this CPU supports)",
    )


def run(args: argparse.Namespace) -> int:
    """Print the hash; exit status 0."""
    print(rollout_hash(args.kernel))
    return 0
