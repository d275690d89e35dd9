"""Time responses of Sec. IV: the pulse responses of Figs. 15 (PID) and 20 (ADRC), and Figs. 21-22
(every controller on Reference Sets 1 and 5), with the claims they carry: both controllers were
tuned on the pulse, so they settle on it; the Inverse Model "is not applicable as wide as the
NN-controller, especially for relatively high frequency reference inputs (Figs. 21, 22)"."""

from __future__ import annotations

from . import protocol as proto
from .context import Context
from .outcome import Outcome, by_criterion, judged_outcome, md_table
from .plots import responses_figure
from .runs import controller_results, controller_runs, nn_results, nn_runs

SETTLED_DEG = 0.15
"""5% of the pulse's 3 deg amplitude."""


def _pulse_item(ctx: Context, item: str, name: str, label: str, fig: str) -> Outcome:
    holds, rows = [], []
    for m, s in controller_runs(ctx):
        p = controller_results(ctx, m, s)[name]["pulse"]
        before = p["error_before_edges_deg"]
        holds.append(bool(before) and max(before) <= SETTLED_DEG)
        rows.append([m, s, ", ".join(f"{v:.4f}" for v in before), f"{p['overshoot_deg']:.3f}"])
    cls = proto.criterion_verdict(holds, every_run=True)
    worst = max(
        max(controller_results(ctx, m, s)[name]["pulse"]["error_before_edges_deg"]) for m, s in controller_runs(ctx)
    )
    tr = ctx.cache["traces"][name]["pulse"]
    files = [
        responses_figure(
            ctx, f"{item}_pulse_{name}.png", f"{fig}: azimuth response to the tuning pulse, {label}", {name: tr}
        )
    ]
    text = f"the {label} settles within {worst:.4f}° of the ±3° pulse before each edge (criterion {SETTLED_DEG}°) in {sum(holds)} of {len(holds)} runs"
    details = (
        "The tuning pulse (±3°, 2 s period, 50%) on both axes, 4 s; the largest |error| in the last 0.1 s before the"
        " edges at 2, 3 and 4 s, and the overshoot.\n\n"
        + md_table(["member", "seed", "|error| before the edges (deg)", "overshoot (deg)"], rows)
    )
    return judged_outcome(
        by_criterion(item, cls, text),
        {"response": f"{label} tuned on the pulse"},
        {"worst_error_before_edge_deg": worst},
        {"holds": holds, "worst_error_before_edge_deg": worst},
        files,
        details,
        (f"the {label}'s pulse response", f"settles to {worst:.3g}° before the edges"),
    )


def fig15(ctx: Context) -> Outcome:
    """Fig. 15: the PID's response to the tuning pulse."""
    return _pulse_item(ctx, "fig15", "pid", "PID", "Fig. 15")


def fig20(ctx: Context) -> Outcome:
    """Fig. 20: the ADRC's response to the tuning pulse."""
    return _pulse_item(ctx, "fig20", "adrc", "ADRC", "Fig. 20")


def _set_item(ctx: Context, item: str, k: int, fig: str) -> Outcome:
    holds, rows = [], []
    for m, s, i in nn_runs(ctx):
        inv = controller_results(ctx, m, s)["inverse"]["sets"][k][0]["mean_deg"]
        nn = nn_results(ctx, m, s, i)["sets"][k][0]["mean_deg"]
        holds.append(nn < inv)
        rows.append([m, s, i, f"{nn:.4f}", f"{inv:.4f}"])
    cls = proto.criterion_verdict(holds)
    tr = ctx.cache["traces"]
    files = [
        responses_figure(
            ctx,
            f"{item}_set{k}.png",
            f"{fig}: azimuth response to Reference Set {k} (central member, first run)",
            {n: tr[n][f"set{k}"] for n in ("pid", "pid+mlp", "adrc", "inverse")},
            until_s=2.0 if k == 1 else 1.0,
        )
    ]
    text = f"PID + NN's azimuth mean error below the Inverse Model's on Set {k} in {sum(holds)} of {len(holds)} runs"
    details = "Azimuth mean error (deg) per run:\n\n" + md_table(
        ["member", "seed", "init", "PID + NN", "Inverse Model"], rows
    )
    return judged_outcome(
        by_criterion(item, cls, text),
        {"pid_mlp_better_than_inverse": True},
        {"runs_nn_better": sum(holds), "runs": len(holds)},
        {"holds": holds},
        files,
        details,
        ("PID + NN better than the Inverse Model", f"{sum(holds)} of {len(holds)} runs"),
    )


def fig21(ctx: Context) -> Outcome:
    """Fig. 21: Reference Set 1, every controller."""
    controller_results(ctx, *controller_runs(ctx)[0])
    nn_results(ctx, *nn_runs(ctx)[0])
    return _set_item(ctx, "fig21", 1, "Fig. 21")


def fig22(ctx: Context) -> Outcome:
    """Fig. 22: Reference Set 5, every controller."""
    controller_results(ctx, *controller_runs(ctx)[0])
    nn_results(ctx, *nn_runs(ctx)[0])
    return _set_item(ctx, "fig22", 5, "Fig. 22")


__all__ = ["fig15", "fig20", "fig21", "fig22"]
