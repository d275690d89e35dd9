"""Sec. IV-A: PID against PID + NN on the azimuth, Figs. 16 and 17 (simulations in the paper).

- ``fig16``: Reference Set 1 (5 deg @ 1 Hz), 3 s: the reached amplitude (``max |y|``, t >= 1 s) and
  the phase lag (sine fits over t >= 1 s) of each controller.
- ``fig17a``: the 1 deg chirp 0 -> 20 Hz in 10 s: the gain at 5 Hz and the lowest -3 dB frequency.
- ``fig17b``: 1 deg @ 5 Hz (both axes), 3 s: the reached amplitude.

PID + NN is the regime's PID with the ``main`` network trained for that regime (Fig. 14).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import gimbal_gym as gg
import numpy as np
from gimbal_gym import bench, metrics
from gimbal_gym.policies import ControllerRunner, load_runner

from .context import REGIMES, Context, deg, finish_regime_panel, new_figure
from .measures import bandwidth_hz, chirp_gain_at, chirp_response, phase_lag_deg, reached_amplitude_deg
from .outcome import BY_CONSTRUCTION, REPRODUCED, Outcome, differs, md_table
from .training import pid_nn

CONTROLLERS = (("pid", "PID"), ("pid_mlp", "PID + NN"))


def _pair(ctx: Context, regime: str) -> dict[str, gg.controllers.Controller]:
    """The regime's PID and PID + NN (``main`` network)."""
    return {
        "pid": ctx.controller("pid", regime),
        "pid_mlp": pid_nn(ctx, "main", regime),
    }


def fig16(ctx: Context) -> Outcome:
    """Fig. 16: 5 deg @ 1 Hz azimuth, PID and PID + NN."""
    ref, duration, f = gg.reference.paper_set(1), 3.0, 1.0
    ours: dict[str, Any] = {}
    fig, axs = new_figure(1, 2, (11.0, 4.2), sharey=True)
    for j, regime in enumerate(REGIMES):
        ours[regime] = {}
        for k, (kind, label) in enumerate(CONTROLLERS):
            tr = ctx.run(_pair(ctx, regime)[kind], ref, duration)
            t, y, r = tr["t"], tr["state"][:, 0], tr["reference"][:, 0, 0]
            lag = phase_lag_deg(t, y, r, f)
            ours[regime][kind] = {
                "reached_deg": reached_amplitude_deg(t, y),
                "phase_lag_deg": lag,
                "delay_ms": lag / 360.0 / f * 1e3,
            }
            if k == 0:
                axs[0, j].plot(t, deg(r), "k--", lw=1.2, label="reference")
            axs[0, j].plot(t, deg(y), lw=1.2, label=f"{label} (reaches {ours[regime][kind]['reached_deg']:.2f}°)")
            ctx.step()
        finish_regime_panel(axs[0, j], regime)
    axs[0, 0].set_ylabel("Azimuth position (deg)")
    fig.suptitle("Fig. 16: azimuth gimbal position for 5° @ 1 Hz with PID and PID + NN", fontsize=10)
    files = [ctx.figure("fig16_sine_1hz.png", fig)]
    p = ours["paper"]
    pid, nn = p["pid"], p["pid_mlp"]
    closer = abs(nn["reached_deg"] - 5.0) < abs(pid["reached_deg"] - 5.0)
    faster = nn["phase_lag_deg"] < pid["phase_lag_deg"]
    head = f"PID {pid['reached_deg']:.2f} deg (paper 4.75): {BY_CONSTRUCTION}"
    nn_text = (
        f"PID + NN reaches {nn['reached_deg']:.2f} deg with a lag of {nn['phase_lag_deg']:.1f} deg "
        f"({nn['delay_ms']:.1f} ms) against the PID's {pid['phase_lag_deg']:.1f} deg ({pid['delay_ms']:.1f} ms)"
    )
    if closer and faster:
        verdict = f"{REPRODUCED}: {nn_text}, closer to 5 deg and with less delay; {head}"
    else:
        verdict = differs(
            f"{nn_text} ({'closer to' if closer else 'not closer to'} 5 deg, {'less' if faster else 'not less'} delay);"
            f" {head}"
        )
    rows = [
        [
            regime,
            label,
            f"{ours[regime][kind]['reached_deg']:.3f}",
            f"{ours[regime][kind]['phase_lag_deg']:.2f}",
            f"{ours[regime][kind]['delay_ms']:.2f}",
        ]
        for regime in REGIMES
        for kind, label in CONTROLLERS
    ]
    details = (
        "Reference Set 1 (azimuth sine, elevation cosine, 5° @ 1 Hz), 3 s; reached = max |azimuth| for t >= 1 s (as the"
        " paper regime's calibration measures Fig. 16); lag = phase of a sine fit of the reference minus the"
        " response's, t >= 1 s.\n\n"
        + md_table(["regime", "controller", "reached (deg)", "phase lag (deg)", "delay (ms)"], rows)
    )
    paper = {"pid_reached_deg": 4.75, "pid_mlp": "closer to 5 deg, less delay"}
    o = Outcome(paper, ours, verdict, files, details)
    o.headline = (
        "PID 4.75°; PID + NN closer to 5°, less delay",
        {
            r: f"PID {ours[r]['pid']['reached_deg']:.2f}° (lag {ours[r]['pid']['phase_lag_deg']:.1f}°), PID + NN "
            f"{ours[r]['pid_mlp']['reached_deg']:.2f}° (lag {ours[r]['pid_mlp']['phase_lag_deg']:.1f}°)"
            for r in REGIMES
        },
    )
    return o


