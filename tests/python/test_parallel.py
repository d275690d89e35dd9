"""``--workers`` / ``--ray-address`` (:mod:`gimbal_gym.bench.parallel`): results in input order
whatever the completion order, a parallel study's outputs byte for byte the serial one's (the
paper and robustness suites, ``reproduce``), on local processes and on Ray; errors as the serial
run gives them; the progress count; Ctrl-C."""

from __future__ import annotations

import functools
import json
import operator
import os
import re
import signal
import subprocess
import sys
import time

import pytest
from conftest import interrupt, running
from gimbal_gym.bench import cli as bench_cli
from gimbal_gym.bench import parallel
from gimbal_gym.cli import main as gg_main

HAS_RAY = parallel.ray_available()
BACKENDS = ["processes", pytest.param("ray", marks=pytest.mark.skipif(not HAS_RAY, reason="ray is not installed"))]


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray (2 CPUs) for the Ray tests of this module, as ``map_ordered`` starts it:
    ``ray.init`` costs seconds, and ``map_ordered`` uses a Ray that is running already."""
    import ray

    assert parallel._ray_start(2, None)
    yield
    ray.shutdown()


@pytest.fixture
def backend(request, monkeypatch):
    """The backend a test runs on: local processes (Ray hidden) or Ray."""
    if request.param == "processes":
        monkeypatch.setattr(parallel, "ray_available", lambda: False)
    else:
        request.getfixturevalue("local_ray")
    return request.param


def _slow_square(x: float) -> float:
    time.sleep(x)
    return x * x


# --- map_ordered -------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS, indirect=True)
def test_results_come_in_input_order_and_every_finished_run_is_counted(backend):
    items = [0.6, 0.0, 0.3, 0.0, 0.1]  # the first finishes last
    ticks: list[int] = []
    out = list(parallel.map_ordered(_slow_square, items, workers=2, progress=ticks.append))
    assert out == [x * x for x in items]
    assert parallel.backend(2) == backend
    assert ticks == [1] * len(items)


@pytest.mark.parametrize("backend", BACKENDS, indirect=True)
def test_the_earliest_failing_item_raises_as_in_the_serial_run(backend):
    fn = functools.partial(operator.truediv, 1.0)
    items = [1.0, 0.0, "x", 2.0]  # item 1 raises ZeroDivisionError, item 2 TypeError
    with pytest.raises(ZeroDivisionError) as serial:
        list(parallel.map_ordered(fn, items, workers=1))
    with pytest.raises(ZeroDivisionError) as par:
        list(parallel.map_ordered(fn, items, workers=2))
    assert str(par.value) == str(serial.value)
    # results before the failure come through first
    it = parallel.map_ordered(fn, items, workers=2)
    assert next(it) == 1.0
    with pytest.raises(ZeroDivisionError):
        next(it)


def _killed_once(marker_dir: str, kill: int, x: int) -> int:
    """``x * x``; the first run of item ``kill`` kills its own worker process instead (SIGKILL: a
    system failure, as an OOM kill or a lost node is)."""
    marker = os.path.join(marker_dir, f"ran-{x}")
    first = not os.path.exists(marker)
    with open(marker, "a") as f:
        f.write("x")
    if x == kill and first:
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


def _fails_and_counts(marker_dir: str, x: int) -> int:
    with open(os.path.join(marker_dir, f"ran-{x}"), "a") as f:
        f.write("x")
    if x == 2:
        raise ValueError("item 2 is bad")
    return x


@pytest.mark.skipif(not HAS_RAY, reason="ray is not installed")
def test_a_sweep_survives_a_worker_killed_mid_sweep(local_ray, tmp_path):
    items = list(range(8))
    (tmp_path / "r").mkdir()
    (tmp_path / "s").mkdir()
    serial = list(parallel.map_ordered(functools.partial(_killed_once, str(tmp_path / "s"), -1), items))
    fn = functools.partial(_killed_once, str(tmp_path / "r"), 3)
    assert list(parallel.map_ordered(fn, items, workers=2)) == serial == [x * x for x in items]
    # item 3 ran twice (killed, then rerun); every other item once
    runs = {x: len((tmp_path / "r" / f"ran-{x}").read_text()) for x in items}
    assert runs == {x: 2 if x == 3 else 1 for x in items}


@pytest.mark.skipif(not HAS_RAY, reason="ray is not installed")
def test_an_application_error_is_never_retried(local_ray, tmp_path):
    fn = functools.partial(_fails_and_counts, str(tmp_path))
    with pytest.raises(ValueError, match="item 2 is bad"):
        list(parallel.map_ordered(fn, range(4), workers=2))
    assert (tmp_path / "ran-2").read_text() == "x"  # once: exceptions are not rerun


def test_bad_arguments_are_refused_before_anything_runs(monkeypatch):
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="--workers must be an integer >= 1"):
            parallel.map_ordered(str, [1], workers=bad)  # type: ignore[arg-type]
    monkeypatch.setattr(parallel, "ray_available", lambda: False)
    with pytest.raises(ValueError, match=r"--ray-address 'ray://x:10001': Ray is not installed \(pip install"):
        parallel.map_ordered(str, [1], ray_address="ray://x:10001")
    assert parallel.backend(1) == "serial" and parallel.backend(3) == "processes"
    assert list(parallel.map_ordered(str, [], workers=2)) == []


def test_ray_address_without_ray_is_a_one_line_cli_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(parallel, "ray_available", lambda: False)
    rc = bench_cli.main(["paper", "--out", str(tmp_path / "o"), "--ray-address", "auto", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err
    assert err == "gimbal-gym bench: error: --ray-address 'auto': Ray is not installed (pip install 'gimbal-gym[ray]')"
    assert not (tmp_path / "o").exists()


# --- the suites: byte for byte the serial run's ------------------------------------------------


def _bench(args: list[str], out, capsys) -> tuple[bytes, str]:
    assert bench_cli.main([*args, "--out", str(out), "--no-progress"]) == 0
    stdout = capsys.readouterr().out
    name = "robustness.json" if args[0] == "robustness" else "results.json"
    # the only timing in the output: the closing "(x.y s)"
    return (out / name).read_bytes(), re.sub(r"\(\d+\.\d s\)", "(T s)", stdout.replace(str(out), "OUT"))


PAPER = ["paper", "--controllers", "pid,adrc", "--seeds", "2", "--cases", "set1,pulse,fig17b"]


@pytest.mark.parametrize("backend", BACKENDS, indirect=True)
def test_paper_suite_in_parallel_is_the_serial_run_byte_for_byte(backend, tmp_path, capsys):
    plots = [] if backend == "processes" else ["--no-plots"]  # the plots once: matplotlib is slow
    serial = _bench([*PAPER, *plots], tmp_path / "serial", capsys)
    par = _bench([*PAPER, *plots, "--workers", "2"], tmp_path / "par", capsys)
    assert par == serial
    assert b'"controller": "adrc"' in serial[0] and "| set1 |" in serial[1]
    pngs = sorted(p.name for p in (tmp_path / "serial").glob("*.png"))
    assert pngs == sorted(p.name for p in (tmp_path / "par").glob("*.png"))
    for name in pngs:
        assert (tmp_path / "par" / name).read_bytes() == (tmp_path / "serial" / name).read_bytes(), name
    if not plots:
        assert pngs


def test_robustness_suite_in_parallel_is_the_serial_run_byte_for_byte(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(parallel, "ray_available", lambda: False)
    args = [
        "robustness",
        "--controllers",
        "pid,inverse",
        "--plants",
        "2",
        "--cases",
        "set1,set3",
        "--sweep",
        "disturbance_scale=0,2",
        "--sweep",
        "cog_offset_mm=0,4",
        "--no-plots",
    ]
    serial = _bench(args, tmp_path / "serial", capsys)
    par = _bench([*args, "--workers", "3"], tmp_path / "par", capsys)
    assert par == serial
    doc = json.loads(serial[0])
    assert len(doc["heldout"]["rows"]) == 2 * 2 * 2 * 2  # controllers x plants x cases x axes
    assert [r["value"] for r in doc["sweeps"]["cog_offset_mm"]["rows"]][::8] == [0.0, 4.0]


def test_a_failing_run_in_a_worker_is_the_serial_one_line_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(parallel, "ray_available", lambda: False)
    policy = tmp_path / "bad_policy.py"
    policy.write_text(
        "import numpy as np\n"
        "class Policy:\n"
        "    n = 0\n"
        "    def __call__(self, obs):\n"
        "        self.n += 1\n"
        "        if self.n > 200:\n"
        "            raise RuntimeError('broke at step 201')\n"
        "        return np.zeros(2)\n",
        encoding="utf-8",
    )
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "results.json").write_text("earlier", encoding="utf-8")
    args = ["paper", "--controllers", f"pid,py:{policy}:Policy", "--cases", "set1,set2", "--no-plots"]
    errs = []
    for extra in ([], ["--workers", "2"]):
        rc = bench_cli.main([*args, *extra, "--out", str(tmp_path / "out"), "--no-progress"])
        errs.append((rc, capsys.readouterr().err))
    assert errs[0] == errs[1]
    assert errs[0][0] == 2 and errs[0][1].count("\n") == 1
    assert "py:Policy: the policy raised RuntimeError: broke at step 201" in errs[0][1]
    assert (tmp_path / "out" / "results.json").read_text(encoding="utf-8") == "earlier"


def test_the_bar_counts_every_run_as_it_finishes_and_is_quiet_off_a_terminal(monkeypatch):
    from gimbal_gym import bench
    from gimbal_gym.bench import runners

    assert runners._progress(3, True).disable  # pytest's stderr is not a terminal
    monkeypatch.setattr(parallel, "ray_available", lambda: False)
    bars = []

    class Bar:
        def __init__(self, total, enabled):
            self.total, self.enabled, self.n, self.closed = total, enabled, 0, False
            bars.append(self)

        def update(self, n=1):
            self.n += n

        def close(self):
            self.closed = True

    monkeypatch.setattr(runners, "_progress", Bar)
    res, _ = bench.run_suite("paper", ["pid", "adrc"], seeds=2, cases=["set1", "set2", "pulse"], workers=2)
    assert [(b.total, b.n, b.enabled, b.closed) for b in bars] == [(12, 12, True, True)]
    assert len(res["cases"]) == 24


def _timing_free(doc: dict) -> dict:
    doc = json.loads(json.dumps(doc))
    for k in ("wall_time_s", "total_wall_time_s", "command"):
        doc.pop(k)
    for t in doc["trainings"].values():
        t.pop("dataset_s")
        t.pop("train_s")
    return doc


def test_reproduce_with_workers_is_the_serial_run_apart_from_timings(tmp_path, monkeypatch):
    from gimbal_agents import experiments, reproduce

    monkeypatch.setattr(parallel, "ray_available", lambda: False)
    only = ["fig16", "fig17b"]
    serial = reproduce.run(str(tmp_path / "serial"), quick=True, progress=False, only=only)
    par = reproduce.run(str(tmp_path / "par"), quick=True, progress=False, only=only, workers=2)
    assert _timing_free(par) == _timing_free(serial)
    members = ["central", "lowest_inverse_gain", "highest_inverse_gain"]
    assert list(par["trainings"]) == list(serial["trainings"]) == [f"main:{m}:0:0" for m in members]
    # the networks an item declares cover the ones it uses (else --workers trains them serially)
    import gimbal_gym as gg

    ctx = experiments.Context(
        spec=gg.RandomizationSpec.preset("paper"), seed=0, quick=True, staging="", plant_description={}
    )
    declared = {k for i in experiments.ITEMS if i.id in only for k in i.trainings(ctx)}
    assert set(serial["trainings"]) <= declared
    pngs = sorted(p.name for p in (tmp_path / "serial").glob("*.png"))
    assert pngs == ["fig16_cells.png", "fig16_sine_1hz.png", "fig17b_1deg_5hz.png", "fig17b_cells.png"]
    for name in pngs:
        assert (tmp_path / "par" / name).read_bytes() == (tmp_path / "serial" / name).read_bytes(), name

    def report(d: str) -> str:  # report.md without its wall times (and the trainings' time column)
        text = (tmp_path / d / "report.md").read_text(encoding="utf-8")
        text = re.sub(r"(in|Wall time) \d+\.\d+ s", r"\1 T s", text)
        return re.sub(r"\| max_iter \| \d+\.\d+ \|", "| max_iter | T |", text)

    assert report("par") == report("serial") and "Wall time T s" in report("serial")


def test_reproduce_cli_takes_only_and_workers(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(parallel, "ray_available", lambda: False)
    assert gg_main(["reproduce", "--out", str(tmp_path / "o"), "--only", "nope", "--workers", "2"]) == 2
    assert "unknown item(s): nope" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # argparse's usage error
        gg_main(["reproduce", "--out", str(tmp_path / "o"), "--only", "fig7", "--workers", "0"])
    assert e.value.code == 2 and "argument --workers: must be an integer >= 1" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# --- Ctrl-C --------------------------------------------------------------------------------------

CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
from gimbal_gym.cli import main
sys.exit(main(["bench", "paper", "--controllers", "pid,adrc,inverse", "--seeds", "40", "--no-plots",
               "--no-progress", "--workers", "2", "--out", sys.argv[1]]))
"""


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children", encoding="ascii") as f:
            return [int(p) for p in f.read().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="reads /proc")
