"""Identification of Eqn 14 by least squares (Sec. III-B, Eqns 14-17, Table I, Figs. 10-12):
``gimbal_agents.identify_disturbance`` and the ``--plant`` loader ``gimbal_gym.plantfile``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_agents import identify_disturbance as idd
from gimbal_gym.plantfile import apply_plant_file, load_plant_file

EPS = np.finfo(np.float64).eps
IDEAL_SENSORS = {
    "encoder_resolution": [0.0, 0.0],
    "gyro_noise": 0.0,
    "gyro_bias": [0.0, 0.0, 0.0],
    "gyro_cutoff_hz": 0.0,
    "accel_window": 1,
}


def known_polynomial() -> np.ndarray:
    """Eqns 18-19 with every other term of Eqn 14 set to a small fixed value, so that all 37
    coefficients of both axes are non-zero (and the open-loop plant stays bounded)."""
    j = np.arange(37)[:, None]
    a = np.arange(2)[None, :]
    return np.where(idd.PAPER_COEFFICIENTS != 0, idd.PAPER_COEFFICIENTS, 0.005 * np.cos(1.7 * j + 2.3 * a))


def ideal_plant(k: np.ndarray) -> dict:
    """A plant whose true residual is exactly the polynomial ``k``: the controller's ideal model
    (inertia off-diagonals zero, CoGs on the axes, consistent formulation, static level base),
    ideal torque sources (no T2V/motor lag), ideal sensors, and the disturbance ``k`` only."""
    cfg = gg.randomize.sample("none", 0)
    cfg.update(gg.Params.default().ideal().to_dict())
    cfg["disturbance"]["polynomial"] = {"yaw": k[:, 0].tolist(), "pitch": k[:, 1].tolist()}
    cfg["sensors"] = dict(IDEAL_SENSORS)
    cfg["actuator"]["actuation"] = "ideal_torque"
    return cfg


def coefficients(d: dict) -> np.ndarray:
    return np.array([d["yaw"], d["pitch"]], dtype=np.float64).T


@pytest.fixture(scope="module")
def paper_run():
    """The identification on the default plant (the ``paper`` preset, seed 0), with its runs."""
    return idd.identify_with_traces(duration=5.0)


# --- the basis ---------------------------------------------------------------------------------


def test_regressors_are_the_rust_basis():
    # A plant with a random Eqn 14 polynomial evaluates it in Rust (polynomial.rs) at its reset
    # state; the Python regressors must give the same torques term for term. A permuted basis
    # fails here.
    rng = np.random.default_rng(7)
    k = rng.standard_normal((37, 2))
    cfg = gg.randomize.sample("none", 0)
    cfg["disturbance"]["polynomial"] = {"yaw": k[:, 0].tolist(), "pitch": k[:, 1].tolist()}
    p = gg.Plant(plant=cfg)
    x = np.column_stack(
        [rng.uniform(-0.7, 0.7, 20), rng.uniform(-3, 3, 20), rng.uniform(-0.3, 0.3, 20), rng.uniform(-3, 3, 20)]
    )
    rust = np.array([p.reset(state=xi)["disturbance"]["polynomial"] for xi in x])
    np.testing.assert_allclose(idd.regressors(x) @ k, rust, rtol=1e-13, atol=1e-13)
    # Eqns 18-19 in the basis
    np.testing.assert_allclose(
        idd.regressors(x) @ idd.PAPER_COEFFICIENTS, gg.disturbance.paper_torques(x), rtol=1e-13, atol=1e-15
    )
    assert len(idd.BASIS) == 37 and idd.BASIS[0] == "theta_dot" and idd.BASIS[36] == "1"
    assert idd.BASIS[33] == "psi_dot^2*theta^2" and idd.BASIS[35] == "theta^2*theta_dot^2"  # k34, k36


def test_solve_reports_rank_deficiency_with_the_minimum_norm_solution():
    rng = np.random.default_rng(3)
    a = rng.standard_normal((200, 37))
    a[:, 5] = 2.0 * a[:, 4]  # k6 collinear with k5
    k = rng.standard_normal((37, 2))
    k[5] = 0.0
    b = a @ k
    f = idd.solve(a, b)
    assert f.rank == 36 and f.cond > 1e12
    np.testing.assert_allclose(a @ f.coefficients, b, atol=1e-10)  # still fits exactly
    # minimum norm in the column-scaled coordinates: k5 and k6 share the weight equally there
    s = np.linalg.norm(a, axis=0)
    assert s[4] * f.coefficients[4, 0] == pytest.approx(s[5] * f.coefficients[5, 0], rel=1e-8)
    assert {"k5 (psi^2)", "k6 (psi_dot^2)"} & set(f.unexcited)
    z = rng.standard_normal((200, 37))
    z[:, 1] = 0.0  # k2 never excited
    fz = idd.solve(z, z @ k)
    assert fz.rank == 36 and math.isinf(fz.cond) and fz.unexcited == ["k2 (theta)"] and fz.coefficients[1, 0] == 0.0


# --- Fig. 10 -----------------------------------------------------------------------------------


def test_fig10_signals_are_the_ideal_inverses(paper_run):
    _, runs = paper_run
    ideal = gg.Params.default().ideal()
    for r in runs.values():
        acc = [gg.reference.evaluate(r.experiment.reference[axis], r.t_cmd)[2] for axis in ("azimuth", "elevation")]
        u_d, _ = gg.dynamics.inverse(r.commanded, np.ascontiguousarray(np.column_stack(acc)), params=ideal)
        np.testing.assert_allclose(r.u_d, u_d, rtol=0, atol=1e-15)
        # open loop: the plant received u_d itself (nothing saturates on the default plant)
        np.testing.assert_array_equal(r.torque, r.u_d)
        # T_ma: the ideal inverse of the measured motion (encoders, filtered gyro, backward difference)
        t_ma, _ = gg.dynamics.inverse(
            np.ascontiguousarray(r.measured), np.ascontiguousarray(r.measured_acc), params=ideal
        )
        np.testing.assert_allclose(r.t_ma, t_ma, rtol=0, atol=1e-14)
        np.testing.assert_allclose(r.t_da, r.t_ma - r.torque, rtol=0, atol=1e-15)
        # the plant starts at the commanded initial state (a cosine starts displaced) and, open loop,
        # does not follow the command
        assert np.all(np.abs(r.state[0, [0, 2]] - r.commanded[0, [0, 2]]) < 5e-3)
        assert np.max(np.abs(r.state[:, 0] - r.commanded[:, 0])) > 0.1 * np.max(np.abs(r.commanded[:, 0]))


# --- round-off recovery ------------------------------------------------------------------------


def test_known_polynomial_is_recovered_to_round_off():
    # On the ideal plant the true residual is the polynomial itself (b = A k exactly, up to the
    # round-off of the 2x2 forward solve and the inverse), so least squares must return k up to
    # the round-off that the regression's conditioning allows. For the column-scaled system
    # (scales s), perturbation theory for a zero-residual least-squares problem bounds the error
    # by ||s (k_fit - k)|| <~ cond * eps * ||s k||; we allow 10x that (the measured constant is
    # about 0.1). The true signals are used: the sensors' backward difference is not the exact
    # acceleration, however ideal the sensors (asserted below), and no sensor option can make it so.
    k = known_polynomial()
    cfg = ideal_plant(k)
    result, runs = idd.identify_with_traces(cfg, duration=3.0, signals="true")
    assert "true residual is this polynomial" in result["true_coefficients_note"]
    np.testing.assert_array_equal(coefficients(result["true_coefficients"]), k)
    fitted = [runs[e.name] for e in idd.PAPER_EXPERIMENTS]
    for name, group in [("joint", fitted)] + [(r.experiment.name, [r]) for r in fitted]:
        f = idd.fit_runs(group, "true")
        assert f.rank == 37, name
        s = np.linalg.norm(idd.regressors(np.vstack([r.state for r in group])), axis=0)
        err = np.linalg.norm(s[:, None] * (f.coefficients - k), axis=0)
        bound = f.cond * EPS * np.linalg.norm(s[:, None] * k, axis=0)
        assert np.all(err <= 10 * bound), (name, err / bound)
        if name == "joint":
            joint_s, joint_allowed = s, 10 * bound
    assert result["fit"]["cond"] < 1e4  # the joint fit: well conditioned (about 760)
    np.testing.assert_allclose(coefficients(result["coefficients"]), k, rtol=0, atol=1e-11)
    # the report's per-term errors, within the componentwise form of the same bound:
    # s_j |fit_j - k_j| <= ||s (fit - k)|| (about 1e-9 relative for the smallest terms; the
    # figure depends on the BLAS kernels the CPU selects)
    for i, a in enumerate(idd.AXES):
        for row in result["true_vs_fit"][a]:
            j = int(row["k"][1:]) - 1
            assert row["rel_error"] * abs(row["true"]) * joint_s[j] <= joint_allowed[i], (a, row["k"])
    assert all(
        result["held_out"][a]["model_error_rms"] < 1e-10 * result["held_out"][a]["true_disturbance_rms"]
        for a in idd.AXES
    )
    # the same plant's measured residual (ideal sensors, 1-sample difference) is not exact
    measured = idd.fit_runs(fitted, "measured")
    assert np.max(np.abs(measured.coefficients - k)) > 1e-3


def test_commanded_motion_alone_would_be_rank_deficient(paper_run):
    # On the commanded motion (same-frequency sine and cosine), the 37 regressors have rank 8:
    # only the plant's own departures from it (start-up transient, drift, harmonics) make the
    # regression full rank, and each experiment alone is badly conditioned.
    result, _ = paper_run
    for e in result["experiments"]:
        assert e["commanded_motion_rank"] == 8
        assert e["measured_motion_rank"] == 37
        assert e["fit"]["cond"] > 1e4
    assert result["fit"]["rank"] == 37 and result["fit"]["cond"] < 2e3  # the joint fit (about 420)


# --- the default (noisy) paper plant -----------------------------------------------------------


def test_paper_plant_identification_within_the_sensing_error(paper_run):
    result, runs = paper_run
    assert result["plant"]["config"]["disturbance"]["paper_scale"] == 1.0
    np.testing.assert_array_equal(coefficients(result["true_coefficients"]), idd.PAPER_COEFFICIENTS)
    fitted = [runs[e.name] for e in idd.PAPER_EXPERIMENTS]
    held = runs["held-out"]
    # (1) The method itself: fitted on the TRUE residual, Eqn 14 explains > 99.9% of the held-out
    # true disturbance (what is left is the inertia off-diagonals and motor dynamics, not in Eqn 14).
    true_fit = idd.fit_runs(fitted, "true")
    err = true_fit.predict(held.state) - held.delta_u_true
    assert np.all(1 - np.mean(err**2, axis=0) / np.var(held.delta_u_true, axis=0) > 0.999)
    # (2) From the measured signals (the paper's way), the model still explains >= 90% of the held-out
    # true disturbance on both axes (measured: 97% / 93%). What it misses is the sensing chain's
    # error: the model's error is at most 2.5x the measured residual's own error on that experiment
    # (measured: 1.5x / 2.2x), i.e. the fit adds little to what the sensors lose.
    ho = result["held_out"]
    for a in idd.AXES:
        assert ho[a]["variance_explained"] >= 0.9, (a, ho[a])
        assert ho[a]["model_error_rms"] <= 2.5 * ho[a]["sensing_error_rms"], (a, ho[a])
        assert ho[a]["sensing_error_rms"] < 0.2 * ho[a]["true_disturbance_rms"]
    # (3) The dominant term, -0.2 psi_dot (k3_a), within the bias the sensing delay predicts: the
    # 10-sample backward difference (delay 5 samples) and the 100 Hz Butterworth (group delay
    # sqrt(2) / (2 pi fc)) delay the acceleration by tau, which adds about J w^2 tau to the
    # velocity coefficient, largest at the 5 Hz of experiment (2).
    sensors = result["plant"]["config"]["sensors"]
    dt = result["settings"]["control_dt"]
    tau = sensors["accel_window"] / 2 * dt + math.sqrt(2) / (2 * math.pi * sensors["gyro_cutoff_hz"])
    j_yaw = gg.dynamics.reduced([0.0, 0.0, 0.0, 0.0], params=gg.Params.default().ideal())[0][0, 0]
    bias = j_yaw * (2 * math.pi * 5.0) ** 2 * tau
    k3 = result["coefficients"]["yaw"][2]
    assert abs(k3 - (-0.2)) <= bias, (k3, bias)  # measured: -0.170, bound 0.043
    row = next(r for r in result["true_vs_fit"]["yaw"] if r["k"] == "k3")
    assert row["fit"] == k3 and row["true"] == -0.2


def test_table_i_sets_fit_their_own_data_and_fail_on_the_others(paper_run):
    # The paper's finding (Table I, Fig. 12): each data set's coefficients are very different,
    # work on their own data set and fail on the others.
    result, _ = paper_run
    rows = result["table_i"]
    assert [r["experiment"] for r in rows] == ["(1)", "(2)", "(3)"]
    assert [(r["paper_k1_a"], r["paper_k37_a"]) for r in rows] == [(0.036, -0.094), (2.201, -10.944), (0.281, 3.895)]
    k1 = [r["k1_a"] for r in rows]
    assert max(k1) - min(k1) > 10 * 0.08  # spread ten times the true -0.08
    for a in idd.AXES:
        rel = np.array(result["cross_application"]["relative_error"][a])
        assert np.all(np.diag(rel) < 0.1), rel
        assert np.all(rel[~np.eye(3, dtype=bool)] > 0.5), rel
    fig12 = result["cross_application"]["fig12"]
    assert [(f["coefficients_from"], f["applied_to"]) for f in fig12] == [("(1)", "(1)"), ("(2)", "(1)")]
    assert fig12[0]["yaw"]["error_rms"] < 0.05 * fig12[0]["yaw"]["real_rms"] < fig12[1]["yaw"]["error_rms"]
    md = idd.table_i_markdown(result)
    assert "| k1_a, paper | 0.036 | 2.201 | 0.281 |" in md and "k37_a (N m), ours" in md


# --- plant files -------------------------------------------------------------------------------


def test_plant_files(tmp_path):
    params = gg.Params.default().replace(m_a=0.6)
    pf = tmp_path / "params.json"
    pf.write_text(params.to_json())
    d, kind = load_plant_file(str(pf))
    assert kind == "params" and d == params.to_dict()
    spec, described = apply_plant_file(gg.RandomizationSpec.preset("paper"), str(pf))
    assert described["plant_file"] == "params.json" and described["plant_file_kind"] == "params"
    sample = spec.sample(0)
    assert sample["m_a"] == 0.6 and sample["disturbance"]["paper_scale"] == 1.0  # only the params changed
    assert {k: v for k, v in sample.items() if k != "m_a"} == {
        k: v for k, v in gg.randomize.sample("paper", 0).items() if k != "m_a"
    }

    full = gg.randomize.sample("wide", 3)
    ff = tmp_path / "plant.json"
    ff.write_text(json.dumps(full))
    d, kind = load_plant_file(str(ff))
    assert kind == "plant" and d == full
    spec, described = apply_plant_file(gg.RandomizationSpec.preset("none"), str(ff))
    assert described["plant_file_kind"] == "plant" and described["spec_replaces"] == []
    assert spec.sample(0) == full and spec.sample(5) == full  # the whole nominal replaced
    _, described = apply_plant_file(gg.RandomizationSpec.preset("paper"), str(ff))
    assert described["spec_replaces"] == ["disturbance.paper_scale"]

    for content, problem in [
        ("{not json", "is not JSON"),
        ("[1, 2]", "must hold a JSON object"),
        ('{"m_a": 0.6, "bogus": 1}', "bogus"),
        ('{"m_a": -1}', "m_a"),
        ('{"sensors": {"gyro_noise": "loud"}}', "sensors.gyro_noise"),
        ('{"disturbance": {"paper_scale": 1, "wind": 2}}', "disturbance.wind"),
    ]:
        bad = tmp_path / "bad.json"
        bad.write_text(content)
        with pytest.raises(ValueError, match=problem) as e:
            load_plant_file(str(bad))
        assert "bad.json" in str(e.value)
    with pytest.raises(ValueError, match="cannot be read"):
        load_plant_file(str(tmp_path / "missing.json"))


# --- the command line --------------------------------------------------------------------------


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    rc = idd.main([*args, "--no-progress"])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_writes_identification_json_and_figures(tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, err = run_cli(capsys, "--out", str(out), "--duration", "3")
    assert rc == 0, err
    r = json.loads((out / "identification.json").read_text())
    assert len(r["coefficients"]["yaw"]) == 37 and len(r["coefficients"]["pitch"]) == 37
    assert all(math.isfinite(v) for a in idd.AXES for v in r["coefficients"][a])
    assert len(r["basis"]) == 37 and r["basis"][2] == "psi_dot"
    assert [e["name"] for e in r["experiments"]] == ["(1)", "(2)", "(3)"]
    assert r["experiments"][0]["reference"]["elevation"]["kind"] == "cosine"
    assert r["held_out"]["name"] == "held-out" and r["held_out"]["reference"]["azimuth"]["freq_hz"] == 3.0
    assert r["files"] == ["identification.json", "fig11_torques.png", "fig12_estimated_vs_real.png"]
    for f in r["files"][1:]:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(os.listdir(out)) == sorted(r["files"])  # no temporary files left behind
    assert "k1_a, paper" in stdout and "variance explained" in stdout


def test_cli_plant_files(tmp_path, capsys):
    pf = tmp_path / "params.json"
    pf.write_text(gg.Params.default().replace(m_m=1.2).to_json())
    rc, _, err = run_cli(capsys, "--out", str(tmp_path / "a"), "--plant", str(pf), "--duration", "1", "--no-plots")
    assert rc == 0, err
    r = json.loads((tmp_path / "a" / "identification.json").read_text())
    assert r["plant"]["plant_file_kind"] == "params" and r["plant"]["config"]["m_m"] == 1.2
    assert r["plant"]["config"]["disturbance"]["paper_scale"] == 1.0  # the default plant's disturbance stays
    assert r["files"] == ["identification.json"]

    full = gg.randomize.sample("wide", 3)  # friction, cable, base motion, sensor noise
    ff = tmp_path / "plant.json"
    ff.write_text(json.dumps(full))
    rc, _, err = run_cli(capsys, "--out", str(tmp_path / "b"), "--plant", str(ff), "--duration", "1", "--no-plots")
    assert rc == 0, err
    r = json.loads((tmp_path / "b" / "identification.json").read_text())
    assert r["plant"]["plant_file_kind"] == "plant" and r["plant"]["config"] == full
    assert r["true_coefficients"] is None and "not a polynomial" in r["true_coefficients_note"]
    assert len(r["coefficients"]["pitch"]) == 37


def test_cli_bad_input(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    earlier = out / "identification.json"
    earlier.write_text('{"earlier": true}')

    def fails(code: int, needle: str, *args: str) -> None:
        rc, stdout, err = run_cli(capsys, "--out", str(out), *args)
        assert rc == code, (args, err)
        assert err.count("\n") == 1 and needle in err and "Traceback" not in err, err
        assert earlier.read_text() == '{"earlier": true}'  # left intact
        assert sorted(os.listdir(out)) == ["identification.json"]  # nothing partial

    zero = tmp_path / "zero.json"
    zero.write_text(
        json.dumps(
            [
                {
                    "name": e.name,
                    "reference": {"azimuth": gg.reference.sine(0.0, 2.0), "elevation": gg.reference.cosine(0.0, 2.0)},
                }
                for e in idd.PAPER_EXPERIMENTS
            ]
        )
    )
    fails(1, "no excitation", "--experiments", str(zero))
    blind = gg.randomize.sample("paper", 0)
    blind["sensors"]["encoder_resolution"] = [1.0, 1.0]  # 1 rad per count: the angles read 0 throughout
    bf = tmp_path / "blind.json"
    bf.write_text(json.dumps(blind))
    fails(1, "singular regression: rank", "--plant", str(bf), "--duration", "1")
    bad = tmp_path / "bad.json"
    bad.write_text('{"m_a": 0.6, "wheels": 4}')
    fails(2, "wheels", "--plant", str(bad))
    bad.write_text("not json")
    fails(2, "bad.json", "--plant", str(bad))
    fails(2, "missing.json", "--plant", str(tmp_path / "missing.json"))
    blocker = tmp_path / "file"
    blocker.write_text("")
    rc, _, err = run_cli(capsys, "--out", str(blocker / "sub"))
    assert rc == 2 and "not a writable directory" in err and err.count("\n") == 1


def test_cli_process_exit_status(tmp_path):
    # The real process: a one-line error and status 1, no traceback.
    zero = tmp_path / "zero.json"
    zero.write_text(
        json.dumps(
            [
                {
                    "name": "(1)",
                    "reference": {"azimuth": gg.reference.sine(0.0, 2.0), "elevation": gg.reference.sine(0.0, 2.0)},
                }
            ]
        )
    )
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "gimbal_agents.identify_disturbance",
            "--out",
            str(tmp_path / "o"),
            "--experiments",
            str(zero),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 1 and p.stderr.strip().count("\n") == 0 and "Traceback" not in p.stderr
    assert "no excitation" in p.stderr
    assert not (tmp_path / "o" / "identification.json").exists()
