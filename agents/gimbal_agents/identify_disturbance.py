"""Least-squares identification of the disturbance polynomial of Eqn 14 (Sec. III-B: Eqns 14-17,
Figs. 10-12, Table I) on the simulated real plant.

    python -m gimbal_agents.identify_disturbance --out results/ident
    python -m gimbal_agents.identify_disturbance --out DIR --plant plant.json --duration 10 --no-plots

writes ``DIR/identification.json`` (schema below), ``DIR/fig11_torques.png`` and
``DIR/fig12_estimated_vs_real.png``.

**Procedure (Fig. 10, "Open loop block diagram").** For each experiment, the commanded motion
``r_d(t)`` (azimuth sine, elevation cosine) goes through the *ideal* inverse dynamics, giving
``u_d = T_ac`` (N m). ``u_d`` drives the real plant **open loop** through its normal actuation
path (T2V of Fig. 9 at the measured rates, then the motors), held over each control period from
its start. The plant starts at the commanded initial state (the elevation cosine displaced and at
rest, the azimuth sine at zero with its full rate). The second ideal inverse, of the *measured* motion (encoder angles, the 100 Hz filtered
gyro's joint rates and their backward difference over ``accel_window`` samples, Sec. III-B), gives
``u'_d = T_ma``, and ``b = T_da = u'_d - u_applied`` (Eqn 17) is the plant's own
``delta_u_measured`` signal, the one place the residual is computed. Both inverses are the
controller's ideal model: the paper's Table values with the inertia off-diagonals zeroed and the
CoGs on the axes, consistent formulation, static level base (``gg.Params.default().ideal()``;
the plant's residual uses the same one whatever the plant's own parameters, so a plant file's
``options.residual_model`` is set to ``ideal`` here). The rows of ``A`` (Eqn 15) are the 37
regressors of Eqn 14 (``regressors``, the basis of ``src/plant/disturbance/polynomial.rs``)
evaluated on the measured state, and ``A k = b`` is solved per axis in the least-squares sense.

**Experiments.** The paper's three: (1) 10 deg @ 2 Hz azimuth and 7 deg @ 2 Hz elevation,
(2) 3 deg @ 5 Hz on both, (3) 5 deg @ 4 Hz on both; azimuth sines and elevation *cosines*. The
paper does not say which waveform the identification used on the elevation axis; its Reference
Sets and both hardware examples use elevation cosines, and in quadrature the regression is much
better conditioned: on the default plant the column-scaled condition number of the joint fit is
about 420 with cosines against 4800 with sines (an in-phase sine makes ``theta`` nearly a
multiple of ``psi``). The held-out experiment, on which no coefficient set is fitted, is
6 deg @ 3 Hz on both axes: a frequency between the fitted ones and an amplitude none of them has.

**Solver and conditioning.** The columns of ``A`` are scaled to unit norm and the system is
solved by SVD; singular values below ``rcond`` (1e-10) of the largest count as zero (that sets
the reported rank; a rank-deficient fit is the minimum-norm solution). The joint fit must be of
full rank 37, or identification fails with an error naming the unexcited terms. On the
*commanded* motion the 37 regressors have rank 8 (every regressor of two same-frequency
sinusoids in quadrature is a trigonometric polynomial of degree <= 4, and ``psi^2/A^2 +
theta^2/B^2 = 1``): only the plant's own departures from the command - the start-up transient,
the slow drift that makes the open-loop response "not oscillate around 0 deg", the harmonics of
the nonlinear disturbance - make the regression full rank. Each single experiment is therefore
badly conditioned (condition number 2e4-7e4) and the sensing chain's errors (the 10-sample
difference and the filter delay the acceleration by about 7 ms) are amplified into very different
coefficient sets, as the paper's Table I reports; each set fits its own data and fails on the
others (Fig. 12). The joint fit over the three frequencies is far better conditioned.

**The plant.** By default the ``paper`` preset's plant for ``--seed`` (the nominal gimbal with
Eqns 18-19, 16-bit encoders, the 100 Hz gyro filter, 10-sample difference). ``--plant FILE`` takes
a full plant JSON (``gg.randomize.sample``'s form), used as it is, or a bare params JSON, which
replaces the gimbal of the default plant as ``gimbal-gym bench --plant`` does
(``gimbal_gym.plantfile``).

**identification.json**::

    {"basis": [37 term names: entry i is k(i+1)],
     "coefficients": {"yaw": [37], "pitch": [37]},       # joint fit on all experiments
     "fit": {"rank", "cond", "rcond", "samples", "rms_residual": {yaw, pitch}, "singular_values"},
     "true_coefficients": {"yaw", "pitch"} | null, "true_coefficients_note": str,
     "true_vs_fit": {"yaw": [{"k", "term", "true", "fit", "rel_error", "true_contribution_rms",
                              "fit_contribution_rms"}], "pitch": [...]},   # the true terms
     "experiments": [{"name", "label", "reference", "samples", "saturated_fraction",
                      "commanded_motion_rank", "fit": {rank, cond, rms_residual, coefficients}}],
     "table_i": [{"experiment", "k1_a", "k37_a", "paper_k1_a", "paper_k37_a", "rank", "cond"}],
     "held_out": {"name", "label", "reference", "yaw": {...}, "pitch": {...}},
     "cross_application": {"fig12": [{"coefficients_from", "applied_to", "yaw": {...}, ...}],
                           "relative_error": {"yaw": [[from x to]], "pitch": [[...]]}},
     "plant": {"source", ...plant-file description, "config": the plant dict},
     "settings": {...}, "notes": [...], "files": [...], "wall_time_s"}

Coefficients are in N m per unit of the regressor (rad, rad/s). The true coefficients are given
when the plant's disturbance is polynomial (Eqns 18-19 times ``paper_scale``, an Eqn 14
``polynomial`` and a ``constant``, which is a bias). They describe the disturbance torque only:
the effective disturbance that ``b`` measures also holds the plant's departures from the ideal
model (inertia off-diagonals, motor dynamics), which Eqn 14 can only approximate.

Exit status: 0 done; 1 the disturbance cannot be identified (no excitation, a rank-deficient
regression, a diverging or unsupported plant); 2 usage errors (arguments, a bad ``--plant`` or
``--experiments`` file, an unwritable ``--out``). Errors are one line on stderr; a failed run
writes nothing (an earlier identification.json stays as it was). Every file is written
atomically (temporary file in the same directory, fsync, rename).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import gimbal_gym as gg
import numpy as np
from gimbal_gym import _args, atomic
from gimbal_gym.plantfile import PLANT_KEYS, apply_plant_file, load_plant_file

__all__ = [
    "AXES",
    "BASIS",
    "HELD_OUT",
    "IdentificationError",
    "PAPER_COEFFICIENTS",
    "PAPER_EXPERIMENTS",
    "PAPER_TABLE_I",
    "RCOND",
    "Experiment",
    "Fit",
    "Run",
    "default_plant",
    "experiment",
    "figures",
    "fit_runs",
    "identify",
    "identify_with_traces",
    "load_experiments",
    "main",
    "plant_from_file",
    "regressors",
    "run_experiment",
    "solve",
    "table_i",
    "table_i_markdown",
    "true_coefficients",
    "write_figures",
    "write_json",
]

AXES = ("yaw", "pitch")
N_TERMS = 37
RCOND = 1e-10
"""Singular values of the column-scaled ``A`` below ``RCOND`` times the largest count as zero."""

_VARS = ("theta_dot", "theta", "psi_dot", "psi", "psi^2", "psi_dot^2", "theta^2", "theta_dot^2")


def _pair_name(i: int, j: int) -> str:
    return f"{_VARS[i]}*{_VARS[j]}"


BASIS: tuple[str, ...] = (*_VARS, *(_pair_name(i, j) for i, j in combinations(range(8), 2)), "1")
"""The 37 terms of Eqn 14 in the order k1..k37 (``src/plant/disturbance/polynomial.rs``):
``x = [theta_dot, theta, psi_dot, psi, psi^2, psi_dot^2, theta^2, theta_dot^2]``, ``k1..k8``
multiply ``x1..x8``, ``k9..k36`` the products ``x_i x_j`` (``i < j``) in lexicographic order,
``k37`` the bias."""


def _pair_index(i: int, j: int) -> int:
    """0-based index of the product ``x_i x_j`` (``i < j``, 0-based) among the 37 terms."""
    return 8 + sum(7 - r for r in range(i)) + (j - i - 1)


def _paper_coefficients() -> np.ndarray:
    k = np.zeros((N_TERMS, 2))
    # x indices: 0 th_dot, 1 th, 2 psi_dot, 3 psi, 4 psi^2, 5 psi_dot^2, 6 th^2, 7 th_dot^2
    for axis, terms in enumerate(
        (
            # Eqn 18 (T_da)
            {
                0: -0.08,
                1: -0.01,
                6: -0.02,
                2: -0.2,
                3: -0.01,
                _pair_index(1, 3): -0.01,
                _pair_index(1, 6): -0.02,
                _pair_index(1, 4): -0.1,
                _pair_index(3, 6): -0.05,
                36: -0.00045,
            },
            # Eqn 19 (T_dm)
            {
                0: -0.08,
                1: -0.05,
                6: -0.08,
                2: -0.02,
                3: -0.01,
                4: -0.02,
                _pair_index(1, 3): -0.03,
                _pair_index(1, 4): -0.02,
                _pair_index(3, 6): -0.02,
                36: -0.00045,
            },
        )
    ):
        for i, v in terms.items():
            k[i, axis] = v
    return k


PAPER_COEFFICIENTS = _paper_coefficients()
"""Eqns 18-19 in the basis of Eqn 14, shape (37, 2): column 0 yaw (``T_da``), 1 pitch (``T_dm``)."""

PAPER_TABLE_I = {"(1)": (0.036, -0.094), "(2)": (2.201, -10.944), "(3)": (0.281, 3.895)}
"""Table I: ``(k1_a [N m s/rad], k37_a [N m])`` identified from the paper's data sets."""


