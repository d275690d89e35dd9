"""The benchmark suite: deterministic, the documented results.json keys, finite numbers for
every controller on every case, regimes and controller configurations, the pulse's peak and the
chirp's bandwidth as defined, tables in the paper's order, plots, atomic output and clear
errors."""

import json
import math
import os

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_gym import atomic, bench

CASE_KEYS = {
    "reference",
    "axis",
    "controller",
    "seed",
    "mean_abs_error_deg",
    "peak_error_deg",
    "rms_error_deg",
    "bandwidth_hz",
    "reached_amplitude_deg",
}
PAPER_ORDER = ["set1", "set2", "set3", "set4", "set5", "pulse", "chirp", "fig17b"]
SINES = {"set1", "set2", "set3", "set4", "set5", "fig17b"}


@pytest.fixture(scope="module")
def paper_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    assert (
        bench.main(["--suite", "paper", "--controllers", "pid,adrc,inverse", "--out", str(out), "--no-progress"]) == 0
    )
    with open(out / "results.json", encoding="utf-8") as f:
        return out, json.load(f)


def _row(res, ref, axis, controller, seed=0):
    sel = [
        c
        for c in res["cases"]
        if c["reference"] == ref and c["axis"] == axis and c["controller"] == controller and c["seed"] == seed
    ]
    assert len(sel) == 1
    return sel[0]


def test_results_json_keys_and_finite_numbers(paper_results):
    out, res = paper_results
    assert {"suite", "regime", "plant", "controllers", "controller_configs", "cases", "improvement_vs_pid"} <= set(res)
    assert res["suite"] == "paper" and res["regime"] == "tuned"
    assert {c["reference"] for c in res["cases"]} == set(PAPER_ORDER)
    for c in res["cases"]:
        assert CASE_KEYS <= set(c)
        assert c["axis"] in ("azimuth", "elevation")
        for k in ("mean_abs_error_deg", "peak_error_deg", "rms_error_deg"):
            assert math.isfinite(c[k]) and c[k] >= 0
        if c["reference"] == "chirp":
            assert c["bandwidth_hz"] is None or 0 < c["bandwidth_hz"] <= 20
        else:
            assert c["bandwidth_hz"] is None
        if c["reference"] in SINES:
            assert 0 < c["reached_amplitude_deg"] < 10
        else:
            assert c["reached_amplitude_deg"] is None
    # the tuned PID's azimuth bandwidth is reached within the chirp (its elevation's is not, see below)
    assert 10 < _row(res, "chirp", "azimuth", "pid")["bandwidth_hz"] <= 20
    for name in ("pid", "adrc", "inverse"):
        for k in range(1, 6):
            for axis in ("azimuth", "elevation"):
                assert math.isfinite(_row(res, f"set{k}", axis, name)["mean_abs_error_deg"])
    pid1 = _row(res, "set1", "azimuth", "pid")
    assert 0 < pid1["mean_abs_error_deg"] < 0.5  # the tuned PID tracks 5° @ 1 Hz closely
    imp = res["improvement_vs_pid"]
    assert {(r["controller"]) for r in imp} == {"adrc", "inverse"}
    for r in imp:
        assert {"reference", "axis", "controller", "mean_abs_error_pct", "peak_error_pct"} <= set(r)
        assert math.isfinite(r["mean_abs_error_pct"])
    names = ("response_set1.png", "response_set5.png", "response_pulse.png", "response_fig17b.png")
    for f in (*names, "errors_vs_frequency.png", "chirp.png"):
        assert os.path.getsize(out / f) > 10_000
    assert not [f for f in os.listdir(out) if f.endswith(".tmp")]  # no temporary files left


