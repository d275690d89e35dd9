"""Soak benchmark (not a test): step a native vector env with frequent autoresets for a bounded
time and report the process's resident memory over the run, to show that it stays flat.

    .venv/bin/python benches/soak.py --seconds 60 --num-envs 4096 --threads 2

Prints one line per interval (elapsed s, env-steps, RSS MiB) and a summary: RSS at the start of
the stepping, at the end, and the largest; exit 1 if the RSS grew by more than --max-growth-mib
between the first and the last interval (after the warm-up).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import gimbal_gym  # noqa: F401  (registers the environments)
import gymnasium as gym
import numpy as np


def rss_mib() -> float:
    """The resident set size now, MiB (from /proc; the peak from getrusage elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:  # pragma: no cover - not Linux
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Soak a native vector env and report its memory over time.")
    ap.add_argument("--seconds", type=float, default=60.0, help="how long to step (default 60).")
    ap.add_argument("--num-envs", type=int, default=4096, help="envs in the vector env (default 4096).")
    ap.add_argument("--threads", type=int, default=2, help="worker threads (default 2).")
    ap.add_argument(
        "--episode-steps", type=int, default=50, help="steps per episode, so envs autoreset often (default 50)."
    )
    ap.add_argument("--interval", type=float, default=5.0, help="seconds between reports (default 5).")
    ap.add_argument("--max-growth-mib", type=float, default=16.0, help="allowed RSS growth after warm-up (default 16).")
    args = ap.parse_args(argv)
    venv = gym.make_vec(
        "gimbal_gym/Compensation-v0",
        num_envs=args.num_envs,
        vectorization_mode="vector_entry_point",
        num_threads=args.threads,
        episode_steps=args.episode_steps,
        randomization="wide",
    )
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, (args.num_envs, 2)).astype(np.float32)
    for _ in range(2 * args.episode_steps):  # warm-up: every env through an autoreset
        venv.step(actions)
    samples: list[tuple[float, int, float]] = []
    t0 = time.perf_counter()
    steps, next_report = 0, 0.0
    while True:
        el = time.perf_counter() - t0
        if el >= next_report:
            samples.append((el, steps * args.num_envs, rss_mib()))
            print(f"{el:7.1f} s  {steps * args.num_envs:>12,} env-steps  RSS {samples[-1][2]:8.1f} MiB", flush=True)
            next_report += args.interval
        if el >= args.seconds:
            break
        venv.step(actions)
        steps += 1
    venv.close()
    first, last = samples[0][2], samples[-1][2]
    peak = max(s[2] for s in samples)
    rate = samples[-1][1] / max(samples[-1][0], 1e-9)
    print(f"RSS: start {first:.1f} MiB, end {last:.1f} MiB, peak {peak:.1f} MiB; {rate:,.0f} env-steps/s")
    return 0 if last - first <= args.max_growth_mib else 1


if __name__ == "__main__":
    sys.exit(main())
