"""The robustness suite: deterministic, its sweeps change the sampled plants exactly as
configured (and nothing else), held-out plants are the preset's samples for the documented
seeds, and the CLI writes the JSON and plots."""

import json
import os

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_gym.bench import robustness

BASE = gg.RandomizationSpec.preset("paper")


def _diff(a, b, path=""):
    """The dotted paths where two plant dicts differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _diff(a.get(k), b.get(k), f"{path}.{k}" if path else k)
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        out = []
        for i, (x, y) in enumerate(zip(a, b)):
            out += _diff(x, y, f"{path}[{i}]")
        return out
    return [] if a == b else [path]


def test_cog_offset_sweep_moves_only_the_cogs():
    p0 = robustness.sweep_spec(BASE, "cog_offset_mm", 0.0).sample(0)
    assert p0 == BASE.sample(0)
    p5 = robustness.sweep_spec(BASE, "cog_offset_mm", 5.0).sample(0)
    assert _diff(p0, p5) == ["r_Ga_a[0]", "r_Gm_m[0]"]
    assert p5["r_Ga_a"][0] - p0["r_Ga_a"][0] == pytest.approx(5e-3)
    assert p5["r_Gm_m"][0] - p0["r_Gm_m"][0] == pytest.approx(5e-3)


def test_friction_sweep_scales_the_friction_of_both_axes():
    a = robustness.sweep_spec(BASE, "friction_scale", 0.5).sample(0)
    b = robustness.sweep_spec(BASE, "friction_scale", 2.0).sample(0)
    assert BASE.sample(0)["disturbance"]["friction"]["yaw"]["model"] == "none"
    for axis in ("yaw", "pitch"):
        fa, fb = a["disturbance"]["friction"][axis], b["disturbance"]["friction"][axis]
        assert fa["model"] == fb["model"] == "static"
        for k in ("viscous", "coulomb", "stiction"):
            assert fb[k] == pytest.approx(4.0 * fa[k]) and fa[k] > 0
        assert fa["stribeck_velocity"] == fb["stribeck_velocity"]
    assert {p.split(".")[0] for p in _diff(a, b)} == {"disturbance"}


def test_base_motion_sweep_sets_the_body_rate_rms():
    a = robustness.sweep_spec(BASE, "base_rate_rms", 0.1).sample(0)
    b = robustness.sweep_spec(BASE, "base_rate_rms", 0.4).sample(0)
    assert a["base_motion"]["rate"]["kind"] == "band_limited"
    np.testing.assert_allclose(a["base_motion"]["rate"]["rms"], [0.1] * 3)
    np.testing.assert_allclose(b["base_motion"]["rate"]["rms"], [0.4] * 3)
    assert {p.split(".")[0] for p in _diff(a, b)} == {"base_motion"}
    assert BASE.sample(0)["base_motion"]["rate"]["kind"] == "zero"


def test_disturbance_sweep_sets_the_paper_scale():
    for v in (0.0, 1.5):
        p = robustness.sweep_spec(BASE, "disturbance_scale", v).sample(0)
        assert p["disturbance"]["paper_scale"] == v
        assert _diff(p, BASE.sample(0)) in ([], ["disturbance.paper_scale"])


def test_sweeps_reject_bad_values():
    with pytest.raises(ValueError, match="unknown sweep"):
        robustness.sweep_spec(BASE, "mass", 1.0)
    with pytest.raises(ValueError, match="friction_scale"):
        robustness.sweep_spec(BASE, "friction_scale", -1.0)
    with pytest.raises(ValueError):
        robustness.parse_sweep("cog_offset_mm=a,b")
    assert robustness.parse_sweep("cog_offset_mm=0,2.5") == ("cog_offset_mm", (0.0, 2.5))
    assert robustness.parse_sweep("friction_scale") == ("friction_scale", robustness.SWEEPS["friction_scale"].values)


def test_robustness_is_deterministic_and_uses_the_held_out_plants():
    kw = dict(
        plants=2,
        heldout_seed=900_000,
        sweeps=[("cog_offset_mm", (0.0, 5.0)), ("disturbance_scale", (0.0, 2.0))],
        cases=["set1"],
        progress=False,
    )
    a = robustness.run_robustness(["pid", "inverse"], "wide", **kw)
    b = robustness.run_robustness(["pid", "inverse"], "wide", **kw)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    wide = gg.RandomizationSpec.preset("wide")
    assert a["heldout"]["plants"] == [wide.sample(900_000), wide.sample(900_001)]
    assert a["heldout"]["plants"][0] != a["heldout"]["plants"][1]
    for name, sw in a["sweeps"].items():
        assert sw["plants"][0] != sw["plants"][1], name
        assert len(sw["rows"]) == 2 * 2 * 2  # values x controllers x axes
        for c in ("pid", "inverse"):
            curve = sw["curves"][c]["mean_abs_error_deg"]["azimuth"]
            assert set(curve) == {"0.0", "5.0"} or set(curve) == {"0.0", "2.0"}
            assert all(np.isfinite(v) and v > 0 for v in curve.values())
    # the disturbance sweep changes the tracking error (Eqns 18-19 at scale 2 vs none)
    curve = a["sweeps"]["disturbance_scale"]["curves"]["pid"]["mean_abs_error_deg"]["elevation"]
    assert curve["2.0"] > 1.5 * curve["0.0"]


def _pid_sweep_args(plants, sweep, cases, out, *extra):
    """`gimbal-gym bench` arguments: the robustness suite of the PID on `plants` held-out plants,
    one `sweep`, the `cases`, into `out`, without a progress bar, then `extra`."""
    return [
        "--suite",
        "robustness",
        "--controllers",
        "pid",
        "--plants",
        str(plants),
        "--sweep",
        sweep,
        "--cases",
        cases,
        "--out",
        str(out),
        "--no-progress",
        *extra,
    ]


def test_cli_writes_json_and_plots(tmp_path):
    from gimbal_gym import bench

    assert bench.main(_pid_sweep_args(1, "friction_scale=0.5,2", "set1", tmp_path)) == 0
    res = json.loads((tmp_path / "robustness.json").read_text())
    assert set(res["sweeps"]) == {"friction_scale"} and res["heldout"]["seeds"] == [900_000]
    assert (tmp_path / "robustness_friction_scale.png").stat().st_size > 1000
    assert (tmp_path / "robustness_heldout.png").stat().st_size > 1000
    assert (
        bench.main(
            [
                "--suite",
                "robustness",
                "--controllers",
                "pid",
                "--sweep",
                "nope",
                "--out",
                str(tmp_path),
                "--no-progress",
            ]
        )
        == 2
    )


def test_a_sweep_point_with_a_diverged_run_has_no_mean():
    res = robustness.run_robustness(
        ["pid"], plants=0, sweeps=[("base_rate_rms", (0.0, 34.0))], cases=["set1", "set3", "set5"], progress=False
    )
    sw = res["sweeps"]["base_rate_rms"]
    div = sw["curves"]["pid"]["diverged_runs"]
    assert div["0.0"] == 0 and div["34.0"] >= 1
    assert sw["curves"]["pid"]["mean_abs_error_deg"]["azimuth"]["34.0"] is None
    assert sw["curves"]["pid"]["mean_abs_error_deg"]["azimuth"]["0.0"] > 0
    assert "diverged (" in robustness.markdown(res)
    json.dumps(res, allow_nan=False)  # no NaN in the JSON


def test_cli_rejects_options_of_the_other_suite_and_repeated_sweeps(tmp_path, capsys):
    from gimbal_gym import bench

    base = ["--suite", "robustness", "--controllers", "pid", "--out", str(tmp_path), "--no-progress"]
    with pytest.raises(SystemExit) as e:  # the robustness suite's parser has no --seeds
        bench.main([*base, "--seeds", "3"])
    assert e.value.code == 2 and "unrecognized arguments: --seeds" in capsys.readouterr().err
    assert bench.main([*base, "--sweep", "cog_offset_mm=0,1", "--sweep", "cog_offset_mm=2"]) == 2
    assert "given twice" in capsys.readouterr().err
    assert bench.main([*base, "--sweep", "cog_offset_mm=1,1.0"]) == 2
    assert "repeated" in capsys.readouterr().err
    assert bench.main([*base, "--sweep", "disturbance_scale=-1"]) == 2
    assert "disturbance_scale" in capsys.readouterr().err
    (tmp_path / "afile").write_text("x")
    assert bench.main(["--controllers", "pid", "--out", str(tmp_path / "afile"), "--no-progress"]) == 2
    assert "--out" in capsys.readouterr().err


def test_cli_regime_and_controller_config_are_used_and_recorded(tmp_path, capsys):
    from gimbal_gym import bench

    cfg = tmp_path / "pid.json"
    cfg.write_text(json.dumps({"elevation": {"kp": 40.0}}))
    out = tmp_path / "out"
    extra = ["--regime", "paper", "--controller-config", f"pid={cfg}", "--no-plots"]
    args = _pid_sweep_args(0, "disturbance_scale=1", "set5,set1", out, *extra)
    assert bench.main(args) == 0
    assert "regime 'paper'" in capsys.readouterr().out
    res = json.loads((out / "robustness.json").read_text())
    assert res["regime"] == "paper" and res["cases"] == ["set1", "set5"]  # the paper's order
    used = res["controller_configs"]["pid"]
    assert used["elevation"]["kp"] == 40.0
    assert used["azimuth"] == gg.controllers.preset("pid", "paper")["azimuth"]
    # the sweep point at scale 1 is the paper plant: the same numbers as the paper suite with that PID
    suite, _ = bench.run_suite(
        "paper",
        ["pid"],
        cases=["set1"],
        regime="paper",
        controller_configs={"pid": {"elevation": {"kp": 40.0}}},
        progress=False,
    )
    rows = res["sweeps"]["disturbance_scale"]["rows"]
    for axis in ("azimuth", "elevation"):
        a = [r for r in rows if r["reference"] == "set1" and r["axis"] == axis][0]
        b = [r for r in suite["cases"] if r["axis"] == axis][0]
        assert a["mean_abs_error_deg"] == pytest.approx(b["mean_abs_error_deg"])
    default = [
        r
        for r in bench.run_suite("paper", ["pid"], cases=["set1"], regime="paper", progress=False)[0]["cases"]
        if r["axis"] == "elevation"
    ][0]
    assert default["mean_abs_error_deg"] != pytest.approx(b["mean_abs_error_deg"], rel=1e-3)
    # a bad configuration: one line, exit 2, nothing written
    (tmp_path / "bad.json").write_text('{"elevation": {"gain": 1}}')
    bad = tmp_path / "bad_out"
    args = [
        "--suite",
        "robustness",
        "--controllers",
        "pid",
        "--controller-config",
        f"pid={tmp_path / 'bad.json'}",
        "--out",
        str(bad),
        "--no-progress",
    ]
    assert bench.main(args) == 2
    err = capsys.readouterr().err
    assert "gain" in err and err.count("\n") == 1
    assert not bad.exists()
    with pytest.raises(ValueError, match="unknown case"):
        robustness.run_robustness(["pid"], plants=0, sweeps=[], cases=["set9"], progress=False)


def test_the_held_out_plot_draws_no_mean_over_survivors_and_marks_the_diverged(tmp_path, monkeypatch):
    """As the summary: a case in which a plant diverged has no bar (it drew the mean of the plants
    that survived), and the plot says how many diverged."""
    import matplotlib.axes

    spec = gg.RandomizationSpec.preset("wide").to_dict()
    spec["base_motion"] = {**spec["base_motion"], "rate_rms": {"dist": "uniform", "low": 0.0, "high": 2000.0}}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    res = robustness.run_robustness(
        ["pid"], str(tmp_path / "spec.json"), plants=3, sweeps=[], cases=["set1"], progress=False
    )
    lost = res["heldout"]["summary"]["pid"]["diverged_runs"]["set1"]
    assert lost >= 1 and res["heldout"]["summary"]["pid"]["mean_abs_error_deg"]["azimuth"]["set1"] is None
    bars, notes = [], []
    real_bar, real_annotate = matplotlib.axes.Axes.bar, matplotlib.axes.Axes.annotate
    monkeypatch.setattr(
        matplotlib.axes.Axes, "bar", lambda ax, x, h, *a, **k: bars.append(list(h)) or real_bar(ax, x, h, *a, **k)
    )
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "annotate",
        lambda ax, text, *a, **k: notes.append(text) or real_annotate(ax, text, *a, **k),
    )
    files = robustness.write_plots(res, str(tmp_path))
    assert [os.path.basename(f) for f in files] == ["robustness_heldout.png"]
    assert all(np.isnan(h).all() for h in bars) and len(bars) == 2  # (each axis)
    assert notes == [f"pid: {lost} diverged"] * 2
