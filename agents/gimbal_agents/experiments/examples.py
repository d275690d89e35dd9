"""Sec. IV-C, the paper's hardware examples, as simulated analogues on the run's plant.

Example 1 (Figs. 24-26): the ``example1`` network (trained on points of ``y = -3x + 14``, x the
frequency in Hz, y the amplitude in deg; see :mod:`.training` for our reading of Fig. 24's red
crosses) evaluated on its training input and on a grid of amplitude x frequency points on both
sides of that line. Example 2 (Figs. 27-28): the ``example2`` network (2 and 3 deg @ 5 Hz) and the
2 deg chirp and 2 deg @ 5 Hz on the elevation.
"""

from __future__ import annotations

import math
from typing import Any

import gimbal_gym as gg
import numpy as np

from .context import REGIMES, Context, deg, finish_regime_panel, new_figure, sine_ref
from .measures import bandwidth_hz, chirp_gain_at, chirp_response, reached_amplitude_deg, tracking_deg
from .outcome import BY_CONSTRUCTION, REPRODUCED, Outcome, differs, md_table
from .training import example1_line, example1_training_points, pid_nn

ON_LINE_DEG = 0.25
"""A grid point within this many degrees of ``y = -3x + 14`` counts as on the line."""
CAL_TOLERANCE = 0.05
"""A calibration point is met when ours is within 5% of the paper's figure."""


def classify(amp_deg: float, freq_hz: float) -> str:
    """Where a reference ``amp_deg`` deg @ ``freq_hz`` Hz lies relative to Fig. 24's line
    ``y = -3x + 14``: ``"on"`` (within ``ON_LINE_DEG``), ``"below"`` (a smaller amplitude than the
    line's at that frequency) or ``"above"``."""
    d = amp_deg - example1_line(freq_hz)
    if abs(d) <= ON_LINE_DEG:
        return "on"
    return "below" if d < 0 else "above"


def grid(quick: bool) -> tuple[list[float], list[float]]:
    """The evaluation grid: (frequencies Hz, amplitudes deg)."""
    if quick:
        return [1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 5.0, 8.0, 11.0]
    return [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0], [1.0, 2.0, 3.5, 5.0, 6.5, 8.0, 9.5, 11.0]


def _ex1(ctx: Context, regime: str) -> dict[str, gg.controllers.Controller]:
    return {
        "pid": ctx.controller("pid", regime),
        "pid_mlp": pid_nn(ctx, "example1", regime),
    }


def _ex2(ctx: Context, regime: str) -> dict[str, gg.controllers.Controller]:
    return {
        "pid": ctx.controller("pid", regime),
        "pid_mlp": pid_nn(ctx, "example2", regime),
    }


def _decrease(base: float, value: float) -> float:
    return float(gg.metrics.percent_decrease(base, value))


def grid_results(ctx: Context, regime: str, recipe: str = "example1") -> list[dict[str, Any]]:
    """PID and PID + NN (the ``recipe``'s network, Example 1's by default) on every grid point: mean
    azimuth / elevation errors (deg) and PID + NN's percent decrease wrt. the PID (computed once per
    run)."""

    def make() -> list[dict[str, Any]]:
        freqs, amps = grid(ctx.quick)
        duration = 2.0 if ctx.quick else 3.0
        c = {
            "pid": ctx.controller("pid", regime),
            "pid_mlp": pid_nn(ctx, recipe, regime),
        }
        points = sorted({(a, f) for a in amps for f in freqs} | set(example1_training_points()) | {(6.0, 2.0)})
        out = []
        for a, f in points:
            ref = sine_ref(a, f)
            tr = {k: ctx.run(c[k], ref, duration) for k in c}
            e = {k: [tracking_deg(tr[k], i)["mean_abs_deg"] for i in (0, 1)] for k in c}
            out.append(
                {
                    "amp_deg": a,
                    "freq_hz": f,
                    "side": classify(a, f),
                    "training": (a, f) in example1_training_points(),
                    "pid_mean_deg": e["pid"],
                    "pid_mlp_mean_deg": e["pid_mlp"],
                    "decrease_pct": [_decrease(e["pid"][i], e["pid_mlp"][i]) for i in (0, 1)],
                    # the fraction of the control steps in which PID + NN's drive saturates, per axis
                    "saturated_fraction": np.mean(tr["pid_mlp"]["saturated"], axis=0).tolist(),
                }
            )
        ctx.step()
        return out

    return ctx.shared(f"grid:{regime}:{recipe}", make)


