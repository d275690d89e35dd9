"""Sec. IV-B: PID, PID + NN, ADRC and the inverse-model controller on Reference Sets 1-5 (5 deg
azimuth sine and elevation cosine at 1-5 Hz, 3 s each): Tables II-III (percent decrease of the
azimuth's mean tracking and peak errors with respect to the PID, positive = better) and Fig. 23
(the errors against the frequency).

The runs are ``gimbal_gym.bench.run_suite``'s (the benchmark suite's metrics over the whole run),
one suite per regime, each controller from the regime's preset, PID + NN with the regime's ``main``
network. The variant that says why our percentages differ: the regime's PID on the run's plant
without its disturbance torques, i.e. how much of the PID's error the disturbance causes (what a
perfect disturbance compensator could remove).
"""

from __future__ import annotations

from typing import Any

import gimbal_gym as gg
import numpy as np
from gimbal_gym import bench
from gimbal_gym.policies import ControllerRunner

from .context import REGIMES, Context, new_figure
from .measures import tracking_deg
from .outcome import REPRODUCED, Outcome, differs, md_table
from .training import pid_nn

SETS = tuple(f"set{k}" for k in range(1, 6))
NAMES = ("pid", "pid+mlp", "adrc", "inverse")
LABELS = {"pid": "PID", "pid+mlp": "PID + NN", "adrc": "ADRC", "inverse": "Inverse Model"}
PAPER_TABLES = {
    "set1": {"pid+mlp": (44.3, 97.65), "adrc": (44.2, 88.13), "inverse": (31.54, 60.57)},
    "set5": {"pid+mlp": (14.25, 54.5), "adrc": (-246.48, 15.8), "inverse": (31.54, 60.57)},
}
"""Tables II (Set 1) and III (Set 5): (mean tracking error, peak error) percent decrease wrt. PID."""
TOLERANCE_POINTS = 10.0
"""A table cell agrees with the paper's within this many percentage points."""


def suite(ctx: Context, regime: str) -> dict[str, Any]:
    """The benchmark suite's results on Sets 1-5 for ``regime`` (computed once per run)."""

    def make() -> dict[str, Any]:
        runners: list[str | bench.Runner] = [
            "pid",
            ControllerRunner("pid+mlp", lambda: pid_nn(ctx, "main", regime)),
            "adrc",
            "inverse",
        ]
        results, _ = bench.run_suite(
            "paper", runners, spec=ctx.spec, seeds=[ctx.seed], progress=False, cases=list(SETS), regime=regime
        )
        if results.get("regime") != regime:
            raise RuntimeError(f"the suite ran in regime {results.get('regime')!r}, not {regime!r}")
        ctx.step()
        return results

    return ctx.shared(f"suite:{regime}", make)


def errors(results: dict[str, Any], axis: str = "azimuth") -> dict[str, dict[str, list[float]]]:
    """``{"mean_deg"|"peak_deg": {controller: [Set 1..5]}}`` from a suite's results."""
    out: dict[str, dict[str, list[float]]] = {"mean_deg": {}, "peak_deg": {}}
    for name in NAMES:
        rows = {r["reference"]: r for r in results["cases"] if r["controller"] == name and r["axis"] == axis}
        out["mean_deg"][name] = [rows[s]["mean_abs_error_deg"] for s in SETS]
        out["peak_deg"][name] = [rows[s]["peak_error_deg"] for s in SETS]
    return out


def improvements(results: dict[str, Any], ref: str) -> dict[str, dict[str, float | None]]:
    """The azimuth's percent decreases wrt. PID on ``ref``: ``{controller: {"mean_pct", "peak_pct"}}``."""
    imp = {
        r["controller"]: r for r in results["improvement_vs_pid"] if r["reference"] == ref and r["axis"] == "azimuth"
    }
    return {
        n: {"mean_pct": imp[n]["mean_abs_error_pct"], "peak_pct": imp[n]["peak_error_pct"]}
        for n in NAMES[1:]
        if n in imp
    }


def disturbance_share(ctx: Context, regime: str, ref_name: str) -> dict[str, float]:
    """The variant run: the regime's PID with and without the plant's disturbance torques on
    ``ref_name``; ``share_pct`` is the part of the PID's mean azimuth error the disturbance causes."""

    def make() -> dict[str, float]:
        case = next(c for c in bench.paper_cases() if c.name == ref_name)
        with_d = tracking_deg(ctx.run(ctx.controller("pid", regime), case.reference, case.duration), 0)
        without = tracking_deg(
            ctx.run_on(ctx.undisturbed_plant(), ctx.controller("pid", regime), case.reference, case.duration), 0
        )
        return {
            "pid_mean_deg": with_d["mean_abs_deg"],
            "pid_undisturbed_mean_deg": without["mean_abs_deg"],
            "share_pct": 100.0 * (1.0 - without["mean_abs_deg"] / with_d["mean_abs_deg"]),
        }

    return ctx.shared(f"share:{regime}:{ref_name}", make)


