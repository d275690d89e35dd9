"""Atomic outputs under real faults: with a file-size limit (RLIMIT_FSIZE: a write fails as on a
full disk) a run fails with a one-line error and the previous outputs stay as they were, with no
temporary files left behind; an unusable output path is refused before any work."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from gimbal_gym import atomic, bench

pytestmark = pytest.mark.skipif(os.name != "posix", reason="uses POSIX resource limits and permissions")

LIMITED = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit then fails with EFBIG
resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))
from gimbal_gym import bench
sys.exit(bench.main(sys.argv[1:]))
"""


def _bench_args(out) -> list[str]:
    return ["--controllers", "pid", "--cases", "set1", "--out", str(out), "--no-progress", "--no-plots"]


def test_a_write_past_the_file_size_limit_leaves_the_old_results(tmp_path):
    assert bench.main(_bench_args(tmp_path)) == 0
    before = (tmp_path / "results.json").read_bytes()
    assert len(before) > 2000, "the results must be larger than the limit for the write to fail"
    run = subprocess.run(
        [sys.executable, "-c", LIMITED, *_bench_args(tmp_path)], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 1, (run.returncode, run.stderr[-2000:])
    err = run.stderr.strip().splitlines()
    assert len(err) == 1 and ("results.json" in err[0] or "File too large" in err[0]), err
    assert (tmp_path / "results.json").read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["results.json"], "no temporary file left"


def test_an_unusable_output_path_is_refused_before_the_work(tmp_path):
    f = tmp_path / "not_a_dir"
    f.write_text("keep")
    assert bench.main(_bench_args(f)) == 2
    assert f.read_text() == "keep"


def test_atomic_writers_never_leave_a_partial_file(tmp_path):
    path = str(tmp_path / "x.json")
    atomic.write_json(path, {"a": 1})

    def boom(f):
        f.write(b'{"partial": ')
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic.write_atomic(path, boom)
    with pytest.raises(ValueError):
        atomic.write_json(path, {"nan": float("nan")})  # not JSON: refused before anything is replaced
    assert json.loads(open(path).read()) == {"a": 1}
    assert sorted(os.listdir(tmp_path)) == ["x.json"]
