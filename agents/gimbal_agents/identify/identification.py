"""The whole identification (Sec. III-B): run the experiments open or closed loop, fit Eqn 14
jointly and per data set, and measure the fits (Table I, Fig. 12, the held-out experiment)."""

from __future__ import annotations

import inspect
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ParamSpec, TypeVar

import numpy as np

from .basis import AXES, BASIS, N_TERMS, regressors
from .errors import DivergenceError, IdentificationError
from .experiments import HELD_OUT, PAPER_EXPERIMENTS, Experiment, check_excitation
from .fit import RCOND, Fit, apply, fit_runs, held_out_metrics, motion_rank, num, rms, true_coefficients, true_vs_fit
from .plant import default_plant, prepare_plant
from .runs import Run, closed_loop_controller, run_experiment

__all__ = ["LOOP_MODES", "PAPER_TABLE_I", "identify", "identify_with_traces", "table_i", "table_i_markdown"]

LOOP_MODES = ("open", "closed", "auto")
"""``loop=`` of :func:`identify`: open loop (Fig. 10), closed loop (a PID in the loop), or open
loop unless an experiment diverges there, then closed loop for every experiment (the default)."""

PAPER_TABLE_I = {"(1)": (0.036, -0.094), "(2)": (2.201, -10.944), "(3)": (0.281, 3.895)}
"""Table I: ``(k1_a [N m s/rad], k37_a [N m])`` identified from the paper's data sets."""


_P = ParamSpec("_P")
_R = TypeVar("_R")


def _parameters_of(f: Callable[_P, Any]) -> Callable[[Callable[..., _R]], Callable[_P, _R]]:
    """Give the decorated function, which passes its arguments on to ``f``, ``f``'s parameters:
    for type checkers and for ``help`` (its own return annotation stays)."""

    def decorate(g: Callable[..., _R]) -> Callable[_P, _R]:
        own = inspect.signature(g).return_annotation
        g.__signature__ = inspect.signature(f).replace(return_annotation=own)  # type: ignore[attr-defined]
        return g

    return decorate


def _run_all(
    cfg: dict[str, Any],
    todo: Sequence[Experiment],
    duration: float,
    seed: int,
    loop: str,
    controller: Any,
    progress: bool,
) -> tuple[dict[str, Run], str, str]:
    """Every experiment of ``todo`` run in the ``loop`` mode: the runs, the loop that ran them
    ("open" or "closed") and why."""
    from tqdm import tqdm

    def run_each(mode: str, bar: Any) -> dict[str, Run]:
        runs: dict[str, Run] = {}
        bar.reset()
        for i, exp in enumerate(todo):
            bar.set_postfix_str(f"{exp.name}, {mode} loop")
            runs[exp.name] = run_experiment(
                cfg, exp, duration, seed=seed, env_index=i, loop=mode, controller=controller
            )
            bar.update()
        return runs

    with tqdm(total=len(todo), desc="identify", unit="run", disable=not progress, file=sys.stderr) as bar:
        if loop == "closed":
            return run_each("closed", bar), "closed", "closed loop was asked for (loop='closed')"
        try:
            runs = run_each("open", bar)
        except DivergenceError as e:
            if loop == "open":
                raise IdentificationError(
                    f"{e}; the open loop cannot identify this plant: identify it closed loop (--loop closed or auto)"
                ) from None
            reason = f"auto: {e}; so every experiment ran closed loop, with " + (
                "the paper regime's PID" if controller is None else "the given controller"
            )
            try:
                return run_each("closed", bar), "closed", reason
            except DivergenceError as closed:
                raise IdentificationError(f"{closed}; open loop too: {e}") from None
    why = "open loop was asked for (loop='open')" if loop == "open" else "auto: no experiment diverges open loop"
    return runs, "open", why


def _table_i_rows(
    experiments: Sequence[Experiment], per: Mapping[str, Fit], k_true: np.ndarray | None
) -> list[dict[str, Any]]:
    paper_default = [e.reference for e in experiments] == [e.reference for e in PAPER_EXPERIMENTS]
    rows = []
    for e in experiments:
        f = per[e.name]
        row: dict[str, Any] = {
            "experiment": e.name,
            "k1_a": float(f.coefficients[0, 0]),
            "k37_a": float(f.coefficients[N_TERMS - 1, 0]),
            "rank": f.rank,
            "cond": num(f.cond),
        }
        if paper_default:
            row["paper_k1_a"], row["paper_k37_a"] = PAPER_TABLE_I[e.name]
        if k_true is not None:
            row["true_k1_a"], row["true_k37_a"] = float(k_true[0, 0]), float(k_true[N_TERMS - 1, 0])
        rows.append(row)
    return rows


def _cross_application(
    experiments: Sequence[Experiment], per: Mapping[str, Fit], runs: Mapping[str, Run]
) -> dict[str, Any]:
    cross: dict[str, Any] = {}
    if len(experiments) >= 2:
        e1, e2 = experiments[0].name, experiments[1].name
        cross["fig12"] = [{"coefficients_from": src, "applied_to": e1, **apply(per[src], runs[e1])} for src in (e1, e2)]
    n = len(experiments)
    rel: dict[str, list[list[float | None]]] = {a: [[None] * n for _ in range(n)] for a in AXES}
    r2: dict[str, list[list[float | None]]] = {a: [[None] * n for _ in range(n)] for a in AXES}
    for i, src in enumerate(experiments):
        for j, dst in enumerate(experiments):
            m = apply(per[src.name], runs[dst.name])
            for a in AXES:
                rel[a][i][j] = m[a]["error_rms"] / m[a]["real_rms"] if m[a]["real_rms"] > 0 else None
                r2[a][i][j] = m[a]["r2"]
    cross["relative_error"] = rel
    cross["r2"] = r2
    cross["definitions"] = (
        "fig12: the coefficient set of one experiment applied to the measured data of another; real_rms is the RMS "
        "of the measured T_da, error_rms that of estimate minus T_da (N m), r2 = 1 - SSE/SST (SST about the mean "
        "of T_da). relative_error[a][i][j]: error_rms / real_rms of set i applied to experiment j; r2[a][i][j]: "
        "its R^2 (the diagonal is each set's own fit)"
    )
    return cross