def literal(ctx: Context, ref_name: str) -> dict[str, float | None]:
    """The variant run: PID + NN with the paper-literal network (Fig. 13 as drawn), paper regime, on
    ``ref_name``: the percent decreases of the azimuth's mean and peak errors wrt. the PID."""

    def make() -> dict[str, float | None]:
        case = next(c for c in bench.paper_cases() if c.name == ref_name)
        base = tracking_deg(ctx.run(ctx.controller("pid", "paper"), case.reference, case.duration), 0)
        nn = tracking_deg(ctx.run(pid_nn(ctx, "literal", "paper"), case.reference, case.duration), 0)
        return {
            "mean_pct": float(gg.metrics.percent_decrease(base["mean_abs_deg"], nn["mean_abs_deg"])),
            "peak_pct": float(gg.metrics.percent_decrease(base["peak_deg"], nn["peak_deg"])),
        }

    return ctx.shared(f"literal:{ref_name}", make)


def _table(ctx: Context, ref: str, title: str) -> Outcome:
    ours = {regime: improvements(suite(ctx, regime), ref) for regime in REGIMES}
    paper = {n: {"mean_pct": m, "peak_pct": p} for n, (m, p) in PAPER_TABLES[ref].items()}
    share = {regime: disturbance_share(ctx, regime, ref) for regime in REGIMES}
    ctx.step()
    rows, off = [], []
    for n, (pm, pp) in PAPER_TABLES[ref].items():
        cells = [LABELS[n], f"{pm:.2f} / {pp:.2f}"]
        for regime in REGIMES:
            o = ours[regime].get(n, {})
            cells.append(f"{_pct(o.get('mean_pct'))} / {_pct(o.get('peak_pct'))}")
        rows.append(cells)
        o = ours["paper"].get(n, {})
        for what, pv in (("mean", pm), ("peak", pp)):
            v = o.get(f"{what}_pct")
            if v is None or abs(v - pv) > TOLERANCE_POINTS:
                off.append(f"{LABELS[n]} {what} {_pct(v)}% (paper {pv:g}%)")
    sh = share["paper"]
    lit = literal(ctx, ref)
    why = (
        f"measured: the paper regime's PID has {sh['pid_mean_deg']:.3f} deg mean azimuth error on {ref} with the"
        f" disturbance and {sh['pid_undisturbed_mean_deg']:.3f} deg without it, so the disturbance causes"
        f" {sh['share_pct']:.0f}% of it; compensators that cancel the disturbance (PID + NN, Inverse Model) can remove"
        f" up to that share; the paper-literal recipe's PID + NN (Fig. 13 as drawn) gives {_pct(lit['mean_pct'])} /"
        f" {_pct(lit['peak_pct'])}% (paper {PAPER_TABLES[ref]['pid+mlp'][0]:g} / {PAPER_TABLES[ref]['pid+mlp'][1]:g}%)"
    )
    if not off:
        verdict = f"{REPRODUCED}: every cell within {TOLERANCE_POINTS:g} points of the paper's (paper regime); {why}"
    else:
        verdict = differs(
            f"{len(off)} of 6 cells off by more than {TOLERANCE_POINTS:g} points: {'; '.join(off)}; {why}"
        )
    details = (
        f"{title}: azimuth, percent decrease of the mean tracking / peak error wrt. the regime's PID (positive ="
        " better), Reference Set run for 3 s (azimuth sine, elevation cosine), errors over the whole run"
        " (gimbal_gym.bench.run_suite).\n\n"
        + md_table(["controller", "paper", "ours, paper regime", "ours, tuned regime"], rows)
        + "\n\nVariant (why): the regime's PID without the plant's disturbance torques (mean azimuth error, deg):\n\n"
        + md_table(
            ["regime", "PID", "PID, no disturbance", "share the disturbance causes"],
            [
                [
                    r,
                    f"{share[r]['pid_mean_deg']:.4f}",
                    f"{share[r]['pid_undisturbed_mean_deg']:.4f}",
                    f"{share[r]['share_pct']:.1f}%",
                ]
                for r in REGIMES
            ],
        )
        + f"\n\nVariant (why): PID + NN with the paper-literal network (Fig. 13 as drawn: the training sweep only, the"
        f" true residual, the PID's torque as input; paper regime): {_pct(lit['mean_pct'])} / {_pct(lit['peak_pct'])}%."
        + (
            "\n\nThe paper's Inverse Model row is the same in Tables II and III (31.54 / 60.57), which looks like a"
            " copy of one table's row into the other."
            if ref == "set5"
            else ""
        )
    )
    out = Outcome(paper, ours, verdict, [], details, {"disturbance_share": share, "paper_literal_pid_mlp": lit})

    def line(d: dict[str, Any]) -> str:
        return "; ".join(
            f"{LABELS[n]} {_pct(d[n]['mean_pct'])} / {_pct(d[n]['peak_pct'])}" for n in NAMES[1:] if n in d
        )

    out.headline = (line(paper) + " (mean / peak %)", {r: line(ours[r]) for r in REGIMES})
    return out


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2f}"