def test_ctrl_c_stops_the_workers_and_exits_promptly(tmp_path):
    code = "import gimbal_gym.bench.parallel as p; p.ray_available = lambda: False\n" + CHILD
    with running([sys.executable, "-c", code, str(tmp_path / "out")], stderr=subprocess.PIPE, text=True) as proc:
        deadline = time.monotonic() + 60
        while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:  # the workers (and a tracker)
            time.sleep(0.2)
        time.sleep(2.0)  # the workers are running
        workers = _children(proc.pid)
        assert workers, "no worker processes started"
        _, err, waited = interrupt(proc, 30)
    assert proc.returncode == 130 and "gimbal-gym bench: interrupted" in err, err[-2000:]
    assert waited < 5.0, f"exit {waited:.2f} s after SIGINT"
    deadline = time.monotonic() + 5
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers), "worker processes outlived the run"
    assert not (tmp_path / "out" / "results.json").exists()


@pytest.mark.skipif(not HAS_RAY, reason="ray is not installed")
def test_a_ray_address_where_nothing_answers_is_a_one_line_error(tmp_path):
    # a fresh process: this one may have a Ray running (local_ray), which map_ordered would use
    out = tmp_path / "o"
    cmd = ["bench", "paper", "--out", str(out), "--ray-address", "127.0.0.1:1", "--no-progress"]
    proc = subprocess.run([sys.executable, "-m", "gimbal_gym.cli", *cmd], capture_output=True, text=True, timeout=120)
    err = proc.stderr.strip()
    assert proc.returncode == 2 and "\n" not in err, err
    assert err.startswith("gimbal-gym bench: error: --ray-address '127.0.0.1:1': cannot connect (nothing answers at")
    assert not out.exists()
