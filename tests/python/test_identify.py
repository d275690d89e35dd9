"""Identification of Eqn 14 by least squares (Sec. III-B, Eqns 14-17, Table I, Figs. 10-12):
the package ``gimbal_agents.identify`` (and its former module ``gimbal_agents.identify_disturbance``),
open and closed loop, ``gimbal-gym identify``, and the ``--plant`` loader ``gimbal_gym.plantfile``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_agents import identify as ident
from gimbal_agents import identify_disturbance as idd
from gimbal_gym import _core
from gimbal_gym import cli as gg_cli
from gimbal_gym.plantfile import apply_plant_file, load_plant_file
from hypothesis import given, settings
from hypothesis import strategies as st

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


def _evaluate_term(name: str, x: np.ndarray) -> np.ndarray:
    """A term of Eqn 14 evaluated from its name alone ("psi_dot^2*theta" -> psi_dot**2 * theta)."""
    cols = {"psi": x[:, 0], "psi_dot": x[:, 1], "theta": x[:, 2], "theta_dot": x[:, 3]}
    out = np.ones(len(x))
    if name == "1":
        return out
    for factor in name.split("*"):
        var, _, power = factor.partition("^")
        out = out * cols[var] ** int(power or 1)
    return out


def test_the_basis_and_eqns_18_19_come_from_the_rust_core():
    # The Python package reads the basis from the core (polynomial.rs) instead of writing it again;
    # its regressors are the core's, and an independent evaluation of each term from its name on
    # random states gives the same columns: a permuted or misnamed basis fails here.
    assert idd.BASIS == ident.BASIS == tuple(_core.POLYNOMIAL_BASIS) and len(idd.BASIS) == ident.N_TERMS == 37
    assert idd.BASIS[:8] == ("theta_dot", "theta", "psi_dot", "psi", "psi^2", "psi_dot^2", "theta^2", "theta_dot^2")
    np.testing.assert_array_equal(idd.PAPER_COEFFICIENTS, np.array(_core.PAPER_POLYNOMIAL))
    assert idd.PAPER_COEFFICIENTS.shape == (37, 2) and not idd.PAPER_COEFFICIENTS.flags.writeable
    # Eqn 18's printed terms: -0.2 psi_dot, -0.1 theta psi^2, -0.00045 (k3, k?, k37 of the yaw)
    k = dict(zip(idd.BASIS, idd.PAPER_COEFFICIENTS[:, 0]))
    assert k["psi_dot"] == -0.2 and k["theta*psi^2"] == -0.1 and k["1"] == -0.00045 and k["theta*theta^2"] == -0.02
    rng = np.random.default_rng(11)
    x = np.column_stack(
        [rng.uniform(-1, 1, 200), rng.uniform(-4, 4, 200), rng.uniform(-1, 1, 200), rng.uniform(-4, 4, 200)]
    )
    by_name = np.column_stack([_evaluate_term(n, x) for n in idd.BASIS])
    rust = _core.polynomial_regressors(np.ascontiguousarray(x))
    np.testing.assert_allclose(rust, by_name, rtol=1e-14, atol=0)
    np.testing.assert_array_equal(idd.regressors(x), rust)
    np.testing.assert_array_equal(_core.polynomial_regressors(x[0]), rust[0])  # one state: (37,)
    assert idd.regressors(np.zeros((0, 4))).shape == (0, 37)
    with pytest.raises(ValueError, match="shape"):
        idd.regressors(np.zeros((3, 5)))
    with pytest.raises(gg.NonFiniteError):
        idd.regressors(np.array([[np.nan, 0.0, 0.0, 0.0]]))
    with pytest.raises(gg.NonFiniteError, match="overflow"):
        idd.regressors(np.array([[1e160, 0.0, 0.0, 0.0]]))  # psi^2 * psi overflows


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


# --- the numbers of Table I / Fig. 12 ----------------------------------------------------------


def _r2(pred: np.ndarray, data: np.ndarray) -> np.ndarray:
    return 1 - np.sum((pred - data) ** 2, axis=0) / np.sum((data - data.mean(axis=0)) ** 2, axis=0)


def test_r2_of_the_joint_fit_single_sets_and_cross_application(paper_run):
    # held_out.r2, held_out.single_r2 and cross_application.r2, recomputed from the runs and the
    # reported coefficients (1 - SSE/SST against the measured residual, SST about its mean).
    result, runs = paper_run
    held = runs["held-out"]
    joint = coefficients(result["coefficients"])
    np.testing.assert_allclose(
        [result["held_out"]["r2"][a] for a in idd.AXES],
        _r2(idd.regressors(held.measured) @ joint, held.t_da),
        rtol=1e-12,
    )
    sets = {e["name"]: coefficients(e["fit"]["coefficients"]) for e in result["experiments"]}
    assert list(result["held_out"]["single_r2"]) == ["(1)", "(2)", "(3)"]
    for name, k in sets.items():
        np.testing.assert_allclose(
            [result["held_out"]["single_r2"][name][a] for a in idd.AXES],
            _r2(idd.regressors(held.measured) @ k, held.t_da),
            rtol=1e-12,
        )
    names = list(sets)
    for i, a in enumerate(idd.AXES):
        m = np.array(result["cross_application"]["r2"][a])
        assert m.shape == (3, 3)
        for si, src in enumerate(names):
            for dj, dst in enumerate(names):
                r = runs[dst]
                expect = _r2(idd.regressors(r.measured) @ sets[src], r.t_da)[i]
                assert m[si, dj] == pytest.approx(expect, rel=1e-12, abs=1e-15)
        # the diagonal is each set's own fit: 1 - N rms_residual^2 / SST of its own data
        for dj, e in enumerate(result["experiments"]):
            b = runs[e["name"]].t_da[:, i]
            own = 1 - e["fit"]["samples"] * e["fit"]["rms_residual"][a] ** 2 / np.sum((b - b.mean()) ** 2)
            assert m[dj, dj] == pytest.approx(own, rel=1e-9)
    # On this plant the joint fit generalizes and the single sets do not (measured: joint 0.981 /
    # 0.969; single sets -3.2 / -0.14, -149 / -194, -5.1 / -6.3): Table I's finding for the single
    # sets, against the paper's conclusion that no polynomial fits.
    assert all(result["held_out"]["r2"][a] > 0.95 for a in idd.AXES)
    assert all(v[a] < 0.5 for v in result["held_out"]["single_r2"].values() for a in idd.AXES)
    assert all(np.diag(result["cross_application"]["r2"][a]).min() > 0.99 for a in idd.AXES)
    fig12 = result["cross_application"]["fig12"]
    assert fig12[1]["yaw"]["r2"] == result["cross_application"]["r2"]["yaw"][1][0]


def test_fig11_magnitudes_are_the_first_experiments_azimuth_curves(paper_run):
    result, runs = paper_run
    m, r = result["fig11_magnitudes"], runs["(1)"]
    assert m["experiment"] == "(1)"
    assert m["T_ac_peak_nm"] == np.max(np.abs(r.u_d[:, 0]))
    assert m["T_ma_peak_nm"] == np.max(np.abs(r.t_ma[:, 0]))
    assert m["T_da_peak_nm"] == np.max(np.abs(r.t_da[:, 0]))
    assert m["T_da_rms_nm"] == pytest.approx(np.sqrt(np.mean(r.t_da[:, 0] ** 2)), rel=1e-12)
    # T_ac of 10 deg @ 2 Hz on the ideal azimuth inertia (the elevation's cosine adds coupling)
    j_yaw = gg.dynamics.reduced([0.0, 0.0, 0.0, 0.0], params=gg.Params.default().ideal())[0][0, 0]
    assert m["T_ac_peak_nm"] == pytest.approx(j_yaw * math.radians(10) * (2 * math.pi * 2) ** 2, rel=0.15)
    assert m["T_da_rms_nm"] < m["T_da_peak_nm"] < m["T_ma_peak_nm"]


# --- closed loop -------------------------------------------------------------------------------


def test_closed_loop_runs_the_paper_pid_and_regresses_the_plants_residual():
    # loop="closed" on the default plant: the commands are the paper regime's PID fed the
    # reference and the plant's measured signals of the period before (replayed here on a fresh
    # PID, bitwise), the plant received them (nothing saturates), and b = T_ma - torque with T_ma
    # the ideal inverse of the measured motion, as open loop.
    result, runs = idd.identify_with_traces(duration=2.0, loop="closed")
    s = result["settings"]
    assert s["loop"] == "closed" and s["loop_requested"] == "closed" and not s["open_loop"]
    assert "asked for" in s["loop_reason"]
    assert s["controller"]["config"] == gg.controllers.PID(regime="paper").config
    ideal = gg.Params.default().ideal()
    cfg = result["plant"]["config"]
    for i, r in enumerate(runs.values()):
        assert r.loop == "closed"
        pid = gg.controllers.PID(regime="paper")
        pid.reset()
        plant = gg.Plant(plant=cfg, seed=0, env_index=i)
        m0 = plant.reset(state=r.commanded[0])["measured"]
        _, _, acc_a = gg.reference.evaluate(r.experiment.reference["azimuth"], r.t_cmd)
        _, _, acc_e = gg.reference.evaluate(r.experiment.reference["elevation"], r.t_cmd)
        for k in range(len(r.t)):
            m = (
                m0
                if k == 0
                else {
                    "angles": r.measured[k - 1, [0, 2]],
                    "rates": r.measured[k - 1, [1, 3]],
                    "acc": r.measured_acc[k - 1],
                }
            )
            ref = np.array(
                [[r.commanded[k, 0], r.commanded[k, 1], acc_a[k]], [r.commanded[k, 2], r.commanded[k, 3], acc_e[k]]]
            )
            np.testing.assert_array_equal(pid.step(ref, m, r.t_cmd[k]), r.command[k])
        assert not r.saturated.any()
        np.testing.assert_array_equal(r.torque, r.command)
        t_ma, _ = gg.dynamics.inverse(
            np.ascontiguousarray(r.measured), np.ascontiguousarray(r.measured_acc), params=ideal
        )
        np.testing.assert_allclose(r.t_ma, t_ma, rtol=0, atol=1e-14)
        np.testing.assert_allclose(r.t_da, r.t_ma - r.torque, rtol=0, atol=1e-15)
        # the loose loop follows the command, yet departs from it (what excites the regression)
        dep = np.max(np.abs(r.state[:, [0, 2]] - r.commanded[:, [0, 2]]), axis=0)
        amp = np.max(np.abs(r.commanded[:, [0, 2]]), axis=0)
        assert np.all(dep < amp) and np.all(dep > 0.05 * amp), (r.experiment.name, dep, amp)
    assert result["fit"]["rank"] == 37


def cog_above_the_elevation_axis() -> tuple[dict, np.ndarray]:
    """A plant that the open loop cannot identify: Eqns 18-19 plus the torque of a centre of
    gravity 4.45 cm above the elevation axis of the 1.138 kg camera, m g d sin(theta) ~ m g d
    (theta - theta^3 / 6): a negative stiffness of 0.50 N m/rad against Eqn 19's 0.05, an
    open-loop pole near +4.7 1/s (the elevation falls over within 0.7 s), which the paper PID
    holds easily (its stiffness per unit inertia, kv kp = 80 x 33 = 2600 1/s^2, against
    0.45 / 0.003 = 150 1/s^2). Returns the plant and its true coefficients.

    Why this is a fair test of the closed-loop mode: the gimbal is the controller's ideal model with
    ideal torque sources and ideal sensors (``ideal_plant``), so the plant's true residual is this
    polynomial exactly (asserted) and the test measures the identification alone, neither what
    Eqn 14 cannot represent (inertia off-diagonals) nor the sensing chain. The paper's sensing
    chain and motors bias the measured residual by 13-25 % and 2-3 % of its RMS on either loop,
    but the closed loop's regression is about ten times worse conditioned than the open loop's
    (the PID holds the motion near the rank-8 commanded motion), so they cost the closed-loop fit
    far more: with the paper's sensing chain its yaw error on fresh states is about 90 %, with the
    paper's T2V and motors 17 %, while the open loop's on the stable version of this plant with
    both is 17-24 % (the package docstring says what the closed loop costs)."""
    k = np.array(idd.PAPER_COEFFICIENTS)
    mgd = gg.Params.default().to_dict()["m_m"] * 9.81 * 0.0445
    k[idd.BASIS.index("theta"), 1] += mgd
    k[idd.BASIS.index("theta*theta^2"), 1] -= mgd / 6
    return ideal_plant(k), k


def held_out_relative_error(result: dict, runs: dict, k_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per axis, the RMS of the fitted polynomial's torque (on the measured held-out states) minus
    the plant's true disturbance torque (on the true states), over the RMS of the true one; and
    the true torque."""
    held = runs["held-out"]
    true_torque = idd.regressors(held.state) @ k_true
    fitted = idd.regressors(held.measured) @ coefficients(result["coefficients"])
    return np.sqrt(np.mean((fitted - true_torque) ** 2, axis=0) / np.mean(true_torque**2, axis=0)), true_torque


