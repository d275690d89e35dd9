"""Sec. IV-A: PID against PID + NN on the azimuth, Figs. 16 and 17 (simulations in the paper).

- ``fig16``: Reference Set 1 (5 deg @ 1 Hz): the PID's reached amplitude is the protocol's target
  ``fig16_pid`` (calibrated, and missed on this plant); PID + NN's lag reduction is the prediction.
- ``fig17a``: the protocol chirp: the PID's 5 Hz gain and -3 dB frequency are targets; PID + NN's
  bandwidth ratio is the prediction.
- ``fig17b``: 1 deg @ 5 Hz: the PID's amplitude is a target; PID + NN's is the prediction.
- ``fig17_current``: the text's "motor current applied to the system is within the saturation
  limits in both cases", on the chirp and on 1 deg @ 5 Hz.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import protocol as proto
from .context import Context, deg, finish_panel, new_figure
from .outcome import Outcome, by_cells, by_criterion, judged_outcome, md_table, predictions_table
from .plots import cells_figure, responses_figure
from .runs import CURRENT_LIMIT_A, ceiling_results, controller_results, controller_runs, nn_results, nn_runs


def _target(tid: str) -> dict[str, Any]:
    return next(t for t in proto.protocol()["targets"] if t["id"] == tid)


def _calibrated_text(tid: str, ours: float | None) -> str:
    t = _target(tid)
    met = ours is not None and abs(ours - t["paper"]) <= t["tolerance"]
    o = "n/a" if ours is None else f"{ours:.4g}"
    return f"{tid} {o} (paper {t['paper']:g} ± {t['tolerance']:g}: {'met' if met else 'missed'})"


def _central(ctx: Context) -> tuple[dict[str, Any], dict[str, Any]]:
    m, s = controller_runs(ctx)[0]
    return controller_results(ctx, m, s), nn_results(ctx, *nn_runs(ctx)[0])


def fig16(ctx: Context) -> Outcome:
    """Fig. 16: 5 deg @ 1 Hz azimuth, PID and PID + NN."""
    lags = []
    for m, s, i in nn_runs(ctx):
        pid = controller_results(ctx, m, s)["pid"]["set1_lag_deg"]
        nn = nn_results(ctx, m, s, i)["set1_lag_deg"]
        lags.append(None if pid == 0 else 100.0 * (pid - nn) / pid)
    ceil = [_lag_ceiling(ctx, m, s) for m, s in controller_runs(ctx)]
    why = (
        f"the PID without the disturbance lags {_span([c[1] for c in ceil])}° against {_span([c[0] for c in ceil])}° with"
        f" it: a perfect disturbance compensator cuts the lag by {_span([c[2] for c in ceil])}% (the ceiling), the rest is"
        " the position loop's own lag"
    )
    entries = [proto.prediction_entry("fig16_lag", lags, None, why)]
    r, nn = _central(ctx)
    cal = proto.calibration()["members"][0]["measured"]
    pid_reached, nn_reached = r["pid"]["sets"][1][0]["reached_deg"], nn["sets"][1][0]["reached_deg"]
    tr = ctx.cache["traces"]
    files = [
        responses_figure(
            ctx,
            "fig16_sine_1hz.png",
            "Fig. 16: azimuth, 5° @ 1 Hz, PID and PID + NN (central member)",
            {"pid": tr["pid"]["set1"], "pid+mlp": tr["pid+mlp"]["set1"]},
        ),
        cells_figure(ctx, "fig16_cells.png", "Fig. 16", entries),
    ]
    calibrated = (
        f"calibrated target {_calibrated_text('fig16_pid', cal.get('fig16_pid'))}; from rest the first peak is"
        f" {cal.get('fig16_first_peak_from_rest', float('nan')):.3f}°; no admissible cascade meets 4.75° (the protocol's"
        " fig16_rule), because the loop that keeps 73% at 5 Hz reaches more than 5° at 1 Hz here"
    )
    details = (
        "Reference Set 1, 3 s; reached = max |azimuth| for t >= 1 s; lag = phase of a sine fit of the reference minus the"
        " response's (t >= 1 s), the prediction its percent reduction by PID + NN.\n\n"
        + predictions_table(entries)
        + f"\n\nCentral member, first run: PID reaches {pid_reached:.3f}° (lag {r['pid']['set1_lag_deg']:.2f}°), PID + NN"
        f" {nn_reached:.3f}° (lag {nn['set1_lag_deg']:.2f}°). The PID's amplitude is {calibrated}."
    )
    return judged_outcome(
        by_cells(entries, calibrated),
        {"pid_reached_deg": 4.75, "pid_mlp": "closer to 5°, less delay"},
        {"pid_reached_deg": pid_reached, "pid_mlp_reached_deg": nn_reached, "lag_reduction_pct": entries[0]["ours"]},
        {
            "lag_reduction_pct": lags,
            "fig16_pid": cal.get("fig16_pid"),
            "fig16_first_peak_from_rest": cal.get("fig16_first_peak_from_rest"),
        },
        files,
        details,
        ("PID 4.75°; PID + NN less delay", f"PID {pid_reached:.2f}°; lag −{_n(entries[0]['ours']['mean'])}%"),
    )


def fig17a(ctx: Context) -> Outcome:
    """Fig. 17(a): the protocol chirp, 1 deg 0 -> 20 Hz in 10 s: PID + NN's bandwidth over the PID's."""
    ratios = []
    for m, s, i in nn_runs(ctx):
        p = controller_results(ctx, m, s)["pid"]["chirp"]["bandwidth_or_f1_hz"]
        ratios.append(nn_results(ctx, m, s, i)["chirp"]["bandwidth_or_f1_hz"] / p)
    ceil = [
        ceiling_results(ctx, m, s)["chirp_bandwidth_or_f1_hz"]
        / controller_results(ctx, m, s)["pid"]["chirp"]["bandwidth_or_f1_hz"]
        for m, s in controller_runs(ctx)
    ]
    why = (
        f"the PID without the disturbance reaches {_span(ceil)}x the PID's -3 dB frequency: a compensator that cancelled"
        " the whole disturbance could not widen the bandwidth further (the ceiling)"
    )
    entries = [proto.prediction_entry("fig17a_ratio", ratios, None, why)]
    cal = proto.calibration()["members"][0]["measured"]
    r, nn = _central(ctx)
    tr = ctx.cache["traces"]
    fig, axs = new_figure(2, 1, (9.0, 7.0))
    sel = tr["pid"]["chirp"]["t"] <= 5.0
    axs[0, 0].plot(
        tr["pid"]["chirp"]["t"][sel], deg(tr["pid"]["chirp"]["reference"][sel, 0, 0]), "k--", lw=0.8, label="reference"
    )
    for k, label in (("pid", "PID"), ("pid+mlp", "PID + NN")):
        t = tr[k]["chirp"]
        axs[0, 0].plot(t["t"][sel], deg(t["state"][sel, 0]), lw=0.9, label=label)
        fr = tr[k]["chirp_fr"]
        axs[1, 0].plot(fr["freq_hz"], fr["gain"], lw=1.0, label=label)
    finish_panel(axs[0, 0], "first 5 s (central member)")
    axs[1, 0].axhline(math.sqrt(0.5), color="gray", ls="--", lw=0.8, label="70.7%")
    axs[1, 0].set_xlabel("Chirp frequency (Hz)")
    axs[1, 0].set_ylabel("Response / reference")
    axs[1, 0].grid(alpha=0.3)
    axs[1, 0].legend(fontsize=8)
    fig.suptitle("Fig. 17(a): azimuth response to the 1° chirp, 0 → 20 Hz in 10 s", fontsize=10)
    files = [ctx.figure("fig17a_chirp.png", fig), cells_figure(ctx, "fig17a_cells.png", "Fig. 17(a)", entries)]
    calibrated = (
        f"calibrated targets {_calibrated_text('fig17a_gain', cal.get('fig17a_gain'))},"
        f" {_calibrated_text('fig17a_bw', cal.get('fig17a_bw'))}"
    )
    details = (
        "The protocol chirp (azimuth sine chirp, elevation cosine chirp, 1°), 10 s; one-cycle sine fits; an unreached"
        " −3 dB crossing counts as 20 Hz.\n\n"
        + predictions_table(entries)
        + f"\n\nCentral member, first run: PID −3 dB {_n(r['pid']['chirp']['bandwidth_hz'])} Hz, PID + NN"
        f" {_n(nn['chirp']['bandwidth_hz'])} Hz (None: not reached by 20 Hz); {calibrated}."
    )
    return judged_outcome(
        by_cells(entries, calibrated),
        {"pid_gain_at_5hz": 0.73, "pid_bandwidth_hz": 5.0, "bandwidth_ratio": 4.2},
        {"bandwidth_ratio": entries[0]["ours"]},
        {"bandwidth_ratio": ratios, "ceiling_bandwidth_ratio": ceil},
        files,
        details,
        ("PID 0.73 at 5 Hz; NN ×4.2 bandwidth", f"ratio {_n(entries[0]['ours']['mean'])}"),
    )


def fig17b(ctx: Context) -> Outcome:
    """Fig. 17(b): 1 deg @ 5 Hz, the PID's amplitude (a target) and PID + NN's (the prediction)."""
    reached = [nn_results(ctx, m, s, i)["fig17b"]["reached_deg"] for m, s, i in nn_runs(ctx)]
    ceil = [ceiling_results(ctx, m, s)["fig17b_reached_deg"] for m, s in controller_runs(ctx)]
    why = f"the PID without the disturbance reaches {_span(ceil)}° (the ceiling of a disturbance compensator)"
    entries = [proto.prediction_entry("fig17b_nn", reached, None, why)]
    cal = proto.calibration()["members"][0]["measured"]
    _central(ctx)
    tr = ctx.cache["traces"]
    files = [
        responses_figure(
            ctx,
            "fig17b_1deg_5hz.png",
            "Fig. 17(b): azimuth, 1° @ 5 Hz (central member)",
            {"pid": tr["pid"]["fig17b"], "pid+mlp": tr["pid+mlp"]["fig17b"]},
            until_s=1.5,
        ),
        cells_figure(ctx, "fig17b_cells.png", "Fig. 17(b)", entries),
    ]
    calibrated = f"calibrated target {_calibrated_text('fig17b_pid', cal.get('fig17b_pid'))}"
    details = (
        "1° @ 5 Hz, 3 s; reached = max |azimuth| for t >= 1 s.\n\n" + predictions_table(entries) + f"\n\n{calibrated}."
    )
    return judged_outcome(
        by_cells(entries, calibrated),
        {"pid_reached_deg": 0.73, "pid_mlp_reached_deg": 0.88},
        {"pid_mlp_reached_deg": entries[0]["ours"]},
        {"pid_mlp_reached_deg": reached, "ceiling_reached_deg": ceil},
        files,
        details,
        ("PID 0.73°, PID + NN 0.88°", f"PID + NN {_n(entries[0]['ours']['mean'])}°"),
    )


def fig17_current(ctx: Context) -> Outcome:
    """Fig. 17's "motor current ... within the saturation limits in both cases"."""
    holds, worst = [], 0.0
    for m, s, i in nn_runs(ctx):
        results = [controller_results(ctx, m, s)["pid"], nn_results(ctx, m, s, i)]
        cur = [r[case]["currents"] for r in results for case in ("chirp", "fig17b")]
        peak = max(max(c["max_current_a"]) for c in cur)
        sat = max(max(c["saturated_fraction"]) + max(c["at_limit_fraction"]) for c in cur)
        worst = max(worst, peak)
        holds.append(peak < CURRENT_LIMIT_A and sat == 0.0)
    cls = proto.criterion_verdict(holds, every_run=True)
    r, nn = _central(ctx)
    tr = ctx.cache["traces"]
    fig, axs = new_figure(1, 2, (11.0, 3.8), sharey=True)
    kt = (float(ctx.plant["motor_yaw"]["Kt"]), float(ctx.plant["motor_pitch"]["Kt"]))
    for j, case in enumerate(("chirp", "fig17b")):
        for k, label in (("pid", "PID"), ("pid+mlp", "PID + NN")):
            t = tr[k][case]
            axs[0, j].plot(t["t"], np.abs(t["torque"][:, 0]) / kt[0], lw=0.8, label=f"{label}, azimuth")
        axs[0, j].axhline(CURRENT_LIMIT_A, color="r", ls="--", lw=0.8, label="15 A limit")
        finish_panel(axs[0, j], "the 1° chirp" if case == "chirp" else "1° @ 5 Hz")
    axs[0, 0].set_ylabel("|motor current| (A)")
    axs[0, 0].set_yscale("log")
    fig.suptitle("Fig. 17: motor current against the drive's limit (central member, first run)", fontsize=10)
    files = [ctx.figure("fig17_current.png", fig)]
    text = f"largest current over every run {worst:.3f} A against the 15 A limit; within it in {sum(holds)} of {len(holds)} runs"
    rows: list[list[Any]] = [
        [
            label,
            case,
            *[f"{v:.4f}" for v in res[case]["currents"]["max_current_a"]],
            f"{max(res[case]['currents']['saturated_fraction']):.3f}",
        ]
        for label, res in (("PID", r["pid"]), ("PID + NN", nn))
        for case in ("chirp", "fig17b")
    ]
    details = (
        "Motor current = |shaft torque| / Kt (Table B.II), per axis, on the chirp's first 5 s (the span Fig. 17(a) shows)"
        " and on 1° @ 5 Hz (3 s); saturated = the drive limited the command; at limit = the controller's command sat at"
        " its torque limit (15 A x Kt). Either counts as saturation.\n\n"
        + md_table(
            ["controller", "case", "azimuth max (A)", "elevation max (A)", "saturated fraction", "at limit fraction"],
            rows,
        )
    )
    return judged_outcome(
        by_criterion("fig17_current", cls, text),
        {"within_limits": True},
        {"max_current_a": worst, "runs_within": sum(holds)},
        {"max_current_a": worst, "holds": holds},
        files,
        details,
        ("current within the saturation limits", f"max {worst:.3g} A of 15 A"),
    )


def _lag_ceiling(ctx: Context, m: str, s: int) -> tuple[float, float, float]:
    """The PID's Set 1 lag with and without the disturbance (deg) and the reduction (%)."""
    with_d = controller_results(ctx, m, s)["pid"]["set1_lag_deg"]
    without = ceiling_results(ctx, m, s)["set1_lag_deg"]
    return with_d, without, 100.0 * (with_d - without) / with_d if with_d else float("nan")


def _span(v: list[float]) -> str:
    return f"{min(v):.3g}" if max(v) - min(v) < 5e-4 * max(1.0, abs(max(v))) else f"{min(v):.3g}-{max(v):.3g}"


def _n(v: Any) -> str:
    return "n/a" if v is None else f"{v:.3g}"