def test_fig17b_is_1_deg_at_5_hz_with_reached_amplitudes(paper_results):
    _, res = paper_results
    case = [c for c in bench.paper_cases() if c.name == "fig17b"][0]
    assert case.reference == gg.reference.paper_fig17b() and case.duration == 3.0
    assert case.reference["azimuth"] == gg.reference.sine(math.radians(1.0), 5.0)
    assert case.reference["elevation"] == gg.reference.cosine(math.radians(1.0), 5.0)
    # in the paper's order: after the chirp (Fig. 17b follows 17a)
    assert [c.name for c in bench.paper_cases()] == PAPER_ORDER
    for axis in ("azimuth", "elevation"):
        r = _row(res, "fig17b", axis, "pid")
        assert 0.9 < r["reached_amplitude_deg"] < 1.1  # the tuned PID reaches about the 1 deg
        assert _row(res, "set1", axis, "pid")["reached_amplitude_deg"] == pytest.approx(5.0, abs=0.1)


def test_reached_amplitude_is_max_abs_response_after_the_first_period():
    """The same measure as the protocol's Fig. 16 target (max |y| for t >= 1 s at 1 Hz): the
    paper PID's Set 1 azimuth amplitude is exactly its fig16_pid target as the calibration
    measures it."""
    res, traces = bench.run_suite("paper", ["pid"], cases=["set1"], regime="paper", progress=False, keep_traces=True)
    got = _row(res, "set1", "azimuth", "pid")["reached_amplitude_deg"]
    targets = gg.controllers.calibration(gg.controllers.PID(regime="paper"))["targets"]
    fig16 = next(t for t in targets if t["id"] == "fig16_pid")
    assert got == pytest.approx(fig16["ours"], rel=1e-12)
    # the protocol's PID overshoots at 1 Hz (Fig. 16's 4.75 deg is missed; docs/PROTOCOL.md)
    assert 5.0 < got < 5.3
    tr = traces[("set1", "pid", 0)]
    late = tr["t"] >= 1.0
    assert got == pytest.approx(np.degrees(np.max(np.abs(tr["state"][late, 0]))))
    assert got < np.degrees(np.max(np.abs(tr["state"][:, 0]))) + 1e-12


def test_suite_is_deterministic(paper_results, tmp_path):
    out, res = paper_results
    assert bench.main(["--controllers", "pid,adrc,inverse", "--out", str(tmp_path), "--no-progress", "--no-plots"]) == 0
    with open(tmp_path / "results.json", encoding="utf-8") as f:
        again = json.load(f)
    assert again.pop("files") == [] and res["files"]  # (the plots it wrote: none with --no-plots)
    assert again == {k: v for k, v in res.items() if k != "files"}


def test_improvement_is_percent_decrease(paper_results):
    _, res = paper_results
    r = [
        x
        for x in res["improvement_vs_pid"]
        if x["reference"] == "set1" and x["axis"] == "azimuth" and x["controller"] == "adrc"
    ][0]
    pid = _row(res, "set1", "azimuth", "pid")
    adrc = _row(res, "set1", "azimuth", "adrc")
    assert r["mean_abs_error_pct"] == pytest.approx(
        100 * (pid["mean_abs_error_deg"] - adrc["mean_abs_error_deg"]) / pid["mean_abs_error_deg"]
    )


def test_regime_is_recorded_and_the_paper_regime_changes_the_pid(paper_results, tmp_path):
    _, tuned = paper_results
    assert (
        bench.main(
            [
                "--regime",
                "paper",
                "--controllers",
                "pid,adrc",
                "--cases",
                "set1,pulse",
                "--out",
                str(tmp_path),
                "--no-progress",
                "--no-plots",
            ]
        )
        == 0
    )
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["regime"] == "paper"
    assert res["controller_configs"]["pid"] == gg.controllers.PID(regime="paper").config
    assert res["controller_configs"]["adrc"]["feedforward"] is False  # the paper's setpoint-law ADRC
    p, t = _row(res, "set1", "azimuth", "pid"), _row(tuned, "set1", "azimuth", "pid")
    assert p["mean_abs_error_deg"] > 10 * t["mean_abs_error_deg"]  # the paper's loose PID
    # the protocol's PID overshoots at 1 Hz (5.1 deg; Fig. 16's 4.75 is missed, docs/PROTOCOL.md)
    assert p["reached_amplitude_deg"] > 5.05 and abs(t["reached_amplitude_deg"] - 5.0) < 0.05
    # the robustness suite records it too
    from gimbal_gym.bench import robustness

    rob = robustness.run_robustness(
        ["pid"], plants=0, sweeps=[("disturbance_scale", (1.0,))], cases=["set1"], progress=False, regime="paper"
    )
    assert rob["regime"] == "paper" and rob["controller_configs"]["pid"] == res["controller_configs"]["pid"]
    row = [r for r in rob["sweeps"]["disturbance_scale"]["rows"] if r["axis"] == "azimuth"][0]
    assert row["mean_abs_error_deg"] == pytest.approx(p["mean_abs_error_deg"])  # the same plant (scale 1 = paper)