def _bw_text(bw: float | None, f1: float) -> str:
    return f"{bw:.2f} Hz" if bw is not None else f"not reached (> {f1:g} Hz)"


def chirp_1_2() -> dict[str, Any]:
    """The variant of Fig. 17(a)'s chirp: 1 deg on the azimuth beside the 2 deg elevation chirp of
    Fig. 27 (the paper does not say what the elevation did during Fig. 17(a))."""
    return {
        "azimuth": gg.reference.chirp(math.radians(1.0), 0.0, 20.0, 10.0),
        "elevation": gg.reference.chirp(math.radians(2.0), 0.0, 20.0, 10.0),
    }


def fig17a(ctx: Context) -> Outcome:
    """Fig. 17(a): the azimuth's 1 deg chirp 0 -> 20 Hz in 10 s (both axes, as the suite's chirp case
    and the paper regime's calibration run it)."""
    ref = gg.reference.paper_chirp()
    f1 = float(ref["azimuth"]["f1"])
    ours: dict[str, Any] = {}
    fig, axs = new_figure(3, 1, (9.0, 9.0))
    for regime in REGIMES:
        ours[regime] = {}
        for kind, label in CONTROLLERS:
            tr = ctx.run(_pair(ctx, regime)[kind], ref, 10.0)
            fr = chirp_response(tr["t"], tr["state"][:, 0], ref["azimuth"])
            f, g = np.asarray(fr["freq_hz"]), np.asarray(fr["gain"])
            band = (f >= 2.0) & (f <= 8.0)
            ours[regime][kind] = {
                "gain_at_5hz": chirp_gain_at(fr, 5.0),
                "bandwidth_hz": bandwidth_hz(fr),
                "gain_range_2_8hz": [float(g[band].min()), float(g[band].max())] if band.any() else None,
            }
            sel = tr["t"] <= 5.0
            row = 0 if regime == "paper" else 1
            if kind == "pid":
                axs[row, 0].plot(tr["t"][sel], deg(tr["reference"][sel, 0, 0]), "k--", lw=0.8, label="reference")
            axs[row, 0].plot(tr["t"][sel], deg(tr["state"][sel, 0]), lw=0.9, label=label)
            axs[2, 0].plot(
                fr["freq_hz"],
                fr["gain"],
                lw=1.0,
                ls="-" if regime == "paper" else ":",
                label=f"{label}, {regime} regime",
            )
            ctx.step()
    for row, regime in enumerate(REGIMES):
        axs[row, 0].set_title(f"{regime} regime: first 5 s", fontsize=9)
        axs[row, 0].set_xlabel("Time (s)")
        axs[row, 0].set_ylabel("Azimuth (deg)")
        axs[row, 0].legend(fontsize=8, loc="lower left")
    axs[2, 0].axhline(math.sqrt(0.5), color="gray", ls="--", lw=0.8, label="70.7%")
    axs[2, 0].set_xlabel("Chirp frequency (Hz)")
    axs[2, 0].set_ylabel("Response / reference")
    axs[2, 0].legend(fontsize=7, ncol=2)
    for a in axs[:, 0]:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 17(a): azimuth response to the 1° chirp, 0 → 20 Hz in 10 s (both axes)", fontsize=10)
    files = [ctx.figure("fig17a_chirp.png", fig)]
    for regime in REGIMES:
        pid_bw, nn_bw = ours[regime]["pid"]["bandwidth_hz"], ours[regime]["pid_mlp"]["bandwidth_hz"]
        ours[regime]["bandwidth_ratio"] = None if pid_bw is None or nn_bw is None else nn_bw / pid_bw
        ours[regime]["bandwidth_ratio_at_least"] = None if pid_bw is None or nn_bw is not None else f1 / pid_bw
    p = ours["paper"]
    pid, nn = p["pid"], p["pid_mlp"]
    ratio = p["bandwidth_ratio"] if p["bandwidth_ratio"] is not None else p["bandwidth_ratio_at_least"]
    ratio_text = (
        "n/a"
        if ratio is None
        else (
            f"{ratio:.2f}x" if p["bandwidth_ratio"] is not None else f">= {ratio:.2f}x (PID + NN not reached by 20 Hz)"
        )
    )
    head = (
        f"PID gain {pid['gain_at_5hz']:.3f} at 5 Hz (paper 0.73): {BY_CONSTRUCTION}; PID -3 dB at"
        f" {_bw_text(pid['bandwidth_hz'], f1)}"
    )
    nn_text = (
        f"PID + NN gain {nn['gain_at_5hz']:.3f} at 5 Hz, -3 dB at {_bw_text(nn['bandwidth_hz'], f1)}, bandwidth ratio"
        f" {ratio_text} (paper about 4.2x)"
    )
    better = (
        nn["gain_at_5hz"] is not None
        and pid["gain_at_5hz"] is not None
        and abs(1 - nn["gain_at_5hz"]) < abs(1 - pid["gain_at_5hz"])
    )
    # an exact ratio within 20% of 4.2; a lower bound (PID + NN not reached by 20 Hz) that allows 4.2
    ratio_ok = ratio is not None and ratio <= 1.2 * 4.2 and (p["bandwidth_ratio"] is None or ratio >= 0.8 * 4.2)
    if better and ratio_ok:
        verdict = f"{REPRODUCED}: {nn_text}; {head}"
    else:
        why = [] if better else ["PID + NN is not closer to 1 at 5 Hz"]
        if not ratio_ok:
            why.append(f"the bandwidth ratio is {ratio_text}, not about 4.2x")
            rng = pid["gain_range_2_8hz"]
            if rng is not None and pid["bandwidth_hz"] is not None:
                why.append(
                    f"measured: the PID's gain stays at {rng[0]:.3f}-{rng[1]:.3f} from 2 to 8 Hz, so its lowest -3 dB"
                    f" crossing ({pid['bandwidth_hz']:.2f} Hz) is where it grazes 70.7%; against the paper's 5 Hz the"
                    " ratio is " + ("n/a" if nn["bandwidth_hz"] is None else f"{nn['bandwidth_hz'] / 5.0:.2f}x")
                )
        verdict = differs(f"{'; '.join(why)}: {nn_text}; {head}")
    rows = [
        [regime, label, _f(ours[regime][kind]["gain_at_5hz"]), _bw_text(ours[regime][kind]["bandwidth_hz"], f1)]
        for regime in REGIMES
        for kind, label in CONTROLLERS
    ]
    # variant: the same azimuth chirp beside the 2 deg elevation chirp of Fig. 27
    variant = {}
    for regime in REGIMES:
        tr = ctx.run(ctx.controller("pid", regime), chirp_1_2(), 10.0)
        fr = chirp_response(tr["t"], tr["state"][:, 0], ref["azimuth"])
        variant[regime] = {"gain_at_5hz": chirp_gain_at(fr, 5.0), "bandwidth_hz": bandwidth_hz(fr)}
    intro = (
        "The 1° chirp (0 → 20 Hz in 10 s) on both axes, as the benchmark suite's chirp case and the paper regime's"
        " calibration run it; azimuth gain from one-cycle sine fits along the chirp (gg.metrics.frequency_response),"
        " interpolated at 5 Hz; bandwidth = the lowest frequency where the gain falls below 70.7%."
    )
    var_text = ", ".join(
        f"{_f(variant[r]['gain_at_5hz'])} ({r} regime, -3 dB at {_bw_text(variant[r]['bandwidth_hz'], f1)})"
        for r in REGIMES
    )
    details = (
        intro
        + "\n\n"
        + md_table(["regime", "controller", "gain at 5 Hz", "-3 dB"], rows)
        + "\n\nVariant: with the 2° elevation chirp of Fig. 27 beside it the PID's azimuth gain at"
        + f" 5 Hz is {var_text}: the elevation's motion couples into the azimuth."
    )
    paper = {"pid_gain_at_5hz": 0.73, "pid_bandwidth_hz": 5.0, "bandwidth_ratio": 4.2}
    o = Outcome(paper, ours, verdict, files, details, {"variant_elevation_2deg": variant})
    o.headline = (
        "PID 0.73 at 5 Hz, -3 dB near 5 Hz; PID + NN bandwidth x4.2",
        {
            r: f"PID {_f(ours[r]['pid']['gain_at_5hz'])}, -3 dB {_bw_text(ours[r]['pid']['bandwidth_hz'], f1)};"
            f" PID + NN {_f(ours[r]['pid_mlp']['gain_at_5hz'])},"
            f" -3 dB {_bw_text(ours[r]['pid_mlp']['bandwidth_hz'], f1)}"
            for r in REGIMES
        },
    )
    return o


