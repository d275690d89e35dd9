"""The throughput suite's ``remote_vector_env`` rows: ``gimbal_gym.remote.make_vec`` against a
server on loopback, and the in-process vector env of the same configuration in the same run.

The server is a separate process (``_core.Server`` on ``127.0.0.1``, port 0: what
``gimbal-gym serve`` runs), as in a deployment; the world's batch takes the default thread count
(one per core, at most one per env), and so does the in-process env it is compared with. Both
step Compensation-v0 (``randomization="paper"``) with zero actions, NEXT_STEP, ``rounds`` times
alternately; the rates' medians are kept, and the row's ``ratio`` is the median of the rounds'
ratios. A client step is one
round trip: the actions out, the world's step, the observations the client reads back.

Two rows per batch size, by the step infos both envs give (``step_infos``): ``"all"`` (the
default: every output and info; the episode statistics only for the envs whose episode ended,
``final_observation`` only under SAME_STEP) and ``"none"`` (``step_info_keys=()``: the results,
the flags and ``info["episode"]``, what a training loop such as SB3's reads).
"""

from __future__ import annotations

import contextlib
import functools
import statistics
import subprocess
import sys
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from .markdown import table

#: Batch sizes of the rows.
REMOTE_NUM_ENVS = (4096,)
#: The rows' step infos: the ``step_info_keys`` both envs take, by the rows' ``step_infos``.
STEP_INFOS: dict[str, tuple[str, ...] | None] = {"all": None, "none": ()}

#: The loopback server's program (``python -c``): prints its address, stops when its stdin
#: closes (also run under callgrind by ``scripts/remote_counts.py``).
SERVER_PROGRAM = """
import sys
from gimbal_gym._core import Server
s = Server("127.0.0.1", 0, max_worlds=4, max_envs=1 << 20)
print(s.address, flush=True)
sys.stdin.read()
"""


@contextlib.contextmanager
def loopback_server(timeout: float = 60.0) -> Iterator[str]:
    """A server process on loopback for the duration: yields its ``HOST:PORT``."""
    proc = subprocess.Popen(
        [sys.executable, "-c", SERVER_PROGRAM], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        address = proc.stdout.readline().strip()
        if ":" not in address:
            code = proc.wait(timeout)
            raise RuntimeError(f"the loopback server did not start (exit status {code})")
        yield address
    finally:
        if proc.stdin is not None:
            proc.stdin.close()
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def available() -> str | None:
    """Why the rows cannot be measured here (the ``remote`` extra or the server missing), or
    None."""
    from gimbal_gym import _core

    if not hasattr(_core, "Server"):
        return "the extension was built without the server"
    try:
        import dm_env_rpc  # type: ignore[import-untyped]  # noqa: F401
        import grpc  # type: ignore[import-untyped]  # noqa: F401
    except ImportError as e:
        return f"the remote client needs the remote extra (pip install gimbal-gym[remote]): {e}"
    return None


def remote_rows(
    num_envs: Sequence[int] = REMOTE_NUM_ENVS, seconds: float = 1.0, rounds: int = 3
) -> list[dict[str, Any]]:
    """Per batch size a row for each of :data:`STEP_INFOS`: ``impl`` ``remote_vector_env``,
    ``num_envs``, ``step_infos``, ``bytes_per_env_step`` (of a step's response on the wire),
    ``env_steps_per_s`` (remote) and ``in_process_env_steps_per_s``, medians of ``rounds``
    measurements of ``seconds`` each (the four envs' rounds interleaved), and ``ratio``, the
    median of the rounds' remote over in-process ratios (each round times the two back to back),
    with their ``ratio_range``."""
    from gimbal_gym import remote
    from gimbal_gym.vector import CompensationVectorEnv

    from .costs import timed as _timed

    rows: list[dict[str, Any]] = []
    with loopback_server() as address:
        for n in num_envs:
            pairs = {}
            try:
                for name, keys in STEP_INFOS.items():
                    kw: dict[str, Any] = {"randomization": "paper", "step_info_keys": keys}
                    pairs[name] = (
                        remote.make_vec(address, "gimbal_gym/Compensation-v0", n, **kw),
                        CompensationVectorEnv(num_envs=n, **kw),
                    )
                rates: dict[str, tuple[list[float], list[float]]] = {name: ([], []) for name in pairs}
                a = np.zeros((n, 2))
                for far, near in pairs.values():
                    far.reset(seed=0)
                    near.reset(seed=0)
                for _ in range(rounds):
                    # each round times the two envs back to back and gives one ratio: a shared
                    # machine's speed drifts between rounds more than within one
                    for name, (far, near) in pairs.items():
                        rates[name][1].append(_timed(functools.partial(near.step, a), n, seconds))
                        rates[name][0].append(_timed(functools.partial(far.step, a), n, seconds))
                sizes = {name: _response_bytes(far, a) for name, (far, _) in pairs.items()}
                threads = next(iter(pairs.values()))[1]._batch.num_threads  # (the world takes the same)
            finally:
                for far, near in pairs.values():
                    far.close()
                    near.close()
            for name, (remote_rates, local_rates) in rates.items():
                ratios = [r / loc for r, loc in zip(remote_rates, local_rates)]
                rows.append(
                    {
                        "impl": "remote_vector_env",
                        "num_envs": n,
                        "step_infos": name,
                        "threads": threads,
                        "bytes_per_env_step": sizes[name] / n,
                        "env_steps_per_s": statistics.median(remote_rates),
                        "in_process_env_steps_per_s": statistics.median(local_rates),
                        "ratio": statistics.median(ratios),
                        "ratio_range": [min(ratios), max(ratios)],
                        "ratios": ratios,
                    }
                )
    return rows


def _response_bytes(env: Any, actions: np.ndarray) -> int:
    """The size on the wire of a step's response to remote env ``env`` (one more step): its
    serialized ``EnvironmentResponse``."""
    env.step(actions)
    return int(env._conn.last_response_bytes)


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    return table(
        "num_envs | step infos | bytes per env-step | remote make_vec | in-process vector env | remote / in-process (range)",
        rows,
        fmt="{num_envs} | {step_infos} | {bytes_per_env_step:.0f} | {env_steps_per_s:,.0f} | "
        "{in_process_env_steps_per_s:,.0f} | {ratio:.2f}x ({ratio_range[0]:.2f}-{ratio_range[1]:.2f})",
    )