@pytest.fixture(scope="module")
def unstable_run():
    """The default (auto) identification of ``cog_above_the_elevation_axis``'s plant."""
    cfg, k_true = cog_above_the_elevation_axis()
    return cfg, k_true, *idd.identify_with_traces(cfg)


def test_open_loop_unstable_plant_is_identified_closed_loop_instead_of_exiting_diverged(unstable_run):
    # Issue: identification exited "non-finite value ... diverged" on a plant whose disturbance
    # destabilizes the open loop. Now: loop="open" says why it cannot, auto switches to the closed
    # loop, and the closed-loop fit recovers the disturbance on the held-out experiment's states
    # within 15 % relative RMS on each axis (measured: 2.8 % yaw, 1.0 % pitch).
    cfg, k_true, result, runs = unstable_run  # loop="auto", the default
    with pytest.raises(idd.IdentificationError, match=r"diverges open loop.*--loop closed or auto") as e:
        idd.identify(cfg, loop="open")
    assert "elevation" in str(e.value) and "\n" not in str(e.value)
    s = result["settings"]
    assert s["loop"] == "closed" and s["loop_requested"] == "auto"
    assert s["loop_reason"].startswith("auto: experiment (1): the plant diverges open loop")
    assert "paper regime's PID" in s["loop_reason"]
    assert all(r.loop == "closed" for r in runs.values())
    np.testing.assert_array_equal(coefficients(result["true_coefficients"]), k_true)
    held = runs["held-out"]
    rel, true_torque = held_out_relative_error(result, runs, k_true)
    np.testing.assert_allclose(held.delta_u_true, true_torque, rtol=0, atol=1e-12)  # the residual is Eqn 14
    assert np.all(rel < 0.15), rel
    # the held-out state is fresh: the closed loop departs from its command, and no fit saw it
    assert result["fit"]["experiments"] == ["(1)", "(2)", "(3)"]
    assert np.max(np.abs(held.state[:, 2] - held.commanded[:, 2])) > 0.01


