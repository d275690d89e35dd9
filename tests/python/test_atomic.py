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


def test_staged_outputs_move_in_together_or_not_at_all(tmp_path):
    out = tmp_path / "out"
    with atomic.staged_outputs(str(out), last=("main.json",)) as staging:
        for name in ("main.json", "a.png", "b.png"):
            atomic.write_text(os.path.join(staging, name), f"first {name}")
    assert sorted(os.listdir(out)) == ["a.png", "b.png", "main.json"]
    with pytest.raises(KeyboardInterrupt):  # interrupted after some of the files were written
        with atomic.staged_outputs(str(out), last=("main.json",)) as staging:
            atomic.write_text(os.path.join(staging, "a.png"), "second")
            raise KeyboardInterrupt
    (out / "b.png").unlink()
    (out / "b.png").mkdir()  # a target that cannot be replaced: found before anything moves
    with pytest.raises(IsADirectoryError, match="b.png"):
        with atomic.staged_outputs(str(out), last=("main.json",)) as staging:
            for name in ("main.json", "a.png", "b.png"):
                atomic.write_text(os.path.join(staging, name), "third")
    assert (out / "a.png").read_text() == "first a.png"
    assert (out / "main.json").read_text() == "first main.json"
    assert sorted(os.listdir(out)) == ["a.png", "b.png", "main.json"], "no staging directory left"


@pytest.mark.parametrize("keep", ["link", "copy", "rename"])
def test_a_move_that_fails_puts_back_the_files_moved_before_it(tmp_path, monkeypatch, keep):
    # (a CLI probe injected EIO into the third rename of a run: the first files were the new
    # run's, the rest the old one's). The old files are kept by a hard link, else a copy (no
    # hard links, or protected_hardlinks), else by renaming them aside (a file this user cannot
    # read); a file named like the backup directory moves as any other.
    out = tmp_path / "out"
    with atomic.staged_outputs(str(out), last=("main.json",)) as staging:
        for name in ("main.json", "a.png"):
            atomic.write_text(os.path.join(staging, name), f"first {name}")
    replace, calls = os.replace, []

    def failing(src, dst, *a, **kw):
        if os.path.dirname(str(dst)) == str(out) and ".previous-" not in str(src):  # (a move into out)
            calls.append(dst)
            if len(calls) == 4:
                raise OSError(5, "Input/output error")
        return replace(src, dst, *a, **kw)

    def refused(*a, **kw):
        raise PermissionError(13, "Permission denied")

    if keep in ("copy", "rename"):
        monkeypatch.setattr(atomic.os, "link", refused)
    if keep == "rename":
        monkeypatch.setattr(atomic.shutil, "copy2", refused)
    monkeypatch.setattr(atomic.os, "replace", failing)
    with pytest.raises(OSError, match="Input/output"):
        with atomic.staged_outputs(str(out), last=("main.json",)) as staging:
            for name in ("main.json", "a.png", "new.png", ".previous"):
                atomic.write_text(os.path.join(staging, name), f"second {name}")
    monkeypatch.undo()
    assert len(calls) == 4  # .previous, a.png and new.png had moved in, main.json failed
    assert sorted(os.listdir(out)) == ["a.png", "main.json"], "new files removed, no staging left"
    assert (out / "a.png").read_text() == "first a.png"
    assert (out / "main.json").read_text() == "first main.json"


@pytest.mark.parametrize("suite", ["paper", "robustness"])
def test_a_run_that_fails_writing_its_plots_leaves_the_earlier_results(tmp_path, suite):
    args = ["--suite", suite, "--controllers", "pid", "--cases", "set1", "--out", str(tmp_path), "--no-progress"]
    if suite == "robustness":
        args += ["--plants", "1", "--sweep", "cog_offset_mm=0,1"]
    assert bench.main(args) == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    plot = sorted(n for n in before if n.endswith(".png"))[-1]
    (tmp_path / plot).unlink()
    (tmp_path / plot).mkdir()
    assert bench.main([*args[:3], "pid,inverse", *args[4:]]) == 1
    for name, data in before.items():
        if name != plot:
            assert (tmp_path / name).read_bytes() == data, name
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")], "no staging directory left"


def test_a_ctrl_c_during_the_moves_takes_effect_after_them(tmp_path, monkeypatch):
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("Python's signal handlers run in the main thread only")
    # (Python's own handler, as in a command-line run: a test runner's worker may ignore SIGINT)
    kept = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _interrupt_during_moves(tmp_path, monkeypatch)
    finally:
        signal.signal(signal.SIGINT, kept)


def _interrupt_during_moves(tmp_path, monkeypatch):
    import signal

    out = tmp_path / "out"
    with atomic.staged_outputs(str(out), last=("main.json",)) as staging:
        for name in ("main.json", "a.png", "b.png"):
            atomic.write_text(os.path.join(staging, name), "old")
    moved = []
    replace = os.replace

    def replace_then_interrupt(src, dst):
        replace(src, dst)
        moved.append(os.path.basename(dst))
        if len(moved) == 1:
            os.kill(os.getpid(), signal.SIGINT)  # (held back until every file is moved)

    with pytest.raises(KeyboardInterrupt):
        with atomic.staged_outputs(str(out), last=("main.json",)) as staging:
            for name in ("main.json", "a.png", "b.png"):
                atomic.write_text(os.path.join(staging, name), "new")
            monkeypatch.setattr(os, "replace", replace_then_interrupt)  # (the moves' renames)
    assert moved == ["a.png", "b.png", "main.json"]
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.png": "new", "b.png": "new", "main.json": "new"}


def test_a_staging_directory_a_killed_run_left_is_removed_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (out / f".staging-{dead.stdout.strip()}-abc").mkdir(parents=True)
    (out / f".staging-{os.getppid()}-def").mkdir()  # (a live run's: kept)
    with atomic.staged_outputs(str(out)) as staging:
        atomic.write_text(os.path.join(staging, "x.json"), "{}")
    assert sorted(p.name for p in out.iterdir()) == [f".staging-{os.getppid()}-def", "x.json"]
