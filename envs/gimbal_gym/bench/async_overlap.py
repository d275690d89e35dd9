"""How much asynchronous stepping (``make_vec(..., batch_size=B)``, EnvPool-style ``send``/
``recv``) gains over a synchronous step loop when the policy takes time.

The policy is simulated: each inference call waits ``latency_ms`` and returns cheap actions of
the observations. ``wait="busy"`` spins, holding a core and the GIL (a forward pass on the CPU);
``wait="sleep"`` sleeps, leaving the core to the workers (waiting for an accelerator). Three loops, each with
``batch`` envs per inference call:

- ``sync``: ``num_envs = batch``, ``step(policy(obs))``: stepping and inference alternate;
- ``async``: ``num_envs = 2 * batch``, ``batch_size = batch`` (EnvPool's recommended double
  buffer): ``recv()`` one batch, compute its actions while the other batch steps in the workers,
  ``send`` them;
- ``halves``: ``num_envs = batch``, ``batch_size = batch // 2``: the same envs as ``sync`` in two
  halves (each inference call then covers half as many envs).

``measure`` returns one row (a dict) per (batch, latency) point; ``markdown`` formats them.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["DEFAULT_POINTS", "markdown", "measure", "policy"]

#: (envs per inference call, inference latency in ms) points of the default run.
DEFAULT_POINTS: tuple[tuple[int, float], ...] = ((256, 0.5), (1024, 2.0))


def policy(obs: np.ndarray, latency_s: float, wait: str = "busy") -> np.ndarray:
    """The simulated policy: wait ``latency_s`` seconds (``busy``: spinning; ``sleep``:
    sleeping), then actions in [-0.5, 0.5] from the first two observations of each row (float64,
    ``(len(obs), 2)``)."""
    end = time.perf_counter() + latency_s
    if wait == "sleep":
        if latency_s > 0:
            time.sleep(latency_s)
    else:
        while time.perf_counter() < end:
            pass
    return 0.5 * np.tanh(obs[:, :2].astype(np.float64))


def _make(env_id: str, num_envs: int, batch_size: int | None, num_threads: int | None, kwargs: dict[str, Any]):
    return gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        batch_size=batch_size,
        num_threads=num_threads,
        **kwargs,
    )


def _sync_rate(env: Any, latency_s: float, seconds: float, warmup: int, wait: str) -> float:
    obs, _ = env.reset(seed=0)
    steps = 0
    t0 = 0.0
    k = 0
    while True:
        if k == warmup:
            t0, steps = time.perf_counter(), 0
        obs, *_ = env.step(policy(obs, latency_s, wait))
        steps += env.num_envs
        k += 1
        if k > warmup and time.perf_counter() - t0 >= seconds:
            return steps / (time.perf_counter() - t0)


def _async_rate(env: Any, latency_s: float, seconds: float, warmup: int, wait: str) -> float:
    env.async_reset(seed=0)
    steps = 0
    t0 = 0.0
    k = 0
    while True:
        if k == warmup:
            t0, steps = time.perf_counter(), 0
        obs, _, _, _, _, ids = env.recv()
        env.send(policy(obs, latency_s, wait), ids)
        steps += len(ids)
        k += 1
        if k > warmup and time.perf_counter() - t0 >= seconds:
            rate = steps / (time.perf_counter() - t0)
            while env.in_flight:  # leave nothing in flight (close would drop it anyway)
                env.recv()
            return rate


def measure(
    points: Iterable[tuple[int, float]] = DEFAULT_POINTS,
    env_id: str = "gimbal_gym/Compensation-v0",
    seconds: float = 1.0,
    num_threads: int | None = None,
    warmup: int = 5,
    wait: str = "busy",
    **env_kwargs: Any,
) -> list[dict[str, Any]]:
    """One row per ``(batch, latency_ms)`` point: env-steps/s of the ``sync``, ``async`` and
    ``halves`` loops (module docs), each run for ``seconds`` after ``warmup`` iterations, the
    gains ``async / sync`` and ``halves / sync``, and ``step_ms``, one synchronous step of
    ``batch`` envs without a policy. ``num_threads``: the pool's workers (and the synchronous
    batch's rayon threads); ``wait``: how the policy waits (module docs); ``env_kwargs`` go to
    ``gymnasium.make_vec``."""
    if wait not in ("busy", "sleep"):
        raise ValueError(f"wait must be 'busy' or 'sleep', got {wait!r}")
    rows = []
    for batch, latency_ms in points:
        if batch < 2:
            raise ValueError(f"batch must be at least 2 (it is halved), got {batch}")
        latency_s = latency_ms / 1000.0
        env = _make(env_id, batch, None, num_threads, env_kwargs)
        try:
            step_rate = _sync_rate(env, 0.0, min(seconds, 0.5), warmup, "busy")
            sync = _sync_rate(env, latency_s, seconds, warmup, wait)
        finally:
            env.close()
        env = _make(env_id, 2 * batch, batch, num_threads, env_kwargs)
        try:
            threads = env.unwrapped._batch.num_threads
            async_ = _async_rate(env, latency_s, seconds, warmup, wait)
        finally:
            env.close()
        env = _make(env_id, batch, batch // 2, num_threads, env_kwargs)
        try:
            halves = _async_rate(env, latency_s, seconds, warmup, wait)
        finally:
            env.close()
        rows.append(
            {
                "env": env_id,
                "batch": batch,
                "latency_ms": latency_ms,
                "wait": wait,
                "step_ms": 1000.0 * batch / step_rate,
                "threads": threads,
                "sync_steps_per_s": sync,
                "async_steps_per_s": async_,
                "halves_steps_per_s": halves,
                "async_gain": async_ / sync,
                "halves_gain": halves / sync,
            }
        )
    return rows


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| batch | latency (ms) | wait | step (ms) | threads | sync (steps/s) | async 2B/B (steps/s) | gain | halves B/(B/2) (steps/s) | gain |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['batch']} | {r['latency_ms']:g} | {r['wait']} | {r['step_ms']:.2f} | {r['threads']} | "
            f"{r['sync_steps_per_s']:,.0f} | {r['async_steps_per_s']:,.0f} | {r['async_gain']:.2f}x | "
            f"{r['halves_steps_per_s']:,.0f} | {r['halves_gain']:.2f}x |"
        )
    return "\n".join(lines)
