"""Least squares of Eqns 15-17 (``A k = b`` per axis), the regression's rank and conditioning, the
plant's true coefficients, and the measures of a coefficient set on an experiment's data
(held-out metrics, R^2, the cross-application of Fig. 12)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gimbal_gym.plantfile import PLANT_KEYS

from .basis import AXES, BASIS, N_TERMS, PAPER_COEFFICIENTS, regressors, term_label
from .errors import IdentificationError
from .plant import IDEAL
from .runs import Run

__all__ = [
    "RCOND",
    "Fit",
    "apply",
    "fit_runs",
    "held_out_metrics",
    "motion_rank",
    "num",
    "r2",
    "rms",
    "solve",
    "true_coefficients",
    "true_vs_fit",
]

RCOND = 1e-10
"""Singular values of the column-scaled ``A`` below ``RCOND`` times the largest count as zero."""


def num(v: float) -> float | None:
    """``v`` as a float, or None when it is not finite (JSON has no inf)."""
    return float(v) if math.isfinite(v) else None


def rms(x: np.ndarray) -> np.ndarray:
    """The root mean square over the first axis."""
    return np.sqrt(np.mean(np.square(x), axis=0))


def r2(pred: np.ndarray, data: np.ndarray) -> list[float | None]:
    """Per column, the coefficient of determination of ``pred`` on ``data`` ((N, 2) each):
    ``1 - SSE / SST`` with ``SST`` the sum of squares about the data's mean; None where the data
    are constant."""
    sse = np.sum((pred - data) ** 2, axis=0)
    sst = np.sum((data - np.mean(data, axis=0)) ** 2, axis=0)
    return [float(1.0 - e / s) if s > 0 else None for e, s in zip(sse, sst)]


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
            "cond": num(self.cond),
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
            unexcited = [term_label(int(i)) for i in np.flatnonzero(zero)]
        else:  # the terms that dominate the dropped directions
            weight = (vt[~keep] ** 2).sum(axis=0)
            unexcited = [term_label(int(i)) for i in np.argsort(-weight)[: a.shape[1] - rank]]
    res = np.sqrt(np.mean((a @ k - b) ** 2, axis=0)) if a.shape[0] else np.full(b.shape[1], math.nan)
    return Fit(k, rank, cond, rcond, s, res, int(a.shape[0]), unexcited)


def fit_runs(runs: Sequence[Run], signals: str = "measured", rcond: float = RCOND) -> Fit:
    """The least-squares fit of Eqn 14 on the stacked samples of ``runs``."""
    xs, bs = zip(*(r.signals(signals) for r in runs))
    return solve(regressors(np.vstack(xs)), np.vstack(bs), rcond)


def motion_rank(x: np.ndarray, rcond: float = RCOND) -> int:
    """The numerical rank of the (column-scaled) regressors of the states ``x`` (N, 4)."""
    a = regressors(x)
    scale = np.linalg.norm(a, axis=0)
    if not scale.any():
        return 0
    s = np.linalg.svd(a[:, scale > 0] / scale[scale > 0], compute_uv=False)
    return int((s > rcond * s[0]).sum())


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
    k[N_TERMS - 1] += np.asarray(d["constant"], dtype=np.float64)
    k += 0.0  # no negative zeros
    exact = (
        {k2: v for k2, v in plant.items() if k2 not in PLANT_KEYS} == IDEAL.to_dict()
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


def true_vs_fit(k_true: np.ndarray, k_fit: np.ndarray, a: np.ndarray) -> dict[str, list[dict[str, Any]]]:
    """Per axis, the terms of the true polynomial (largest first) with the fitted coefficient and
    the RMS of each term's contribution ``k_j A_j`` over the regressors ``a`` (N m)."""
    reg_rms = rms(a)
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


def held_out_metrics(run: Run, fit: Fit, singles: Mapping[str, Fit] | None = None) -> dict[str, Any]:
    """How ``fit`` (fitted on the measured state) does on ``run``, an experiment it was not fitted
    on: against the true residual (the effective disturbance) and the measured one; ``r2`` its
    R^2 on the measured residual and ``single_r2`` that of each of ``singles``' coefficient sets."""
    pred = fit.predict(run.measured)
    true = run.delta_u_true
    err = pred - true
    var = np.var(true, axis=0)
    e = run.experiment
    out: dict[str, Any] = {"name": e.name, "label": e.label, "reference": e.reference}
    for i, axis in enumerate(AXES):
        out[axis] = {
            "true_disturbance_rms": float(rms(true[:, i])),
            "model_error_rms": float(rms(err[:, i])),
            "variance_explained": float(1.0 - np.mean(err[:, i] ** 2) / var[i]) if var[i] > 0 else None,
            "measured_residual_rms": float(rms(run.t_da[:, i])),
            "model_error_vs_measured_rms": float(rms(pred[:, i] - run.t_da[:, i])),
            "sensing_error_rms": float(rms(run.t_da[:, i] - true[:, i])),
            "plant_disturbance_rms": float(rms(run.disturbance[:, i])),
        }
    out["r2"] = dict(zip(AXES, r2(pred, run.t_da)))
    if singles is not None:
        out["single_r2"] = {name: dict(zip(AXES, r2(f.predict(run.measured), run.t_da))) for name, f in singles.items()}
    out["definitions"] = (
        "true_disturbance_rms: RMS of the true residual delta_u_true (the effective disturbance, N m); "
        "model_error_rms: RMS of the fitted model (on the measured state) minus it; variance_explained: "
        "1 - model_error^2 / its variance; sensing_error_rms: RMS of the measured residual minus the true one; "
        "r2: 1 - SSE/SST of the joint fit on the measured residual (SST about its mean); single_r2: the same "
        "for each single data set's coefficients"
    )
    return out


def apply(fit: Fit, run: Run) -> dict[str, Any]:
    """``fit``'s coefficients applied to ``run``'s measured data (Fig. 12): per axis the RMS of
    the measured residual (``real_rms``), of the estimate minus it (``error_rms``, N m) and R^2."""
    pred = fit.predict(run.measured)
    scores = r2(pred, run.t_da)
    out = {}
    for i, axis in enumerate(AXES):
        real = run.t_da[:, i]
        out[axis] = {"real_rms": float(rms(real)), "error_rms": float(rms(pred[:, i] - real)), "r2": scores[i]}
    return out
