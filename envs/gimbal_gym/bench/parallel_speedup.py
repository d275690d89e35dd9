"""``gimbal-gym bench parallel``: the speed-up of ``gimbal-gym bench paper --workers N`` over the
serial run, on local processes and (when installed) on a local Ray, with the equality check:
results.json and every plot must be the serial run's bytes.

    gimbal-gym bench parallel [--workers 2] [--seeds 4] [--controllers pid,adrc,inverse] [--no-plots]

Each configuration runs as its own ``gimbal-gym bench`` process (start-up, Ray's ``ray.init`` and
the workers' imports included, as a user sees it); the wall time is the process's.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import subprocess
import sys
import tempfile
import time

from gimbal_gym.cli_args import positive_int

from . import parallel

HELP = "Time gimbal-gym bench paper --workers N against the serial run and check that the outputs are the same bytes."

CHILD = """
import sys
from gimbal_gym.bench import parallel
if sys.argv[1] == "processes":
    parallel.ray_available = lambda: False
from gimbal_gym.cli import main
sys.exit(main(["bench", *sys.argv[2:]]))
"""


class RunFailed(Exception):
    """A run of the suite exited with this status (its own error is already on stderr)."""


def _timed_run(backend: str, args: list[str], out: str) -> float:
    """Wall time of one ``gimbal-gym bench`` process on ``backend`` writing to ``out``, s; a run
    that fails raises :class:`RunFailed` with its exit status (it printed its error)."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", CHILD, backend, *args, "--out", out], stdout=subprocess.DEVNULL)
    if done.returncode != 0:
        raise RunFailed(done.returncode)
    return time.perf_counter() - t0


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``gimbal-gym bench parallel``."""
    ap.add_argument("--workers", type=positive_int, default=2, help="the workers of the parallel runs")
    ap.add_argument("--seeds", type=positive_int, default=4, help="the paper suite's --seeds")
    ap.add_argument("--controllers", default="pid,adrc,inverse", help="the paper suite's --controllers")
    ap.add_argument("--no-plots", action="store_true", help="time the runs without the plots (drawn serially)")


def run(a: argparse.Namespace) -> int:
    """The runs and their comparison (module docs); exit status 1 if a run's outputs differ from the
    serial run's."""
    args = ["paper", "--controllers", a.controllers, "--seeds", str(a.seeds), "--no-progress"]
    args += ["--no-plots"] if a.no_plots else []
    runs: list[tuple[str, str, list[str]]] = [("serial", "serial", [])]
    runs.append(("processes", "processes", ["--workers", str(a.workers)]))
    if parallel.ray_available():
        runs.append(("ray", "ray", ["--workers", str(a.workers)]))
    differ = False
    with tempfile.TemporaryDirectory() as tmp:
        times = {}
        for name, backend, extra in runs:
            try:
                times[name] = _timed_run(backend, [*args, *extra], os.path.join(tmp, name))
            except RunFailed as e:  # (the run's own one-line error is above; its status is ours)
                return int(e.args[0])
        files = sorted(os.listdir(os.path.join(tmp, "serial")))
        print(f"gimbal-gym bench {' '.join(args)} ({len(files)} files; {os.cpu_count()} CPUs)")
        for name, _, _ in runs:
            same = all(filecmp.cmp(os.path.join(tmp, "serial", f), os.path.join(tmp, name, f), False) for f in files)
            same = same and sorted(os.listdir(os.path.join(tmp, name))) == files
            differ |= not same
            print(
                f"  {name:10s} {times[name]:7.1f} s  speed-up {times['serial'] / times[name]:.2f}x  "
                f"outputs identical to serial: {same}"
            )
    return 1 if differ else 0