class IdentificationError(ValueError):
    """The disturbance cannot be identified (no excitation, a singular regression, a plant that
    cannot run the experiments)."""


def regressors(x: np.ndarray) -> np.ndarray:
    """The 37 regressors of Eqn 14 (the rows of ``A``, Eqn 15) at states ``x`` of shape (N, 4),
    ``[psi_a, psi_a_dot, theta_m, theta_m_dot]`` (rad, rad/s); returns (N, 37)."""
    x = np.asarray(x, dtype=np.float64)
    psi, psi_dot, th, th_dot = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    v = [th_dot, th, psi_dot, psi, psi * psi, psi_dot * psi_dot, th * th, th_dot * th_dot]
    cols = [*v, *(v[i] * v[j] for i, j in combinations(range(8), 2)), np.ones_like(psi)]
    return np.stack(cols, axis=1)


# --- experiments -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Experiment:
    """One identification experiment: a two-axis reference (``gg.reference`` dicts, rad, Hz)."""

    name: str
    reference: dict[str, Any]
    label: str = ""


def experiment(
    name: str, az_deg: float, az_hz: float, el_deg: float, el_hz: float, elevation: str = "cosine"
) -> Experiment:
    """An azimuth sine of ``az_deg`` deg at ``az_hz`` Hz with an elevation ``elevation`` ("cosine"
    or "sine") of ``el_deg`` deg at ``el_hz`` Hz."""
    if elevation not in ("sine", "cosine"):
        raise ValueError(f"elevation must be 'sine' or 'cosine', got {elevation!r}")
    el = gg.reference.cosine if elevation == "cosine" else gg.reference.sine
    ref = {"azimuth": gg.reference.sine(math.radians(az_deg), az_hz), "elevation": el(math.radians(el_deg), el_hz)}
    label = f"{az_deg:g} deg @ {az_hz:g} Hz azimuth sine, {el_deg:g} deg @ {el_hz:g} Hz elevation {elevation}"
    return Experiment(name, ref, label)


