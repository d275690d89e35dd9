"""``gimbal-gym reproduce``: the quick run's outputs, all-or-nothing failures, and the pieces."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_agents import experiments
from gimbal_agents.experiments import examples, measures, model, report, training
from gimbal_agents.experiments.context import Progress

IDS = [
    "fig7",
    "sec3b",
    "table1",
    "fig12",
    "fig16",
    "fig17a",
    "fig17b",
    "table2",
    "table3",
    "fig23",
    "fig24",
    "fig25",
    "fig26",
    "fig27",
    "fig28",
    "fig29",
]
REGIME_ITEMS = {
    "fig16",
    "fig17a",
    "fig17b",
    "table2",
    "table3",
    "fig23",
    "fig24",
    "fig25",
    "fig26",
    "fig27",
    "fig28",
    "fig29",
}


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gimbal_gym.cli", "reproduce", *args], capture_output=True, text=True, timeout=600
    )


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """One quick run (with the progress bar) shared by the tests below."""
    out = tmp_path_factory.mktemp("reproduce") / "out"
    proc = cli("--quick", "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / "reproduce.json", encoding="utf-8") as f:
        doc = json.load(f)
    return out, doc, proc


def test_quick_run_has_every_item_filled(quick):
    out, doc, _ = quick
    assert [it["id"] for it in doc["items"]] == IDS
    assert sorted(experiments.IDS) == sorted(IDS)
    for it in doc["items"]:
        assert it["title"] and it["paper"] is not None and it["ours"] is not None, it["id"]
        assert it["verdict"].startswith("reproduced") or it["verdict"].startswith("differs: "), it["verdict"]
        assert len(it["verdict"]) > 40, it["verdict"]  # says why
        if it["id"] in REGIME_ITEMS:
            assert set(it["ours"]) == {"paper", "tuned"}, it["id"]
        for f in it["files"]:
            assert os.path.getsize(out / f) > 1000, f
    with_plots = [it["id"] for it in doc["items"] if any(f.endswith(".png") for f in it["files"])]
    assert set(IDS) - set(with_plots) == {"table2", "table3"}  # tables; Table I carries Fig. 11
    assert doc["quick"] is True and doc["seed"] == 0
    assert set(doc["wall_time_s"]) == set(IDS) and doc["total_wall_time_s"] > 0
    assert {"gimbal_gym", "python", "numpy"} <= set(doc["versions"])
    assert doc["plant"]["randomization"] == "paper" and doc["plant"]["sample"]["disturbance"]["paper_scale"] == 1.0
    # nothing left of the staging directory
    assert not [n for n in os.listdir(out) if n.startswith(".")]


def test_quick_run_report_and_progress(quick):
    out, doc, proc = quick
    text = (out / "report.md").read_text(encoding="utf-8")
    for i in IDS:
        assert f"## {i}\n" in text and f"[{i}](#{i})" in text
    for it in doc["items"]:
        for f in it["files"]:
            assert f"]({f})" in text
        assert it["verdict"] in text
    # the calibration points say so, and the fig7 check holds to round-off
    byid = {it["id"]: it for it in doc["items"]}
    assert "reproduced by construction (calibration point)" in byid["fig16"]["verdict"]
    assert byid["fig27"]["verdict"].startswith("reproduced by construction (calibration point)")
    for m in ("consistent", "paper"):
        assert byid["fig7"]["ours"][m]["reactions_relative_difference"] < 1e-12
    assert "reproduce fig29" in proc.stderr and "step" in proc.stderr  # the tqdm bar, with the item's name
    assert "items (" in proc.stdout


def _snapshot(out):
    return {n: (out / n).read_bytes() for n in ("report.md", "reproduce.json")}


def test_missing_plant_file_fails_in_one_line_and_keeps_the_report(quick, tmp_path):
    out, _, _ = quick
    before = _snapshot(out)
    proc = cli("--quick", "--no-progress", "--out", str(out), "--plant", str(tmp_path / "nope.json"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--plant" in lines[0] and "nope.json" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert _snapshot(out) == before


def test_unwritable_out_fails_in_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = cli("--quick", "--no-progress", "--out", str(blocker / "sub"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--out" in lines[0] and "writable" in lines[0], proc.stderr


def test_failing_experiment_exits_1_and_publishes_nothing(quick, tmp_path):
    """A valid plant that the identification (Fig. 10 drives torque) refuses: a voltage-driven
    actuator. The run fails at table1; the earlier report stays and no staging is left behind."""
    out, _, _ = quick
    before = _snapshot(out)
    names = set(os.listdir(out))
    plant = gg.randomize.sample("paper", 0)
    plant["actuator"]["actuation"] = "voltage"
    path = tmp_path / "voltage_plant.json"
    path.write_text(json.dumps(plant))
    proc = cli("--quick", "--no-progress", "--out", str(out), "--plant", str(path))
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gimbal-gym reproduce: error: table1:"), proc.stderr
    assert _snapshot(out) == before and set(os.listdir(out)) == names


def test_failed_run_removes_the_directory_it_created(tmp_path):
    plant = gg.randomize.sample("paper", 0)
    plant["actuator"]["actuation"] = "voltage"
    path = tmp_path / "voltage_plant.json"
    path.write_text(json.dumps(plant))
    proc = cli("--quick", "--no-progress", "--out", str(tmp_path / "new"), "--plant", str(path))
    assert proc.returncode == 1 and not (tmp_path / "new").exists()


def test_bad_seed_is_a_usage_error(tmp_path):
    proc = cli("--out", str(tmp_path / "o"), "--seed", "-3")
    assert proc.returncode == 2 and "--seed" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_cli_usage_lists_reproduce():
    proc = subprocess.run([sys.executable, "-m", "gimbal_gym.cli"], capture_output=True, text=True)
    assert proc.returncode == 2 and "reproduce" in proc.stderr


# --- the pieces -----------------------------------------------------------------------------


@pytest.mark.parametrize("formulation", model.FORMULATIONS)
def test_fig7_inverse_and_forward_agree_to_round_off(formulation):
    ref = {"azimuth": gg.reference.sine(0.3, 2.5, phase=0.4), "elevation": gg.reference.cosine(0.2, 3.0)}
    t = np.linspace(0.0, 1.0, 401)
    params = gg.Params.default()
    sig = model.inverse_forward(params, ref, t, formulation)
    a = model.agreement(sig)
    assert a["reactions_relative_difference"] < 1e-12 and a["qdd_max_difference"] < 1e-9
    assert a["m_amz_amplitude_nm"] > 1e-3  # the moment is not trivially zero
    # a torque that is not the inverse's gives different reactions: the check can fail
    qdd, x_f = gg.dynamics.forward(
        sig["state"], np.ascontiguousarray(sig["torque"] + 1e-3), params=params, model=formulation
    )
    assert np.max(np.abs(x_f - sig["reactions_inverse"])) > 1e-6 and np.max(np.abs(qdd - sig["qdd"])) > 1e-3


def test_example1_line_and_grid_classification():
    assert [examples.classify(a, f) for a, f in training.example1_training_points()] == ["on"] * 4
    assert training.example1_training_points() == [(11.0, 1.0), (8.0, 2.0), (5.0, 3.0), (2.0, 4.0)]
    assert examples.classify(5.0, 3.0) == "on" and examples.classify(8.0, 2.0) == "on"
    assert examples.classify(6.0, 2.0) == "below"  # Fig. 26's input
    assert examples.classify(11.0, 2.0) == "above" and examples.classify(2.0, 5.0) == "above"
    assert examples.classify(8.2, 2.0) == "on" and examples.classify(8.3, 2.0) == "above"
    for quick in (True, False):
        freqs, amps = examples.grid(quick)
        sides = {examples.classify(a, f) for a in amps for f in freqs}
        assert sides == {"on", "below", "above"}  # both sides of the line, and on it


def test_measures_on_known_signals():
    t = np.arange(0.0, 3.0, 1e-3)
    w = 2 * math.pi * 2.0
    r = 0.1 * np.sin(w * t)
    y = 0.08 * np.sin(w * t - math.radians(30.0)) + 0.01
    assert measures.reached_amplitude_deg(t, y) == pytest.approx(math.degrees(0.09), rel=1e-3)
    assert measures.phase_lag_deg(t, y, r, 2.0) == pytest.approx(30.0, abs=1e-6)
    assert measures.phase_lag_deg(t, r, y, 2.0) == pytest.approx(-30.0, abs=1e-6)
    pure = measures.open_loop_shape(t, r, 0.1, 2.0, 1.0)
    assert pure["amplitude_ratio"] == pytest.approx(1.0, abs=1e-3) and abs(pure["mean_offset_deg"]) < 1e-3
    assert pure["distortion"] < 1e-9
    bent = measures.open_loop_shape(t, y + 0.02 * np.sin(3 * w * t), 0.1, 2.0, 1.0)
    assert bent["mean_offset_deg"] == pytest.approx(math.degrees(0.01), rel=1e-3) and bent["distortion"] > 0.2
    fr = {"freq_hz": [3.0, 1.0, 2.0], "gain": [0.5, 1.0, 0.8], "bandwidth_hz": None}
    assert measures.chirp_gain_at(fr, 2.5) == pytest.approx(0.65) and measures.chirp_gain_at(fr, 4.0) is None
    with pytest.raises(ValueError):
        measures.reached_amplitude_deg(t, y, from_s=5.0)


def test_report_json_is_strict_and_compact():
    v = report.jsonable(
        {"a": np.float64(1.5), "b": [np.int64(2), float("nan")], "c": np.array([1.0, np.inf]), "d": np.bool_(True)}
    )
    assert v == {"a": 1.5, "b": [2, None], "c": [1.0, None], "d": True}
    json.dumps(v, allow_nan=False)
    assert report.compact({"x": 1.23456, "y": [True, None]}) == "{x: 1.235, y: [true, null]}"
    assert len(report.compact(list(range(200)))) == 160


def test_progress_counts_at_most_an_items_steps():
    p = Progress(10, enabled=False)
    p.item("a", 3)
    p.step(2)
    p.step(5)  # more than the item has left: capped
    assert p.n == 3
    p.item("b", 7)
    p.end_item()
    assert p.n == 10
    p.close()


def test_items_are_the_papers_in_order():
    assert list(experiments.IDS) == IDS
    assert all(i.steps >= 1 and i.source.startswith("Sec.") for i in experiments.ITEMS)


def test_plant_files_params_and_full(tmp_path):
    from gimbal_agents.reproduce import UsageError, load_plant

    params = gg.Params.default().replace(m_a=0.6)
    pf = tmp_path / "params.json"
    pf.write_text(params.to_json())
    spec, desc = load_plant(str(pf))
    sample = spec.sample(0)
    assert sample["m_a"] == 0.6 and sample["disturbance"]["paper_scale"] == 1.0  # the paper plant, new gimbal
    assert desc["randomization"] == "paper" and desc["plant_file_kind"] == "params"
    full = gg.randomize.sample("paper", 3)
    full["disturbance"]["constant"] = [0.01, 0.0]
    ff = tmp_path / "plant.json"
    ff.write_text(json.dumps(full))
    spec, desc = load_plant(str(ff))
    assert desc["randomization"] == "none" and spec.sample(0)["disturbance"]["constant"] == [0.01, 0.0]
    bad = tmp_path / "bad.json"
    bad.write_text('{"m_a": -1}')
    with pytest.raises(UsageError, match="bad.json"):
        load_plant(str(bad))
    spec, desc = load_plant(None)
    assert spec == gg.RandomizationSpec.preset("paper") and desc["randomization"] == "paper"