def test_the_tuned_pid_would_leave_the_closed_loop_regression_nearly_singular(unstable_run):
    # Why the closed loop uses the paper regime's PID: the tuned one holds the plant so close to
    # the commanded motion (rank 8) that the regression's condition number grows by more than an
    # order of magnitude and the fit's error on fresh states doubles (measured: condition number
    # 2.9e5 against 5.1e3, relative error 5.8 % / 2.6 % against 2.8 % / 1.0 %; with the paper's
    # T2V and motors in the loop, 44 % / 119 % against 17 % / 1 %).
    cfg, k_true, loose, loose_runs = unstable_run
    tight, tight_runs = idd.identify_with_traces(cfg, loop="closed", controller=gg.controllers.PID(regime="tuned"))
    assert (
        tight["settings"]["controller"]["config"]["azimuth"]["kv"]
        > 2 * loose["settings"]["controller"]["config"]["azimuth"]["kv"]
    )
    assert "the given controller (PID)" == tight["settings"]["controller"]["description"]
    assert tight["fit"]["cond"] > 10 * loose["fit"]["cond"]
    tight_error = held_out_relative_error(tight, tight_runs, k_true)[0]
    assert np.all(tight_error > 1.5 * held_out_relative_error(loose, loose_runs, k_true)[0]), tight_error


