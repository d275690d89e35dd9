"""The ``throughput`` suite: env-steps/s of Compensation-v0, the native vector env against the raw
Rust loop and gymnasium's ``SyncVectorEnv``."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


def run_throughput(
    num_envs: Sequence[int] = (1, 16, 256, 4096),
    threads: Sequence[int] = (1, 2),
    seconds: float = 1.0,
    sync_max_envs: int = 4096,
) -> list[dict[str, Any]]:
    """Env-steps/s of Compensation-v0 with ``randomization="paper"``: the native vector env, the
    raw Rust loop (no Python) and gymnasium's ``SyncVectorEnv`` over single envs, all measured
    in this process, one after the other."""
    import time

    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be finite and > 0, got {seconds!r}")

    import gymnasium as gym

    from gimbal_gym._core import raw_throughput
    from gimbal_gym._task import task_config
    from gimbal_gym.vector import CompensationVectorEnv

    cfg = task_config("compensation", "paper")
    rows: list[dict[str, Any]] = []

    def timed(step: Callable[[], Any], n: int) -> float:
        step()  # warm up
        steps, t0 = 0, time.perf_counter()
        while True:
            step()
            steps += 1
            el = time.perf_counter() - t0
            if el >= seconds and steps >= 3:
                return steps * n / el

    for n in num_envs:
        for t in threads:
            v = CompensationVectorEnv(num_envs=n, num_threads=t, copy=False, randomization="paper")
            v.reset(seed=0)
            a = np.zeros((n, 2))
            rows.append(
                {
                    "impl": "native_vector_env",
                    "num_envs": n,
                    "threads": t,
                    "env_steps_per_s": timed(functools.partial(v.step, a), n),
                }
            )
            steps = max(3, int(200_000 / n))
            rows.append(
                {"impl": "raw_rust", "num_envs": n, "threads": t, "env_steps_per_s": raw_throughput(cfg, n, t, steps)}
            )
        if n <= sync_max_envs:
            sv = gym.vector.SyncVectorEnv(
                [lambda: gym.make("gimbal_gym/Compensation-v0", randomization="paper") for _ in range(n)]
            )
            sv.reset(seed=0)
            sa = np.zeros((n, 2), np.float32)
            rows.append(
                {
                    "impl": "gymnasium_sync_vector_env",
                    "num_envs": n,
                    "threads": 1,
                    "env_steps_per_s": timed(functools.partial(sv.step, sa), n),
                }
            )
            sv.close()
    return rows


def throughput_table(rows: list[dict[str, Any]]) -> str:
    out = [
        "| num_envs | threads | native VectorEnv | raw Rust loop | native / raw | SyncVectorEnv | native / Sync |",
        "|---|---|---|---|---|---|---|",
    ]

    def get(impl: str, n: int, t: int) -> float | None:
        return next(
            (r["env_steps_per_s"] for r in rows if r["impl"] == impl and r["num_envs"] == n and r["threads"] == t),
            None,
        )

    for n in sorted({r["num_envs"] for r in rows}):
        for t in sorted({r["threads"] for r in rows if r["impl"] == "native_vector_env"}):
            nat, raw, sync = (
                get("native_vector_env", n, t),
                get("raw_rust", n, t),
                get("gymnasium_sync_vector_env", n, 1),
            )
            if nat is None or raw is None:
                continue
            sync_s = f"{sync:,.0f}" if sync else "-"
            ratio = f"{nat / sync:.0f}x" if sync else "-"
            out.append(f"| {n} | {t} | {nat:,.0f} | {raw:,.0f} | {nat / raw:.2f} | {sync_s} | {ratio} |")
    return "\n".join(out)