PAPER_EXPERIMENTS: tuple[Experiment, ...] = (
    experiment("(1)", 10.0, 2.0, 7.0, 2.0),
    experiment("(2)", 3.0, 5.0, 3.0, 5.0),
    experiment("(3)", 5.0, 4.0, 5.0, 4.0),
)
"""The paper's three identification data sets (Sec. III-B), elevation cosines."""

HELD_OUT = experiment("held-out", 6.0, 3.0, 6.0, 3.0)
"""The held-out experiment: 6 deg @ 3 Hz on both axes (no coefficient set is fitted on it)."""


def load_experiments(path: str) -> list[Experiment]:
    """Experiments from a JSON file: a list of ``{"name": str, "reference": {"azimuth": ref,
    "elevation": ref}, "label": str (optional)}`` with ``gg.reference`` dicts (rad, Hz), e.g. the
    ``experiments`` entries of an identification.json. Raises ``ValueError`` naming the file."""
    try:
        with open(path, encoding="utf-8") as f:
            raw = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"experiments file {path!r}: cannot be read as JSON ({e})") from None
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"experiments file {path!r}: must hold a non-empty JSON list of experiments")
    out = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict) or not isinstance(entry.get("reference"), dict):
            raise ValueError(f"experiments file {path!r}: entry {i} needs a 'reference' object")
        ref = entry["reference"]
        if set(ref) != {"azimuth", "elevation"}:
            raise ValueError(
                f"experiments file {path!r}: entry {i}: the reference needs exactly 'azimuth' and 'elevation'"
            )
        for axis in ("azimuth", "elevation"):
            try:
                gg.reference.evaluate(ref[axis], np.zeros(1))
            except (ValueError, TypeError) as err:
                raise ValueError(f"experiments file {path!r}: entry {i}, {axis}: {err}") from None
        out.append(Experiment(str(entry.get("name", f"({i + 1})")), ref, str(entry.get("label", ""))))
    return out


# --- the plant ---------------------------------------------------------------------------------


def default_plant(seed: int = 0) -> dict[str, Any]:
    """The ``paper`` preset's plant for ``seed``: the nominal gimbal with Eqns 18-19."""
    return gg.randomize.sample("paper", seed)


def plant_from_file(path: str, seed: int = 0) -> tuple[dict[str, Any], dict[str, Any]]:
    """The plant of a ``--plant`` file, sampled for ``seed``, and the file's description
    (``gimbal_gym.plantfile``); raises ``ValueError`` for a bad file.

    A full plant file is used as it is (the ``none`` randomization). A params file replaces the
    gimbal of the default plant, the ``paper`` preset's (Eqns 18-19 stay), as ``gimbal-gym bench
    --plant`` does."""
    _, kind = load_plant_file(path)
    spec, described = apply_plant_file(gg.RandomizationSpec.preset("paper" if kind == "params" else "none"), path)
    return spec.sample(seed), {**described, "randomization": "paper" if kind == "params" else "none"}


_IDEAL = gg.Params.default().ideal()


def _prepare_plant(plant: Mapping[str, Any]) -> tuple[dict[str, Any], list[str]]:
    cfg = json.loads(json.dumps(dict(plant)))  # a deep, JSON-clean copy
    notes = []
    try:
        cfg = gg.Plant(plant=cfg).config  # validated and normalized
    except (ValueError, TypeError) as e:
        raise IdentificationError(f"invalid plant: {e}") from None
    if cfg["actuator"]["actuation"] == "voltage":
        raise IdentificationError(
            "the plant's actuator.actuation is 'voltage': Fig. 10 drives the plant with the torque u_d "
            "(through T2V), so use 'torque' or 'ideal_torque'"
        )
    if cfg["options"]["residual_model"] != "ideal":
        notes.append(f"options.residual_model {cfg['options']['residual_model']!r} set to 'ideal' (Fig. 10)")
        cfg["options"]["residual_model"] = "ideal"
    return cfg, notes


# --- one open-loop run -------------------------------------------------------------------------