def test_controller_config_is_merged_over_the_preset(paper_results, tmp_path):
    _, tuned = paper_results
    preset = gg.controllers.preset("pid", "tuned")
    kp = preset["azimuth"]["kp"] / 4
    cfg = tmp_path / "pid.json"
    cfg.write_text(json.dumps({"azimuth": {"kp": kp}}))
    out = tmp_path / "out"
    args = [
        "--controllers",
        "pid,adrc",
        "--controller-config",
        f"pid={cfg}",
        "--cases",
        "set1",
        "--out",
        str(out),
        "--no-progress",
        "--no-plots",
    ]
    assert bench.main(args) == 0
    res = json.loads((out / "results.json").read_text())
    used = res["controller_configs"]["pid"]
    assert used["azimuth"]["kp"] == kp
    assert used["azimuth"]["kv"] == preset["azimuth"]["kv"] and used["elevation"] == preset["elevation"]  # merged
    assert res["controller_configs"]["adrc"] == gg.controllers.ADRC().config  # untouched
    a, b = _row(res, "set1", "azimuth", "pid"), _row(tuned, "set1", "azimuth", "pid")
    assert a["mean_abs_error_deg"] != pytest.approx(b["mean_abs_error_deg"], rel=1e-3)
    assert _row(res, "set1", "elevation", "pid")["mean_abs_error_deg"] == pytest.approx(
        _row(tuned, "set1", "elevation", "pid")["mean_abs_error_deg"], rel=0.05
    )
    assert _row(res, "set1", "azimuth", "adrc") == _row(tuned, "set1", "azimuth", "adrc")


def test_controller_config_for_pid_mlp_is_its_pid(tmp_path):
    mlp = gg.nn.MLP([6, 4, 2], seed=0)
    weights = tmp_path / "w.json"
    weights.write_text(mlp.to_json())
    runners = bench.make_runners([f"pid+mlp:{weights}"], "paper", {"pid+mlp": {"azimuth": {"kp": 3.0}}})
    cfg = bench.effective_configs(runners)["pid+mlp"]
    assert "mlp" not in cfg  # the weights are the file's, not copied into results.json
    assert cfg["pid"]["azimuth"]["kp"] == 3.0
    assert cfg["pid"]["elevation"] == gg.controllers.preset("pid", "paper")["elevation"]


def test_two_compensators_run_together_are_told_apart_and_recorded(tmp_path):
    # (a CLI probe: both were "pid+mlp", refused as "given twice", and results.json did not say
    # which file a pid+mlp run had used)
    import hashlib

    files = {}
    for name, seed in (("wide", 0), ("one", 1)):
        files[name] = tmp_path / f"{name}.json"
        files[name].write_text(gg.nn.MLP([6, 4, 2], seed=seed).to_json())
    specs = ["pid", *(f"pid+mlp:{files[n]}" for n in ("wide", "one"))]
    res, _ = bench.run_suite("paper", specs, cases=["set1"], progress=False)
    assert res["controllers"] == ["pid", "pid+mlp:wide", "pid+mlp:one"]
    src = res["controller_sources"]
    for n in ("wide", "one"):
        assert src[f"pid+mlp:{n}"] == {
            "spec": f"pid+mlp:{files[n]}",
            "sha256": hashlib.sha256(files[n].read_bytes()).hexdigest(),
        }
    assert src["pid"] == {"spec": "pid"}
    a, b = (_row(res, "set1", "azimuth", f"pid+mlp:{n}")["mean_abs_error_deg"] for n in ("wide", "one"))
    assert a != b  # two networks, two runs
    alone, _ = bench.run_suite("paper", ["pid", specs[1]], cases=["set1"], progress=False)
    assert alone["controllers"] == ["pid", "pid+mlp"]  # one alone keeps its short name
    assert _row(alone, "set1", "azimuth", "pid+mlp")["mean_abs_error_deg"] == a
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "wide.json").write_text(files["one"].read_text())
    with pytest.raises(ValueError, match="given twice .*rename one"):
        bench.make_runners([specs[1], f"pid+mlp:{tmp_path / 'sub' / 'wide.json'}"])