def table2(ctx: Context) -> Outcome:
    """Table II: Reference Set 1 (5 deg @ 1 Hz)."""
    return _table(ctx, "set1", "Table II, Reference Set 1 (5° @ 1 Hz)")


def table3(ctx: Context) -> Outcome:
    """Table III: Reference Set 5 (5 deg @ 5 Hz)."""
    return _table(ctx, "set5", "Table III, Reference Set 5 (5° @ 5 Hz)")


def fig23(ctx: Context) -> Outcome:
    """Fig. 23: the azimuth's mean and peak errors of each controller over Sets 1-5."""
    ours = {regime: errors(suite(ctx, regime)) for regime in REGIMES}
    freqs = list(range(1, 6))
    fig, axs = new_figure(2, 2, (11.0, 7.0), sharex=True)
    for j, regime in enumerate(REGIMES):
        for i, key in enumerate(("mean_deg", "peak_deg")):
            for n in NAMES:
                axs[i, j].plot(freqs, ours[regime][key][n], "o-", label=LABELS[n])
            axs[i, j].set_yscale("log")
            axs[i, j].grid(alpha=0.3, which="both")
            axs[i, j].set_ylabel(("Mean tracking error" if key == "mean_deg" else "Peak error") + " (deg)")
        axs[0, j].set_title(f"{regime} regime", fontsize=9)
        axs[1, j].set_xlabel("Reference Set frequency (Hz)")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 23: azimuth mean tracking and peak errors, Reference Sets 1-5", fontsize=10)
    files = [ctx.figure("fig23_errors_vs_frequency.png", fig)]
    ctx.step()
    claims: dict[str, dict[str, Any]] = {}
    for regime in REGIMES:
        e = ours[regime]
        nn_better = [bool(e[k]["pid+mlp"][s] < e[k]["pid"][s]) for k in ("mean_deg", "peak_deg") for s in range(5)]
        adrc = np.sign(np.subtract(e["mean_deg"]["pid"], e["mean_deg"]["adrc"]))
        claims[regime] = {
            "pid_mlp_better_everywhere": all(nn_better),
            "pid_mlp_better_count": int(sum(nn_better)),
            "adrc_better_on_sets": [k + 1 for k in range(5) if adrc[k] > 0],
        }
    c = claims["paper"]
    adrc_dep = 0 < len(c["adrc_better_on_sets"]) < 5
    text = (
        f"PID + NN below the PID in {c['pid_mlp_better_count']} of 10 (set, error) pairs; ADRC better than the PID"
        f" (mean error) on sets {c['adrc_better_on_sets'] or 'none'}"
    )
    if c["pid_mlp_better_everywhere"] and adrc_dep:
        verdict = (
            f"{REPRODUCED}: {text}: PID + NN always better, ADRC input dependent (paper regime; tuned: PID + NN better"
            f" in {claims['tuned']['pid_mlp_better_count']} of 10, ADRC better on sets"
            f" {claims['tuned']['adrc_better_on_sets'] or 'none'})"
        )
    else:
        verdict = differs(text)
    rows = []
    for regime in REGIMES:
        for n in NAMES:
            rows.append(
                [regime, LABELS[n]]
                + [f"{m:.4f} / {p:.4f}" for m, p in zip(ours[regime]["mean_deg"][n], ours[regime]["peak_deg"][n])]
            )
    details = "Azimuth mean / peak tracking error (deg) per Reference Set (gimbal_gym.bench.run_suite):\n\n" + md_table(
        ["regime", "controller"] + [f"Set {k}" for k in freqs], rows
    )
    paper = {"pid_mlp_always_better": True, "adrc": "input dependent"}
    o = Outcome(paper, ours, verdict, files, details, {"claims": claims})
    o.headline = (
        "PID + NN always better than PID; ADRC input dependent",
        {
            r: f"PID + NN better in {claims[r]['pid_mlp_better_count']}/10; ADRC better on sets "
            f"{claims[r]['adrc_better_on_sets'] or 'none'}"
            for r in REGIMES
        },
    )
    return o
