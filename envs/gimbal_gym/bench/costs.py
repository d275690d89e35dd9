"""Parts of the ``throughput`` suite beside its grid (``gimbal_gym.bench.throughput``): the cost of
a step in which every env resets, the single env's call against the raw step, and the physical
limit (instructions and flops per env-step of each kernel, the flop/s reached and the fraction
of the CPU's peak).
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

#: f64 flops a core can issue per cycle with AVX2 and FMA (two 4-lane FMA pipes).
AVX2_FMA_FLOP_PER_CYCLE = 16


def timed(step: Callable[[], Any], n: int, seconds: float) -> float:
    """Env-steps/s of ``step`` (one batch step of ``n`` envs), over at least ``seconds`` (the
    throughput suite's and ``remote_rate``'s timer)."""
    step()  # warm up
    steps, t0 = 0, time.perf_counter()
    while True:
        step()
        steps += 1
        el = time.perf_counter() - t0
        if el >= seconds and steps >= 3:
            return steps * n / el


def full_reset_rows(cfg: str, num_envs: Sequence[int], threads: Sequence[int], pairs: int) -> list[dict[str, Any]]:
    """The time of a step in which every env resets against a plain step, in Rust
    (``_core.full_reset_cost``: interleaved, medians), for each kernel."""
    from gimbal_gym._core import full_reset_cost

    rows = []
    for n in num_envs:
        for t in threads:
            for kernel in ("simd", "scalar"):
                plain, after, reset = full_reset_cost(cfg, n, t, pairs, kernel)
                rows.append(
                    {
                        "impl": "full_reset",
                        "kernel": kernel,
                        "num_envs": n,
                        "threads": t,
                        "plain_s": plain,
                        "after_reset_s": after,
                        "reset_s": reset,
                        "ratio": reset / plain,
                    }
                )
    return rows


def _ns_per_call(f: Callable[[], Any], calls: int, rounds: int) -> float:
    f()
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(calls):
            f()
        times.append((time.perf_counter() - t0) / calls)
    return 1e9 * statistics.median(times)


def single_env_rows(cfg: str, seconds: float = 0.5, rounds: int = 5) -> list[dict[str, Any]]:
    """ns per call of ``gymnasium.make("gimbal_gym/Compensation-v0").step``, of the unwrapped env's
    ``step``, and of the raw Rust step of one env (the same configuration), interleaved."""
    import gymnasium as gym

    from gimbal_gym._core import raw_throughput

    env = gym.make("gimbal_gym/Compensation-v0", randomization="paper")
    env.reset(seed=0)
    inner = env.unwrapped
    a = np.zeros(2, np.float32)

    def wrapped() -> None:
        if env.step(a)[3]:
            env.reset()

    def unwrapped() -> None:
        if inner.step(a)[3]:
            inner.reset()

    # calls per round: about `seconds / rounds` of the wrapped call
    t0 = time.perf_counter()
    for _ in range(200):
        wrapped()
    calls = max(100, int(seconds / rounds / ((time.perf_counter() - t0) / 200)))
    made, inner_ns, raw = [], [], []
    for _ in range(rounds):
        made.append(_ns_per_call(wrapped, calls, 1))
        inner_ns.append(_ns_per_call(unwrapped, calls, 1))
        raw.append(1e9 / raw_throughput(cfg, 1, 1, calls))
    env.close()
    rows = [
        {"impl": "single_env_make", "num_envs": 1, "threads": 1, "ns_per_call": statistics.median(made)},
        {"impl": "single_env_unwrapped", "num_envs": 1, "threads": 1, "ns_per_call": statistics.median(inner_ns)},
        {"impl": "single_env_raw", "num_envs": 1, "threads": 1, "ns_per_call": statistics.median(raw)},
    ]
    return rows


def cpu_ghz() -> float | None:
    """The clock the kernel reports for this CPU, GHz (``/proc/cpuinfo``), or None."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("cpu MHz"):
                    return float(line.split(":")[1]) / 1000.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def limit_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The physical limit of the raw loop's rows: per kernel, the counted instructions and
    flops per env-step (``gimbal_gym.bench.counts``, from ``scripts/kernel_counts.py``), the
    flop/s each raw rate reaches and its fraction of the peak ``threads x clock x 16``."""
    from .counts import COUNTS, SOURCE

    ghz = cpu_ghz()
    out = []
    for r in rows:
        if r["impl"] not in ("raw_rust", "raw_rust_scalar") or "episode_steps" in r:
            continue
        kernel = r.get("kernel", "simd" if r["impl"] == "raw_rust" else "scalar")
        c = COUNTS.get(kernel)
        if c is None:
            continue
        flops = r["env_steps_per_s"] * c["flops_f64"]
        peak = None if ghz is None else r["threads"] * ghz * 1e9 * AVX2_FMA_FLOP_PER_CYCLE
        out.append(
            {
                "impl": "physical_limit",
                "kernel": kernel,
                "num_envs": r["num_envs"],
                "threads": r["threads"],
                "instructions_per_env_step": c["instructions"],
                "flops_per_env_step": c["flops_f64"],
                "gflops": flops / 1e9,
                "peak_gflops": None if peak is None else peak / 1e9,
                "fraction_of_peak": None if peak is None else flops / peak,
                "counted_at": SOURCE.get("commit"),
            }
        )
    return out


def machine_load() -> float | None:
    """The 1-minute load average (the machine is shared: the figures are ratios of one run)."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return None
