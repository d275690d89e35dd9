"""Sec. IV-B: PID, PID + NN, ADRC and the Inverse Model on Reference Sets 1-5 (5 deg azimuth sine
and elevation cosine at 1-5 Hz, 3 s each): Tables II-III (percent decrease of the azimuth's mean
tracking and peak errors wrt. the PID, positive = better) and Fig. 23 (the errors against the
frequency), as the protocol's predictions over its runs (:mod:`.runs`).

Beside the cells, the numbers that say why they come out as they do: the ceiling (the member's PID
on the plant without its disturbance torques: what a perfect disturbance compensator could remove),
the ADRC's observer-bandwidth sweep, every candidate peak metric, and the two other recipes (the
paper's text taken literally, and Fig. 13 as drawn: open-loop data).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gimbal_gym as gg
import numpy as np
from gimbal_gym.reference import PAPER_TABLES

from . import protocol as proto
from .context import Context, new_figure
from .measures import tracking_deg
from .outcome import Outcome, by_cells, from_cells, judged_outcome, md_table, predictions_table, verdict
from .plots import LABELS, cells_figure
from .runs import SET_S, SETS, controller_results, controller_runs, decrease, nn_results, nn_runs
from .training import key, pid_nn


def _peak(errs: dict[str, Any], metric: str) -> float | None:
    v = errs["peak_deg"].get(metric)
    return None if v is None else float(v)


def nn_values(ctx: Context, k: int, what: str, metric: str | None = None) -> list[float | None]:
    """PID + NN's percent decrease of the azimuth's ``what`` ("mean" or "peak") on Set ``k`` over
    the NN runs."""
    metric = metric or proto.peak_metric()
    out = []
    for m, s, i in nn_runs(ctx):
        base = controller_results(ctx, m, s)["pid"]["sets"][k][0]
        v = nn_results(ctx, m, s, i)["sets"][k][0]
        out.append(
            decrease(base["mean_deg"], v["mean_deg"])
            if what == "mean"
            else decrease(_peak(base, metric), _peak(v, metric))
        )
    return out


def controller_values(ctx: Context, name: str, k: int, what: str, metric: str | None = None) -> list[float | None]:
    """The percent decrease of controller ``name`` (``adrc`` or ``inverse``) over the controller
    runs, as :func:`nn_values`."""
    metric = metric or proto.peak_metric()
    out = []
    for m, s in controller_runs(ctx):
        r = controller_results(ctx, m, s)
        base, v = r["pid"]["sets"][k][0], r[name]["sets"][k][0]
        out.append(
            decrease(base["mean_deg"], v["mean_deg"])
            if what == "mean"
            else decrease(_peak(base, metric), _peak(v, metric))
        )
    return out


def ceiling(ctx: Context, k: int) -> list[dict[str, float | None]]:
    """Per controller run: the member's PID mean and peak azimuth errors on Set ``k`` with and
    without the plant's disturbance torques, and the share the disturbance causes (%): what a
    perfect disturbance compensator could remove."""

    def make() -> list[dict[str, float | None]]:
        from .runs import controllers_of
        from .training import member_named

        out = []
        pm = proto.peak_metric()
        for m, s in controller_runs(ctx):
            tr = ctx.run_on(ctx.undisturbed_plant(), controllers_of(member_named(m))["pid"], ctx.set_ref(k), SET_S, s)
            from .runs import axis_errors

            und = axis_errors(tr, 5.0, float(k))[0]
            base = controller_results(ctx, m, s)["pid"]["sets"][k][0]
            out.append(
                {
                    "member": m,
                    "seed": s,
                    "pid_mean_deg": base["mean_deg"],
                    "undisturbed_mean_deg": und["mean_deg"],
                    "share_mean_pct": decrease(base["mean_deg"], und["mean_deg"]),
                    "share_peak_pct": decrease(_peak(base, pm), _peak(und, pm)),
                }
            )
        return out

    return ctx.shared(f"ceiling:{k}", make)


def observer_sweep(ctx: Context) -> list[dict[str, Any]]:
    """The ADRC with its observer bandwidth ``wo`` scaled by the protocol's factors, on Sets 1 and 5
    (central member, first noise seed): percent decreases wrt. that PID (mean / peak)."""

    def make() -> list[dict[str, Any]]:
        from .runs import axis_errors

        base = gg.controllers.preset("adrc", "paper")
        m, s = controller_runs(ctx)[0]
        pid = controller_results(ctx, m, s)["pid"]["sets"]
        pm = proto.peak_metric()
        rows = []
        for f in proto.protocol()["adrc"]["observer_sweep"]:
            cfg = {ax: {**base[ax], "wo": base[ax]["wo"] * f} for ax in ("azimuth", "elevation")}
            c = gg.controllers.make("adrc", cfg, "paper")
            row: dict[str, Any] = {"factor": f, "wo": cfg["azimuth"]["wo"]}
            for k in (1, 5):
                e = axis_errors(ctx.run(c, ctx.set_ref(k), SET_S, s), 5.0, float(k))[0]
                row[f"set{k}_mean_pct"] = decrease(pid[k][0]["mean_deg"], e["mean_deg"])
                row[f"set{k}_peak_pct"] = decrease(_peak(pid[k][0], pm), _peak(e, pm))
            rows.append(row)
        ctx.step()
        return rows

    return ctx.shared("observer_sweep", make)


def recipe_variant(ctx: Context, recipe: str, k: int) -> dict[str, float | None]:
    """PID + NN with another recipe's network (central member, first seed and initialisation) on
    Set ``k``: the percent decreases of the azimuth's mean and peak errors wrt. that PID."""

    def make() -> dict[str, float | None]:
        from .runs import axis_errors

        m, s, i = nn_runs(ctx)[0]
        e = axis_errors(ctx.run(pid_nn(ctx, key(recipe, m, s, i)), ctx.set_ref(k), SET_S, s), 5.0, float(k))[0]
        base = controller_results(ctx, m, s)["pid"]["sets"][k][0]
        pm = proto.peak_metric()
        return {
            "mean_pct": decrease(base["mean_deg"], e["mean_deg"]),
            "peak_pct": decrease(_peak(base, pm), _peak(e, pm)),
        }

    return ctx.shared(f"variant:{recipe}:{k}", make)


