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
from gimbal_agents.experiments import examples, measures, model, protocol, report, training
from gimbal_agents.experiments.context import Progress

IDS = [
    "fig7",
    "sec3b",
    "table1",
    "fig12",
    "fig15",
    "fig16",
    "fig17a",
    "fig17b",
    "fig17_current",
    "fig20",
    "fig21",
    "fig22",
    "table2",
    "table3",
    "fig23",
    "adrc_retuning",
    "fig24",
    "fig25",
    "fig26",
    "fig27",
    "fig28",
    "fig29",
]
CLASSES = ("verified", "calibrated", "reproduced", "differs", "inconclusive")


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
    criteria = protocol.protocol()["item_criteria"]
    for it in doc["items"]:
        assert it["title"] and it["paper"] is not None and it["ours"] is not None, it["id"]
        assert it["verdict"].split(":")[0] in CLASSES and it["class"] == it["verdict"].split(":")[0], it["verdict"]
        assert len(it["verdict"]) > 40, it["verdict"]  # says why
        assert it["criterion"] and isinstance(it["measured"], dict) and it["measured"], it["id"]
        assert it["criterion"] == criteria.get(it["id"], protocol.protocol()["item_rule"]), it["id"]
        assert any(f.endswith(".png") for f in it["files"]), f"{it['id']} has no plot"
        for f in it["files"]:
            assert os.path.getsize(out / f) > 1000, f
    assert doc["quick"] is True and doc["seed"] == 0
    assert set(doc["wall_time_s"]) == set(IDS) and doc["total_wall_time_s"] > 0
    assert {"gimbal_gym", "python", "numpy"} <= set(doc["versions"])
    assert doc["plant"]["randomization"] == "paper" and doc["plant"]["sample"]["disturbance"]["paper_scale"] == 1.0
    assert doc["counts"] == {c: sum(it["class"] == c for it in doc["items"]) for c in CLASSES}
    # nothing left of the staging directory
    assert not [n for n in os.listdir(out) if n.startswith(".")]


def test_quick_run_carries_the_protocol(quick):
    """reproduce.json's protocol block: every target with the paper's figure, ours, the tolerance
    and whether it is met; every pre-registered prediction with its band, its spread over at least
    3 runs and a verdict; no target is ever counted as a reproduction."""
    _, doc, _ = quick
    block = doc["protocol"]
    assert block["file"] == "src/control/presets/protocol.json"
    registered = {p["id"]: p for p in protocol.protocol()["predictions"]}
    assert {p["id"] for p in block["predictions"]} == set(registered)
    for p in block["predictions"]:
        assert p["band"] == registered[p["id"]]["band"] and p["paper"] == registered[p["id"]]["paper"]
        assert set(p["ours"]) == {"mean", "min", "max", "runs"} and p["ours"]["runs"] >= 3, p
        assert p["verdict"].split(":")[0] == p["class"] in ("reproduced", "differs", "inconclusive")
        cls, _ = protocol.cell_verdict(p["values"], p["band"])
        if registered[p["id"]].get("also") is None:
            assert cls == p["class"], p  # the verdict follows from the runs by the registered rule
    targets = {t["id"]: t for t in block["targets"]}
    assert set(targets) == {t["id"] for t in protocol.protocol()["targets"]}
    for t in targets.values():
        assert t["met"] == (t["ours"] is not None and abs(t["ours"] - t["paper"]) <= t["tolerance"]), t
    assert not targets["fig16_pid"]["met"]  # reported as missed, with the reason in fig16's verdict
    by_id = {it["id"]: it for it in doc["items"]}
    assert "fig16_pid" in by_id["fig16"]["verdict"] and "missed" in by_id["fig16"]["verdict"]
    # a target is calibration: an item made of targets only could never read "reproduced", and an
    # item's class follows from its cells by the registered item rule
    for it in doc["items"]:
        cells = [p for p in block["predictions"] if p["id"] in it["predictions"]]
        if cells:
            assert it["class"] == protocol.item_verdict([c["class"] for c in cells]), it["id"]
    assert set(block["sensitivity"]) == {"cosine", "sine", "zero"}
    for w in block["sensitivity"].values():
        assert set(w["targets"]) == set(targets)


