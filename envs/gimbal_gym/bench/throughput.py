"""The ``throughput`` suite: env-steps/s of Compensation-v0 (``randomization="paper"``), measured in
one process, one configuration after the other:

- the native vector env against the raw Rust loop (no Python) with the default kernel
  (``raw_rust``: SIMD where the CPU has AVX2 and FMA) and with the scalar kernel
  (``raw_rust_scalar``), and gymnasium's ``SyncVectorEnv`` over single envs, over a grid of batch
  sizes and thread counts;
- a NumPy peer of the physics (``gimbal_gym.bench.numpy_peer``: the reduced-form RK4 step,
  vectorized over envs) at the peer sizes;
- the cost of a step in which every env resets against a plain step (Rust, interleaved);
- the autoreset-heavy case: the same with 50-step episodes, so that one step in 51 of every env
  is a reset (NEXT_STEP), against the 2000-step episodes of the grid;
- the bytes of memory each env holds (the resident-set growth of building and resetting a batch);
- the asynchronous API (``make_vec(..., batch_size=B)``, EnvPool-style ``send``/``recv``) against a
  synchronous loop with a simulated policy latency (``gimbal_gym.bench.async_overlap``);
- the asynchronous overlap (``gimbal_gym.bench.async_overlap.overlap``: halves against step +
  policy, a policy of half a step's time per full batch that sleeps or spins);
- the remote vector env (``gimbal_gym.remote.make_vec`` over loopback) against the in-process one
  (``gimbal_gym.bench.remote_rate``);
- the single env's call (``gymnasium.make(...).step``) against the raw step, ns;
- the physical limit: instructions and flops per env-step of each kernel (counted by
  ``scripts/kernel_counts.py``), the flop/s of the raw rates and the fraction of the CPU's peak;
- anchors that put the figures in proportion on this machine: gymnasium's ``Pendulum-v1`` through
  ``SyncVectorEnv`` and, where it is installed (``pip install envpool``, or the ``envpool``
  extra), EnvPool's ``Pendulum-v1``.

Each native slice takes the same steps of the same episodes as the raw loop's (a reset with seed
0, a tenth untimed, then the timed steps), so native / raw is the binding's cost alone. Timings on a
shared machine are noisy: each native / raw / raw-scalar triple is measured ``rounds`` times,
alternating, and the median of each is kept; the grid's native / raw is the
median of the rounds' ratios (each round's native and raw slices back to back, steadier on a
machine whose speed drifts than the ratio of two medians), with its range on the native rows
(``raw_ratio_min``, ``raw_ratio_max``). The other parts alternate their loops the same way. Compare
ratios across machines, not absolute rates. The rows carry the machine's load average at the
start. ``parts`` (``--parts``) picks the parts to measure (``PARTS``), ``kernel`` the native
vector env's kernel and the raw_rust rows', and ``copy`` the native env's ``copy``.
"""

from __future__ import annotations

import ast
import functools
import gc
import math
import os
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .costs import timed as _timed
from .markdown import section, table

#: The batch sizes and thread counts of the grid.
NUM_ENVS = (1, 16, 256, 1024, 4096, 16384)
THREADS = (1, 2)
#: Episode length of the autoreset-heavy case, steps.
AUTORESET_EPISODE_STEPS = 50
#: Batch sizes of the autoreset-heavy case and of the anchors.
AUTORESET_NUM_ENVS = (256, 4096)
ANCHOR_NUM_ENVS = (16, 256)
#: (envs per inference call, policy latency in ms) of the asynchronous rows, and how the
#: simulated policy waits (``sleep``: as for an accelerator).
ASYNC_POINTS = ((1024, 1.0),)
ASYNC_WAIT = "sleep"
#: Batch size whose memory growth gives the bytes per env.
MEMORY_NUM_ENVS = 16384
#: Batch sizes of the NumPy peer, of the full-reset cost and of the overlap measurement.
PEER_NUM_ENVS = (4096,)
RESET_NUM_ENVS = (1024,)
OVERLAP_NUM_ENVS = (4096,)
#: Batch sizes of the remote vector env against the in-process one (``remote_rate``).
REMOTE_NUM_ENVS = (4096,)
#: The parts of the suite, in the order they run (``gimbal-gym bench throughput --parts``); the
#: physical limit is computed from the grid's raw rows. ``sync`` is ``SyncVectorEnv`` at the grid's
#: batch sizes.
PARTS = ("grid", "sync", "peer", "reset", "autoreset", "anchors", "async", "overlap", "remote", "single", "memory")
# the arguments of run_throughput that leave a part out
_PART_OFF: dict[str, dict[str, Any]] = {
    "grid": {"grid": False},
    "sync": {"sync_max_envs": 0},
    "peer": {"peer_num_envs": ()},
    "reset": {"reset_num_envs": ()},
    "autoreset": {"autoreset_num_envs": ()},
    "anchors": {"anchor_num_envs": ()},
    "async": {"async_points": ()},
    "overlap": {"overlap_num_envs": ()},
    "remote": {"remote_num_envs": ()},
    "single": {"single_env": False},
    "memory": {"memory_num_envs": None},
}


