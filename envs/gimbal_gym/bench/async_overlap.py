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

``overlap`` is the measurement of ARCHITECTURE.md §6 ("Async that overlaps"): ``num_envs`` envs
stepped synchronously against the same envs in two halves (``batch_size = num_envs / 2``), the
policy taking ``fraction`` of the synchronous step's time per full batch (in proportion to its
batch), so that the policy on one half runs while the workers step the other; ideally
``1 + fraction`` times the synchronous rate when the policy sleeps. The sleeps are calibrated
(the policy sleeps its latency less the measured overshoot of ``time.sleep``, with the timer
slack at 1 us where Linux allows), and the realized latencies are reported. Each of ``rounds``
rounds measures the step time, calibrates the policy to it and runs the two loops, which give
the round's ratio; the medians are kept (the gain is the median of the rounds' ratios, whose
range the row carries). ``overlap_markdown`` formats its rows.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from .markdown import table

__all__ = ["DEFAULT_POINTS", "markdown", "measure", "overlap", "overlap_markdown", "policy"]

#: (envs per inference call, inference latency in ms) points of the default run.
DEFAULT_POINTS: tuple[tuple[int, float], ...] = ((256, 0.5), (1024, 2.0))

#: The header, column alignment and row format of the tables of :func:`markdown` and of
#: :func:`overlap_markdown` (:func:`gimbal_gym.bench.markdown.table`).
_POINTS_TABLE = (
    "batch | latency (ms) | wait | step (ms) | threads | sync (steps/s) | async 2B/B (steps/s) | gain | halves B/(B/2) (steps/s) | gain",
    "rrlrrrrrrr",
    "{batch} | {latency_ms:g} | {wait} | {step_ms:.2f} | {threads} | {sync_steps_per_s:,.0f} | {async_steps_per_s:,.0f} | {async_gain:.2f}x | {halves_steps_per_s:,.0f} | {halves_gain:.2f}x",
)
_OVERLAP_TABLE = (
    "num_envs | batch_size | threads | kernel | policy | step infos | step (ms) | policy per batch (ms) | waits (ms, sync / half) | sync (steps/s) | halves (steps/s) | gain (range) | ideal | halves alone / step",
    "rrrlllrrlrrlrr",
    "{num_envs} | {batch_size} | {threads} | {kernel} | {wait} | {step_infos} | {step_ms:.3f} | {latency_ms:.3f} | {wait_sync_ms:.3f} / {wait_half_ms:.3f} | {sync_steps_per_s:,.0f} | {halves_steps_per_s:,.0f} | {gain:.2f}x ({gain_range[0]:.2f}-{gain_range[1]:.2f}) | {ideal:.2f}x | {halves_alone:.2f}x",
)


def policy(obs: np.ndarray, latency_s: float, wait: str = "busy") -> np.ndarray:
    """The simulated policy: wait ``latency_s`` seconds (``busy``: spinning; ``sleep``:
    sleeping), then actions in [-0.5, 0.5] from the first two observations of each row (float64,
    ``(len(obs), 2)``)."""
    _waiter(latency_s, wait)()
    return _actions(obs)


def _waiter(latency_s: float, wait: str) -> Callable[[], None]:
    """The wait of :func:`policy`: a spin of ``latency_s`` (``busy``) or a sleep of it."""
    if wait != "sleep":
        return _spinner(latency_s)[0]
    return (lambda: time.sleep(latency_s)) if latency_s > 0 else (lambda: None)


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
    """Env-steps/s of ``step(policy(obs))`` (:func:`policy`'s wait and actions)."""
    return _loop_sync(env, _waiter(latency_s, wait), seconds, warmup)


def _async_rate(env: Any, latency_s: float, seconds: float, warmup: int, wait: str) -> float:
    """Env-steps/s of ``recv``, :func:`policy`, ``send``."""
    return _loop_async(env, _waiter(latency_s, wait), seconds, warmup)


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
    """The rows of :func:`measure` as a markdown table."""
    header, align, fmt = _POINTS_TABLE
    return table(header, rows, align, fmt)