def _no_output(out):
    return not out.exists()


def test_bad_controller_configs_fail_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "out"
    good = tmp_path / "good.json"
    good.write_text('{"azimuth": {"kp": 10}}')
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "key.json").write_text('{"azimuth": {"kpp": 10}}')
    base = ["--controllers", "pid,adrc", "--out", str(out), "--no-progress"]
    cases = [
        (f"lqr={good}", "'lqr' is not one of --controllers"),
        (f"inverse={good}", "'inverse' is not one of --controllers"),
        (f"pid={tmp_path / 'missing.json'}", "no file"),
        (f"pid={tmp_path / 'bad.json'}", "is not JSON"),
        (f"pid={tmp_path / 'list.json'}", "must hold a JSON object"),
        (f"pid={tmp_path / 'key.json'}", "kpp"),
        (f"adrc={tmp_path / 'key.json'}", "kpp"),
        ("pid", "expected NAME=FILE.json"),
    ]
    for item, msg in cases:
        assert bench.main([*base, "--controller-config", item]) == 2, item
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") == 1 and "Traceback" not in err, err
        assert _no_output(out)
    assert bench.main([*base, "--controller-config", f"pid={good}", "--controller-config", f"pid={good}"]) == 2
    assert "given twice" in capsys.readouterr().err
    with pytest.raises(ValueError, match="not one of the controllers"):
        bench.make_runners(["pid"], controller_configs={"adrc": {}})


