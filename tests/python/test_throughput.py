"""The throughput suite runs end to end on tiny sizes and reports every part the issue asks for
(the figures themselves are benchmarks, never asserted)."""

from __future__ import annotations

import json

import pytest
from gimbal_gym.bench import throughput
from gimbal_gym.bench.cli import main as bench_main


def test_suite_reports_the_grid_autoreset_anchors_and_memory():
    rows = throughput.run_throughput(
        num_envs=(1, 4),
        threads=(1, 2),
        seconds=0.01,
        rounds=1,
        sync_max_envs=4,
        autoreset_num_envs=(4,),
        anchor_num_envs=(2,),
        memory_num_envs=64,
        async_points=((4, 0.1),),
    )
    grid = {(r["impl"], r["num_envs"], r.get("threads")) for r in rows if "episode_steps" not in r}
    for n in (1, 4):
        for t in (1, 2):
            assert ("native_vector_env", n, t) in grid and ("raw_rust", n, t) in grid
        assert ("gymnasium_sync_vector_env", n, 1) in grid
    short = [r for r in rows if r.get("episode_steps") == throughput.AUTORESET_EPISODE_STEPS]
    assert {(r["impl"], r["threads"]) for r in short} == {
        (i, t) for i in ("native_vector_env", "raw_rust") for t in (1, 2)
    }
    assert any(r["impl"] == "pendulum_sync_vector_env" for r in rows)
    mem = [r for r in rows if r["impl"] == "bytes_per_env"]
    assert len(mem) == 1 and mem[0]["num_envs"] == 64
    assert all(r["env_steps_per_s"] > 0 for r in rows if "env_steps_per_s" in r)
    table = throughput.throughput_table(rows)
    assert [r["batch"] for r in rows if r["impl"] == "async_overlap"] == [4]
    for part in ("native / raw", "Autoreset-heavy", "Pendulum-v1", "per env", "Asynchronous API"):
        assert part in table


def test_bytes_per_env_is_measured_in_a_fresh_interpreter(monkeypatch):
    # growth of 256 envs in a fresh interpreter, where nothing freed earlier is reused: at least a
    # kilobyte per env (an env is several kB; in a warm interpreter small batches could show none)
    v = throughput.bytes_per_env(256)
    assert v is not None and v > 1000
    # a child that cannot start: no figure, and a warning that says why
    monkeypatch.setattr(throughput.sys, "executable", "/nonexistent/python")
    with pytest.warns(UserWarning, match="bytes per env not measured"):
        assert throughput.bytes_per_env(16) is None


def test_cli_grid_options(tmp_path, capsys, monkeypatch):
    # the CLI passes its grid through; the other parts are shrunk to keep the test fast
    seen = {}
    real = throughput.run_throughput

    def small(**kw):
        seen.update(kw)
        return real(**kw, rounds=1, sync_max_envs=2, autoreset_num_envs=(2,), anchor_num_envs=(2,), memory_num_envs=16)

    monkeypatch.setattr(throughput, "run_throughput", small)
    assert (
        bench_main(["throughput", "--out", str(tmp_path), "--seconds", "0.01", "--num-envs", "2,1,2", "--threads", "1"])
        == 0
    )
    assert seen["num_envs"] == (2, 1) and seen["threads"] == (1,)
    data = json.loads((tmp_path / "throughput.json").read_text())
    assert data["suite"] == "throughput" and data["results"]
    assert "Autoreset-heavy" in capsys.readouterr().out


@pytest.mark.parametrize("bad", ["0", "1,x", "", "1,99999999999"])
def test_cli_refuses_bad_grids(tmp_path, bad):
    with pytest.raises(SystemExit) as e:
        bench_main(["throughput", "--out", str(tmp_path), "--num-envs", bad])
    assert e.value.code == 2