def _compare_grids(ex1: list[dict[str, Any]], main: list[dict[str, Any]]) -> str:
    """Which grid points Example 1's network loses (azimuth mean error above the PID's) that the main
    network does not, and which both lose (paper regime)."""
    by = {(r["amp_deg"], r["freq_hz"]): r["decrease_pct"][0] for r in main}
    worse = [(r["amp_deg"], r["freq_hz"]) for r in ex1 if r["decrease_pct"][0] <= 0]
    only = [p for p in worse if by.get(p, 0.0) > 0]
    both = [p for p in worse if by.get(p, 0.0) <= 0]
    text = lambda ps: ", ".join(f"{a:g}°@{f:g} Hz" for a, f in ps) or "none"  # noqa: E731
    return (
        f"Paper regime: points where Example 1's network is worse than the PID and the main one is not: {text(only)};"
        f" where both are: {text(both)}."
    )


GROUPS = ("training", "on", "below", "above")
"""The grid's groups: Example 1's training points, the other points on the line, below and above it."""


def group(row: dict[str, Any]) -> str:
    """The group of a grid point (see ``GROUPS``)."""
    return "training" if row["training"] else str(row["side"])


def _side_summary(rows: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for side in GROUPS:
        sel = [r for r in rows if group(r) == side]
        out[side] = {
            "points": len(sel),
            "azimuth_better": sum(r["decrease_pct"][0] > 0 for r in sel),
            "both_axes_better": sum(min(r["decrease_pct"]) > 0 for r in sel),
        }
    return out


def fig24(ctx: Context) -> Outcome:
    """Fig. 24: PID + NN's mean-error decrease wrt. PID over the amplitude x frequency grid, with
    the training points and the line ``y = -3x + 14``."""
    res = {regime: grid_results(ctx, regime) for regime in REGIMES}
    fig, axs = new_figure(1, 2, (12.0, 5.0), sharey=True)
    x = np.linspace(0.8, 5.2, 50)
    for j, regime in enumerate(REGIMES):
        rows = res[regime]
        ax = axs[0, j]
        dec = np.array([r["decrease_pct"][0] for r in rows])
        sc = ax.scatter(
            [r["freq_hz"] for r in rows],
            [r["amp_deg"] for r in rows],
            c=np.clip(dec, -100, 100),
            cmap="RdYlGn",
            vmin=-100,
            vmax=100,
            s=140,
            edgecolors="k",
            linewidths=0.4,
        )
        for r in rows:
            ax.annotate(
                f"{r['decrease_pct'][0]:.0f}", (r["freq_hz"], r["amp_deg"]), fontsize=6, ha="center", va="center"
            )
        tp = example1_training_points()
        ax.plot([f for _, f in tp], [a for a, _ in tp], "rx", ms=12, mew=2, label="training inputs (red crosses)")
        ax.plot([2.0], [6.0], "o", mfc="none", mec="b", ms=16, mew=1.5, label="6° @ 2 Hz (Fig. 26)")
        ax.plot(x, -3 * x + 14, color="orange", lw=1.5, label="y = -3x + 14")
        ax.set_xlim(0.7, 5.3)
        ax.set_ylim(0, 14.5)
        ax.set_xlabel("Frequency (Hz)")
        ax.set_title(f"{regime} regime: azimuth mean-error decrease of PID + NN wrt. PID (%)", fontsize=9)
        ax.grid(alpha=0.3)
    axs[0, 0].set_ylabel("Amplitude (deg)")
    axs[0, 0].legend(fontsize=7, loc="upper right", ncol=3)
    fig.colorbar(sc, ax=axs[0, 1], label="decrease (%)")
    fig.suptitle("Fig. 24: Example 1's training inputs and the reference grid", fontsize=10)
    files = [ctx.figure("fig24_example1_grid.png", fig)]
    ours = {regime: _side_summary(res[regime]) for regime in REGIMES}
    s = ours["paper"]
    names = {"training": "training points", "on": "other points on the line", "below": "below it", "above": "above it"}
    present = [g for g in GROUPS if s[g]["points"]]
    text = (
        "azimuth better on "
        + ", ".join(f"{s[g]['azimuth_better']}/{s[g]['points']} {names[g]}" for g in present)
        + "; both axes better on "
        + ", ".join(f"{s[g]['both_axes_better']}/{s[g]['points']}" for g in present)
    )
    losing = [r for r in res["paper"] if r["decrease_pct"][0] <= 0]
    if losing:
        sat = [max(r["saturated_fraction"]) for r in losing]
        span = (
            f"{100 * max(sat):.0f}%"
            if round(100 * min(sat)) == round(100 * max(sat))
            else (f"{100 * min(sat):.0f}-{100 * max(sat):.0f}%")
        )
        text += f"; measured: where PID + NN loses ({len(losing)} points), its drive saturates in {span} of the steps"
    all_better = all(v["azimuth_better"] == v["points"] for v in s.values())
    verdict = f"{REPRODUCED}: {text}" if all_better else differs(f"PID + NN is not better everywhere: {text}")
    rows_md = []
    for regime in REGIMES:
        for side, v in ours[regime].items():
            rows_md.append([regime, names[side], v["points"], v["azimuth_better"], v["both_axes_better"]])
    worst = sorted(res["paper"], key=lambda r: r["decrease_pct"][0])[:3]
    details = (
        "Our reading of Fig. 24: the red crosses (training inputs) are points on the orange line y = -3x + 14 (x the"
        " frequency in Hz, y the amplitude in deg); 5° @ 3 Hz is the text's training input and 8° @ 2 Hz lies on the"
        " line. We train on 11@1, 8@2, 5@3 and 2@4 (deg@Hz), azimuth sines and elevation cosines, and evaluate a grid"
        f" on both sides of the line ('on' = within {ON_LINE_DEG}° of it), {'2' if ctx.quick else '3'} s per run."
        " Decrease = percent decrease of the mean tracking error wrt. the regime's PID.\n\n"
        + md_table(["regime", "points", "count", "azimuth better", "both axes better"], rows_md)
        + "\n\nWorst points (paper regime, azimuth): "
        + ", ".join(
            f"{r['amp_deg']:g}°@{r['freq_hz']:g} Hz ({group(r)}): {r['decrease_pct'][0]:.1f}%, drive saturated in"
            f" {100 * max(r['saturated_fraction']):.0f}% of the steps"
            for r in worst
        )
    )
    paper = {"pid_mlp_better_on_training_input": True, "pid_mlp_better_outside": True}
    variant = {regime: _side_summary(grid_results(ctx, regime, "main")) for regime in REGIMES}
    details += (
        "\n\nVariant (why): the main network (trained on the paper's sweep, 30 → 1° azimuth and 15 → 1° elevation at"
        " 0.5 → 5 Hz, plus 2, 5, 8° sweeps) on the same grid, azimuth better on: "
        + "; ".join(
            f"{r} regime " + ", ".join(f"{v['azimuth_better']}/{v['points']} {k}" for k, v in variant[r].items())
            for r in REGIMES
        )
        + ". "
        + _compare_grids(res["paper"], grid_results(ctx, "paper", "main"))
    )
    o = Outcome(paper, ours, verdict, files, details, {"grid": res, "variant_main_network": variant})
    o.headline = (
        "PID + NN better on the training input and outside it",
        {
            r: "azimuth better on " + ", ".join(f"{v['azimuth_better']}/{v['points']} {k}" for k, v in ours[r].items())
            for r in REGIMES
        },
    )
    return o


def _example_response(
    ctx: Context, amp: float, freq: float, axes: tuple[int, ...], name: str, title: str, paper_fig: str
) -> Outcome:
    duration = 3.0
    ref = sine_ref(amp, freq)
    ours: dict[str, Any] = {}
    fig, axs = new_figure(len(axes), 2, (11.0, 3.6 * len(axes)), sharex=True)
    for j, regime in enumerate(REGIMES):
        c = _ex1(ctx, regime)
        ours[regime] = {}
        for kind, label in (("pid", "PID"), ("pid_mlp", "PID + NN")):
            tr = ctx.run(c[kind], ref, duration)
            ours[regime][kind] = {}
            for i, ax_i in enumerate(axes):
                axis = ("azimuth", "elevation")[ax_i]
                m = tracking_deg(tr, ax_i)
                ours[regime][kind][axis] = {
                    "mean_error_deg": m["mean_abs_deg"],
                    "reached_deg": reached_amplitude_deg(tr["t"], tr["state"][:, 2 * ax_i]),
                }
                a = axs[i, j]
                if kind == "pid":
                    a.plot(tr["t"], deg(tr["reference"][:, ax_i, 0]), "k--", lw=1.0, label="reference")
                a.plot(
                    tr["t"],
                    deg(tr["state"][:, 2 * ax_i]),
                    lw=1.0,
                    label=f"{label} (mean error {m['mean_abs_deg']:.3f}°)",
                )
                a.set_ylabel(f"{axis.capitalize()} (deg)")
                a.set_title(f"{regime} regime, {axis}", fontsize=9)
                a.grid(alpha=0.3)
                a.legend(fontsize=7, loc="lower left")
            ctx.step()
        axs[-1, j].set_xlabel("Time (s)")
    fig.suptitle(title, fontsize=10)
    files = [ctx.figure(name, fig)]
    p = ours["paper"]
    names = [("azimuth", "elevation")[i] for i in axes]
    better = [p["pid_mlp"][a]["mean_error_deg"] < p["pid"][a]["mean_error_deg"] for a in names]
    text = "; ".join(
        f"{a}: mean error {p['pid'][a]['mean_error_deg']:.4f} deg (PID) -> "
        f"{p['pid_mlp'][a]['mean_error_deg']:.4f} deg (PID + NN)"
        for a in names
    )
    verdict = f"{REPRODUCED}: {text}" if all(better) else differs(f"PID + NN is not better on every axis: {text}")
    rows = [
        [regime, label, a, f"{ours[regime][k][a]['mean_error_deg']:.4f}", f"{ours[regime][k][a]['reached_deg']:.3f}"]
        for regime in REGIMES
        for k, label in (("pid", "PID"), ("pid_mlp", "PID + NN"))
        for a in names
    ]
    details = (
        f"{paper_fig} on the physical set-up in the paper; here simulated on the run's plant with the Example 1"
        f" network, {amp:g}° @ {freq:g} Hz (azimuth sine, elevation cosine), {duration:g} s; reached = max |y| for t >="
        " 1 s.\n\n" + md_table(["regime", "controller", "axis", "mean error (deg)", "reached (deg)"], rows)
    )
    o = Outcome({"pid_mlp_better_than_pid": True}, ours, verdict, files, details)
    o.headline = (
        "PID + NN better than PID",
        {
            r: "; ".join(
                f"{a} mean error {ours[r]['pid'][a]['mean_error_deg']:.3f}° →"
                f" {ours[r]['pid_mlp'][a]['mean_error_deg']:.3f}°"
                for a in names
            )
            for r in REGIMES
        },
    )
    return o


def fig25(ctx: Context) -> Outcome:
    """Fig. 25: the training input 5 deg @ 3 Hz, azimuth, PID vs PID + NN (Example 1)."""
    return _example_response(
        ctx,
        5.0,
        3.0,
        (0,),
        "fig25_example1_5deg_3hz.png",
        "Fig. 25: azimuth response to the training input 5° @ 3 Hz (Example 1)",
        "Fig. 25",
    )


def fig26(ctx: Context) -> Outcome:
    """Fig. 26: 6 deg @ 2 Hz, azimuth and elevation, PID vs PID + NN (Example 1)."""
    return _example_response(
        ctx,
        6.0,
        2.0,
        (0, 1),
        "fig26_example1_6deg_2hz.png",
        "Fig. 26: azimuth and elevation response to 6° @ 2 Hz (Example 1)",
        "Fig. 26",
    )


def chirp2() -> dict[str, Any]:
    """Fig. 27's chirp on both axes: 2 deg, 0 -> 20 Hz in 10 s."""
    c = gg.reference.chirp(math.radians(2.0), 0.0, 20.0, 10.0)
    return {"azimuth": c, "elevation": dict(c)}


def chirp_results(ctx: Context, regime: str) -> dict[str, Any]:
    """PID and PID + NN (Example 2) on the 2 deg chirp: elevation response at 3 and 5 Hz (deg) and
    -3 dB frequency, with the traces (computed once per run)."""

    def make() -> dict[str, Any]:
        ref = chirp2()
        out: dict[str, Any] = {}
        for kind, c in _ex2(ctx, regime).items():
            tr = ctx.run(c, ref, 10.0)
            fr = chirp_response(tr["t"], tr["state"][:, 2], ref["elevation"])
            g3, g5 = chirp_gain_at(fr, 3.0), chirp_gain_at(fr, 5.0)
            out[kind] = {
                "deg_at_3hz": None if g3 is None else 2.0 * g3,
                "deg_at_5hz": None if g5 is None else 2.0 * g5,
                "bandwidth_hz": bandwidth_hz(fr),
                "trace": tr,
                "fr": fr,
            }
        ctx.step()
        return out

    return ctx.shared(f"chirp2:{regime}", make)


def _public(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if k not in ("trace", "fr")}


def _cal(ours: float | None, paper: float) -> bool:
    return ours is not None and abs(ours / paper - 1.0) <= CAL_TOLERANCE


def fig27(ctx: Context) -> Outcome:
    """Fig. 27: the elevation's response to the 2 deg chirp (first 6 s), PID (calibration points)."""
    res = {regime: chirp_results(ctx, regime) for regime in REGIMES}
    fig, axs = new_figure(3, 1, (9.0, 9.0))
    for row, regime in enumerate(REGIMES):
        tr = res[regime]["pid"]["trace"]
        sel = tr["t"] <= 6.0
        axs[row, 0].plot(tr["t"][sel], deg(tr["reference"][sel, 1, 0]), "k--", lw=0.8, label="reference")
        axs[row, 0].plot(tr["t"][sel], deg(tr["state"][sel, 2]), lw=0.9, label="PID")
        tn = res[regime]["pid_mlp"]["trace"]
        axs[row, 0].plot(tn["t"][sel], deg(tn["state"][sel, 2]), lw=0.7, alpha=0.8, label="PID + NN (Example 2)")
        axs[row, 0].set_title(f"{regime} regime: first 6 s", fontsize=9)
        axs[row, 0].set_xlabel("Time (s)")
        axs[row, 0].set_ylabel("Elevation (deg)")
        axs[row, 0].legend(fontsize=7, loc="lower left")
        for kind, ls in (("pid", "-"), ("pid_mlp", ":")):
            fr = res[regime][kind]["fr"]
            axs[2, 0].plot(
                fr["freq_hz"],
                2.0 * np.asarray(fr["gain"]),
                ls=ls,
                lw=1.0,
                label=f"{'PID' if kind == 'pid' else 'PID + NN'}, {regime}",
            )
    axs[2, 0].plot([3.0, 5.0], [1.9, 1.5], "r*", ms=12, label="paper: 1.9° @ 3 Hz, 1.5° @ 5 Hz")
    axs[2, 0].axhline(2.0 * math.sqrt(0.5), color="gray", ls="--", lw=0.8, label="70.7%")
    axs[2, 0].set_xlabel("Chirp frequency (Hz)")
    axs[2, 0].set_ylabel("Elevation response amplitude (deg)")
    axs[2, 0].legend(fontsize=7, ncol=2)
    for a in axs[:, 0]:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 27: elevation response to the 2° chirp, 0 → 20 Hz in 10 s", fontsize=10)
    files = [ctx.figure("fig27_chirp_elevation.png", fig)]
    ours = {regime: {k: _public(v) for k, v in res[regime].items()} for regime in REGIMES}
    p = ours["paper"]["pid"]
    text = f"PID {p['deg_at_3hz']:.3f} deg near 3 Hz (paper 1.9) and {p['deg_at_5hz']:.3f} deg near 5 Hz (paper 1.5)"
    if _cal(p["deg_at_3hz"], 1.9) and _cal(p["deg_at_5hz"], 1.5):
        verdict = f"{BY_CONSTRUCTION}: {text}, within {100 * CAL_TOLERANCE:.0f}%"
    else:
        verdict = differs(
            f"{text}: the paper regime's fit does not meet these calibration points within {100 * CAL_TOLERANCE:.0f}%"
        )
    cal = {c["id"]: c for c in gg.controllers.calibration(ctx.controller("pid", "paper"))}
    rows = [
        [
            regime,
            lab,
            _f(ours[regime][k]["deg_at_3hz"]),
            _f(ours[regime][k]["deg_at_5hz"]),
            _bw(ours[regime][k]["bandwidth_hz"]),
        ]
        for regime in REGIMES
        for k, lab in (("pid", "PID"), ("pid_mlp", "PID + NN (Example 2)"))
    ]
    details = (
        "The paper's Fig. 27 is from the physical set-up; here the 2° chirp (0 → 20 Hz in 10 s) drives both axes of the"
        " run's plant. Response amplitude = 2° times the gain of one-cycle sine fits along the chirp, at the frequency."
        "\n\n"
        + md_table(["regime", "controller", "elevation near 3 Hz (deg)", "near 5 Hz (deg)", "elevation -3 dB"], rows)
        + "\n\nThe paper regime's calibration (gg.controllers.calibration, with a 1° azimuth chirp beside the 2°"
        + f" elevation one): {2 * cal['fig27_3hz']['ours']:.3f}° at 3 Hz and"
        + f" {2 * cal['fig27_5hz']['ours']:.3f}° at 5 Hz."
    )
    o = Outcome({"pid_deg_at_3hz": 1.9, "pid_deg_at_5hz": 1.5}, ours, verdict, files, details)
    o.headline = (
        "PID 1.9° near 3 Hz, 1.5° near 5 Hz",
        {r: f"PID {_f(ours[r]['pid']['deg_at_3hz'])}°, {_f(ours[r]['pid']['deg_at_5hz'])}°" for r in REGIMES},
    )
    return o


def _f(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"


def _bw(v: float | None) -> str:
    return "not reached (> 20 Hz)" if v is None else f"{v:.2f} Hz"


def fig28(ctx: Context) -> Outcome:
    """Fig. 28: the elevation's response to 2 deg @ 5 Hz (cosine), PID vs PID + NN (Example 2), and
    the bandwidth increase on Fig. 27's chirp."""
    ref, duration = sine_ref(2.0, 5.0), 3.0
    ours: dict[str, Any] = {}
    fig, axs = new_figure(1, 2, (11.0, 4.0), sharey=True)
    for j, regime in enumerate(REGIMES):
        ours[regime] = {}
        for k, (kind, label) in enumerate((("pid", "PID"), ("pid_mlp", "PID + NN"))):
            tr = ctx.run(_ex2(ctx, regime)[kind], ref, duration)
            ours[regime][kind] = {"reached_deg": reached_amplitude_deg(tr["t"], tr["state"][:, 2])}
            sel = tr["t"] <= 1.5
            if k == 0:
                axs[0, j].plot(tr["t"][sel], deg(tr["reference"][sel, 1, 0]), "k--", lw=1.0, label="reference")
            axs[0, j].plot(
                tr["t"][sel],
                deg(tr["state"][sel, 2]),
                lw=1.1,
                label=f"{label} (reaches {ours[regime][kind]['reached_deg']:.2f}°)",
            )
            ctx.step()
        tr = ctx.run(pid_nn(ctx, "main", regime), ref, duration)
        ours[regime]["main_network_reached_deg"] = reached_amplitude_deg(tr["t"], tr["state"][:, 2])
        ch = chirp_results(ctx, regime)
        bp, bn = ch["pid"]["bandwidth_hz"], ch["pid_mlp"]["bandwidth_hz"]
        ours[regime]["bandwidth_increase_pct"] = None if bp is None or bn is None else 100.0 * (bn / bp - 1.0)
        ours[regime]["bandwidth_hz"] = {"pid": bp, "pid_mlp": bn}
        finish_regime_panel(axs[0, j], regime)
    axs[0, 0].set_ylabel("Elevation position (deg)")
    fig.suptitle("Fig. 28: elevation response to 2° @ 5 Hz (cosine) with PID and PID + NN (Example 2)", fontsize=10)
    files = [ctx.figure("fig28_example2_2deg_5hz.png", fig)]
    p = ours["paper"]
    pid, nn, inc = p["pid"]["reached_deg"], p["pid_mlp"]["reached_deg"], p["bandwidth_increase_pct"]
    inc_text = "n/a (a -3 dB crossing not reached by 20 Hz)" if inc is None else f"{inc:+.0f}%"
    text = (
        f"PID {pid:.3f} deg (paper 1.55: {BY_CONSTRUCTION}), PID + NN {nn:.3f} deg (paper 1.95), elevation bandwidth"
        f" {inc_text} (paper +66%)"
    )
    nn_ok = abs(nn / 1.95 - 1.0) <= CAL_TOLERANCE
    bw_ok = inc is not None and 33.0 <= inc <= 99.0
    if nn_ok and bw_ok and _cal(pid, 1.55):
        verdict = f"{REPRODUCED}: {text}"
    else:
        why = []
        if not _cal(pid, 1.55):
            why.append("the PID misses its calibration point by more than 5%")
        if not nn_ok:
            why.append(f"PID + NN is {abs(nn - 1.95):.3f} deg {'above' if nn > 1.95 else 'below'} 1.95 deg")
        if not bw_ok:
            why.append("the bandwidth increase is not within +33..+99%")
        verdict = differs(f"{'; '.join(why)}: {text}")
    rows = [
        [
            regime,
            f"{ours[regime]['pid']['reached_deg']:.3f}",
            f"{ours[regime]['pid_mlp']['reached_deg']:.3f}",
            _bw(ours[regime]["bandwidth_hz"]["pid"]),
            _bw(ours[regime]["bandwidth_hz"]["pid_mlp"]),
            (
                "n/a"
                if ours[regime]["bandwidth_increase_pct"] is None
                else f"{ours[regime]['bandwidth_increase_pct']:+.0f}%"
            ),
        ]
        for regime in REGIMES
    ]
    details = (
        "2° @ 5 Hz (azimuth sine, elevation cosine), 3 s; reached = max |elevation| for t >= 1 s. The bandwidth is the"
        " elevation's lowest -3 dB crossing on Fig. 27's 2° chirp, PID + NN with the Example 2 network.\n\n"
        + md_table(
            [
                "regime",
                "PID reached (deg)",
                "PID + NN reached (deg)",
                "PID -3 dB",
                "PID + NN -3 dB",
                "bandwidth increase",
            ],
            rows,
        )
        + "\n\nVariant (why): the main network (the paper's training sweep plus 2, 5, 8° sweeps) reaches "
        + ", ".join(f"{ours[r]['main_network_reached_deg']:.3f}° ({r} regime)" for r in REGIMES)
        + " on the same input, against Example 2's "
        + ", ".join(f"{ours[r]['pid_mlp']['reached_deg']:.3f}°" for r in REGIMES)
        + (
            ": both fall short of the paper's 1.95°, so the shortfall is not Example 2's training set alone."
            if ours["paper"]["main_network_reached_deg"] < 1.95 * (1.0 - CAL_TOLERANCE)
            else ": the main network meets 1.95°, so Example 2's training set accounts for the shortfall."
        )
    )
    o = Outcome(
        {"pid_reached_deg": 1.55, "pid_mlp_reached_deg": 1.95, "bandwidth_increase_pct": 66.0},
        ours,
        verdict,
        files,
        details,
    )

    def bw(r: str) -> str:
        v = ours[r]["bandwidth_increase_pct"]
        return "n/a" if v is None else f"{v:+.0f}%"

    o.headline = (
        "PID 1.55°, PID + NN 1.95°, bandwidth +66%",
        {
            r: f"PID {ours[r]['pid']['reached_deg']:.2f}°, PID + NN {ours[r]['pid_mlp']['reached_deg']:.2f}°,"
            f" bandwidth {bw(r)}"
            for r in REGIMES
        },
    )
    return o
