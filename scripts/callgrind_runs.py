"""What the instruction-count scripts (`remote_counts.py`, `front_end_counts.py`) share: the
environment of a counted Python process, valgrind's command line, a profile's instructions by
function, and the per-unit difference of two runs that differ only in how many units (steps,
calls) they do, which leaves out the start-up and the imports."""

from __future__ import annotations

import os
import re
import subprocess
from collections import defaultdict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def environment() -> dict[str, str]:
    """The environment of a counted process: the source tree's packages on the path, a fixed
    hash seed (the interpreter's own work is the same from run to run) and one BLAS thread
    (numpy's BLAS threads otherwise spin for a time-dependent while)."""
    path = os.pathsep.join([os.path.join(ROOT, "envs"), os.path.join(ROOT, "agents")])
    return {**os.environ, "PYTHONPATH": path, "PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1"}


def callgrind(out: str) -> list[str]:
    """The command prefix that runs a process under callgrind, its profile written to `out`."""
    return ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}"]


def functions(out: str) -> dict[str, int]:
    """A profile's instructions by function (their own, `callgrind_annotate`'s), and
    `"total"`."""
    text = subprocess.run(
        ["callgrind_annotate", "--threshold=100", out], check=True, capture_output=True, text=True
    ).stdout
    by: dict[str, int] = defaultdict(int)
    for line in text.splitlines():
        m = re.match(r"^\s*([\d,]+) \([^)]*\)\s+(.*)$", line)
        if not m:
            continue
        count, name = int(m.group(1).replace(",", "")), m.group(2).strip()
        if name.startswith("PROGRAM TOTALS"):
            by["total"] = count
        else:
            by[re.sub(r" \[.*\]$", "", name)] += count
    return by


def difference(fewer: dict[str, int], more: dict[str, int], units: int) -> dict[str, float]:
    """Per unit, by function and `"total"`: the instructions of the run `more` beyond those of
    `fewer`, which did `units` fewer units of the same work."""
    return {k: (more.get(k, 0) - fewer.get(k, 0)) / units for k in set(fewer) | set(more)}