def _above(v: float | None, w: float | None) -> bool:
    """Whether ``v`` is above ``w`` (False when either is missing)."""
    return v is not None and w is not None and v > w


def _stats(v: Sequence[float | None]) -> str:
    f = [x for x in v if x is not None]
    return "n/a" if not f else f"{np.mean(f):.1f} ({min(f):.1f} .. {max(f):.1f})"


def _table(ctx: Context, k: int) -> Outcome:
    pm = proto.peak_metric()
    tag = f"set{k}"
    inv_mean = controller_values(ctx, "inverse", k, "mean")
    inv_by_run = dict(zip(controller_runs(ctx), inv_mean, strict=True))
    nn_mean = nn_values(ctx, k, "mean")
    above = [_above(v, inv_by_run[(m, s)]) for (m, s, _), v in zip(nn_runs(ctx), nn_mean, strict=True)]
    ceil = ceiling(ctx, k)
    share = _stats([c["share_mean_pct"] for c in ceil])
    share_peak = _stats([c["share_peak_pct"] for c in ceil])
    why_nn = (
        f"the disturbance causes {share}% of the PID's mean error and {share_peak}% of its peak error here (the ceiling of"
        " any disturbance compensator)"
    )
    sweep = observer_sweep(ctx)

    def why_adrc(what: str) -> str:
        v = [r[f"set{k}_{what}_pct"] for r in sweep if r[f"set{k}_{what}_pct"] is not None]
        if not v:
            return "at the PID's bandwidth"
        return (
            f"at the PID's bandwidth; the observer sweep ({sweep[0]['factor']:g}-{sweep[-1]['factor']:g}x wo) moves"
            f" the cell over {min(v):.3g} to {max(v):.3g}%"
        )

    entries = [
        proto.prediction_entry(f"nn_{tag}_mean", nn_mean, above if k == 1 else None, why_nn),
        proto.prediction_entry(f"nn_{tag}_peak", nn_values(ctx, k, "peak"), None, why_nn),
        proto.prediction_entry(f"adrc_{tag}_mean", controller_values(ctx, "adrc", k, "mean"), None, why_adrc("mean")),
        proto.prediction_entry(f"adrc_{tag}_peak", controller_values(ctx, "adrc", k, "peak"), None, why_adrc("peak")),
    ]
    inv_peak = controller_values(ctx, "inverse", k, "peak")
    candidates = {
        m: {
            "pid+mlp": _stats(nn_values(ctx, k, "peak", m)),
            "adrc": _stats(controller_values(ctx, "adrc", k, "peak", m)),
            "inverse": _stats(controller_values(ctx, "inverse", k, "peak", m)),
        }
        for m in gg.metrics.PEAK_METRICS
    }
    lit, drawn = recipe_variant(ctx, "literal", k), recipe_variant(ctx, "drawn", k)
    ctx.step()
    files = [cells_figure(ctx, f"table{1 if k == 1 else 3}_{tag}_cells.png", f"Reference Set {k}, azimuth", entries)]
    paper = {n: {"mean_pct": a, "peak_pct": b} for n, (a, b) in PAPER_TABLES[k].items()}
    ours = {
        "pid+mlp": {"mean_pct": entries[0]["ours"], "peak_pct": entries[1]["ours"]},
        "adrc": {"mean_pct": entries[2]["ours"], "peak_pct": entries[3]["ours"]},
        "inverse": {"mean_pct": _stats(inv_mean), "peak_pct": _stats(inv_peak)},
    }
    inverse_note = (
        "calibrated: the Inverse Model's Set 1 mean decrease is the protocol's target table2_inverse_mean"
        if k == 1
        else "excluded: Table III's Inverse Model row repeats Table II's digit for digit (a copy), so it is reported, not judged"
    )
    v = from_cells(entries, inverse_note)
    details = (
        f"Reference Set {k} (5° @ {k} Hz, azimuth sine and elevation {ctx.elevation}), {SET_S:g} s; percent decrease wrt."
        f" the member's PID (positive = better); peak = the protocol's peak metric `{pm}`; runs: PID + NN"
        f" {len(nn_mean)} (members × seeds × initialisations), ADRC and Inverse Model {len(inv_mean)} (members ×"
        " seeds).\n\n"
        + predictions_table(entries)
        + f"\n\nInverse Model: mean {_stats(inv_mean)}%, peak {_stats(inv_peak)}% (paper {PAPER_TABLES[k]['inverse'][0]} /"
        f" {PAPER_TABLES[k]['inverse'][1]}); {inverse_note}.\n\n"
        + "Ceiling (why): the member's PID without the plant's disturbance torques; the share of its error the"
        + " disturbance causes is what a perfect disturbance compensator could remove:\n\n"
        + md_table(
            ["member", "seed", "PID mean (deg)", "undisturbed (deg)", "share, mean (%)", f"share, {pm} (%)"],
            [
                [
                    c["member"],
                    c["seed"],
                    f"{c['pid_mean_deg']:.4f}",
                    f"{c['undisturbed_mean_deg']:.4f}",
                    _n(c["share_mean_pct"]),
                    _n(c["share_peak_pct"]),
                ]
                for c in ceil
            ],
        )
        + "\n\nEvery candidate peak metric (mean over the runs, range):\n\n"
        + md_table(
            ["metric", "PID + NN", "ADRC", "Inverse Model"],
            [
                [m + (" (chosen)" if m == pm else ""), c["pid+mlp"], c["adrc"], c["inverse"]]
                for m, c in candidates.items()
            ],
        )
        + "\n\nThe ADRC's observer bandwidth swept (×factor of the calibrated wo; central member, first seed):\n\n"
        + md_table(
            ["factor", "wo (rad/s)", "Set 1 mean / peak (%)", "Set 5 mean / peak (%)"],
            [
                [
                    r["factor"],
                    f"{r['wo']:.1f}",
                    f"{_n(r['set1_mean_pct'])} / {_n(r['set1_peak_pct'])}",
                    f"{_n(r['set5_mean_pct'])} / {_n(r['set5_peak_pct'])}",
                ]
                for r in sweep
            ],
        )
        + f"\n\nOther recipes (central member, first run): the paper's text taken literally {_n(lit['mean_pct'])} /"
        f" {_n(lit['peak_pct'])}%; Fig. 13 as drawn (open-loop data) {_n(drawn['mean_pct'])} / {_n(drawn['peak_pct'])}%."
    )
    measured = {
        "inverse_mean_pct": inv_mean,
        "inverse_peak_pct": inv_peak,
        "ceiling": ceil,
        "peak_metric": pm,
        "peak_candidates": candidates,
        "observer_sweep": sweep,
        "recipes": {"literal": lit, "drawn": drawn},
    }
    o = Outcome(paper, ours, v, proto.protocol()["item_rule"], measured, files, details, predictions=entries)
    o.headline = (
        "; ".join(f"{LABELS[n]} {a:g} / {b:g}" for n, (a, b) in PAPER_TABLES[k].items()),
        "; ".join(f"{e['id']} {_n(e['ours']['mean'])}" for e in entries) + f"; inverse mean {_stats(inv_mean)}",
    )
    return o