def _fine_timer_slack() -> None:
    """Ask Linux for a 1 us timer slack (the default 50 us makes every sleep late by about as
    much); nothing elsewhere."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None).prctl(29, 1000, 0, 0, 0)  # PR_SET_TIMERSLACK, ns
        except (OSError, AttributeError):
            pass


def _sleeper(latency_s: float, calls: int = 50) -> tuple[Callable[[], None], float]:
    """A wait of about ``latency_s`` that frees the CPU: ``time.sleep`` of the latency less its
    median overshoot here; returns it and the realized median wait, s."""

    def overshoot(d: float) -> float:
        xs = []
        for _ in range(calls):
            t0 = time.perf_counter()
            time.sleep(d)
            xs.append(time.perf_counter() - t0 - d)
        return statistics.median(xs)

    if latency_s <= 0:
        return (lambda: None), 0.0
    d = max(0.0, latency_s - overshoot(latency_s))

    def wait() -> None:
        time.sleep(d)

    xs = []
    for _ in range(calls):
        t0 = time.perf_counter()
        wait()
        xs.append(time.perf_counter() - t0)
    return wait, statistics.median(xs)


def _spinner(latency_s: float) -> tuple[Callable[[], None], float]:
    """A wait of ``latency_s`` that holds the CPU (a policy computed on it)."""

    def wait() -> None:
        end = time.perf_counter() + latency_s
        while time.perf_counter() < end:
            pass

    return wait, latency_s


def overlap(
    num_envs: int = 4096,
    num_threads: int | None = None,
    waits: Sequence[str] = ("sleep", "busy"),
    fraction: float = 0.5,
    seconds: float = 1.0,
    rounds: int = 3,
    env_id: str = "gimbal_gym/Compensation-v0",
    warmup: int = 5,
    **env_kwargs: Any,
) -> list[dict[str, Any]]:
    """The overlap measurement (module docs): one row per wait, with ``step_ms`` (a synchronous
    step of ``num_envs`` without a policy), ``latency_ms`` (the policy's time per full batch, as
    asked) and the realized waits per call, env-steps/s of the synchronous loop and of the
    halves, and their ratio ``gain``; ``halves_alone``: the halves without a policy against the
    synchronous step without one (each round's ratio, the median), the engine's own cost of
    stepping asynchronously, which bounds the gain as much as the policy's overlap does."""
    if num_envs < 2 or num_envs % 2:
        raise ValueError(f"num_envs must be even and at least 2, got {num_envs}")
    if not (0 <= fraction <= 10):
        raise ValueError(f"fraction must be in [0, 10], got {fraction}")
    for w in waits:
        if w not in ("busy", "sleep"):
            raise ValueError(f"wait must be 'busy' or 'sleep', got {w!r}")
    _fine_timer_slack()
    half = num_envs // 2
    sync_env = _make(env_id, num_envs, None, num_threads, env_kwargs)
    halves_env = _make(env_id, num_envs, half, num_threads, env_kwargs)
    rows = []
    try:
        threads = halves_env.unwrapped._batch.num_threads
        kernel = sync_env.unwrapped.kernel
        for wait in waits:
            make = _sleeper if wait == "sleep" else _spinner
            # each round calibrates the policy to the step time it measures first, and its two
            # loops give one ratio: a machine whose speed drifts (a shared VM) moves the rates
            # between rounds, not the ratios
            steps, fulls, parts, sync, halves, gains, alone = [], [], [], [], [], [], []
            for _ in range(rounds):
                step_s = num_envs / _sync_rate(sync_env, 0.0, min(seconds, 0.25), warmup, "busy")
                alone.append(_loop_async(halves_env, _no_wait, min(seconds, 0.25), warmup) * step_s / num_envs)
                full, full_real = make(fraction * step_s)
                part, part_real = make(fraction * step_s * half / num_envs)
                sync.append(_loop_sync(sync_env, full, seconds, warmup))
                halves.append(_loop_async(halves_env, part, seconds, warmup))
                steps.append(step_s)
                fulls.append(full_real)
                parts.append(part_real)
                gains.append(halves[-1] / sync[-1])
            step_s = statistics.median(steps)
            rows.append(
                {
                    "env": env_id,
                    "num_envs": num_envs,
                    "batch_size": half,
                    "threads": threads,
                    "kernel": kernel,
                    "wait": wait,
                    "step_infos": _step_infos(env_kwargs.get("step_info_keys")),
                    "fraction": fraction,
                    "step_ms": 1000.0 * step_s,
                    "latency_ms": 1000.0 * fraction * step_s,
                    "wait_sync_ms": 1000.0 * statistics.median(fulls),
                    "wait_half_ms": 1000.0 * statistics.median(parts),
                    "sync_steps_per_s": statistics.median(sync),
                    "halves_steps_per_s": statistics.median(halves),
                    "gain": statistics.median(gains),
                    "gain_range": [min(gains), max(gains)],
                    "gains": gains,
                    "ideal": 1.0 + fraction if wait == "sleep" else 1.0,
                    "halves_alone": statistics.median(alone),
                }
            )
    finally:
        sync_env.close()
        halves_env.close()
    return rows


def _no_wait() -> None:
    """No policy: the loop's next call at once."""


def _step_infos(keys: Any) -> str:
    """How a row names the envs' ``step_info_keys``: ``all`` (None), ``none`` (empty) or the keys."""
    if keys is None:
        return "all"
    return ",".join(keys) if len(keys) else "none"


def _actions(obs: np.ndarray) -> np.ndarray:
    return 0.5 * np.tanh(obs[:, :2].astype(np.float64))


def _loop_sync(env: Any, wait: Callable[[], None], seconds: float, warmup: int) -> float:
    obs, _ = env.reset(seed=0)
    steps, k, t0 = 0, 0, 0.0
    while True:
        if k == warmup:
            t0, steps = time.perf_counter(), 0
        wait()
        obs, *_ = env.step(_actions(obs))
        steps += env.num_envs
        k += 1
        if k > warmup and time.perf_counter() - t0 >= seconds:
            return steps / (time.perf_counter() - t0)


def _loop_async(env: Any, wait: Callable[[], None], seconds: float, warmup: int) -> float:
    env.async_reset(seed=0)
    steps, k, t0 = 0, 0, 0.0
    while True:
        if k == warmup:
            t0, steps = time.perf_counter(), 0
        obs, _, _, _, _, ids = env.recv()
        wait()
        env.send(_actions(obs), ids)
        steps += len(ids)
        k += 1
        if k > warmup and time.perf_counter() - t0 >= seconds:
            rate = steps / (time.perf_counter() - t0)
            while env.in_flight:  # leave nothing in flight (close would drop it anyway)
                env.recv()
            return rate


def overlap_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of :func:`overlap` as a markdown table."""
    header, align, fmt = _OVERLAP_TABLE
    return table(header, rows, align, fmt)
