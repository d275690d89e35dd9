"""Independent runs in parallel, their results in input order: ``map_ordered(fn, items, workers,
ray_address, progress)``, the backend of ``--workers`` / ``--ray-address`` (the bench suites and
``gimbal-gym reproduce``).

Backends:

- serial (``workers == 1`` and no ``ray_address``): ``fn(item)`` in this process, one after the
  other; nothing is pickled.
- Ray, when ``import ray`` works: a local ``ray.init(num_cpus=workers)`` (its workers get this
  process's import path, so that they import the same ``gimbal_gym``), or the cluster at
  ``ray_address`` (``ray.init(address=...)``; every node needs the same gimbal-gym installed, its
  CPUs decide the parallelism; an address where nothing answers is refused at once). A Ray
  already running in this process (the caller's ``ray.init``) is used as it is, whatever
  ``ray_address`` says; one this call started is shut down at the end.
- local processes otherwise: a ``concurrent.futures.ProcessPoolExecutor`` of ``workers``
  processes started with ``spawn`` (the extension runs rayon threads, and a process that has
  threads must not be forked).

``fn`` and the items travel by value (pickled), so they must be picklable: a module-level
function or a ``functools.partial`` of one. As with any ``spawn``, a script that calls this
needs the ``if __name__ == "__main__":`` guard (the workers import the main module). The
results come back in input order whatever the order of completion, so a parallel run assembles
exactly what the serial run does. An exception
raised by ``fn`` is raised here as it is (the one of the earliest failing item, as the serial run
would raise it; later items are cancelled). Ctrl-C stops the workers (cancelled, the processes
terminated) and raises ``KeyboardInterrupt`` at once. ``progress(1)`` is called as each item
finishes, in completion order.

A Ray task whose worker dies (a system failure: the process was killed, ran out of memory, its
node went away) is run again, up to ``RAY_RETRIES`` times: the runs are independent and seeded,
so a rerun gives the same result, and a sweep survives a worker. An exception raised by ``fn``
(an application error) is never retried: it is raised as the serial run raises it.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import importlib.util
import multiprocessing
import os
import signal
import socket
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

__all__ = ["RAY_HINT", "RAY_RETRIES", "backend", "map_ordered", "ray_available"]

T = TypeVar("T")
R = TypeVar("R")

RAY_HINT = "Ray is not installed (pip install 'gimbal-gym[ray]')"

# Reruns of a Ray task whose worker died (Ray's max_retries; exceptions of fn are not retried).
RAY_RETRIES = 3


def ray_available() -> bool:
    """Whether ``import ray`` would work (without importing it)."""
    return importlib.util.find_spec("ray") is not None


def backend(workers: int, ray_address: str | None = None) -> str:
    """The backend ``map_ordered`` uses: ``"serial"``, ``"ray"`` or ``"processes"``. Raises
    ``ValueError`` for ``workers < 1`` and for a ``ray_address`` without Ray installed."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
    if ray_address is not None:
        if not ray_available():
            raise ValueError(f"--ray-address {ray_address!r}: {RAY_HINT}")
        return "ray"
    if workers == 1:
        return "serial"
    return "ray" if ray_available() else "processes"


def map_ordered(
    fn: Callable[[T], R],
    items: Iterable[T],
    workers: int = 1,
    ray_address: str | None = None,
    progress: Callable[[int], Any] | None = None,
) -> Iterator[R]:
    """``fn(item)`` for every item, yielded in input order; see the module docstring for the
    backends, errors and Ctrl-C. The backend is chosen (and a bad ``workers`` or ``ray_address``
    refused, ``ValueError``) before anything runs."""
    items = list(items)
    kind = backend(workers, ray_address)
    tick = progress or (lambda n: None)
    if kind == "serial" or not items:
        return _serial(fn, items, tick)
    if kind == "ray":
        return _ray(fn, items, workers, ray_address, tick)
    return _processes(fn, items, workers, tick)


def _serial(fn: Callable[[T], R], items: list[T], tick: Callable[[int], Any]) -> Iterator[R]:
    for item in items:
        r = fn(item)
        tick(1)
        yield r


class _Ordered:
    """Results by index, released in index order; the earliest error wins."""

    def __init__(self, n: int):
        self.n = n
        self.results: dict[int, Any] = {}
        self.errors: dict[int, BaseException] = {}
        self.next = 0

    def ready(self) -> Iterator[Any]:
        while self.next < self.n:
            if self.next in self.errors:
                raise self.errors[self.next]
            if self.next not in self.results:
                return
            yield self.results.pop(self.next)
            self.next += 1