def test_bad_arguments_write_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert bench.main(["--controllers", "lqr", "--out", str(out)]) == 2
    assert "unknown controller" in capsys.readouterr().err
    assert bench.main(["--randomization", "extreme", "--out", str(out)]) == 2
    capsys.readouterr()
    assert bench.main(["--cases", "set1,fig99", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "fig99" in err and err.count("\n") == 1
    with pytest.raises(SystemExit) as e:
        bench.main(["--suite", "nope", "--out", str(out)])
    assert e.value.code == 2
    with pytest.raises(SystemExit) as e:
        bench.main(["--regime", "loose", "--out", str(out)])
    assert e.value.code == 2
    assert "invalid choice: 'loose'" in capsys.readouterr().err
    assert _no_output(out)
    with pytest.raises(ValueError, match="unknown regime"):
        bench.run_suite("paper", ["pid"], regime="loose", progress=False)


def test_a_failed_run_leaves_the_earlier_results_intact(tmp_path, monkeypatch):
    assert (
        bench.main(["--controllers", "pid", "--cases", "set1", "--out", str(tmp_path), "--no-progress", "--no-plots"])
        == 0
    )
    before = (tmp_path / "results.json").read_bytes()
    assert bench.main(["--controllers", "pid", "--cases", "nope", "--out", str(tmp_path), "--no-progress"]) == 2
    assert (tmp_path / "results.json").read_bytes() == before

    def broken(f):
        f.write(b'{"partial": ')
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic.write_atomic(str(tmp_path / "results.json"), broken)
    assert (tmp_path / "results.json").read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["results.json"]
    # a failure while writing is a failure (exit 1), not a usage error, and leaves the file too
    monkeypatch.setattr(atomic, "write_json", lambda path, obj, **kw: atomic.write_atomic(path, broken))
    assert (
        bench.main(["--controllers", "pid", "--cases", "set2", "--out", str(tmp_path), "--no-progress", "--no-plots"])
        == 1
    )
    assert (tmp_path / "results.json").read_bytes() == before


def test_pulse_peak_leaves_out_the_jumps_and_catches_the_overshoot(paper_results):
    _, res = paper_results
    traces = bench.run_suite("paper", ["pid", "inverse"], cases=["pulse"], progress=False, keep_traces=True)[1]
    for name in ("pid", "inverse"):
        for i, axis in enumerate(("azimuth", "elevation")):
            r = _row(res, "pulse", axis, name)
            assert r["peak_error_deg"] < 1.5 < 5.9  # not the 6 deg of the jump
            tr = traces[("pulse", name, 0)]
            err = np.degrees(tr["reference"][:, i, 0] - tr["state"][:, 2 * i])
            assert np.max(np.abs(err)) > 5.9  # the plain peak is the jump
            # the overshoot beyond the +-3 deg levels, measured on the response itself
            overshoot = np.max(np.abs(np.degrees(tr["state"][:, 2 * i]))) - 3.0
            if name == "inverse":  # the inverse model overshoots the pulse by about 0.7-0.9 deg
                assert overshoot > 0.5
                assert r["peak_error_deg"] == pytest.approx(overshoot, rel=0.02)
            assert r["peak_error_deg"] >= overshoot - 1e-9
    assert _row(res, "pulse", "azimuth", "pid")["peak_error_deg"] < 0.2


def test_chirp_bandwidth_not_reached_is_null_and_printed_so(paper_results):
    _, res = paper_results
    el = _row(res, "chirp", "elevation", "pid")
    assert el["bandwidth_hz"] is None and not el.get("diverged")  # the tuned PID's elevation stays above 70.7%
    assert "bandwidth_reached" not in el
    text = bench.markdown_tables(res)
    line = [ln for ln in text.splitlines() if ln.startswith("| chirp |")]
    assert "bw not reached" in line[1] and "bw not reached" not in line[0]
    rows = [{"bandwidth_hz": None}, {"bandwidth_hz": 5.0}, {"bandwidth_hz": None, "diverged": True}]
    assert bench._fmt_bandwidth(rows[:1]) == "not reached"
    assert bench._fmt_bandwidth(rows[1:2]) == "5 Hz"
    assert bench._fmt_bandwidth(rows) == "5 Hz (1 not reached) (1 diverged)"
    assert bench._fmt_bandwidth(rows[2:]) == "diverged"


def test_tables_in_the_paper_order(paper_results):
    _, res = paper_results
    # controllers in the given order; references in the paper's
    shuffled = dict(res, controllers=["inverse", "pid", "adrc"])
    text = bench.markdown_tables(shuffled)
    az = text.split("**Elevation")[0].splitlines()
    assert [ln.split(" | ")[0][2:] for ln in az if ln.startswith("| ") and " | " in ln][1:] == PAPER_ORDER
    assert "| reference | inverse | pid | adrc |" in az
    # the percent decrease: references in the paper's order, the paper's controllers first
    imp = bench.improvements(res["cases"], ["pid", "inverse", "py:mine", "adrc"])
    assert [r["reference"] for r in imp][::4] == PAPER_ORDER
    assert [(r["axis"], r["controller"]) for r in imp[:4]] == [
        ("azimuth", "adrc"),
        ("azimuth", "inverse"),
        ("elevation", "adrc"),
        ("elevation", "inverse"),
    ]
    mine = [dict(c, controller="aaa") for c in res["cases"] if c["controller"] == "adrc"]
    imp = bench.improvements(res["cases"] + mine, ["aaa", "inverse", "pid", "adrc"])
    assert [r["controller"] for r in imp[:3]] == ["adrc", "inverse", "aaa"]
    assert bench.in_paper_controller_order(["x", "inverse", "pid+mlp", "pid", "adrc"]) == [
        "pid+mlp",
        "adrc",
        "inverse",
        "x",
        "pid",
    ]


def _bench_pid_on(plant_file, out, *extra):
    """`bench.main` for the PID on `set1` with the plant file `plant_file`, into `out`, without
    progress bar or plots, with the options `extra`."""
    args = ["--controllers", "pid", "--plant", str(plant_file), "--cases", "set1", "--out", str(out)]
    return bench.main([*args, "--no-progress", "--no-plots", *extra])


def test_seeds_are_labelled_and_plant_file_named_in_the_header(tmp_path, capsys):
    p = tmp_path / "heavy_params.json"
    p.write_text(gg.Params.default().replace(m_m=1.2).to_json())
    results, _ = bench.run_suite("paper", ["pid"], "wide", str(p), seeds=2, progress=False, cases=["set1"])
    assert {c["seed"] for c in results["cases"]} == {0, 1}
    assert results["plant"]["params"]["m_m"] == 1.2
    assert results["plant"]["plant_file"] == "heavy_params.json" and results["plant"]["plant_file_kind"] == "params"
    a = [c["mean_abs_error_deg"] for c in results["cases"] if c["reference"] == "set1" and c["axis"] == "azimuth"]
    assert len(a) == 2 and a[0] != a[1]  # two different sampled plants
    text = bench.markdown_tables(results)
    assert "±" in text
    assert text.count("cells: mean ± std (population) over 2 seeds") == 1
    assert text.index("cells:") < text.index("| reference |")
    assert _bench_pid_on(p, tmp_path / "o") == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert "plant file 'heavy_params.json' (params file)" in head and "regime 'tuned'" in head


def test_a_full_plant_file_is_the_plant_exactly(tmp_path, capsys):
    spec = gg.RandomizationSpec.preset("wide")
    plant = gg.randomize.sample(spec, 7)
    p = tmp_path / "plant.json"
    p.write_text(json.dumps(plant))
    res, _ = bench.run_suite("paper", ["pid"], plant_file=str(p), progress=False, cases=["set1"])
    assert res["plant"]["randomization"] == "none" and res["plant"]["plant_file_kind"] == "plant"
    assert res["plant"]["sample"] == gg.Plant(plant=plant).config  # the file's plant, not re-randomized
    direct = gg.controllers.run(
        gg.controllers.PID(), gg.reference.paper_set(1), 3.0, plant=gg.Plant(plant=plant).config
    )
    err = np.degrees(direct["reference"][:, 0, 0] - direct["state"][:, 0])
    assert _row(res, "set1", "azimuth", "pid")["mean_abs_error_deg"] == pytest.approx(np.mean(np.abs(err)))
    # a randomization given with it acts on top, and the run says what it replaces
    out = tmp_path / "o"
    assert _bench_pid_on(p, out, "--randomization", "paper") == 0
    cap = capsys.readouterr()
    assert "replaces the plant file's disturbance.paper_scale" in cap.err
    assert "randomization 'paper', plant file 'plant.json' (plant file)" in cap.out.splitlines()[0]
    (tmp_path / "broken.json").write_text('{"disturbance": {"bogus": 1}}')
    assert (
        bench.main(
            [
                "--controllers",
                "pid",
                "--plant",
                str(tmp_path / "broken.json"),
                "--out",
                str(tmp_path / "x"),
                "--no-progress",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "broken.json" in err and "bogus" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_cli_entry_point(tmp_path):
    from gimbal_gym import cli

    assert (
        cli.main(
            ["bench", "--controllers", "pid", "--cases", "set1", "--out", str(tmp_path), "--no-plots", "--no-progress"]
        )
        == 0
    )
    assert cli.main([]) == 2


def test_results_record_the_spec_whose_samples_are_each_seeds_plant():
    res, _ = bench.run_suite("paper", ["pid"], "wide", seeds=[3, 8], cases=["pulse"], progress=False)
    p = res["plant"]
    spec = gg.RandomizationSpec.from_json(json.dumps(p["spec"]))
    assert p["sample_seed"] == 3 and p["sample"] == spec.sample(3)
    assert spec.sample(8) == gg.RandomizationSpec.preset("wide").sample(8) != p["sample"]
    json.dumps(res, allow_nan=False)
