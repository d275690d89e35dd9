"""Hash of rollouts of all three tasks in every autoreset mode (vector env, 2 threads, short episodes).
``tests/python/test_golden.py`` pins it (with the golden rollouts per case), for both kernels:
``--kernel scalar`` or ``--kernel simd`` (default: the fastest this CPU supports)."""

import argparse
import hashlib

import gimbal_gym  # noqa
import gymnasium as gym
import numpy as np


def rollout_hash(kernel: str | None = None) -> str:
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


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--kernel", choices=("simd", "scalar"), default=None)
    print(rollout_hash(parser.parse_args().kernel))