def _fig11_magnitudes(run: Run) -> dict[str, Any]:
    return {
        "experiment": run.experiment.name,
        "T_ac_peak_nm": float(np.max(np.abs(run.u_d[:, 0]))),
        "T_ma_peak_nm": float(np.max(np.abs(run.t_ma[:, 0]))),
        "T_da_rms_nm": float(rms(run.t_da[:, 0])),
        "T_da_peak_nm": float(np.max(np.abs(run.t_da[:, 0]))),
    }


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
    loop: str = "auto",
    controller: Any = None,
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
    if signals not in ("measured", "true"):
        raise ValueError(f"signals must be 'measured' or 'true', got {signals!r}")
    if loop not in LOOP_MODES:
        raise ValueError(f"loop must be one of {', '.join(LOOP_MODES)}, got {loop!r}")
    if plant is None:
        plant = default_plant(seed)
        source: dict[str, Any] = {"source": f"randomization 'paper', seed {seed}"}
    else:
        source = {"source": "given plant", **(plant_description or {})}
    cfg, notes = prepare_plant(plant)
    check_excitation(experiments, duration, float(cfg["options"]["control_dt"]))

    todo = [*experiments, *([held_out] if held_out else [])]
    runs, ran, loop_reason = _run_all(cfg, todo, duration, seed, loop, controller, progress)
    fitted = [runs[e.name] for e in experiments]
    joint = fit_runs(fitted, signals, rcond)
    if joint.rank < N_TERMS:
        what = ", ".join(joint.unexcited[:6]) + (", ..." if len(joint.unexcited) > 6 else "")
        raise IdentificationError(
            f"singular regression: rank {joint.rank} of {N_TERMS} at rcond {rcond:g} (condition number "
            f"{joint.cond:.3g}); the {signals} {ran}-loop motion does not excite {what}"
        )
    per = {e.name: fit_runs([runs[e.name]], signals, rcond) for e in experiments}
    held = held_out_metrics(runs[held_out.name], joint, per) if held_out else None
    explained = [held[a]["variance_explained"] for a in AXES] if held else []
    if held_out and any(v is not None and v < 0.5 for v in explained):
        notes.append(
            "the joint fit explains less than half of the true disturbance's variance on the held-out "
            f"experiment {held_out.name}: it does not generalize (condition number {joint.cond:.3g})"
        )
    if ran == "closed":
        notes.append(
            f"identified closed loop: the regression is worse conditioned than open loop (condition number "
            f"{joint.cond:.3g}), so the sensing chain's and the motors' errors weigh more in the fit"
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
                "commanded_motion_rank": motion_rank(r.commanded, rcond),
                "measured_motion_rank": motion_rank(r.signals(signals)[0], rcond),
                "fit": per[e.name].to_dict(),
            }
        )
    settings: dict[str, Any] = {
        "duration_s": duration,
        "seed": seed,
        "signals": signals,
        "rcond": rcond,
        "control_dt": cfg["options"]["control_dt"],
        "loop": ran,
        "loop_reason": loop_reason,
        "loop_requested": loop,
        "open_loop": ran == "open",
        "initial_state": "the commanded state at t = 0",
        "ideal_model": "gg.Params.default().ideal(), consistent formulation, static level base",
        "regressors_on": f"the {signals} state",
    }
    if ran == "closed":
        ctrl = controller if controller is not None else closed_loop_controller()
        settings["controller"] = {
            "description": "the paper regime's cascaded PID (gg.controllers.PID(regime='paper'))"
            if controller is None
            else f"the given controller ({type(controller).__name__})",
            "config": ctrl.config,
        }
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
        else true_vs_fit(k_true, joint.coefficients, regressors(np.vstack([r.signals(signals)[0] for r in fitted]))),
        "experiments": exps_out,
        "table_i": _table_i_rows(experiments, per, k_true),
        "held_out": held,
        "cross_application": _cross_application(experiments, per, runs),
        "fig11_magnitudes": _fig11_magnitudes(runs[experiments[0].name]),
        "plant": {**source, "config": cfg},
        "settings": settings,
        "notes": notes,
        "wall_time_s": time.perf_counter() - t0,
    }
    return result, runs


@_parameters_of(identify_with_traces)
def identify(*args: Any, **kwargs: Any) -> dict[str, Any]:
    """Identify Eqn 14 on ``plant`` (a full plant dict; default the ``paper`` preset's plant for
    ``seed``) from ``experiments``, each run for ``duration`` s, and return the JSON-able report
    described in the package docstring (the parameters are :func:`identify_with_traces`').

    ``loop`` is ``"open"`` (Fig. 10), ``"closed"`` (``controller`` in the loop, default the
    ``paper`` regime's PID) or ``"auto"`` (the default: open loop, and closed loop for every
    experiment when one diverges open loop). ``signals="measured"`` (the paper's) fits the
    measured residual on the measured state; ``"true"`` the true residual on the true state
    (simulation only: the backward difference of the measured rates is not the exact
    acceleration). ``held_out`` is run and evaluated but not fitted. Raises
    ``IdentificationError`` (a ``ValueError``) when the disturbance cannot be identified and
    ``ValueError`` for bad arguments."""
    return identify_with_traces(*args, **kwargs)[0]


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
