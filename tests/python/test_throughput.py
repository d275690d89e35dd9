"""The throughput suite runs end to end on tiny sizes and reports every part the issue asks for
(the figures themselves are benchmarks, never asserted)."""

from __future__ import annotations

import json
import statistics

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
        peer_num_envs=(4,),
        reset_num_envs=(4,),
        overlap_num_envs=(4,),
        remote_num_envs=(4,),
    )
    grid = {(r["impl"], r["num_envs"], r.get("threads")) for r in rows if "num_envs" in r and "episode_steps" not in r}
    for n in (1, 4):
        for t in (1, 2):
            assert ("native_vector_env", n, t) in grid and ("raw_rust", n, t) in grid
            assert ("raw_rust_scalar", n, t) in grid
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
    assert [r["batch"] for r in rows if r["impl"] == "async_points"] == [4]
    assert {(r["wait"], r["step_infos"]) for r in rows if r["impl"] == "async_overlap"} == {
        ("sleep", "all"),
        ("busy", "all"),
        ("sleep", "none"),
    }
    for r in (r for r in rows if r["impl"] == "async_overlap"):
        assert len(r["gains"]) == 1 and r["gain"] == statistics.median(r["gains"]) == r["gain_range"][0]
    assert {(r["kernel"], r["threads"]) for r in rows if r["impl"] == "full_reset"} == {
        (k, t) for k in ("simd", "scalar") for t in (1, 2)
    }
    assert [r["num_envs"] for r in rows if r["impl"] == "numpy_peer"] == [4]
    assert {r["impl"] for r in rows if r["impl"].startswith("single_env_")} == {
        "single_env_make",
        "single_env_unwrapped",
        "single_env_raw",
    }
    remote = [r for r in rows if r["impl"] == "remote_vector_env"]
    assert [(r["num_envs"], r["step_infos"]) for r in remote] == [(4, "all"), (4, "none")]
    for r in remote:
        assert len(r["ratios"]) == 3 and r["ratio"] == statistics.median(r["ratios"])
        assert r["ratio_range"] == [min(r["ratios"]), max(r["ratios"])]
    assert remote[1]["bytes_per_env_step"] < remote[0]["bytes_per_env_step"] / 2
    limit = [r for r in rows if r["impl"] == "physical_limit"]
    assert {r["kernel"] for r in limit} == {"scalar", rows[0]["kernel"]}
    assert all(
        r["flops_per_env_step"] > 100 and r["instructions_per_env_step"] > r["flops_per_env_step"] / 4 for r in limit
    )
    for part in (
        "native / raw",
        "SIMD / scalar",
        "NumPy peer",
        "full reset / plain",
        "Autoreset-heavy",
        "Pendulum-v1",
        "per env",
        "Asynchronous API",
        "Asynchronous overlap",
        "single env's call",
        "of peak",
        "remote / in-process",
    ):
        assert part in table, part


def test_the_numpy_peer_steps_the_native_plants_physics():
    """The peer's RK4 step is the native plant's (ideal torque drives, Eqns 18-19, static base):
    an episode of both agrees to round-off."""
    import gimbal_gym as gg
    import numpy as np
    from gimbal_gym.bench.numpy_peer import NumpyPeer

    cfg = gg.randomize.sample("paper", 0)
    cfg["actuator"]["actuation"] = "ideal_torque"
    plant = gg.Plant(plant=cfg)
    x0 = np.array([0.1, 0.3, -0.05, -0.2])
    plant.reset(x0)
    peer = NumpyPeer(3)
    peer.reset(np.tile(x0, (3, 1)))
    for k in range(1000):
        u = np.array([0.05 * np.sin(0.01 * k), 0.02 * np.cos(0.013 * k)])
        want = plant.step(u)["state"]
        got = peer.step(np.tile(u, (3, 1)))
        np.testing.assert_allclose(got, np.tile(want, (3, 1)), rtol=1e-12, atol=1e-12)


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
        return real(
            **{
                **kw,
                "rounds": 1,
                "sync_max_envs": 2,
                "autoreset_num_envs": (2,),
                "anchor_num_envs": (2,),
                "memory_num_envs": 16,
                "peer_num_envs": (2,),
                "reset_num_envs": (2,),
                "overlap_num_envs": (2,),
                "single_env": False,
            }
        )

    monkeypatch.setattr(throughput, "run_throughput", small)
    assert (
        bench_main(["throughput", "--out", str(tmp_path), "--seconds", "0.01", "--num-envs", "2,1,2", "--threads", "1"])
        == 0
    )
    assert seen["num_envs"] == (2, 1) and seen["threads"] == (1,)
    assert seen["rounds"] == 2 and seen["kernel"] is None and seen["copy"] is False
    data = json.loads((tmp_path / "throughput.json").read_text())
    assert data["suite"] == "throughput" and data["results"]
    assert "Autoreset-heavy" in capsys.readouterr().out