@dataclass
class Run:
    """The signals of one open-loop experiment, ``K`` control periods.

    ``t_cmd`` (K,) are the starts of the periods, ``commanded`` (K, 4) the commanded state there
    and ``u_d`` (K, 2) the ideal inverse dynamics of the commanded motion (``T_ac, T_ec``, N m),
    held over the period. ``t`` (K,) are the ends of the periods, where the plant's signals are:
    ``torque`` the torque it received (N m), ``state`` the true state, ``measured`` the measured
    one (encoders, gyro rates), ``measured_acc`` (K, 2) the backward difference of the measured
    rates (rad/s^2), ``t_ma`` the ideal inverse of the measured motion (``u'_d``),
    ``t_da`` = ``t_ma - torque`` (the measured residual, ``b``), ``delta_u_true`` the residual of
    the true state and acceleration, ``disturbance`` the plant's disturbance torques (mean over the
    period, N m), ``saturated`` (K, 2) where the drive limited the command."""

    experiment: Experiment
    t_cmd: np.ndarray
    commanded: np.ndarray
    u_d: np.ndarray
    t: np.ndarray
    torque: np.ndarray
    state: np.ndarray
    measured: np.ndarray
    measured_acc: np.ndarray
    t_ma: np.ndarray
    t_da: np.ndarray
    delta_u_true: np.ndarray
    disturbance: np.ndarray
    saturated: np.ndarray

    def signals(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        """``(x, b)``: the state the regressors see and the residual they fit, from the
        ``"measured"`` signals (the paper's) or the ``"true"`` ones (simulation only)."""
        if which == "measured":
            return self.measured, self.t_da
        if which == "true":
            return self.state, self.delta_u_true
        raise ValueError(f"signals must be 'measured' or 'true', got {which!r}")


def _commanded(exp: Experiment, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pa, va, aa = gg.reference.evaluate(exp.reference["azimuth"], t)
    pe, ve, ae = gg.reference.evaluate(exp.reference["elevation"], t)
    return np.ascontiguousarray(np.stack([pa, va, pe, ve], axis=1)), np.ascontiguousarray(np.stack([aa, ae], axis=1))


def run_experiment(
    plant: Mapping[str, Any], exp: Experiment, duration: float, seed: int = 0, env_index: int = 0
) -> Run:
    """Run ``exp`` open loop on ``plant`` (a full plant dict) for ``duration`` s (Fig. 10).

    The sensor noise is keyed by ``(seed, env_index)``. Raises ``IdentificationError`` when the
    plant diverges."""
    cfg, _ = _prepare_plant(plant)
    dt = float(cfg["options"]["control_dt"])
    n = int(round(duration / dt))
    if n < 1:
        raise ValueError(f"duration {duration} s is shorter than one control period ({dt} s)")
    t_cmd = np.arange(n) * dt
    x_cmd, qdd_cmd = _commanded(exp, t_cmd)
    u_d, _ = gg.dynamics.inverse(x_cmd, qdd_cmd, params=_IDEAL)
    p = gg.Plant(plant=cfg, seed=seed, env_index=env_index)
    rates0 = np.asarray(p.reset(state=x_cmd[0])["measured"]["rates"])
    try:
        out = p.run(np.ascontiguousarray(u_d))
    except ValueError as e:  # NonFiniteError: the open-loop plant diverged
        raise IdentificationError(f"experiment {exp.name}: the plant cannot run it open loop ({e})") from None
    ang, rates = out["measured_angles"], out["measured_rates"]
    measured = np.stack([ang[:, 0], rates[:, 0], ang[:, 1], rates[:, 1]], axis=1)
    torque = out["torque"]
    saturated = torque != u_d  # the torque limit (ideal torque sources, and T2V's input clamp)
    if cfg["actuator"]["actuation"] == "torque":
        # the voltage and current limits clamp T2V's voltage; the torque reported stays T2V's input
        w = np.vstack([rates0, rates[:-1]])  # T2V uses the rates measured at the start of the period
        for i, m in enumerate((cfg["motor_yaw"], cfg["motor_pitch"])):
            v_cmd = m["R"] * (torque[:, i] + m["b"] * w[:, i]) / m["Kt"] + m["Kb"] * w[:, i]
            saturated[:, i] |= ~np.isclose(out["voltage"][:, i], v_cmd, rtol=1e-12, atol=1e-12)
    return Run(
        experiment=exp,
        t_cmd=t_cmd,
        commanded=x_cmd,
        u_d=u_d,
        t=np.asarray(out["t"]),
        torque=torque,
        state=out["state"],
        measured=measured,
        measured_acc=out["measured_acc"],
        t_ma=out["delta_u_measured"] + torque,
        t_da=out["delta_u_measured"],
        delta_u_true=out["delta_u_true"],
        disturbance=out["disturbance"],
        saturated=saturated,
    )


# --- least squares -----------------------------------------------------------------------------


@dataclass
class Fit:
    """A least-squares solution of ``A k = b`` (Eqns 15-17) for both axes.

    ``coefficients`` (37, 2) in the k1..k37 basis (column 0 yaw, 1 pitch), ``rank`` the
    numerical rank of the column-scaled ``A`` at ``rcond``, ``cond`` its condition number (largest
    over smallest singular value; inf when a column is zero), ``singular_values`` those of the
    column-scaled ``A``, ``rms_residual`` (2,) the RMS of ``A k - b`` (N m), ``unexcited`` the
    terms that a rank deficiency leaves undetermined."""

    coefficients: np.ndarray
    rank: int
    cond: float
    rcond: float
    singular_values: np.ndarray
    rms_residual: np.ndarray
    samples: int
    unexcited: list[str]

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The fitted disturbance torques (N, 2) at states ``x`` (N, 4), N m."""
        return regressors(x) @ self.coefficients

    def to_dict(self, coefficients: bool = True, singular_values: bool = False) -> dict[str, Any]:
        d: dict[str, Any] = {
            "rank": self.rank,
            "cond": _num(self.cond),
            "rcond": self.rcond,
            "samples": self.samples,
            "rms_residual": dict(zip(AXES, self.rms_residual.tolist())),
        }
        if self.unexcited:
            d["unexcited"] = self.unexcited
        if coefficients:
            d["coefficients"] = {a: self.coefficients[:, i].tolist() for i, a in enumerate(AXES)}
        if singular_values:
            d["singular_values"] = self.singular_values.tolist()
        return d


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def solve(a: np.ndarray, b: np.ndarray, rcond: float = RCOND) -> Fit:
    """Solve ``a k = b`` ((N, 37) and (N, 2)) in the least-squares sense, by SVD of ``a`` with its
    columns scaled to unit norm; singular values below ``rcond`` times the largest are dropped
    (the minimum-norm solution in the scaled coordinates)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[0] != b.shape[0]:
        raise ValueError(f"shapes do not match: A {a.shape}, b {b.shape}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise IdentificationError("the regression holds non-finite values")
    scale = np.linalg.norm(a, axis=0)
    zero = scale == 0.0
    safe = np.where(zero, 1.0, scale)
    u, s, vt = np.linalg.svd(a / safe, full_matrices=False)
    keep = s > rcond * s[0] if s.size and s[0] > 0 else np.zeros_like(s, dtype=bool)
    rank = int(keep.sum())
    y = vt[keep].T @ ((u[:, keep].T @ b) / s[keep, None])
    k = y / safe[:, None]
    k[zero] = 0.0
    cond = float(s[0] / s[-1]) if s.size and s[-1] > 0 and not zero.any() else math.inf
    unexcited: list[str] = []
    if rank < a.shape[1]:
        if zero.any():
            unexcited = [f"k{i + 1} ({BASIS[i]})" for i in np.flatnonzero(zero)]
        else:  # the terms that dominate the dropped directions
            weight = (vt[~keep] ** 2).sum(axis=0)
            unexcited = [f"k{i + 1} ({BASIS[i]})" for i in np.argsort(-weight)[: a.shape[1] - rank]]
    rms = np.sqrt(np.mean((a @ k - b) ** 2, axis=0)) if a.shape[0] else np.full(b.shape[1], math.nan)
    return Fit(k, rank, cond, rcond, s, rms, int(a.shape[0]), unexcited)


def fit_runs(runs: Sequence[Run], signals: str = "measured", rcond: float = RCOND) -> Fit:
    """The least-squares fit of Eqn 14 on the stacked samples of ``runs``."""
    xs, bs = zip(*(r.signals(signals) for r in runs))
    return solve(regressors(np.vstack(xs)), np.vstack(bs), rcond)


def _rank(x: np.ndarray, rcond: float = RCOND) -> int:
    a = regressors(x)
    scale = np.linalg.norm(a, axis=0)
    if not scale.any():
        return 0
    s = np.linalg.svd(a[:, scale > 0] / scale[scale > 0], compute_uv=False)
    return int((s > rcond * s[0]).sum())


# --- what the plant really has -----------------------------------------------------------------


def true_coefficients(plant: Mapping[str, Any]) -> tuple[np.ndarray | None, str]:
    """The Eqn 14 coefficients (37, 2) of the plant's disturbance torque, or None when it is not
    a polynomial (friction or cable restraint); and a note saying what they describe."""
    d = plant["disturbance"]
    others = [f"friction.{a}" for a in AXES if d["friction"][a]["model"] != "none"]
    others += [f"cable.{a}" for a in AXES if d["cable"][a] is not None]
    if others:
        return None, f"the plant's disturbance is not a polynomial ({', '.join(others)})"
    k = float(d["paper_scale"]) * PAPER_COEFFICIENTS
    if d.get("polynomial"):
        k = k + np.stack([np.asarray(d["polynomial"][a], dtype=np.float64) for a in AXES], axis=1)
    k[36] += np.asarray(d["constant"], dtype=np.float64)
    k += 0.0  # no negative zeros
    exact = (
        {k2: v for k2, v in plant.items() if k2 not in PLANT_KEYS} == _IDEAL.to_dict()
        and plant["actuator"]["actuation"] == "ideal_torque"
        and plant["base_motion"]["rate"].get("kind") == "zero"
        and plant["base_motion"]["acc"].get("kind") == "zero"
        and plant["base_motion"]["euler321"] == [0.0, 0.0, 0.0]
    )
    note = "the plant's disturbance torque (paper_scale x Eqns 18-19 + polynomial + constant)" + (
        "; the plant is the ideal model with ideal torque sources, so the true residual is this polynomial"
        if exact
        else "; the residual also holds the plant's departures from the ideal model (inertia"
        " off-diagonals, CoG/axis offsets, motor dynamics), which Eqn 14 can only approximate"
    )
    return k, note


def _true_vs_fit(k_true: np.ndarray, k_fit: np.ndarray, a: np.ndarray) -> dict[str, list[dict[str, Any]]]:
    """Per axis, the terms of the true polynomial (largest first) with the fitted coefficient and
    the RMS of each term's contribution ``k_j A_j`` over the fitted data (N m)."""
    reg_rms = _rms(a)
    out: dict[str, list[dict[str, Any]]] = {}
    for i, axis in enumerate(AXES):
        rows = []
        for j in sorted(np.flatnonzero(k_true[:, i]), key=lambda j: -abs(k_true[j, i])):
            t, f = float(k_true[j, i]), float(k_fit[j, i])
            rows.append(
                {
                    "k": f"k{j + 1}",
                    "term": BASIS[j],
                    "true": t,
                    "fit": f,
                    "rel_error": abs(f - t) / abs(t),
                    "true_contribution_rms": abs(t) * float(reg_rms[j]),
                    "fit_contribution_rms": abs(f) * float(reg_rms[j]),
                }
            )
        out[axis] = rows
    return out


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=0))


def _held_out_metrics(run: Run, fit: Fit) -> dict[str, Any]:
    pred = fit.predict(run.measured)
    true = run.delta_u_true
    err = pred - true
    var = np.var(true, axis=0)
    e = run.experiment
    out: dict[str, Any] = {"name": e.name, "label": e.label, "reference": e.reference}
    for i, axis in enumerate(AXES):
        out[axis] = {
            "true_disturbance_rms": float(_rms(true[:, i])),
            "model_error_rms": float(_rms(err[:, i])),
            "variance_explained": float(1.0 - np.mean(err[:, i] ** 2) / var[i]) if var[i] > 0 else None,
            "measured_residual_rms": float(_rms(run.t_da[:, i])),
            "model_error_vs_measured_rms": float(_rms(pred[:, i] - run.t_da[:, i])),
            "sensing_error_rms": float(_rms(run.t_da[:, i] - true[:, i])),
            "plant_disturbance_rms": float(_rms(run.disturbance[:, i])),
        }
    out["definitions"] = (
        "true_disturbance_rms: RMS of the true residual delta_u_true (the effective disturbance, N m); "
        "model_error_rms: RMS of the fitted model (on the measured state) minus it; variance_explained: "
        "1 - model_error^2 / its variance; sensing_error_rms: RMS of the measured residual minus the true one"
    )
    return out


def _apply(fit: Fit, run: Run) -> dict[str, Any]:
    pred = fit.predict(run.measured)
    out = {}
    for i, axis in enumerate(AXES):
        real = run.t_da[:, i]
        out[axis] = {"real_rms": float(_rms(real)), "error_rms": float(_rms(pred[:, i] - real))}
    return out


# --- the whole identification ------------------------------------------------------------------


def _check_excitation(experiments: Sequence[Experiment], duration: float, dt: float) -> None:
    t = np.arange(max(int(round(duration / dt)), 1)) * dt
    for exp in experiments:
        x, a = _commanded(exp, t)
        if np.ptp(x, axis=0).any() or np.abs(a).any():
            return
    raise IdentificationError("no excitation: every experiment commands a motionless reference on both axes")


def identify_with_traces(
    plant: Mapping[str, Any] | None = None,
    experiments: Sequence[Experiment] = PAPER_EXPERIMENTS,
    duration: float = 5.0,
    seed: int = 0,
    held_out: Experiment | None = HELD_OUT,
    signals: str = "measured",
    rcond: float = RCOND,
    progress: bool = False,
    plant_description: Mapping[str, Any] | None = None,
) -> tuple[dict[str, Any], dict[str, Run]]:
    """Like :func:`identify`, also returning the runs by experiment name."""
    t0 = time.perf_counter()
    if not experiments:
        raise ValueError("no experiments")
    names = [e.name for e in experiments] + ([held_out.name] if held_out else [])
    if len(set(names)) != len(names):
        raise ValueError(f"experiment names must be distinct, got {names}")
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be finite and > 0 s, got {duration}")
    if plant is None:
        plant = default_plant(seed)
        source: dict[str, Any] = {"source": f"randomization 'paper', seed {seed}"}
    else:
        source = {"source": "given plant", **(plant_description or {})}
    if signals not in ("measured", "true"):
        raise ValueError(f"signals must be 'measured' or 'true', got {signals!r}")
    cfg, notes = _prepare_plant(plant)
    _check_excitation(experiments, duration, float(cfg["options"]["control_dt"]))

    from tqdm import tqdm

    todo = [*experiments, *([held_out] if held_out else [])]
    runs: dict[str, Run] = {}
    with tqdm(total=len(todo), desc="identify", unit="run", disable=not progress, file=sys.stderr) as bar:
        for i, exp in enumerate(todo):
            bar.set_postfix_str(exp.name)
            runs[exp.name] = run_experiment(cfg, exp, duration, seed=seed, env_index=i)
            bar.update()
    fitted = [runs[e.name] for e in experiments]
    joint = fit_runs(fitted, signals, rcond)
    if joint.rank < N_TERMS:
        what = ", ".join(joint.unexcited[:6]) + (", ..." if len(joint.unexcited) > 6 else "")
        raise IdentificationError(
            f"singular regression: rank {joint.rank} of {N_TERMS} at rcond {rcond:g} (condition number "
            f"{joint.cond:.3g}); the {signals} motion does not excite {what}"
        )
    per = {e.name: fit_runs([runs[e.name]], signals, rcond) for e in experiments}
    held = _held_out_metrics(runs[held_out.name], joint) if held_out else None
    explained = [held[a]["variance_explained"] for a in AXES] if held else []
    if held_out and any(v is not None and v < 0.5 for v in explained):
        notes.append(
            "the joint fit explains less than half of the true disturbance's variance on the held-out "
            f"experiment {held_out.name}: it does not generalize (condition number {joint.cond:.3g})"
        )
    for e in todo:
        frac = np.mean(runs[e.name].saturated, axis=0)
        if frac.any():
            notes.append(
                f"experiment {e.name}: the drive limited the command in {100 * frac[0]:.1f}% (yaw) and "
                f"{100 * frac[1]:.1f}% (pitch) of the periods"
            )

    k_true, true_note = true_coefficients(cfg)
    exps_out = []
    for e in experiments:
        r = runs[e.name]
        exps_out.append(
            {
                "name": e.name,
                "label": e.label,
                "reference": e.reference,
                "samples": int(len(r.t)),
                "saturated_fraction": dict(zip(AXES, np.mean(r.saturated, axis=0).tolist())),
                "commanded_motion_rank": _rank(r.commanded, rcond),
                "measured_motion_rank": _rank(r.signals(signals)[0], rcond),
                "fit": per[e.name].to_dict(),
            }
        )
    paper_default = [e.reference for e in experiments] == [e.reference for e in PAPER_EXPERIMENTS]
    rows = []
    for e in experiments:
        f = per[e.name]
        row: dict[str, Any] = {
            "experiment": e.name,
            "k1_a": float(f.coefficients[0, 0]),
            "k37_a": float(f.coefficients[36, 0]),
            "rank": f.rank,
            "cond": _num(f.cond),
        }
        if paper_default:
            row["paper_k1_a"], row["paper_k37_a"] = PAPER_TABLE_I[e.name]
        if k_true is not None:
            row["true_k1_a"], row["true_k37_a"] = float(k_true[0, 0]), float(k_true[36, 0])
        rows.append(row)

    cross: dict[str, Any] = {}
    if len(experiments) >= 2:
        e1, e2 = experiments[0].name, experiments[1].name
        cross["fig12"] = [
            {"coefficients_from": src, "applied_to": e1, **_apply(per[src], runs[e1])} for src in (e1, e2)
        ]
    rel: dict[str, list[list[float | None]]] = {a: [[None] * len(experiments) for _ in experiments] for a in AXES}
    for i, src in enumerate(experiments):
        for j, dst in enumerate(experiments):
            m = _apply(per[src.name], runs[dst.name])
            for a in AXES:
                rel[a][i][j] = m[a]["error_rms"] / m[a]["real_rms"] if m[a]["real_rms"] > 0 else None
    cross["relative_error"] = rel
    cross["definitions"] = (
        "fig12: the coefficient set of one experiment applied to the measured data of another; real_rms is the RMS "
        "of the measured T_da, error_rms that of estimate minus T_da (N m). relative_error[a][i][j]: error_rms / "
        "real_rms of set i applied to experiment j"
    )

    result: dict[str, Any] = {
        "paper": "Sec. III-B, Eqns 14-17, Table I, Figs. 10-12",
        "basis": list(BASIS),
        "coefficients": {a: joint.coefficients[:, i].tolist() for i, a in enumerate(AXES)},
        "fit": {
            **joint.to_dict(coefficients=False, singular_values=True),
            "experiments": [e.name for e in experiments],
        },
        "true_coefficients": None if k_true is None else {a: k_true[:, i].tolist() for i, a in enumerate(AXES)},
        "true_coefficients_note": true_note,
        "true_vs_fit": None
        if k_true is None
        else _true_vs_fit(k_true, joint.coefficients, regressors(np.vstack([r.signals(signals)[0] for r in fitted]))),
        "experiments": exps_out,
        "table_i": rows,
        "held_out": held,
        "cross_application": cross,
        "plant": {**source, "config": cfg},
        "settings": {
            "duration_s": duration,
            "seed": seed,
            "signals": signals,
            "rcond": rcond,
            "control_dt": cfg["options"]["control_dt"],
            "open_loop": True,
            "initial_state": "the commanded state at t = 0",
            "ideal_model": "gg.Params.default().ideal(), consistent formulation, static level base",
            "regressors_on": f"the {signals} state",
        },
        "notes": notes,
        "wall_time_s": time.perf_counter() - t0,
    }
    return result, runs


def identify(
    plant: Mapping[str, Any] | None = None,
    experiments: Sequence[Experiment] = PAPER_EXPERIMENTS,
    duration: float = 5.0,
    seed: int = 0,
    held_out: Experiment | None = HELD_OUT,
    signals: str = "measured",
    rcond: float = RCOND,
    progress: bool = False,
    plant_description: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Identify Eqn 14 on ``plant`` (a full plant dict; default the ``paper`` preset's plant for
    ``seed``) from ``experiments``, each run open loop for ``duration`` s (Fig. 10), and return the
    JSON-able report described in the module docstring.

    ``signals="measured"`` (the paper's) fits the measured residual on the measured state;
    ``"true"`` the true residual on the true state (simulation only: the backward difference of
    the measured rates is not the exact acceleration). ``held_out`` is run and evaluated but not
    fitted. Raises ``IdentificationError`` (a ``ValueError``) when the disturbance cannot be
    identified and ``ValueError`` for bad arguments."""
    return identify_with_traces(
        plant, experiments, duration, seed, held_out, signals, rcond, progress, plant_description
    )[0]


# --- tables and figures ------------------------------------------------------------------------


def table_i(result: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Table I's rows (``k1_a``, ``k37_a`` per experiment, ours beside the paper's)."""
    return list(result["table_i"])


def table_i_markdown(result: Mapping[str, Any]) -> str:
    """Table I as a markdown table: ours beside the paper's (and the true values, if known)."""
    rows = table_i(result)
    head = "| | " + " | ".join(r["experiment"] for r in rows) + " |"
    out = [head, "|---|" + "---|" * len(rows)]
    for key, unit in (("k1_a", "N m s/rad"), ("k37_a", "N m")):
        out.append(f"| {key} ({unit}), ours | " + " | ".join(f"{r[key]:.4g}" for r in rows) + " |")
        if all(f"paper_{key}" in r for r in rows):
            out.append(f"| {key}, paper | " + " | ".join(f"{r['paper_' + key]:.4g}" for r in rows) + " |")
        if all(f"true_{key}" in r for r in rows):
            out.append(f"| {key}, true | " + " | ".join(f"{r['true_' + key]:.4g}" for r in rows) + " |")
    out.append("| rank / cond | " + " | ".join(f"{r['rank']} / {r['cond'] or float('inf'):.3g}" for r in rows) + " |")
    return "\n".join(out)


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def figures(result: Mapping[str, Any], runs: Mapping[str, Run]) -> dict[str, bytes]:
    """The PNGs of Figs. 11 and 12 (file name -> bytes), for the first two experiments."""
    from matplotlib.figure import Figure

    names = [e["name"] for e in result["experiments"]]
    first = runs[names[0]]
    out: dict[str, bytes] = {}
    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(first.t_cmd, first.u_d[:, 0], lw=1.0, label=r"$T_{ac}$ (ideal inverse of the command)")
    ax.plot(first.t, first.t_ma[:, 0], lw=1.0, label=r"$T_{ma}$ (ideal inverse of the measured motion)")
    ax.plot(first.t, first.t_da[:, 0], lw=1.0, label=r"$T_{da} = T_{ma} - T_{applied}$")
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Torque (N m)")
    ax.set_title(f"Fig. 11: azimuth torques, experiment {first.experiment.name} ({first.experiment.label})", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    out["fig11_torques.png"] = _png(fig)
    if len(names) >= 2:
        fig = Figure(figsize=(8.0, 6.0), layout="constrained")
        axs = fig.subplots(2, 1, sharex=True)
        for ax, src, tag in zip(axs, names[:2], "ab"):
            k = np.asarray(next(e for e in result["experiments"] if e["name"] == src)["fit"]["coefficients"]["yaw"])
            est = regressors(first.measured) @ k
            ax.plot(first.t, first.t_da[:, 0], lw=1.0, label="real disturbance torque (measured $T_{da}$)")
            ax.plot(first.t, est, lw=1.0, ls="--", label=f"estimated, coefficients of {src}")
            ax.set_title(f"({tag}) azimuth, coefficients from {src} on the data of {names[0]}", fontsize=9)
            ax.set_ylabel("Torque (N m)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        axs[-1].set_xlabel("Time (s)")
        out["fig12_estimated_vs_real.png"] = _png(fig)
    return out


def write_figures(result: Mapping[str, Any], runs: Mapping[str, Run], out_dir: str) -> list[str]:
    """Write Figs. 11 and 12 into ``out_dir`` (atomically); returns the paths."""
    paths = []
    for name, data in figures(result, runs).items():
        path = os.path.join(out_dir, name)
        atomic.write_bytes(path, data)
        paths.append(path)
    return paths


def write_json(result: Mapping[str, Any], path: str) -> None:
    """Write ``result`` as JSON to ``path`` atomically."""
    atomic.write_json(path, result, sort_keys=False)


# --- command line ------------------------------------------------------------------------------


def _check_writable(out: str) -> None:
    os.makedirs(out, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".identify-check.", dir=out)
    os.close(fd)
    os.unlink(tmp)


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


def main(argv: Sequence[str] | None = None) -> int:
    prog = "python -m gimbal_agents.identify_disturbance"
    ap = argparse.ArgumentParser(prog=prog, description=_args.description(__doc__), formatter_class=_args.HelpFormatter)
    ap.add_argument("--out", required=True, help="the output directory: identification.json and the figures (required)")
    ap.add_argument(
        "--plant",
        default=None,
        help="a params JSON (gg.Params.to_json) or a full plant JSON "
        "(gg.randomize.sample); default: the 'paper' preset's plant for --seed",
    )
    ap.add_argument("--seed", type=_args.seed, default=0, help="plant and sensor-noise seed (default 0)")
    ap.add_argument(
        "--duration", type=_args.float_in(0.05, 600.0, " s"), default=5.0, help="seconds per experiment (default 5)"
    )
    ap.add_argument(
        "--experiments",
        default=None,
        help="a JSON list of experiments instead of the paper's three (default: the paper's) "
        "([{'name', 'reference': {'azimuth', 'elevation'}}], gg.reference dicts in rad)",
    )
    ap.add_argument(
        "--signals",
        choices=("measured", "true"),
        default="measured",
        help="fit the measured residual on the measured state (the paper's, default) or the true ones",
    )
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    _args.add_debug(ap)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()

    def fail(code: int, e: BaseException | str) -> int:
        print(f"{prog}: error: {_one_line(e) if isinstance(e, BaseException) else e}", file=sys.stderr)
        return code

    try:
        _check_writable(args.out)
    except OSError as e:
        return fail(2, f"--out {args.out!r} is not a writable directory ({_one_line(e)})")
    try:
        plant, described = (None, None) if args.plant is None else plant_from_file(args.plant, args.seed)
        if described is not None:
            described = {
                "source": f"--plant {described['plant_file']} ({described['plant_file_kind']} file, "
                f"randomization '{described['randomization']}', seed {args.seed})",
                **described,
            }
        experiments = PAPER_EXPERIMENTS if args.experiments is None else tuple(load_experiments(args.experiments))
    except ValueError as e:
        return fail(2, e)
    try:
        result, runs = identify_with_traces(
            plant,
            experiments,
            args.duration,
            args.seed,
            signals=args.signals,
            progress=not args.no_progress,
            plant_description=described,
        )
        pngs = {} if args.no_plots else figures(result, runs)
    except (ValueError, ArithmeticError) as e:
        return fail(1, e)
    try:
        files = []
        for name, data in pngs.items():
            atomic.write_bytes(os.path.join(args.out, name), data)
            files.append(name)
        result["files"] = ["identification.json", *files]
        result["wall_time_s"] = time.perf_counter() - t0
        path = os.path.join(args.out, "identification.json")
        write_json(result, path)
    except OSError as e:
        return fail(1, f"cannot write the results into {args.out!r} ({_one_line(e)})")
    print(
        f"Eqn 14 identified on {result['plant']['source']} from {', '.join(e.name for e in experiments)}: "
        f"rank {result['fit']['rank']}, condition number {result['fit']['cond']:.3g}"
    )
    print(table_i_markdown(result))
    ho = result["held_out"]
    if ho:
        for a in AXES:
            print(
                f"held-out {ho['name']} {a}: true disturbance RMS {ho[a]['true_disturbance_rms']:.4g} N m, "
                f"model error RMS {ho[a]['model_error_rms']:.4g} N m "
                f"(variance explained {ho[a]['variance_explained']:.3f})"
            )
    print(f"wrote {path}" + (f" and {len(files)} figures" if files else "") + f" in {result['wall_time_s']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(_args.run_main("python -m gimbal_agents.identify_disturbance", main))
