"""The benchmark suite: deterministic, the documented results.json keys, finite numbers for
every controller on all five reference sets, plots, and clear errors."""

import json
import math
import os

import numpy as np
import pytest

import gimbal_gym as gg
from gimbal_gym import bench

CASE_KEYS = {"reference", "axis", "controller", "seed", "mean_abs_error_deg", "peak_error_deg", "rms_error_deg", "bandwidth_hz"}


@pytest.fixture(scope="module")
def paper_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    assert bench.main(["--suite", "paper", "--controllers", "pid,adrc,inverse", "--out", str(out), "--no-progress"]) == 0
    with open(out / "results.json", encoding="utf-8") as f:
        return out, json.load(f)


def test_results_json_keys_and_finite_numbers(paper_results):
    out, res = paper_results
    assert {"suite", "plant", "cases", "improvement_vs_pid"} <= set(res)
    assert res["suite"] == "paper"
    refs = {"set1", "set2", "set3", "set4", "set5", "pulse", "chirp"}
    assert {c["reference"] for c in res["cases"]} == refs
    for c in res["cases"]:
        assert CASE_KEYS <= set(c)
        assert c["axis"] in ("azimuth", "elevation")
        for k in ("mean_abs_error_deg", "peak_error_deg", "rms_error_deg"):
            assert math.isfinite(c[k]) and c[k] >= 0
        if c["reference"] == "chirp":
            assert 0 < c["bandwidth_hz"] <= 20
        else:
            assert c["bandwidth_hz"] is None
    for name in ("pid", "adrc", "inverse"):
        for k in range(1, 6):
            for axis in ("azimuth", "elevation"):
                sel = [c for c in res["cases"] if c["controller"] == name and c["reference"] == f"set{k}" and c["axis"] == axis]
                assert len(sel) == 1 and math.isfinite(sel[0]["mean_abs_error_deg"])
    pid1 = [c for c in res["cases"] if c["controller"] == "pid" and c["reference"] == "set1" and c["axis"] == "azimuth"][0]
    assert 0 < pid1["mean_abs_error_deg"] < 0.5  # the tuned PID tracks 5° @ 1 Hz closely
    imp = res["improvement_vs_pid"]
    assert {(r["controller"]) for r in imp} == {"adrc", "inverse"}
    for r in imp:
        assert {"reference", "axis", "controller", "mean_abs_error_pct", "peak_error_pct"} <= set(r)
        assert math.isfinite(r["mean_abs_error_pct"])
    for f in ("response_set1.png", "response_set5.png", "errors_vs_frequency.png", "chirp.png", "response_pulse.png"):
        assert os.path.getsize(out / f) > 10_000


def test_suite_is_deterministic(paper_results, tmp_path):
    out, res = paper_results
    assert bench.main(["--controllers", "pid,adrc,inverse", "--out", str(tmp_path), "--no-progress", "--no-plots"]) == 0
    with open(tmp_path / "results.json", encoding="utf-8") as f:
        again = json.load(f)
    assert again == res


def test_improvement_is_percent_decrease(paper_results):
    _, res = paper_results
    rows = res["cases"]
    r = [x for x in res["improvement_vs_pid"] if x["reference"] == "set1" and x["axis"] == "azimuth" and x["controller"] == "adrc"][0]
    pid = [c for c in rows if c["reference"] == "set1" and c["axis"] == "azimuth" and c["controller"] == "pid"][0]
    adrc = [c for c in rows if c["reference"] == "set1" and c["axis"] == "azimuth" and c["controller"] == "adrc"][0]
    assert r["mean_abs_error_pct"] == pytest.approx(100 * (pid["mean_abs_error_deg"] - adrc["mean_abs_error_deg"]) / pid["mean_abs_error_deg"])


def test_randomized_seeds_and_plant_file(tmp_path):
    p = tmp_path / "params.json"
    p.write_text(gg.Params.default().replace(m_m=1.2).to_json())
    results, _ = bench.run_suite("paper", ["pid"], "wide", str(p), seeds=2, progress=False)
    assert {c["seed"] for c in results["cases"]} == {0, 1}
    assert results["plant"]["params"]["m_m"] == 1.2
    a = [c["mean_abs_error_deg"] for c in results["cases"] if c["reference"] == "set1" and c["axis"] == "azimuth"]
    assert len(a) == 2 and a[0] != a[1]  # two different sampled plants
    text = bench.markdown_tables(results)
    assert "±" in text


def test_bad_arguments(tmp_path, capsys):
    assert bench.main(["--controllers", "lqr", "--out", str(tmp_path)]) == 2
    assert "unknown controller" in capsys.readouterr().err
    assert bench.main(["--randomization", "extreme", "--out", str(tmp_path)]) == 2
    with pytest.raises(SystemExit):
        bench.main(["--suite", "nope", "--out", str(tmp_path)])


def test_cli_entry_point(tmp_path):
    from gimbal_gym import cli

    assert cli.main(["bench", "--controllers", "pid", "--out", str(tmp_path), "--no-plots", "--no-progress"]) == 0
    assert cli.main([]) == 2