@pytest.mark.parametrize("bad", ["0", "1,x", "", "1,99999999999"])
def test_cli_refuses_bad_grids(tmp_path, bad):
    with pytest.raises(SystemExit) as e:
        bench_main(["throughput", "--out", str(tmp_path), "--num-envs", bad])
    assert e.value.code == 2


def test_cli_parts_kernel_copy_and_async_points(tmp_path, capsys):
    """--parts measures only the parts named (here the grid and the async points); --kernel and
    --copy reach the native env and the raw loop; the grid's native / raw is the median of the
    rounds' ratios, whose range the native rows carry."""
    argv = ["throughput", "--out", str(tmp_path), "--seconds", "0.01", "--num-envs", "4", "--threads", "1"]
    argv += ["--parts", "grid,async", "--rounds", "3", "--kernel", "scalar", "--copy"]
    assert bench_main([*argv, "--async-points", "4:0.1", "--async-wait", "busy"]) == 0
    data = json.loads((tmp_path / "throughput.json").read_text())
    assert data["options"]["parts"] == ["grid", "async"] and data["options"]["kernel"] == "scalar"
    rows = data["results"]
    assert {r["impl"] for r in rows} == {"machine", "native_vector_env", "raw_rust", "async_points", "physical_limit"}
    assert rows[0]["kernel"] == "scalar" and rows[0]["copy"] is True
    native = next(r for r in rows if r["impl"] == "native_vector_env")
    assert native["raw_ratio_min"] <= native["raw_ratio_median"] <= native["raw_ratio_max"]
    assert [(r["batch"], r["latency_ms"], r["wait"]) for r in rows if r["impl"] == "async_points"] == [(4, 0.1, "busy")]
    out = capsys.readouterr().out
    assert "kernel: scalar; the native env with copy=True." in out and "Asynchronous API" in out
    assert f"| {native['raw_ratio_median']:.2f} |" in out


def test_parts_leave_the_others_out():
    kw = throughput.part_options(("remote",), rounds=1)
    assert kw["grid"] is False and kw["sync_max_envs"] == 0 and kw["memory_num_envs"] is None
    assert "remote_num_envs" not in kw and kw["rounds"] == 1
    assert throughput.parse_parts("grid, async,grid") == ("grid", "async")
    for bad in ("", "grid,nope"):
        with pytest.raises(ValueError, match="expected comma-separated parts"):
            throughput.parse_parts(bad)


@pytest.mark.parametrize("bad", [["--parts", "nope"], ["--async-points", "1:2"], ["--async-points", "4"]])
def test_cli_refuses_bad_parts_and_points(tmp_path, bad):
    with pytest.raises(SystemExit) as e:
        bench_main(["throughput", "--out", str(tmp_path), *bad])
    assert e.value.code == 2


def test_a_peer_size_the_grid_left_out_is_shown_as_not_measured():
    rows = [
        {"impl": "native_vector_env", "num_envs": 16, "threads": 1, "env_steps_per_s": 1e6},
        {"impl": "raw_rust", "num_envs": 16, "threads": 1, "env_steps_per_s": 1.1e6},
        {"impl": "numpy_peer", "num_envs": 4096, "threads": 1, "env_steps_per_s": 2e6},
    ]
    table = throughput.throughput_table(rows)
    assert "| 4096 | 2,000,000 | not measured at this size | - |" in table