def parse_parts(text: str) -> tuple[str, ...]:
    """``"grid,async"`` -> ``("grid", "async")``: names of ``PARTS``, at least one (repeats
    dropped); raises ``ValueError`` on an unknown name."""
    parts = tuple(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))
    unknown = [p for p in parts if p not in PARTS]
    if not parts or unknown:
        raise ValueError(f"expected comma-separated parts of {', '.join(PARTS)}, got {text!r}")
    return parts


def part_options(parts: Sequence[str] = PARTS, **options: Any) -> dict[str, Any]:
    """The keyword arguments of :func:`run_throughput` that measure only ``parts``, with
    ``options`` (its other arguments) passed through."""
    kw = dict(options)
    for part, off in _PART_OFF.items():
        if part not in parts:
            kw.update(off)
    return kw


#: The captions of the sections of :func:`throughput_table` after the grid (``str.format`` fills
#: the names in braces).
CAPTIONS = {
    "peer": "NumPy peer (`gimbal_gym.bench.numpy_peer`: the reduced-form RK4 step of the plant, closed form, Eqns 18-19, ideal torques, vectorized over envs, one thread) against the native vector env at the same size:",
    "reset": "A step in which every env resets (episodes of one step, NEXT_STEP) against a plain step of a batch with long episodes, in Rust, interleaved (medians); the middle column is the step right after the resets:",
    "autoreset": "Autoreset-heavy: {steps}-step episodes against the 2000-step ones (one step in {every} of every env is a reset); the cost ratio is the time of a step over the time of a plain step.",
    "anchors": "Anchors on this machine (Pendulum-v1); the last column is Compensation-v0's native vector env at the same size and thread count over the anchor:",
    "overlap": "Asynchronous overlap (`async_overlap.overlap`): the same envs in two halves (send/recv, batch_size = num_envs / 2) against step + policy, the policy taking half a synchronous step's time per full batch (sleep: an accelerator's policy; busy: one computed on the CPU); step infos `all` (the default) or `none` (`step_info_keys=()`, as a training loop that reads the results and `info[\"episode\"]`); `halves alone / step`: the halves without a policy against the synchronous step without one, the engine's own cost of stepping asynchronously:",
    "points": "Asynchronous API (make_vec(..., batch_size=B), send/recv) against a synchronous step loop, with a simulated policy of the given latency per inference call (B envs per call in both):",
    "remote": 'The remote vector env (`gimbal_gym.remote.make_vec`, a server process on loopback) against the in-process vector env, same configuration and threads ({threads}), alternating (medians; the ratio is the median of the rounds\' ratios); step infos `all` (the default) or `none` (`step_info_keys=()`: the results and `info["episode"]`, what a training loop reads):',
    "single": "The single env's call (ns per step, medians of interleaved rounds):",
    "limit": "The physical limit: instructions and f64 flops per env-step counted by `scripts/kernel_counts.py` (callgrind, at {counted_at}), the flop/s of the raw loop's rates, and the fraction of the peak `threads x clock x 16` (AVX2 FMA, f64):",
}


