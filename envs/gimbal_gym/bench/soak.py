"""``gimbal-gym bench soak`` (a benchmark, not a test): step a native vector env with frequent
autoresets for a bounded time and report the process's resident memory over the run, to show
that it stays flat.

    gimbal-gym bench soak --seconds 60 --num-envs 4096 --threads 2

Prints one line per interval (elapsed s, env-steps, RSS MiB) and a summary: RSS at the start of
the stepping, at the end, and the largest; exit 1 if the RSS grew by more than --max-growth-mib
between the first and the last interval (after the warm-up).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np

from gimbal_gym._core import MAX_ENVS, MAX_THREADS
from gimbal_gym.cli_args import float_in, int_in, positive_float

HELP = "Step a vector env with frequent autoresets for a while and report its resident memory over time."


def rss_mib() -> float:
    """The resident set size now, MiB (from /proc; the peak from getrusage elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:  # pragma: no cover - not Linux
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``gimbal-gym bench soak``."""
    ap.add_argument("--seconds", type=positive_float(1e6, " s"), default=60.0, help="how long to step")
    ap.add_argument("--num-envs", type=int_in(1, MAX_ENVS + 1), default=4096, help="envs in the vector env")
    ap.add_argument("--threads", type=int_in(1, MAX_THREADS + 1), default=2, help="worker threads")
    ap.add_argument(
        "--episode-steps",
        type=int_in(1, 100_001),
        default=50,
        help="steps per episode (at most 100000), so that envs autoreset often",
    )
    ap.add_argument("--interval", type=positive_float(1e6, " s"), default=5.0, help="seconds between reports")
    ap.add_argument(
        "--max-growth-mib",
        type=float_in(0, 1e9, " MiB"),
        default=16.0,
        help="the RSS growth after the warm-up above which the exit status is 1, MiB",
    )


def run(args: argparse.Namespace) -> int:
    """The soak (module docs); exit status 1 if the RSS grew by more than ``--max-growth-mib``."""
    import gymnasium as gym

    import gimbal_gym  # noqa: F401  (registers the environments)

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
    warm = time.perf_counter()
    for _ in range(2 * args.episode_steps):  # warm-up: every env through an autoreset (within --seconds)
        if time.perf_counter() - warm >= args.seconds:
            break
        venv.step(actions)
    samples: list[tuple[float, int, float]] = []
    t0 = time.perf_counter()
    steps, next_report = 0, 0.0

    def sample(el: float) -> None:
        samples.append((el, steps * args.num_envs, rss_mib()))
        print(f"{el:7.1f} s  {steps * args.num_envs:>12,} env-steps  RSS {samples[-1][2]:8.1f} MiB", flush=True)

    while True:
        el = time.perf_counter() - t0
        if el >= args.seconds:
            sample(el)  # (the end of the run: always its last sample, on an interval or not)
            break
        if el >= next_report:
            sample(el)
            next_report += args.interval
        venv.step(actions)
        steps += 1
    venv.close()
    first, last = samples[0][2], samples[-1][2]
    peak = max(s[2] for s in samples)
    rate = samples[-1][1] / max(samples[-1][0], 1e-9)
    print(f"RSS: start {first:.1f} MiB, end {last:.1f} MiB, peak {peak:.1f} MiB; {rate:,.0f} env-steps/s")
    if last - first > args.max_growth_mib:
        print(
            f"gimbal-gym bench soak: the RSS grew by {last - first:.1f} MiB, more than --max-growth-mib "
            f"{args.max_growth_mib:g}",
            file=sys.stderr,
        )
        return 1
    return 0