def _ignore_sigint() -> None:
    # Ctrl-C goes to the whole process group: the parent stops the workers itself, so that they
    # do not each print a KeyboardInterrupt traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _processes(fn: Callable[[T], R], items: list[T], workers: int, tick: Callable[[int], Any]) -> Iterator[R]:
    ctx = multiprocessing.get_context("spawn")
    ex = cf.ProcessPoolExecutor(max_workers=min(workers, len(items)), mp_context=ctx, initializer=_ignore_sigint)
    clean = False
    futures: dict[cf.Future[Any], int] = {}
    try:
        futures = {ex.submit(fn, it): i for i, it in enumerate(items)}
        order = _Ordered(len(items))
        for f in cf.as_completed(futures):
            i = futures[f]
            if f.cancelled():
                continue
            try:
                order.results[i] = f.result()
            except cf.process.BrokenProcessPool as e:
                order.errors[i] = RuntimeError(f"a worker process died ({e})")
            except Exception as e:  # noqa: BLE001 - raised in input order below
                order.errors[i] = e
            if i in order.errors:
                for g, j in futures.items():
                    if j > i:
                        g.cancel()
            else:
                tick(1)
            yield from order.ready()
        yield from order.ready()
        clean = True
    finally:
        if clean or all(f.done() for f in futures):
            ex.shutdown(wait=True)
        else:  # an error, Ctrl-C or an abandoned iterator: stop the workers now
            procs = list((getattr(ex, "_processes", None) or {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                if proc.is_alive():
                    proc.terminate()


def _import_path() -> str:
    """The ``PYTHONPATH`` for local Ray workers: this process's import path (where it finds
    ``gimbal_gym``, ``gimbal_agents`` and the module of ``fn``), as ``spawn`` gives local
    processes."""
    paths: list[str] = []
    for name in ("gimbal_gym", "gimbal_agents"):
        f = getattr(sys.modules.get(name), "__file__", None)
        if f:
            paths.append(os.path.dirname(os.path.dirname(os.path.abspath(f))))
    paths.extend(os.path.abspath(p) for p in sys.path if p and os.path.isdir(p))
    paths.append(os.getcwd())  # py:MODULE:CALLABLE policies import from it, as `python -m` does
    paths.extend(p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p)
    return os.pathsep.join(dict.fromkeys(paths))


def _unreachable(address: str, timeout: float = 5.0) -> str | None:
    """Why nothing answers at a ``HOST:PORT`` or ``ray://HOST:PORT`` address (a TCP connect
    within ``timeout`` s), or None: it answers, or the address has another form (``auto``)."""
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit():
        return None
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        return f"nothing answers at {host}:{port}: {e.strerror or e}"
    return None


def _ray_start(workers: int, address: str | None) -> bool:
    """``ray.init`` unless Ray is running in this process already: a local Ray with ``workers``
    CPUs (its workers get this process's import path) or the cluster at ``address``. Returns
    whether it started one (which the caller shuts down). Raises ``ValueError`` for an address it
    cannot connect to."""
    import ray  # type: ignore[import-not-found]  # the ray extra; mypy without it

    if ray.is_initialized():
        return False
    common: dict[str, Any] = {"include_dashboard": False, "logging_level": "ERROR", "log_to_driver": False}
    if address is None:
        # "local": a new local Ray even where RAY_ADDRESS names a cluster (--ray-address is for that)
        ray.init(address="local", num_cpus=workers, runtime_env={"env_vars": {"PYTHONPATH": _import_path()}}, **common)
    else:
        why = _unreachable(address)
        if why:  # ray.init would retry for minutes
            raise ValueError(f"--ray-address {address!r}: cannot connect ({why})")
        try:
            ray.init(address=address, **common)
        except (ConnectionError, ValueError, RuntimeError) as e:
            raise ValueError(f"--ray-address {address!r}: cannot connect ({' '.join(str(e).split())})") from None
    return True


def _call(fn: Callable[[T], R], item: T) -> R:
    return fn(item)


def _ray(
    fn: Callable[[T], R], items: list[T], workers: int, address: str | None, tick: Callable[[int], Any]
) -> Iterator[R]:
    import ray  # type: ignore[import-not-found]  # the ray extra; mypy without it

    started = _ray_start(workers, address)
    refs: dict[Any, int] = {}
    clean = False
    try:
        # a dead worker (a system failure) reruns the task; an exception of fn does not
        remote: Any = ray.remote(num_cpus=1, max_retries=RAY_RETRIES, retry_exceptions=False)(_call)
        fn_ref = ray.put(fn)  # sent once, not with every item
        refs = {remote.remote(fn_ref, it): i for i, it in enumerate(items)}
        pending = list(refs)
        order = _Ordered(len(items))
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
            for ref in done:
                i = refs[ref]
                try:
                    order.results[i] = ray.get(ref)
                    tick(1)
                except ray.exceptions.TaskCancelledError:
                    continue
                except ray.exceptions.RayTaskError as e:
                    cause = getattr(e, "cause", None)
                    order.errors[i] = (
                        cause
                        if isinstance(cause, Exception)
                        else RuntimeError(f"a Ray task failed: {' '.join(str(e).split()[:40])}")
                    )
                except ray.exceptions.RayError as e:
                    order.errors[i] = RuntimeError(
                        f"a Ray worker failed ({RAY_RETRIES} reruns did not help): {' '.join(str(e).split()[:40])}"
                    )
                if i in order.errors:
                    _cancel_unfinished(ray, [r for r in pending if refs[r] > i])
                    pending = [r for r in pending if refs[r] < i]
            yield from order.ready()
        yield from order.ready()
        clean = True
    finally:
        if not clean:
            _cancel_unfinished(ray, list(refs))
        if started:
            ray.shutdown()


def _cancel_unfinished(ray: Any, refs: list[Any]) -> None:
    """Stop the tasks of ``refs`` that have not finished, killing their workers (a task may run
    for minutes), and wait (up to 10 s) until the cancels have taken effect. A forced cancel
    kills the worker process asynchronously: one that arrives after its task finished, when the
    worker has taken a task of a later ``map_ordered`` in a Ray that stays up, kills that task
    instead. So finished tasks are left alone, and this returns only when the cancelled ones
    have resolved."""
    if not refs:
        return
    with contextlib.suppress(Exception):
        _, unfinished = ray.wait(refs, num_returns=len(refs), timeout=0)
        for r in unfinished:
            with contextlib.suppress(Exception):
                ray.cancel(r, force=True)
        if unfinished:
            ray.wait(unfinished, num_returns=len(unfinished), timeout=10.0)
