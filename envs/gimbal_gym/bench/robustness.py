"""The robustness suite: every controller on held-out randomized plants and on sweeps of single
plant parameters.

    gimbal-gym bench --suite robustness --controllers pid,adrc,inverse,sb3:runs/ppo/model.zip --out out/
    gimbal-gym bench --suite robustness --plants 10 --sweep cog_offset_mm=0,1,2 --sweep friction_scale --out out/

1. **Held-out plants**: ``plants`` (K) plants sampled from ``randomization`` (default ``wide``)
   with seeds ``heldout_seed, heldout_seed + 1, ...`` (default 900000: no training front end
   uses these seeds by default; the plant of seed s is the one sampled for ``(s, 0, 0)``).
2. **Parameter sweeps**, each on the ``sweep_base`` plant (default ``paper``: the nominal gimbal
   with Eqns 18-19) with one parameter set to each value in turn:

   | sweep | parameter | default values |
   |---|---|---|
   | ``cog_offset_mm`` | both gimbals' CoGs moved along their x axes (``r_Ga_a[0]``, ``r_Gm_m[0]``), mm | 0, 1, 2, 3, 4, 5 |
   | ``friction_scale`` | static Stribeck friction on both axes, ``scale`` x (viscous 0.005 N m s/rad, Coulomb 0.01 N m, stiction 0.0125 N m; Stribeck velocity 0.03 rad/s): the midpoints of ``wide``'s ranges | 0.5, 0.75, 1, 1.5, 2 |
   | ``base_rate_rms`` | band-limited (0.1-2 Hz) host-vehicle body rates, RMS per axis, rad/s | 0, 0.1, 0.2, 0.3, 0.4 |
   | ``disturbance_scale`` | the scale of Eqns 18-19 (``paper_scale``) | 0, 0.5, 1, 1.5, 2 |

Cases: Reference Sets 1, 3 and 5 by default (``cases``; any of the paper suite's, run and
reported in the paper's order). Every run goes through the same runners as the paper suite
(:mod:`gimbal_gym.policies`, :func:`gimbal_gym.make_runners`), so the numbers are
comparable with it: ``regime`` and ``controller_configs`` build the controllers as there.
Writes ``robustness.json`` (the ``regime`` and the controllers' effective configurations, every
row, the plants of each sweep point, and the curves: mean over the cases of each metric against
the parameter) and PNG plots (``robustness_<sweep>.png``, ``robustness_heldout.png``), each file
atomically.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import gimbal_gym as gg
from gimbal_gym import atomic

from .paper import CASE_ORDER, in_case_order, paper_cases
from .report import _fmt, save_figure
from .runners import AXES, HELDOUT_SEED, Job, Runner, SuiteRunners, load_spec

__all__ = ["DEFAULT_CASES", "SWEEPS", "Sweep", "parse_sweep", "run_robustness", "sweep_spec"]

DEFAULT_CASES = ("set1", "set3", "set5")
DEFAULT_HELDOUT_SEED = HELDOUT_SEED  # gimbal_gym.bench.runners: one constant for every held-out plant
METRICS = ("mean_abs_error_deg", "peak_error_deg", "rms_error_deg", "effort_rms_nm")


@dataclass(frozen=True)
class Sweep:
    """One parameter sweep: ``apply(spec_dict, value)`` edits a spec dict in place."""

    name: str
    label: str
    values: tuple[float, ...]
    apply: Callable[[dict[str, Any], float], None]


def _cog(d: dict[str, Any], mm: float) -> None:
    n = d["nominal"]
    n["r_Ga_a"][0] += mm * 1e-3
    n["r_Gm_m"][0] += mm * 1e-3


def _friction(d: dict[str, Any], scale: float) -> None:
    if not (np.isfinite(scale) and scale >= 0):
        raise ValueError(f"friction_scale must be finite and >= 0, got {scale}")
    d["disturbance"].update(
        friction="static", viscous=0.005 * scale, coulomb=0.01 * scale, stiction_ratio=1.25, stribeck_velocity=0.03
    )


def _base(d: dict[str, Any], rms: float) -> None:
    if not (np.isfinite(rms) and rms >= 0):
        raise ValueError(f"base_rate_rms must be finite and >= 0, got {rms}")
    d["base_motion"].update(kind="band_limited", rate_rms=rms, acc_rms=0.0, tilt=0.0, f_low=0.1, f_high=2.0)


def _disturbance(d: dict[str, Any], scale: float) -> None:
    if not (np.isfinite(scale) and scale >= 0):
        raise ValueError(f"disturbance_scale must be finite and >= 0, got {scale}")
    d["disturbance"]["paper_scale"] = scale


SWEEPS: dict[str, Sweep] = {
    s.name: s
    for s in (
        Sweep("cog_offset_mm", "CoG offset along x of both gimbals (mm)", (0.0, 1.0, 2.0, 3.0, 4.0, 5.0), _cog),
        Sweep("friction_scale", "static friction scale (x wide's midpoints)", (0.5, 0.75, 1.0, 1.5, 2.0), _friction),
        Sweep("base_rate_rms", "base body-rate RMS per axis (rad/s)", (0.0, 0.1, 0.2, 0.3, 0.4), _base),
        Sweep("disturbance_scale", "Eqns 18-19 scale", (0.0, 0.5, 1.0, 1.5, 2.0), _disturbance),
    )
}


def sweep_spec(base: gg.RandomizationSpec, sweep: str, value: float) -> gg.RandomizationSpec:
    """``base`` with the parameter of ``sweep`` set to ``value`` (validated by the core)."""
    if sweep not in SWEEPS:
        raise ValueError(f"unknown sweep {sweep!r}; available: {', '.join(SWEEPS)}")
    d = copy.deepcopy(base.to_dict())
    SWEEPS[sweep].apply(d, float(value))
    return gg.RandomizationSpec.from_dict(d)


def parse_sweep(text: str) -> tuple[str, tuple[float, ...]]:
    """``"name"`` (default values) or ``"name=v1,v2,..."``."""
    name, sep, vals = text.partition("=")
    name = name.strip()
    if name not in SWEEPS:
        raise ValueError(f"unknown sweep {name!r}; available: {', '.join(SWEEPS)}")
    if not sep:
        return name, SWEEPS[name].values
    try:
        values = tuple(float(v) for v in vals.split(",") if v.strip())
    except ValueError as e:
        raise ValueError(f"--sweep {text!r}: values must be numbers ({e})") from e
    if not values or not all(np.isfinite(values)):
        raise ValueError(f"--sweep {text!r}: give at least one finite value")
    if len(set(values)) != len(values):
        raise ValueError(f"--sweep {text!r}: repeated values")
    return name, values


def _summary(rows: list[dict[str, Any]], names: Sequence[str], key: Callable[[dict[str, Any]], Any]) -> dict[str, Any]:
    """``{controller: {metric: {axis: {group: mean over the group's rows}}, "diverged_runs":
    {group: count}}}``. A group in which any run diverged has no mean (null): a mean over the
    survivors would not be comparable with the other groups."""
    out: dict[str, Any] = {}
    for n in names:
        per: dict[str, Any] = {}
        for m in METRICS:
            per[m] = {}
            for axis in AXES:
                groups: dict[Any, list[float | None]] = {}
                for r in rows:
                    if r["controller"] == n and r["axis"] == axis:
                        groups.setdefault(key(r), []).append(r.get(m))
                per[m][axis] = {
                    str(g): (
                        None if not v or any(x is None for x in v) else float(np.mean([x for x in v if x is not None]))
                    )
                    for g, v in groups.items()
                }
        diverged: dict[str, int] = {}
        for r in rows:
            if r["controller"] == n and r["axis"] == "azimuth":
                diverged[str(key(r))] = diverged.get(str(key(r)), 0) + int(bool(r.get("diverged")))
        per["diverged_runs"] = diverged
        out[n] = per
    return out


def _named(option: str, f: Any, *args: Any) -> Any:
    """``f(*args)``, its ValueError naming the command-line ``option`` it came from."""
    try:
        return f(*args)
    except ValueError as e:
        raise ValueError(f"{option}: {e}") from e


def run_robustness(
    controllers: Sequence[str | Runner],
    randomization: str | None = "wide",
    plants: int = 5,
    heldout_seed: int = DEFAULT_HELDOUT_SEED,
    sweeps: Sequence[tuple[str, Sequence[float]]] | None = None,
    sweep_base: str = "paper",
    cases: Sequence[str] = DEFAULT_CASES,
    progress: bool = True,
    regime: str = "tuned",
    controller_configs: Mapping[str, Mapping[str, Any]] | None = None,
    workers: int = 1,
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Run the robustness suite; returns the ``robustness.json`` content. ``regime`` ("tuned" or
    "paper") and ``controller_configs`` (``{name: partial configuration}``) build the
    controllers as in :func:`gimbal_gym.run_suite`. Every (controller, plant, case) run of the
    held-out plants and of every sweep value is one job: ``workers`` > 1 or ``ray_address`` runs
    them in parallel (:func:`gimbal_gym.bench.runners.run_jobs`), with the serial run's results."""
    if plants < 0:
        raise ValueError(f"--plants must be >= 0, got {plants}")
    if heldout_seed < 0:
        raise ValueError(f"--heldout-seed must be >= 0, got {heldout_seed}")
    sweeps = [(n, SWEEPS[n].values) for n in SWEEPS] if sweeps is None else list(sweeps)
    for name, _ in sweeps:
        if name not in SWEEPS:
            raise ValueError(f"unknown sweep {name!r}; available: {', '.join(SWEEPS)}")
    if len({n for n, _ in sweeps}) != len(sweeps):
        raise ValueError("a sweep is given twice; give all its values in one --sweep NAME=V1,V2,...")
    if heldout_seed + plants > 2**63:
        raise ValueError(f"--heldout-seed + --plants must stay below 2^63, got {heldout_seed} + {plants}")
    unknown = [c for c in cases if c not in CASE_ORDER]
    if unknown or not cases:
        raise ValueError(f"unknown case(s) {', '.join(unknown) or '(none given)'}; available: {', '.join(CASE_ORDER)}")
    cases = in_case_order(cases)
    if regime not in gg.controllers.REGIMES:
        raise ValueError(f"unknown regime {regime!r}; expected {' or '.join(gg.controllers.REGIMES)}")
    suite_runners = SuiteRunners(controllers, regime, controller_configs)
    names = list(suite_runners.runners)
    run_cases = [c for c in paper_cases() if c.name in cases]
    out: dict[str, Any] = {
        "suite": "robustness",
        "regime": regime,
        "controllers": names,
        "controller_configs": suite_runners.configs(),
        "controller_sources": suite_runners.sources(),
        "cases": list(cases),
    }
    specs: dict[str, gg.RandomizationSpec] = {}
    jobs: list[Job] = []
    seeds = [heldout_seed + k for k in range(plants)]
    if plants:
        specs["heldout"], described = _named("--randomization", load_spec, randomization, None)
        jobs += [Job(n, c, s, "heldout") for n in names for s in seeds for c in run_cases]
    base, _ = _named("--sweep-base", load_spec, sweep_base, None)
    for name, values in sweeps:
        for k, v in enumerate(values):
            specs[f"{name}#{k}"] = _named(f"--sweep {name}={v:g}", sweep_spec, base, name, v)
            jobs += [Job(n, c, 0, f"{name}#{k}") for n in names for c in run_cases]
    rows_of: dict[str, list[dict[str, Any]]] = {}
    for job, job_rows, _ in suite_runners.rows(specs, jobs, False, workers, ray_address, progress):
        rows_of.setdefault(job.spec, []).extend(job_rows)
    if plants:
        heldout_rows = rows_of["heldout"]
        out["heldout"] = {
            "randomization": described["randomization"],
            "seeds": seeds,
            "plants": [specs["heldout"].sample(s) for s in seeds],
            "rows": heldout_rows,
            "summary": _summary(heldout_rows, names, lambda r: r["reference"]),
        }
    out["sweep_base"] = sweep_base
    out["sweeps"] = {}
    for name, values in sweeps:
        rows: list[dict[str, Any]] = []
        plants_of: list[dict[str, Any]] = []
        for k, v in enumerate(values):
            plants_of.append(specs[f"{name}#{k}"].sample(0))
            rows.extend({**r, "value": float(v)} for r in rows_of[f"{name}#{k}"])
        out["sweeps"][name] = {
            "label": SWEEPS[name].label,
            "values": [float(v) for v in values],
            "plants": plants_of,
            "rows": rows,
            "curves": _summary(rows, names, lambda r: r["value"]),
        }
    return out


def _curve(summary: Mapping[str, Any], name: str, metric: str, axis: str, keys: Sequence[str]) -> list[float]:
    vals = summary[name][metric][axis]
    return [np.nan if vals.get(k) is None else vals[k] for k in keys]


def markdown(results: Mapping[str, Any]) -> str:
    """Tables: held-out mean errors per case and the mean error against each swept parameter."""
    names = results["controllers"]
    lines: list[str] = []
    if "heldout" in results:
        h = results["heldout"]
        lines.append(
            f"\n**Held-out plants ({len(h['seeds'])} from '{h['randomization']}', seeds {h['seeds'][0]}..{h['seeds'][-1]}): mean absolute error (deg), mean ± std over plants**\n"
        )
        lines.append("| case | axis | " + " | ".join(names) + " |")
        lines.append("|---|---|" + "---|" * len(names))
        for case in results["cases"]:
            for axis in AXES:
                cells = [
                    _fmt(
                        [
                            r["mean_abs_error_deg"]
                            for r in h["rows"]
                            if r["reference"] == case and r["axis"] == axis and r["controller"] == n
                        ]
                    )
                    for n in names
                ]
                lines.append(f"| {case} | {axis} | " + " | ".join(cells) + " |")
    for sname, sw in results.get("sweeps", {}).items():
        keys = [str(v) for v in sw["values"]]
        lines.append(
            f"\n**Sweep {sname}: {sw['label']}; mean absolute error (deg), mean over {', '.join(results['cases'])}**\n"
        )
        lines.append("| controller | axis | " + " | ".join(f"{v:g}" for v in sw["values"]) + " |")
        lines.append("|---|---|" + "---|" * len(keys))
        for n in names:
            div = sw["curves"][n]["diverged_runs"]
            for axis in AXES:
                vals = _curve(sw["curves"], n, "mean_abs_error_deg", axis, keys)
                lines.append(
                    f"| {n} | {axis} | "
                    + " | ".join(
                        f"diverged ({div.get(k, 0)} of {len(results['cases'])})" if np.isnan(v) else f"{v:.3g}"
                        for v, k in zip(vals, keys)
                    )
                    + " |"
                )
    return "\n".join(lines)


def write_plots(results: Mapping[str, Any], out: str) -> list[str]:
    """One PNG per sweep (mean and peak error against the parameter, per axis) and one of the
    held-out plants (mean error per case)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = results["controllers"]
    files: list[str] = []
    for sname, sw in results.get("sweeps", {}).items():
        keys = [str(v) for v in sw["values"]]
        fig, axs = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
        for j, axis in enumerate(AXES):
            for i, metric in enumerate(("mean_abs_error_deg", "peak_error_deg")):
                curves = [_curve(sw["curves"], n, metric, axis, keys) for n in names]
                for n, c in zip(names, curves):
                    axs[i, j].plot(sw["values"], c, "o-", label=n)
                finite = [v for c in curves for v in c if np.isfinite(v) and v > 0]
                if finite and max(finite) > 20 * min(finite):
                    axs[i, j].set_yscale("log")
                axs[i, j].set_ylabel(metric.replace("_deg", " (deg)").replace("_", " "))
                axs[i, j].grid(alpha=0.3)
            axs[0, j].set_title(axis)
            axs[1, j].set_xlabel(sw["label"])
        axs[0, 0].legend(fontsize=8)
        fig.suptitle(f"Robustness: {sname} (mean over {', '.join(results['cases'])})")
        path = os.path.join(out, f"robustness_{sname}.png")
        save_figure(fig, path)
        files.append(path)
    if "heldout" in results:
        h = results["heldout"]
        fig, axs = plt.subplots(1, 2, figsize=(10, 4))
        width = 0.8 / max(len(names), 1)
        for j, axis in enumerate(AXES):
            drawn: list[float] = []
            for k, n in enumerate(names):
                # the summary's means: none for a case in which a plant diverged (as the JSON),
                # marked where the bar would be, not a mean over the plants that survived
                vals = _curve(h["summary"], n, "mean_abs_error_deg", axis, list(results["cases"]))
                x = np.arange(len(vals)) + k * width
                axs[j].bar(x, vals, width, label=n)
                drawn += [v for v in vals if np.isfinite(v) and v > 0]
                for xi, c in zip(x, results["cases"]):  # (a case with a diverged plant has no mean)
                    lost = h["summary"][n]["diverged_runs"].get(c, 0)
                    if lost:
                        where = ("data", "axes fraction")
                        axs[j].annotate(
                            f"{n}: {lost} diverged", (xi, 0.03), xycoords=where, rotation=90, ha="center", fontsize=7
                        )
            axs[j].set_xticks(np.arange(len(results["cases"])) + 0.4 - width / 2, results["cases"])
            axs[j].set_xlim(-width / 2 - 0.1, len(results["cases"]) - 1 + (len(names) - 0.5) * width + 0.1)
            axs[j].set_title(f"{axis}: held-out '{h['randomization']}' plants")
            axs[j].set_ylabel("mean abs error (deg)")
            if drawn:  # (no bar when every controller diverged on some plant of each case)
                axs[j].set_yscale("log")
            axs[j].grid(alpha=0.3, axis="y")
        axs[0].legend(fontsize=8)
        path = os.path.join(out, "robustness_heldout.png")
        save_figure(fig, path)
        files.append(path)
    return files


def save(results: Mapping[str, Any], out: str) -> str:
    """Write ``robustness.json`` to the directory ``out`` (created if missing), atomically."""
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "robustness.json")
    atomic.write_json(path, results)
    return path