def test_a_plant_that_runs_away_slowly_counts_as_diverged():
    # Issue: a plant that tumbled over without reaching the core's divergence bound within the
    # experiment (the 'wide' preset's seed 3: its elevation falls 2 rad in 5 s) was fitted as if
    # it had followed the excitation. A departure from the command beyond a quarter turn is
    # divergence; auto mode identifies such a plant closed loop.
    cfg = gg.randomize.sample("wide", 3)
    with pytest.raises(ident.DivergenceError, match="departs more than 1.57 rad from the command") as e:
        ident.run_experiment(cfg, idd.PAPER_EXPERIMENTS[0], 5.0)
    assert e.value.loop == "open" and e.value.experiment == "(1)" and 0 < e.value.t < 5.0
    r = ident.run_experiment(cfg, idd.PAPER_EXPERIMENTS[0], 5.0, loop="closed")
    assert np.max(np.abs(r.state[:, [0, 2]] - r.commanded[:, [0, 2]])) < 0.2


def test_loop_argument_is_checked():
    with pytest.raises(ValueError, match="loop must be one of open, closed, auto, got 'closd'"):
        idd.identify(loop="closd")
    with pytest.raises(ValueError, match="loop must be one of open, closed"):
        idd.run_experiment(idd.default_plant(), idd.HELD_OUT, 1.0, loop="auto")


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