def test_quick_run_report_and_progress(quick):
    out, doc, proc = quick
    text = (out / "report.md").read_text(encoding="utf-8")
    for i in IDS:
        assert f"## {i}\n" in text and f"[{i}](#{i})" in text
    for it in doc["items"]:
        for f in it["files"]:
            assert f"]({f})" in text
        assert it["verdict"] in text and it["criterion"] in text
    assert f"**{doc['counts']['reproduced']} of {len(IDS)} items reproduced.**" in text
    byid = {it["id"]: it for it in doc["items"]}
    assert byid["fig7"]["class"] == "verified"
    assert byid["fig7"]["measured"]["reactions_relative_difference"] < 1e-12
    assert (
        byid["fig7"]["measured"]["energy_drift_j"]["consistent"]
        < 1e-6
        < byid["fig7"]["measured"]["energy_drift_j"]["paper"]
    )
    assert "reproduce fig29" in proc.stderr and "step" in proc.stderr  # the tqdm bar, with the item's name
    assert "items reproduced" in proc.stdout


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
    actuator. The run fails at sec3b (the first item that reads the identification: Fig. 11's
    torques); the earlier report stays and no staging is left behind."""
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
    assert len(lines) == 1 and lines[0].startswith("gimbal-gym reproduce: error: sec3b:"), proc.stderr
    assert _snapshot(out) == before and set(os.listdir(out)) == names


def test_a_publish_whose_move_fails_leaves_the_earlier_report_and_figures(quick, tmp_path, monkeypatch):
    # (a CLI probe injected EIO into the third rename: the figures were the new run's, the
    # report the old one's)
    import shutil

    src, doc, _ = quick
    out = tmp_path / "out"
    shutil.copytree(src, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    figures = sorted(n for n in before if n.endswith(".png"))[:2]
    staging = tmp_path / "out" / ".reproduce-staging-test"
    staging.mkdir()
    for f in figures:
        (staging / f).write_bytes(b"a new figure")
    replace, moves = os.replace, []

    def failing(a, b, *args, **kw):
        if os.path.dirname(str(b)) == str(out) and ".previous" not in str(a):
            moves.append(b)
            if len(moves) == 3:
                raise OSError(5, "Input/output error")
        return replace(a, b, *args, **kw)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OSError, match="Input/output"):
        report.publish({**doc, "seed": 1}, str(staging), str(out), figures)
    monkeypatch.undo()
    shutil.rmtree(staging)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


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


def test_example1_line_and_the_grid_on_both_sides_of_it():
    assert training.example1_training_points() == [(11.0, 1.0), (8.0, 2.0), (5.0, 3.0), (2.0, 4.0)]
    assert all(a == training.example1_line(f) for a, f in training.example1_training_points())
    for quick in (True, False):
        freqs, amps = examples.grid(quick)
        offs = {a - training.example1_line(f) for a in amps for f in freqs}
        assert min(offs) < -examples.NEAR_LINE_DEG and max(offs) > examples.NEAR_LINE_DEG  # both sides
        assert any(abs(o) <= examples.NEAR_LINE_DEG for o in offs)  # and near it


# --- the protocol's verdict rules, on synthetic runs --------------------------------------------


def test_cell_verdict_rules():
    band = [34.0, 55.0]
    assert protocol.cell_verdict([40.0, 45.0, 50.0, 36.0, 54.0], band)[0] == "reproduced"
    # 4 of 5 inside (80%) and the mean inside: reproduced; 3 of 5: inconclusive
    assert protocol.cell_verdict([40.0, 45.0, 50.0, 36.0, 60.0], band)[0] == "reproduced"
    assert protocol.cell_verdict([40.0, 45.0, 50.0, 60.0, 60.0], band)[0] == "inconclusive"
    # every run outside on one side: differs; on both sides: inconclusive
    assert protocol.cell_verdict([6.0, 7.0, 7.5], band)[0] == "differs"
    assert protocol.cell_verdict([70.0, 80.0], band)[0] == "differs"
    assert protocol.cell_verdict([20.0, 70.0], band)[0] == "inconclusive"  # straddles, the mean 45 inside
    # open bands, ends included
    assert protocol.cell_verdict([85.0, 99.0, 100.0], [85.0, None])[0] == "reproduced"
    assert protocol.cell_verdict([-300.0, -250.0], [None, -100.0])[0] == "reproduced"
    assert protocol.cell_verdict([10.0, 10.0, 10.0], [10.0, 10.0])[0] == "reproduced"
    assert protocol.cell_verdict([9.0, 10.0, 10.0], [10.0, 10.0])[0] == "inconclusive"
    # the extra condition (NN above the Inverse Model): a run inside the band that fails it is outside
    assert protocol.cell_verdict([40.0, 45.0, 50.0], band, [True, True, True])[0] == "reproduced"
    assert protocol.cell_verdict([40.0, 45.0, 50.0], band, [False, False, False])[0] == "differs"
    assert protocol.cell_verdict([40.0, 45.0, 50.0], band, [True, False, False])[0] == "inconclusive"
    # unmeasured runs never count as inside
    cls, stats = protocol.cell_verdict([None, 40.0, 45.0], band)
    assert cls == "inconclusive" and stats["inside"] == 2 and stats["runs"] == 3
    with pytest.raises(ValueError):
        protocol.cell_verdict([], band)


def test_criterion_and_item_rules():
    assert protocol.criterion_verdict([True] * 4 + [False]) == "reproduced"
    assert protocol.criterion_verdict([True] * 4 + [False], every_run=True) == "inconclusive"
    assert protocol.criterion_verdict([False, False]) == "differs"
    assert protocol.item_verdict(["reproduced", "reproduced"]) == "reproduced"
    assert protocol.item_verdict(["reproduced", "inconclusive"]) == "inconclusive"
    assert protocol.item_verdict(["reproduced", "differs", "inconclusive"]) == "differs"
    assert protocol.verdict_class("calibrated: fig16_pid") == "calibrated"
    with pytest.raises(ValueError, match="starts with none"):
        protocol.verdict_class("reproduced by construction")
    with pytest.raises(ValueError):
        experiments.Outcome({}, {}, "ok: fine", "c", {"x": 1})  # an Outcome refuses a verdict without a class


def test_protocol_file_schema():
    """The protocol file (src/control/presets/protocol.json): what the reproduction and the
    calibration read from it is there and well-formed."""
    p = protocol.protocol()
    assert p["schema"] == 1 and p["document"] == "docs/PROTOCOL.md"
    assert p["fixed"]["elevation_reference"] == "cosine"
    assert set(p["fixed"]["elevation_waveform_sensitivity"]) == {"zero", "sine"}
    ids = [t["id"] for t in p["targets"]]
    assert ids == ["fig17a_gain", "fig17a_bw", "fig17b_pid", "table2_inverse_mean", "fig16_pid"]
    for t in p["targets"]:
        assert t["tolerance"] > 0 and t["role"] in ("admissibility", "admissibility_if_compatible") and t["source"]
    assert [c["id"] for c in p["peak_metric"]["candidates"]] == list(gg.metrics.PEAK_METRICS)
    assert p["peak_metric"]["chooser"]["paper"] == 60.57
    for pr in p["predictions"]:
        lo, hi = pr["band"]
        assert lo is not None or hi is not None, pr
        assert lo is None or hi is None or lo <= hi, pr
        assert pr["cell"] and pr["source"], pr
    assert {r for r in p["verdict_rule"]} == {"reproduced", "differs", "inconclusive"}
    assert set(p["item_criteria"]) | {"fig16", "fig17a", "fig17b", "table2", "table3", "fig23"} == set(IDS)
    assert p["runs"]["noise_seeds"] == [0, 1, 2] and p["runs"]["nn_inits"] == [0, 1, 2]
    assert {e["id"] for e in p["excluded"]} >= {"table3_inverse", "fig25_fig28"}
    # the shipped calibration follows the protocol: three members, the first the paper PID
    cal = protocol.calibration()
    assert [m["name"] for m in cal["members"]] == ["central", "lowest_inverse_gain", "highest_inverse_gain"]
    assert protocol.members()[0].pid["azimuth"] == {
        k: v for k, v in gg.controllers.preset("pid", "paper")["azimuth"].items()
    }
    assert cal["peak_metric"]["chosen"] in gg.metrics.PEAK_METRICS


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