def _f(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"


def fig17b(ctx: Context) -> Outcome:
    """Fig. 17(b): 1 deg @ 5 Hz, the reached amplitude of PID and PID + NN: the benchmark suite's
    ``fig17b`` case and its ``reached_amplitude_deg`` (``max |y|`` after the first period)."""
    ours: dict[str, Any] = {}
    fig, axs = new_figure(1, 2, (11.0, 4.0), sharey=True)
    for j, regime in enumerate(REGIMES):
        runners = [
            load_runner("pid", regime=regime),
            ControllerRunner("pid+mlp", functools.partial(pid_nn, ctx, "main", regime)),
        ]
        results, traces = bench.run_suite(
            "paper",
            runners,
            spec=ctx.spec,
            seeds=[ctx.seed],
            progress=False,
            keep_traces=True,
            cases=["fig17b"],
            regime=regime,
        )
        rows = {(r["controller"], r["axis"]): r for r in results["cases"]}
        ours[regime] = {}
        for k, (kind, label) in enumerate(CONTROLLERS):
            name = "pid" if kind == "pid" else "pid+mlp"
            tr = traces[("fig17b", name, ctx.seed)]
            ours[regime][kind] = {
                "reached_deg": rows[(name, "azimuth")]["reached_amplitude_deg"],
                "elevation_reached_deg": rows[(name, "elevation")]["reached_amplitude_deg"],
            }
            t = tr["t"]
            sel = t <= 2.0
            if k == 0:
                axs[0, j].plot(t[sel], deg(tr["reference"][sel, 0, 0]), "k--", lw=1.0, label="reference")
            reached = ours[regime][kind]["reached_deg"]
            axs[0, j].plot(t[sel], deg(tr["state"][sel, 0]), lw=1.1, label=f"{label} (reaches {reached:.2f}°)")
            ctx.step()
        finish_regime_panel(axs[0, j], regime)
    axs[0, 0].set_ylabel("Azimuth position (deg)")
    fig.suptitle("Fig. 17(b): azimuth response to 1° @ 5 Hz", fontsize=10)
    files = [ctx.figure("fig17b_sine_5hz.png", fig)]
    nn = ours["paper"]["pid_mlp"]["reached_deg"]
    pid = ours["paper"]["pid"]["reached_deg"]
    text = f"PID + NN reaches {nn:.3f} deg (paper 0.88), the PID {pid:.3f} deg"
    # variant (why): the network of Fig. 13 as drawn (paper regime)
    case = next(c for c in bench.paper_cases() if c.name == "fig17b")
    tr = ctx.run(pid_nn(ctx, "literal", "paper"), case.reference, case.duration)
    literal = metrics.reached_amplitude(tr["t"], np.degrees(tr["state"][:, 0]), 5.0)
    literal_text = f"the paper-literal recipe's PID + NN (Fig. 13 as drawn) reaches {literal:.3f} deg"
    if abs(nn - 0.88) <= 0.05:
        verdict = f"{REPRODUCED}: {text}; {literal_text}"
    else:
        verdict = differs(
            f"{text}: {abs(nn - 0.88):.3f} deg {'above' if nn > 0.88 else 'below'} the paper's;"
            f" measured: {literal_text}"
        )
    rows_md = [
        [
            regime,
            label,
            f"{ours[regime][kind]['reached_deg']:.3f}",
            f"{ours[regime][kind]['elevation_reached_deg']:.3f}",
        ]
        for regime in REGIMES
        for kind, label in CONTROLLERS
    ]
    details = (
        "The benchmark suite's fig17b case: 1° @ 5 Hz (azimuth sine, elevation cosine), 3 s; reached = its"
        " reached_amplitude_deg, max |y| after the first period. Within 0.05° of 0.88° counts as reproduced (the"
        " paper's figure is read to about two digits).\n\n"
        + md_table(["regime", "controller", "azimuth reached (deg)", "elevation reached (deg)"], rows_md)
    )
    details += f"\n\nVariant (why): {literal_text} (paper regime)."
    o = Outcome({"pid_mlp_reached_deg": 0.88}, ours, verdict, files, details, {"literal_reached_deg": literal})
    o.headline = (
        "PID + NN 0.88°",
        {
            r: f"PID {ours[r]['pid']['reached_deg']:.3f}°, PID + NN {ours[r]['pid_mlp']['reached_deg']:.3f}°"
            for r in REGIMES
        },
    )
    return o