def _n(v: Any) -> str:
    return "n/a" if v is None else f"{v:.3g}"


def table2(ctx: Context) -> Outcome:
    """Table II: Reference Set 1 (5 deg @ 1 Hz)."""
    return _table(ctx, 1)


def table3(ctx: Context) -> Outcome:
    """Table III: Reference Set 5 (5 deg @ 5 Hz)."""
    return _table(ctx, 5)


def fig23(ctx: Context) -> Outcome:
    """Fig. 23: PID + NN better than the PID on every (set, axis) pair; the ADRC input dependent."""
    nn_counts = []
    for m, s, i in nn_runs(ctx):
        pid, nn = controller_results(ctx, m, s)["pid"]["sets"], nn_results(ctx, m, s, i)["sets"]
        nn_counts.append(float(sum(nn[k][a]["mean_deg"] < pid[k][a]["mean_deg"] for k in SETS for a in (0, 1))))
    adrc_counts = []
    for m, s in controller_runs(ctx):
        r = controller_results(ctx, m, s)
        adrc_counts.append(
            float(sum(r["adrc"]["sets"][k][0]["mean_deg"] < r["pid"]["sets"][k][0]["mean_deg"] for k in SETS))
        )
    entries = [proto.prediction_entry("fig23_nn", nn_counts), proto.prediction_entry("fig23_adrc", adrc_counts)]
    m, s = controller_runs(ctx)[0]
    i = nn_runs(ctx)[0][2]
    r, nn = controller_results(ctx, m, s), nn_results(ctx, m, s, i)
    pm = proto.peak_metric()
    series = {
        "pid": r["pid"]["sets"],
        "pid+mlp": nn["sets"],
        "adrc": r["adrc"]["sets"],
        "inverse": r["inverse"]["sets"],
    }
    fig, axs = new_figure(2, 2, (11.0, 7.0), sharex=True)
    for col, axis in enumerate(("azimuth", "elevation")):
        for row, what in enumerate(("mean", "peak")):
            ax = axs[row, col]
            for name, sets in series.items():
                ys = [sets[k][col]["mean_deg"] if what == "mean" else _peak(sets[k][col], pm) for k in SETS]
                ax.plot(list(SETS), [np.nan if y is None else y for y in ys], "o-", label=LABELS[name])
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_title(f"{axis}, {'mean |error|' if what == 'mean' else 'peak (' + pm + ')'}", fontsize=9)
        axs[1, col].set_xlabel("Reference Set frequency (Hz)")
    axs[0, 0].set_ylabel("deg")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 23: errors of each controller over Reference Sets 1-5 (central member, first run)", fontsize=10)
    files = [ctx.figure("fig23_errors_vs_frequency.png", fig), cells_figure(ctx, "fig23_cells.png", "Fig. 23", entries)]
    ctx.step()
    rows = [[LABELS[n]] + [f"{sets[k][0]['mean_deg']:.4f}" for k in SETS] for n, sets in series.items()]
    details = (
        "Counts per run: (set, axis) pairs of Sets 1-5 where PID + NN's mean error is below the PID's; sets where the"
        " ADRC's azimuth mean error is below the PID's.\n\n"
        + predictions_table(entries)
        + "\n\nAzimuth mean error (deg) per Reference Set, central member, first run:\n\n"
        + md_table(["controller"] + [f"Set {k}" for k in SETS], rows)
    )
    return judged_outcome(
        by_cells(entries),
        {"pid_mlp_better_pairs": 10, "adrc": "input dependent"},
        {e["id"]: e["ours"] for e in entries},
        {"nn_better_pairs": nn_counts, "adrc_better_sets": adrc_counts},
        files,
        details,
        (
            "PID + NN better on 10/10 pairs; ADRC better on some sets",
            f"PID + NN {_stats(nn_counts)} of 10; ADRC better on {_stats(adrc_counts)} of 5 sets",
        ),
    )


__all__ = ["PAPER_TABLES", "fig23", "table2", "table3", "tracking_deg", "verdict"]
