import contextlib
import importlib.util
import pathlib
import signal
import subprocess
import time

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def load_script(relpath):
    """The source tree's script `relpath` (under `scripts/`) imported as a module, for the tests
    of the developer tools that no installed package holds."""
    path = ROOT / "scripts" / relpath
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def loopback_server():
    """An in-process gimbal-gym server on loopback for a module's remote envs (skipped without
    the remote extra)."""
    pytest.importorskip("dm_env_rpc")
    from gimbal_gym._core import Server

    s = Server("127.0.0.1", 0, max_worlds=8, max_envs=64, max_message_mb=1.0)
    yield s
    s.stop()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_states(rng, n):
    return np.ascontiguousarray(
        np.stack(
            [rng.uniform(-1.5, 1.5, n), rng.uniform(-5, 5, n), rng.uniform(-1, 1, n), rng.uniform(-5, 5, n)],
            axis=1,
        )
    )


@contextlib.contextmanager
def running(args, **popen_kwargs):
    """`subprocess.Popen(args, **popen_kwargs)`, killed on leaving the block if still running."""
    proc = subprocess.Popen(args, **popen_kwargs)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()


def interrupt(proc, timeout):
    """Send SIGINT to `proc` and wait at most `timeout` s for it to exit: `(stdout, stderr, seconds
    from the signal to the exit)`."""
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout)
    return out, err, time.perf_counter() - sent
