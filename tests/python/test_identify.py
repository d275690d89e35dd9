"""Identification of Eqn 14 by least squares (Sec. III-B, Eqns 14-17, Table I, Figs. 10-12):
the package ``gimbal_agents.identify`` (and its former module ``gimbal_agents.identify_disturbance``),
open and closed loop, ``gimbal-gym identify``, and the ``--plant`` loader ``gimbal_gym.plantfile``."""

from __future__ import annotations

import math

import gimbal_gym as gg
import numpy as np
import pytest
from gimbal_agents import identify as ident
from gimbal_agents import identify_disturbance as idd
from gimbal_gym import _core
from identify_plants import coefficients, cog_above_the_elevation_axis, ideal_plant, known_polynomial

EPS = np.finfo(np.float64).eps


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
