"""The paper suite's aggregates (gimbal_gym.bench.aggregate) against rliable called directly: the
scores normalised by hand, the estimators against rliable.metrics, and every interval against
rliable's own bootstrap of rliable's own estimators under the same seed; the block in results.json
and the report of ``gimbal-gym bench``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rliable")
from gimbal_gym import bench  # noqa: E402
from gimbal_gym.bench import aggregate as agg  # noqa: E402
from gimbal_gym.bench import cli as bench_cli  # noqa: E402
from rliable import library as rly  # noqa: E402
from rliable import metrics as rm  # noqa: E402

REFS = ("set1", "set5", "pulse")
AXES = ("azimuth", "elevation")


def synthetic(errors: dict[str, np.ndarray], diverged=()) -> dict:
    """A results dict with ``errors[name][seed, task]`` as mean_abs_error_deg (tasks: REFS x AXES
    in order) and ``diverged`` runs ``(name, seed, task)`` marked as the suite marks them."""
    rows = []
    for name, e in errors.items():
        for s in range(e.shape[0]):
            for k, (ref, axis) in enumerate((r, a) for r in REFS for a in AXES):
                d = (name, s, k) in diverged
                rows.append(
                    {
                        "reference": ref,
                        "controller": name,
                        "seed": 10 + s,
                        "axis": axis,
                        "mean_abs_error_deg": None if d else float(e[s, k]),
                        "peak_error_deg": None if d else float(2 * e[s, k]),
                        **({"diverged": True} if d else {}),
                    }
                )
    return {"controllers": list(errors), "cases": rows}


def _errors(seeds=4, seed=1):
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.05, 0.5, (seeds, 6))
    return {
        "pid": base,
        "adrc": base * rng.lognormal(0.2, 0.5, (seeds, 6)),
        "inverse": base * rng.lognormal(-0.3, 0.4, (seeds, 6)),
    }


def test_the_scores_are_the_errors_relative_to_the_pid_on_the_same_task_and_plant():
    e = _errors()
    tasks, seeds, scores, left_out = agg.score_matrices(synthetic(e)["cases"], list(e), "pid")
    assert tasks == [f"{r}/{a}" for r in REFS for a in AXES] and seeds == [10, 11, 12, 13] and not left_out
    for name in e:
        np.testing.assert_array_equal(scores[name], e[name] / e["pid"])
    assert agg.baseline_of(["adrc", "pid"]) == "pid" and agg.baseline_of(["adrc", "inverse"]) == "adrc"


def test_estimators_are_rliables():
    rng = np.random.default_rng(3)
    for shape in [(2, 3), (5, 16), (7, 1), (3, 5)]:
        s = rng.lognormal(0, 1, shape)
        s[0, 0] = s[1, 0] if shape[0] > 1 else s[0, 0]  # a tie
        head = agg.estimates(s, np.array([0.5, 1.0, 2.0]))
        np.testing.assert_allclose(
            head[:3], [rm.aggregate_iqm(s), rm.aggregate_mean(s), rm.aggregate_median(s)], rtol=1e-13
        )
        np.testing.assert_array_equal(head[3:], [np.mean(s < t) for t in (0.5, 1.0, 2.0)])


finite_or_inf = st.one_of(st.sampled_from([0.5, 1.0, 2.0, np.inf]), st.floats(0.01, 10.0))


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 5),
    st.integers(1, 5),
    st.integers(1, 4),
    st.data(),
)
def test_probability_of_improvement_is_rliables(nx, ny, tasks, data):
    x = np.array(data.draw(st.lists(finite_or_inf, min_size=nx * tasks, max_size=nx * tasks))).reshape(nx, tasks)
    y = np.array(data.draw(st.lists(finite_or_inf, min_size=ny * tasks, max_size=ny * tasks))).reshape(ny, tasks)
    if data.draw(st.booleans()) and nx == ny:
        y[:, 0] = x[:, 0]  # an equal column
    assert agg.probability_of_improvement(x, y) == pytest.approx(rm.probability_of_improvement(x, y), abs=1e-12)
    assert agg.probability_of_improvement(-x, -y) == pytest.approx(rm.probability_of_improvement(-x, -y), abs=1e-12)


def _seeded(fn, seed=agg.BOOTSTRAP_SEED):
    np.random.seed(seed)
    return fn()


def test_the_block_is_rliable_called_directly():
    e = _errors(seeds=4)
    reps = 300
    block = agg.aggregate(synthetic(e), reps=reps)
    scores = {n: e[n] / e["pid"] for n in e}
    assert block["baseline"] == "pid" and block["lower_is_better"] and block["seeds"] == [10, 11, 12, 13]
    assert "divided by pid's on the same reference, axis and plant" in block["metric"]
    assert block["bootstrap"]["reps"] == reps and block["bootstrap"]["library"].startswith("rliable ")

    def three(x):
        return np.array([rm.aggregate_iqm(x), rm.aggregate_mean(x), rm.aggregate_median(x)])

    for name, s in scores.items():
        point, ci = _seeded(lambda s=s, name=name: rly.get_interval_estimates({name: s}, three, reps=reps))
        c = block["controllers"][name]
        np.testing.assert_allclose([c["iqm"], c["mean"], c["median"]], point[name], rtol=1e-12)
        np.testing.assert_allclose(
            np.array([c["ci95"], c["mean_ci95"], c["median_ci95"]]).T, ci[name], rtol=1e-12, atol=1e-15
        )
        assert c["runs"] == 24 and c["diverged"] == 0
    assert block["controllers"]["pid"]["ci95"] == [1.0, 1.0]
    tau = np.array(block["performance_profile"]["tau"])
    assert tau[0] < scores["inverse"].min() and tau[-1] > scores["adrc"].max() and tau[0] < 1 < tau[-1]
    for name, s in scores.items():
        prof, pci = _seeded(lambda s=s, name=name: rly.create_performance_profile({name: -s}, -tau, reps=reps))
        np.testing.assert_array_equal(block["performance_profile"]["fraction_below"][name], prof[name])
        np.testing.assert_allclose(block["performance_profile"]["ci95"][name], pci[name], atol=1e-15)
    pairs = [(r["x"], r["y"]) for r in block["probability_of_improvement"]]
    assert pairs == [("adrc", "pid"), ("inverse", "pid"), ("inverse", "adrc")]
    for r in block["probability_of_improvement"]:
        sx, sy = -scores[r["x"]], -scores[r["y"]]
        point, ci = _seeded(
            lambda sx=sx, sy=sy: rly.get_interval_estimates({"p": [sx, sy]}, rm.probability_of_improvement, reps=reps)
        )
        assert r["p"] == pytest.approx(float(point["p"]), abs=1e-12)
        np.testing.assert_allclose(r["ci95"], np.ravel(ci["p"]), atol=1e-12)


def test_analytic_cases_and_divergence():
    e = _errors(seeds=3)
    e["twice"] = 2 * e["pid"]
    block = agg.aggregate(synthetic(e), reps=200)
    c = block["controllers"]["twice"]
    assert c["iqm"] == c["mean"] == c["median"] == 2.0 and c["ci95"] == [2.0, 2.0]
    poi = {(r["x"], r["y"]): r for r in block["probability_of_improvement"]}
    assert poi[("twice", "pid")]["p"] == 0.0 and poi[("twice", "pid")]["ci95"] == [0.0, 0.0]
    assert block["performance_profile"]["fraction_below"]["pid"] == [
        float(t > 1) for t in block["performance_profile"]["tau"]
    ]
    # a diverged run: an infinite score; the mean is then unbounded (null), the IQM still finite
    d = agg.aggregate(synthetic(_errors(seeds=3), diverged={("adrc", 1, 2)}), reps=200)
    a = d["controllers"]["adrc"]
    assert a["diverged"] == 1 and a["mean"] is None and a["iqm"] is not None and a["mean_ci95"][1] is None
    json.dumps(d, allow_nan=False)  # JSON as written
    # the baseline diverged on a plant: that task has no normalisation and is left out for everyone
    d = agg.aggregate(synthetic(_errors(seeds=3), diverged={("pid", 2, 1)}), reps=200)
    assert "set1/elevation" not in d["tasks"] and len(d["tasks"]) == 5
    assert d["left_out"] == ["set1/elevation: pid diverged or tracked exactly on a plant (no normalisation)"]
    assert all(c["runs"] == 15 for c in d["controllers"].values())
    # one seed: no intervals to draw, no block
    assert agg.aggregate(synthetic(_errors(seeds=1)), reps=10) is None


def test_the_zero_width_note_reads_the_other_controllers_not_the_baseline():
    # (a CLI probe: with the PID alone on two different plants the report said the seeds repeat
    # one plant; the baseline's scores are 1 by definition, its interval always zero wide)
    note = "every interval has zero width"
    alone = agg.aggregate(synthetic({"pid": _errors()["pid"]}), reps=50)
    assert note not in agg.markdown(alone)
    same = _errors()
    same = {name: np.repeat(e[:1], 4, axis=0) for name, e in same.items()}  # one plant, four seeds
    assert note in agg.markdown(agg.aggregate(synthetic(same), reps=50))
    assert note not in agg.markdown(agg.aggregate(synthetic(_errors()), reps=50))


def test_the_block_is_deterministic_and_leaves_numpys_generator_alone():
    res = synthetic(_errors())
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a = agg.aggregate(res, reps=100)
    assert np.array_equal(np.random.get_state()[1], before)
    assert json.dumps(agg.aggregate(res, reps=100)) == json.dumps(a)
    assert json.dumps(agg.aggregate(res, reps=100, seed=1)) != json.dumps(a)


def test_missing_runs_and_bad_input_are_named():
    res = synthetic(_errors())
    with pytest.raises(ValueError, match="missing"):
        agg.aggregate({**res, "cases": res["cases"][1:]})
    with pytest.raises(ValueError, match="twice"):
        agg.aggregate({**res, "cases": res["cases"] + res["cases"][:1]})
    with pytest.raises(ValueError, match="reps"):
        agg.aggregate(res, reps=0)
    with pytest.raises(ValueError, match="same tasks"):
        agg.probability_of_improvement(np.ones((2, 3)), np.ones((2, 2)))


def test_run_suite_adds_the_block_from_two_seeds_on():
    res, _ = bench.run_suite("paper", ["pid", "inverse"], "wide", seeds=2, progress=False, cases=["set1"])
    block = res["aggregate"]
    assert block["tasks"] == ["set1/azimuth", "set1/elevation"] and block["seeds"] == [0, 1]
    assert set(block["controllers"]) == {"pid", "inverse"}
    one, _ = bench.run_suite("paper", ["pid", "inverse"], "wide", seeds=1, progress=False, cases=["set1"])
    off, _ = bench.run_suite(
        "paper", ["pid", "inverse"], "wide", seeds=2, progress=False, cases=["set1"], aggregate=False
    )
    assert "aggregate" not in one and "aggregate" not in off


def test_bench_writes_the_block_the_table_and_the_profile(tmp_path, capsys):
    out = tmp_path / "o"
    args = ["paper", "--controllers", "pid,adrc", "--seeds", "2", "--cases", "set1", "--randomization", "wide"]
    assert bench_cli.main([*args, "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    doc = json.loads((out / "results.json").read_text())
    assert set(doc["aggregate"]["controllers"]) == {"pid", "adrc"}
    assert "**Aggregate over 2 seeds x 2 tasks" in text and "| adrc | pid |" in text
    assert "too narrow to support a claim" in text  # 2 seeds
    assert (out / "performance_profile.png").stat().st_size > 1000


def test_without_rliable_the_bench_says_so_and_writes_the_rest(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(agg, "unavailable_reason", lambda: "rliable is not usable (test)")
    out = tmp_path / "o"
    args = ["paper", "--controllers", "pid", "--seeds", "2", "--cases", "set1", "--no-plots", "--no-progress"]
    assert bench_cli.main([*args, "--out", str(out)]) == 0
    assert "no aggregate block: rliable is not usable (test)" in capsys.readouterr().err
    assert "aggregate" not in json.loads((out / "results.json").read_text())


def test_a_bench_whose_baseline_diverged_on_every_task_says_which_were_left_out(tmp_path, capsys, monkeypatch):
    """With seeds enough but every task left out (the PID diverged on a plant of each) there is
    no block: the bench says so and names the tasks, where it was silent."""
    e = _errors(seeds=2)
    diverged = {("pid", 0, k) for k in range(6)}
    assert agg.aggregate(synthetic(e, diverged)) is None
    assert agg.left_out_tasks(synthetic(e, diverged)) == [
        f"{r}/{a}: pid diverged or tracked exactly on a plant (no normalisation)" for r in REFS for a in AXES
    ]
    assert agg.left_out_tasks(synthetic(e)) == []

    def suite(*args, **kwargs):
        return {**synthetic(e, diverged), "plant": {}, "regime": "tuned"}, {}

    monkeypatch.setattr(bench_cli, "run_suite", suite)
    monkeypatch.setattr(bench_cli.report, "header", lambda results: "")
    monkeypatch.setattr(bench_cli.report, "markdown_tables", lambda results: "")
    monkeypatch.setattr(bench_cli.report, "paper_comparison", lambda results: "")
    args = ["paper", "--controllers", "pid,adrc", "--seeds", "2", "--no-plots", "--no-progress"]
    assert bench_cli.main([*args, "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "no aggregate block: every task was left out: set1/azimuth: pid diverged" in err