def _rss_bytes() -> int | None:
    """The resident set size of this process, bytes (None where /proc is missing)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def _native_and_raw(
    cfg: str,
    n: int,
    t: int,
    seconds: float,
    rounds: int,
    kernel: str | None = None,
    copy: bool = False,
    **env_kwargs: Any,
) -> tuple[float, float, float, list[float]]:
    """Median-of-``rounds`` env-steps/s of the native vector env and of the raw Rust loop with the
    same configuration, with ``kernel`` (None: the default) and with the scalar one (measured once
    where ``kernel`` is scalar), alternately, and each round's native / raw.

    Each loop takes the same steps of the same episodes: the raw loop (``_core.raw_throughput``)
    resets with seed 0, takes ``steps // 10`` untimed steps and times ``steps``, and so does the
    native env in each round (:func:`_matched`). The work per env-step depends on where an episode
    is (a reference's sines need argument reduction once ``w t`` is large), so a native env that
    went on stepping across rounds against a raw loop that always starts afresh compared two
    loads, not the binding's cost; about 10 % at 4096 envs."""
    from gimbal_gym._core import raw_throughput
    from gimbal_gym.vector import CompensationVectorEnv

    v = CompensationVectorEnv(num_envs=n, num_threads=t, copy=copy, randomization="paper", kernel=kernel, **env_kwargs)
    a = np.zeros((n, 2))
    steps = max(3, int(seconds * 1_000_000 / n))
    native, raw, scalar = [], [], []
    try:
        for _ in range(rounds):
            native.append(_matched(v, a, steps))
            raw.append(raw_throughput(cfg, n, t, steps, kernel))
            scalar.append(raw[-1] if kernel == "scalar" else raw_throughput(cfg, n, t, steps, "scalar"))
    finally:
        v.close()
    ratios = [x / y for x, y in zip(native, raw)]
    return statistics.median(native), statistics.median(raw), statistics.median(scalar), ratios


def _matched(v: Any, actions: np.ndarray, steps: int) -> float:
    """Env-steps/s of the vector env ``v`` over the steps the raw loop times: reset with seed 0,
    ``max(1, steps // 10)`` untimed steps, then ``steps`` timed ones."""
    v.reset(seed=0)
    for _ in range(max(1, steps // 10)):
        v.step(actions)
    t0 = time.perf_counter()
    for _ in range(steps):
        v.step(actions)
    return steps * v.num_envs / (time.perf_counter() - t0)


def _sync_vector(make: Callable[[], Any], n: int, seconds: float, dtype: Any = np.float32) -> float:
    import gymnasium as gym

    sv = gym.vector.SyncVectorEnv([make for _ in range(n)])
    sv.reset(seed=0)
    a = np.zeros((n, *(sv.single_action_space.shape or ())), dtype)
    try:
        return _timed(functools.partial(sv.step, a), n, seconds)
    finally:
        sv.close()


def bytes_per_env(n: int = MEMORY_NUM_ENVS) -> float | None:
    """The resident-set growth of building and resetting ``n`` Compensation envs (with the
    vector env's output buffers), bytes per env, measured in a fresh interpreter; None where it
    cannot be measured.

    A fresh interpreter, because in this one the memory that the suite's earlier measurements
    freed is reused: the envs' heap parts (the plant's boxed configuration, the observation and
    sensor buffers) then do not show as growth, and the figure shrinks to the envs' inline bytes
    (when measured: 3,888 in a full suite run against about 5,600 in a fresh process)."""
    code = f"from gimbal_gym.bench.throughput import _bytes_per_env_here as f; print(repr(f({int(n)})))"
    try:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True)
        value = ast.literal_eval(done.stdout.strip().splitlines()[-1])
    except (OSError, subprocess.SubprocessError, ValueError, SyntaxError, IndexError) as e:
        detail = e.stderr.strip().splitlines()[-1:] if isinstance(e, subprocess.CalledProcessError) and e.stderr else []
        warnings.warn(f"bytes per env not measured: {e}{': ' + detail[0] if detail else ''}", stacklevel=2)
        return None
    return None if value is None else float(value)


def _bytes_per_env_here(n: int) -> float | None:
    """:func:`bytes_per_env` in this interpreter (what the fresh one runs)."""
    from gimbal_gym.vector import CompensationVectorEnv

    gc.collect()
    before = _rss_bytes()
    v = CompensationVectorEnv(num_envs=n, num_threads=1, copy=False, randomization="paper")
    v.reset(seed=0)
    after = _rss_bytes()
    v.close()
    del v
    gc.collect()
    if before is None or after is None:
        return None
    return max(0, after - before) / n


def run_throughput(
    num_envs: Sequence[int] = NUM_ENVS,
    threads: Sequence[int] = THREADS,
    seconds: float = 1.0,
    sync_max_envs: int = 4096,
    rounds: int = 2,
    autoreset_num_envs: Sequence[int] = AUTORESET_NUM_ENVS,
    anchor_num_envs: Sequence[int] = ANCHOR_NUM_ENVS,
    memory_num_envs: int | None = MEMORY_NUM_ENVS,
    async_points: Sequence[tuple[int, float]] = ASYNC_POINTS,
    peer_num_envs: Sequence[int] = PEER_NUM_ENVS,
    reset_num_envs: Sequence[int] = RESET_NUM_ENVS,
    overlap_num_envs: Sequence[int] = OVERLAP_NUM_ENVS,
    single_env: bool = True,
    remote_num_envs: Sequence[int] = REMOTE_NUM_ENVS,
    grid: bool = True,
    kernel: str | None = None,
    copy: bool = False,
    async_wait: str = ASYNC_WAIT,
) -> list[dict[str, Any]]:
    """The suite's rows (see the module docs): dicts with ``impl``, ``num_envs``, ``threads`` and
    ``env_steps_per_s``, ``episode_steps`` on the autoreset rows, and one ``bytes_per_env`` row.
    ``seconds`` is the time of one measurement; ``sync_max_envs`` the largest batch that
    ``SyncVectorEnv`` is measured at (it builds one Python env per sub-env: about 4 s for the
    4096 of the targets' configuration, and it would take several times that, and much more
    memory, at 16384). ``grid=False`` leaves out the native / raw grid (and the physical limit);
    an empty size sequence, ``single_env=False`` or ``memory_num_envs=None`` a part (module docs).
    ``kernel``: the native env's and the raw_rust rows' kernel (None: the default); ``copy``: the
    native env's ``copy``; ``async_wait``: how the asynchronous points' policy waits."""
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be finite and > 0, got {seconds!r}")
    if not (isinstance(rounds, int) and rounds >= 1):
        raise ValueError(f"rounds must be an int >= 1, got {rounds!r}")

    import gymnasium as gym

    from gimbal_gym._core import Batch
    from gimbal_gym._task import task_config

    from . import costs, numpy_peer

    cfg = task_config("compensation", "paper")
    asked, kernel = kernel, Batch(cfg, 1, kernel=kernel).kernel
    rows: list[dict[str, Any]] = [
        {"impl": "machine", "load_average": costs.machine_load(), "cores": os.cpu_count(), "kernel": kernel}
    ]
    if asked is not None or copy:
        rows[0].update(kernel_option=asked, copy=copy)
    for n in num_envs:
        for t in threads if grid else ():
            native, raw, scalar, ratios = _native_and_raw(cfg, n, t, seconds, rounds, asked, copy)
            rows.append(
                {
                    "impl": "native_vector_env",
                    "num_envs": n,
                    "threads": t,
                    "env_steps_per_s": native,
                    "raw_ratio_median": statistics.median(ratios),
                    "raw_ratio_min": min(ratios),
                    "raw_ratio_max": max(ratios),
                }
            )
            rows.append({"impl": "raw_rust", "kernel": kernel, "num_envs": n, "threads": t, "env_steps_per_s": raw})
            if kernel != "scalar":  # (else the raw_rust row is the scalar kernel's)
                rows.append(
                    {
                        "impl": "raw_rust_scalar",
                        "kernel": "scalar",
                        "num_envs": n,
                        "threads": t,
                        "env_steps_per_s": scalar,
                    }
                )
        if n <= sync_max_envs:
            make = functools.partial(gym.make, "gimbal_gym/Compensation-v0", randomization="paper")
            rows.append(
                {
                    "impl": "gymnasium_sync_vector_env",
                    "num_envs": n,
                    "threads": 1,
                    "env_steps_per_s": _sync_vector(make, n, seconds),
                }
            )
    for n in peer_num_envs:
        rates = [numpy_peer.peer_rate(n, seconds) for _ in range(rounds)]
        rows.append({"impl": "numpy_peer", "num_envs": n, "threads": 1, "env_steps_per_s": statistics.median(rates)})
    if reset_num_envs:
        rows += costs.full_reset_rows(cfg, reset_num_envs, threads, max(10, int(40 * seconds)))
    short = task_config("compensation", "paper", episode_steps=AUTORESET_EPISODE_STEPS)
    for n in autoreset_num_envs:
        for t in threads:
            native, raw, _, _ = _native_and_raw(
                short, n, t, seconds, rounds, asked, copy, episode_steps=AUTORESET_EPISODE_STEPS
            )
            for impl, v in (("native_vector_env", native), ("raw_rust", raw)):
                rows.append(
                    {
                        "impl": impl,
                        "num_envs": n,
                        "threads": t,
                        "episode_steps": AUTORESET_EPISODE_STEPS,
                        "env_steps_per_s": v,
                    }
                )
    for n in anchor_num_envs:
        make = functools.partial(gym.make, "Pendulum-v1")
        rows.append(
            {
                "impl": "pendulum_sync_vector_env",
                "num_envs": n,
                "threads": 1,
                "env_steps_per_s": _sync_vector(make, n, seconds),
            }
        )
        try:
            import envpool  # type: ignore[import-not-found]
        except ImportError:
            continue
        for t in threads:
            with warnings.catch_warnings():  # EnvPool's float64 Box bounds
                warnings.simplefilter("ignore")
                pool = envpool.make_gymnasium("Pendulum-v1", num_envs=n, num_threads=t)
            pool.reset()
            a = np.zeros((n, 1), np.float32)
            rows.append(
                {
                    "impl": "envpool_pendulum",
                    "num_envs": n,
                    "threads": t,
                    "env_steps_per_s": _timed(functools.partial(pool.step, a), n, seconds),
                }
            )
            pool.close()
    if async_points:
        from . import async_overlap

        for r in async_overlap.measure(async_points, seconds=seconds, wait=async_wait, randomization="paper"):
            rows.append({"impl": "async_points", "num_envs": 2 * r["batch"], **r})
    for n in overlap_num_envs:
        from . import async_overlap

        for r in async_overlap.overlap(
            n, num_threads=max(threads), seconds=seconds, rounds=rounds, randomization="paper"
        ):
            rows.append({"impl": "async_overlap", **r})
        # and a training loop's envs, which give no step infos (the results and info["episode"])
        for r in async_overlap.overlap(
            n,
            num_threads=max(threads),
            waits=("sleep",),
            seconds=seconds,
            rounds=rounds,
            randomization="paper",
            step_info_keys=(),
        ):
            rows.append({"impl": "async_overlap", **r})
    if remote_num_envs:
        from . import remote_rate

        why = remote_rate.available()
        if why is None:
            rows += remote_rate.remote_rows(remote_num_envs, seconds, max(3, rounds))
        else:
            warnings.warn(f"remote vector env not measured: {why}", stacklevel=2)
    if single_env:
        rows += costs.single_env_rows(cfg, seconds)
    rows += costs.limit_rows(rows)
    if memory_num_envs:
        rows.append({"impl": "bytes_per_env", "num_envs": memory_num_envs, "value": bytes_per_env(memory_num_envs)})
    return rows


def _get(rows: Sequence[dict[str, Any]], impl: str, n: int, t: int, episode_steps: int | None = None) -> float | None:
    row = _row(rows, impl, n, t, episode_steps)
    return None if row is None else row["env_steps_per_s"]


def _row(
    rows: Sequence[dict[str, Any]], impl: str, n: int, t: int, episode_steps: int | None = None
) -> dict[str, Any] | None:
    return next(
        (
            r
            for r in rows
            if r["impl"] == impl
            and r["num_envs"] == n
            and r.get("threads") == t
            and r.get("episode_steps") == episode_steps
        ),
        None,
    )


def throughput_table(rows: list[dict[str, Any]]) -> str:
    """The suite's markdown: the grid with both kernels, the NumPy peer, the full-reset cost, the
    autoreset-heavy case, the anchors, the asynchronous overlap, the single env's call, the
    physical limit and the bytes per env."""
    from . import async_overlap, remote_rate

    machine = next((r for r in rows if r["impl"] == "machine"), None)
    out = []
    if machine is not None:
        load, cores = machine.get("load_average"), machine.get("cores")
        what = f"{'default kernel' if machine.get('kernel_option') is None else 'kernel'}: {machine.get('kernel')}"
        what += "; the native env with copy=True" if machine.get("copy") else ""
        at = f", load average {load:.2f} at the start" if load is not None else ""
        out.append(f"{cores} cores{at}; {what}.")
    grid = [r for r in rows if r["impl"] == "native_vector_env" and "episode_steps" not in r]
    cells = []
    for n in sorted({r["num_envs"] for r in grid}):
        for t in sorted({r["threads"] for r in grid}):
            native, raw = _row(rows, "native_vector_env", n, t), _get(rows, "raw_rust", n, t)
            scalar = _get(rows, "raw_rust_scalar", n, t)
            sync = _get(rows, "gymnasium_sync_vector_env", n, 1)
            if native is None or raw is None:
                continue
            nat = native["env_steps_per_s"]
            sc = [f"{scalar:,.0f}", f"{raw / scalar:.2f}x"] if scalar else ["-", "-"]
            sync_s = [f"{sync:,.0f}", f"{nat / sync:.0f}x"] if sync else ["-", "-"]
            cells.append(
                [n, t, f"{nat:,.0f}", f"{raw:,.0f}", *sc, f"{native.get('raw_ratio_median', nat / raw):.2f}", *sync_s]
            )
    if cells:
        out += [
            "",
            table(
                "num_envs | threads | native VectorEnv | raw Rust loop | raw, scalar kernel | SIMD / scalar | native / raw | SyncVectorEnv | native / Sync",
                cells,
            ),
        ]
    peers = [r for r in rows if r["impl"] == "numpy_peer"]
    if peers:
        cells = []
        for r in peers:
            n = r["num_envs"]
            natives = [(t, _get(rows, "native_vector_env", n, t)) for t in sorted({g["threads"] for g in grid})]
            for t, nat in natives:
                if nat:
                    cells.append(
                        [n, f"{r['env_steps_per_s']:,.0f}", f"{nat:,.0f}, {t}", f"{nat / r['env_steps_per_s']:.1f}x"]
                    )
            if not any(nat for _, nat in natives):  # (the grid left this size out: --num-envs)
                cells.append([n, f"{r['env_steps_per_s']:,.0f}", "not measured at this size", "-"])
        out += section(CAPTIONS["peer"], table("num_envs | NumPy peer | native, threads | native / peer", cells))
    resets = [r for r in rows if r["impl"] == "full_reset"]
    if resets:
        out += section(
            CAPTIONS["reset"],
            table(
                "num_envs | threads | kernel | plain step (ms) | step after the resets (ms) | full-reset step (ms) | full reset / plain",
                (
                    {
                        **r,
                        "plain_ms": 1e3 * r["plain_s"],
                        "after_ms": 1e3 * r["after_reset_s"],
                        "reset_ms": 1e3 * r["reset_s"],
                    }
                    for r in resets
                ),
                fmt="{num_envs} | {threads} | {kernel} | {plain_ms:.3f} | {after_ms:.3f} | {reset_ms:.3f} | {ratio:.2f}x",
            ),
        )
    short = [r for r in rows if r.get("episode_steps") is not None and r["impl"] == "native_vector_env"]
    if short:
        steps = short[0]["episode_steps"]
        cells = []
        for r in short:
            n, t = r["num_envs"], r["threads"]
            nat, raw = r["env_steps_per_s"], _get(rows, "raw_rust", n, t, steps)
            plain_nat, plain_raw = _get(rows, "native_vector_env", n, t), _get(rows, "raw_rust", n, t)
            cost_nat = f"{plain_nat / nat:.2f}x" if plain_nat else "-"
            cost_raw = f"{plain_raw / raw:.2f}x" if plain_raw and raw else "-"
            raw_s = f"{raw:,.0f}" if raw else "-"
            ratio = f"{nat / raw:.2f}" if raw else "-"
            cells.append([n, t, f"{nat:,.0f}", cost_nat, raw_s, cost_raw, ratio])
        out += section(
            CAPTIONS["autoreset"].format(steps=steps, every=steps + 1),
            table(
                "num_envs | threads | native, short episodes | cost vs plain | raw, short episodes | cost vs plain | native / raw",
                cells,
            ),
        )
    anchors = [r for r in rows if r["impl"] in ("pendulum_sync_vector_env", "envpool_pendulum")]
    if anchors:
        cells = []
        for r in anchors:
            n, t = r["num_envs"], r["threads"]
            nat = _get(rows, "native_vector_env", n, t)
            ratio = f"{nat / r['env_steps_per_s']:.1f}x" if nat else "-"
            name = "gymnasium SyncVectorEnv" if r["impl"] == "pendulum_sync_vector_env" else "EnvPool"
            cells.append([name, n, t, f"{r['env_steps_per_s']:,.0f}", ratio])
        out += section(
            CAPTIONS["anchors"],
            table("anchor | num_envs | threads | env-steps/s | native Compensation / anchor", cells),
        )
    overlap = [r for r in rows if r["impl"] == "async_overlap"]
    if overlap:
        out += section(CAPTIONS["overlap"], async_overlap.overlap_markdown(overlap))
    points = [r for r in rows if r["impl"] == "async_points"]
    if points:
        out += section(CAPTIONS["points"], async_overlap.markdown(points))
    remote = [r for r in rows if r["impl"] == "remote_vector_env"]
    if remote:
        out += section(CAPTIONS["remote"].format(threads=remote[0]["threads"]), remote_rate.markdown(remote))
    single = {r["impl"]: r["ns_per_call"] for r in rows if r["impl"].startswith("single_env_")}
    if single:
        raw = single.get("single_env_raw")
        cells = [
            [name, f"{single[key]:,.0f}", f"{single[key] - raw:,.0f}" if raw is not None else "-"]
            for key, name in (
                ("single_env_make", "`gymnasium.make(...).step`"),
                ("single_env_unwrapped", "`env.unwrapped.step`"),
                ("single_env_raw", "raw Rust step of one env"),
            )
            if key in single
        ]
        out += section(CAPTIONS["single"], table("call | ns | over the raw step", cells))
    limit = [r for r in rows if r["impl"] == "physical_limit"]
    if limit:
        limit_cells = [
            {
                **r,
                "peak": f"{r['peak_gflops']:.1f} | {100 * r['fraction_of_peak']:.1f}%" if r["peak_gflops"] else "- | -",
            }
            for r in limit
        ]
        out += section(
            CAPTIONS["limit"].format(counted_at=limit[0]["counted_at"]),
            table(
                "kernel | num_envs | threads | instructions / env-step | flop / env-step | GFLOP/s | peak GFLOP/s | of peak",
                limit_cells,
                fmt="{kernel} | {num_envs} | {threads} | {instructions_per_env_step:,.0f} | {flops_per_env_step:,.0f}"
                " | {gflops:.2f} | {peak}",
            ),
        )
    mem = next((r for r in rows if r["impl"] == "bytes_per_env"), None)
    if mem is not None:
        value = f"{mem['value']:,.0f} bytes" if mem["value"] is not None else "not measurable here"
        out += [
            "",
            f"Memory: {value} per env (resident-set growth of {mem['num_envs']:,} envs, reset, in a fresh process).",
        ]
    return "\n".join(out).lstrip("\n")  # (no blank line first where there is no machine row)
