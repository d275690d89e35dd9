"""The cost of an autoreset step against a plain step of the native vector env (issue 15).

1024 envs of Compensation-v0 with 50-step episodes, all started together, so that every 51st
step (NEXT_STEP) or every 50th (SAME_STEP) resets all of them. Prints, per autoreset mode and
``info_plant`` setting, the median time of a plain step, of an autoreset step, their ratio and
the env-steps/s over whole episodes.

    PYTHONPATH=envs .venv/bin/python benches/autoreset_step.py [--envs 1024] [--episodes 6]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from gimbal_gym.vector import CompensationVectorEnv


def measure(num_envs: int, episodes: int, mode: str, threads: int | None, **kw) -> tuple[float, float, float]:
    v = CompensationVectorEnv(num_envs=num_envs, autoreset_mode=mode, num_threads=threads, episode_steps=50, **kw)
    v.reset(seed=0)
    a = np.zeros((num_envs, 2), np.float32)
    plain: list[float] = []
    reset: list[float] = []
    t_all = time.perf_counter()
    steps = 0
    for _ in range(episodes * 51):
        t0 = time.perf_counter()
        _, _, _, trunc, info = v.step(a)
        dt = time.perf_counter() - t0
        steps += 1
        autoreset = (not v._batch.stepped.all()) if mode == "next_step" else bool(trunc.any())
        (reset if autoreset else plain).append(dt)
    total = time.perf_counter() - t_all
    v.close()
    return float(np.median(plain)), float(np.median(reset)), steps * num_envs / total


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=1024)
    p.add_argument("--episodes", type=int, default=6)
    p.add_argument("--threads", type=int, default=None)
    args = p.parse_args()
    print(f"num_envs={args.envs}, episode_steps=50, threads={args.threads or 'all'}")
    print("| mode | info_plant | plain step ms | autoreset step ms | ratio | env-steps/s |")
    print("|---|---|---|---|---|---|")
    for mode in ("next_step", "same_step"):
        for info_plant in (False, True):
            try:
                plain, reset, rate = measure(args.envs, args.episodes, mode, args.threads, info_plant=info_plant)
            except TypeError:  # a tree before the flag (its infos always carry the plant dicts)
                if info_plant:
                    continue
                plain, reset, rate = measure(args.envs, args.episodes, mode, args.threads)
                info_plant = "(no flag: plant dicts)"  # type: ignore[assignment]
            print(
                f"| {mode} | {info_plant} | {plain * 1e3:.3f} | {reset * 1e3:.3f} | {reset / plain:.1f}x | {rate:,.0f} |"
            )


if __name__ == "__main__":
    main()