# --- gimbal-gym identify and --loop ------------------------------------------------------------


def test_gimbal_gym_identify_is_a_subcommand(tmp_path, capsys):
    assert gg_cli.main(["--help"]) == 0
    assert "identify" in gg_cli.commands() and "  identify" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        gg_cli.main(["identify", "--help"])
    assert e.value.code == 0
    help_text = capsys.readouterr().out
    assert help_text.startswith("usage: gimbal-gym identify")
    for option in ("--out", "--plant", "--seed", "--duration", "--experiments", "--signals", "--loop", "--no-plots"):
        assert option in help_text
    assert "{open,closed,auto}" in help_text and "default auto" in help_text
    out = tmp_path / "o"
    rc = gg_cli.main(
        ["identify", "--out", str(out), "--duration", "1", "--loop", "closed", "--no-plots", "--no-progress"]
    )
    assert rc == 0, capsys.readouterr().err
    r = json.loads((out / "identification.json").read_text())
    assert r["settings"]["loop"] == "closed" and r["files"] == ["identification.json"]
    assert "closed loop (closed loop was asked for" in capsys.readouterr().out


def test_cli_loop_modes_on_the_unstable_plant(tmp_path, capsys):
    cfg, _ = cog_above_the_elevation_axis()
    pf = tmp_path / "unstable.json"
    pf.write_text(json.dumps(cfg))
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, "--out", str(out), "--plant", str(pf), "--duration", "2", "--loop", "open")
    assert rc == 1 and err.count("\n") == 1 and "diverges open loop" in err and "Traceback" not in err
    assert not (out / "identification.json").exists()
    rc, stdout, err = run_cli(capsys, "--out", str(out), "--plant", str(pf), "--duration", "2", "--no-plots")
    assert rc == 0, err
    r = json.loads((out / "identification.json").read_text())
    assert r["settings"]["loop"] == "closed" and r["settings"]["loop_reason"].startswith("auto: experiment (1)")
    assert "closed loop (auto: experiment (1)" in stdout


@settings(max_examples=40, deadline=None)
@given(st.text(max_size=12).filter(lambda v: v not in ident.LOOP_MODES))
def test_a_bad_loop_is_a_one_line_usage_error_naming_the_flag(value):
    import contextlib
    import io

    for main in (idd.main, ident.main):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as e:
            main(["--out", "unused", f"--loop={value}"])
        assert e.value.code == 2
        text = err.getvalue()
        assert text.count("\n") == 1 and "argument --loop: invalid choice" in text, text


def test_a_plant_that_no_loop_holds_says_so_for_both():
    # A negative stiffness far beyond what the paper PID holds (its stiffness per unit inertia,
    # kv kp = 2600 1/s^2, against 50 / 0.003 = 17000 1/s^2; its torque limit 0.54 N m): auto mode
    # fails naming both loops, in one line.
    k = np.array(idd.PAPER_COEFFICIENTS)
    k[idd.BASIS.index("theta"), 1] += 50.0
    with pytest.raises(
        idd.IdentificationError, match=r"diverges closed loop.*; open loop too: .*diverges open loop"
    ) as e:
        idd.identify(ideal_plant(k), duration=2.0)
    assert "\n" not in str(e.value)
