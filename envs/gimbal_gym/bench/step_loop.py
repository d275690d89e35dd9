"""``gimbal-gym bench step-loop``: a fixed number of native vector-env steps, or of the raw Rust
loop, to run under a profiler (issue 16): ``perf stat -e context-switches`` or ``perf record -e cpu-clock`` of the two loops
show where the native loop's time beyond the raw one goes. The native loop also prints the
Python part of one step: ``Batch.all_stepped_results`` right after each ``Batch.step`` (the
results' tuple and info dict, which lend the arrays the step wrote; median over the steps: a
second call without a step would time copies instead), and the single call ``Batch.step_vector``
against ``Batch.step`` (best of 9).

    perf stat -e context-switches gimbal-gym bench step-loop native 256 2 20000
    perf stat -e context-switches gimbal-gym bench step-loop raw 256 2 22000

(22,000 raw steps match the native loop's 20,000 plus its 2,000 warm-up steps.)
"""

from __future__ import annotations

import argparse
import time
import timeit

import numpy as np

from gimbal_gym._core import MAX_ENVS, MAX_THREADS
from gimbal_gym.cli_args import int_in, positive_int

HELP = "Step the native vector env or the raw Rust loop a fixed number of times, to run under a profiler."


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The arguments of ``gimbal-gym bench step-loop``."""
    ap.add_argument("loop", choices=["native", "raw"], help="the native vector env's loop or the raw Rust loop")
    ap.add_argument("envs", type=int_in(1, MAX_ENVS + 1), help="the batch size")
    ap.add_argument("threads", type=int_in(1, MAX_THREADS + 1), help="worker threads")
    ap.add_argument("steps", type=positive_int, help="batch steps (the native loop adds a tenth as warm-up)")


def run(args: argparse.Namespace) -> int:
    """The loop (module docs); exit status 0."""
    n, t = args.envs, args.threads
    if args.loop == "raw":
        from gimbal_gym._core import raw_throughput
        from gimbal_gym.envs import task_config

        rate = raw_throughput(task_config("compensation", "paper"), n, t, args.steps)
        print(f"raw {n} x {t}: {rate:,.0f} env-steps/s")
        return 0
    from gimbal_gym.vector import CompensationVectorEnv

    v = CompensationVectorEnv(num_envs=n, num_threads=t, copy=False, randomization="paper")
    v.reset(seed=0)
    a = np.zeros((n, 2))
    for _ in range(args.steps // 10):
        v.step(a)
    t0 = time.perf_counter()
    for _ in range(args.steps):
        v.step(a)
    rate = args.steps * n / (time.perf_counter() - t0)
    b = v._batch
    k = max(20, 20000 // n)

    def us(f) -> float:
        return min(timeit.repeat(f, number=k, repeat=9)) / k * 1e6

    after_step = []
    for _ in range(9 * k):
        b.step(a)
        t1 = time.perf_counter()
        b.all_stepped_results(False)
        after_step.append(time.perf_counter() - t1)
    results = float(np.median(after_step)) * 1e6
    both = us(lambda: b.step_vector(a, True, False))
    step = us(lambda: b.step(a))
    v.close()
    print(
        f"native {n} x {t}: {rate:,.0f} env-steps/s; per step: all_stepped_results {results:.1f} us, "
        f"step_vector {both:.1f} us, Batch.step {step:.1f} us"
    )
    return 0
