"""Sec. IV-C, the paper's hardware examples, as simulated analogues on the run's plant (the protocol
never fits them: docs/PROTOCOL.md).

Example 1 (Figs. 24-26): the ``example1`` network (trained on points of ``y = -3x + 14``, x the
frequency in Hz, y the amplitude in deg; see :mod:`.training` for our reading of Fig. 24's red
crosses), trained per noise seed and initialisation on the central member's PID, evaluated on its
training input and on a grid of amplitude x frequency points on both sides of that line. Example 2
(Figs. 27-28): the PID's elevation on the 2 deg chirp, and the ``example2`` network (2 and 3 deg @
5 Hz) on 2 deg @ 5 Hz.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import protocol as proto
from .context import Context, new_figure
from .measures import reached_amplitude_deg, tracking_deg
from .outcome import Outcome, by_criterion, judged_outcome, md_table
from .plots import responses_figure
from .runs import SET_S, controller_results, controller_runs, controllers_of, decrease, run_seeds
from .training import example1_line, example1_training_points, key, member_named, pid_nn

NEAR_LINE_DEG = 2.0
"""A grid point within this many degrees of ``y = -3x + 14`` is near the line (the protocol)."""
GRID_SHARE = 0.8
"""The share of the near-line points PID + NN must win."""
REDUCTION_PCT = 20.0
"""Figs. 25-26: the reduction every run must reach."""


def grid(quick: bool) -> tuple[list[float], list[float]]:
    """The evaluation grid: (frequencies Hz, amplitudes deg)."""
    if quick:
        return [1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 5.0, 8.0, 11.0]
    return [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0], [1.0, 2.0, 3.5, 5.0, 6.5, 8.0, 9.5, 11.0]


def example_runs(ctx: Context, inits: bool = True) -> list[tuple[str, int, int]]:
    """``(member, seed, init)`` of the example networks: the central member x the noise seeds (x the
    initialisations when ``inits``)."""
    seeds, (_, ini) = run_seeds(ctx), proto.runs(ctx.quick)
    m = proto.members()[0].name
    return [(m, s, i) for s in seeds for i in (ini if inits else ini[:1])]


def _mean_errors(ctx: Context, c: Any, amp: float, freq: float, seed: int) -> list[float]:
    tr = ctx.run(c, ctx.sine_ref(amp, freq), SET_S, seed)
    return [tracking_deg(tr, a)["mean_abs_deg"] for a in (0, 1)]


def pid_grid(ctx: Context, seed: int) -> dict[tuple[float, float], list[float]]:
    """The central member's PID on every grid point (mean errors per axis), noise seed ``seed``."""

    def make() -> dict[tuple[float, float], list[float]]:
        pid = controllers_of(proto.members()[0])["pid"]
        out = {p: _mean_errors(ctx, pid, *p, seed) for p in _points(ctx)}
        ctx.step()
        return out

    return ctx.shared(f"pid_grid:{seed}", make)


def _points(ctx: Context) -> list[tuple[float, float]]:
    freqs, amps = grid(ctx.quick)
    return sorted({(a, f) for a in amps for f in freqs} | set(example1_training_points()) | {(6.0, 2.0)})


def grid_results(ctx: Context, m: str, s: int, i: int) -> list[dict[str, Any]]:
    """PID and PID + NN (Example 1's network of the run) on every grid point (computed once)."""

    def make() -> list[dict[str, Any]]:
        nn = pid_nn(ctx, key("example1", m, s, i))
        pid = pid_grid(ctx, s)
        out = []
        for a, f in _points(ctx):
            e = _mean_errors(ctx, nn, a, f, s)
            out.append(
                {
                    "amp_deg": a,
                    "freq_hz": f,
                    "training": (a, f) in example1_training_points(),
                    "near_line": abs(a - example1_line(f)) <= NEAR_LINE_DEG,
                    "pid_mean_deg": pid[(a, f)],
                    "pid_mlp_mean_deg": e,
                    "decrease_pct": [decrease(pid[(a, f)][j], e[j]) for j in (0, 1)],
                }
            )
        ctx.step()
        return out

    return ctx.shared(f"grid:{m}:{s}:{i}", make)


def _better(r: dict[str, Any]) -> bool:
    d = r["decrease_pct"][0]
    return d is not None and d > 0


def fig24(ctx: Context) -> Outcome:
    """Fig. 24: PID + NN's azimuth mean-error decrease over the amplitude x frequency grid."""
    holds, summary = [], []
    for m, s, i in example_runs(ctx):
        rows = grid_results(ctx, m, s, i)
        train = [r for r in rows if r["training"]]
        near = [r for r in rows if r["near_line"] and not r["training"]]
        won_train, won_near = sum(map(_better, train)), sum(map(_better, near))
        holds.append(won_train == len(train) and won_near >= GRID_SHARE * len(near))
        summary.append(
            {
                "seed": s,
                "init": i,
                "training_won": won_train,
                "training": len(train),
                "near_won": won_near,
                "near": len(near),
            }
        )
    cls = proto.criterion_verdict(holds)
    rows = grid_results(ctx, *example_runs(ctx)[0])
    fig, axs = new_figure(1, 1, (7.5, 5.0))
    ax = axs[0, 0]
    dec = np.array([np.nan if r["decrease_pct"][0] is None else r["decrease_pct"][0] for r in rows])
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
    tp = example1_training_points()
    ax.plot([f for _, f in tp], [a for a, _ in tp], "rx", ms=12, mew=2, label="training inputs")
    x = np.linspace(0.8, 5.2, 50)
    ax.plot(x, -3 * x + 14, color="orange", lw=1.5, label="y = -3x + 14")
    ax.fill_between(
        x, -3 * x + 14 - NEAR_LINE_DEG, -3 * x + 14 + NEAR_LINE_DEG, color="orange", alpha=0.1, label="within 2°"
    )
    ax.set_xlabel("Frequency (Hz)")
    ax.set_ylabel("Amplitude (deg)")
    ax.set_ylim(0, 14.5)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.colorbar(sc, ax=ax, label="azimuth mean-error decrease (%)")
    fig.suptitle("Fig. 24: Example 1's network over the grid (central member, first run)", fontsize=10)
    files = [ctx.figure("fig24_example1_grid.png", fig)]
    text = "; ".join(
        f"seed {r['seed']} init {r['init']}: training {r['training_won']}/{r['training']}, near the line {r['near_won']}/{r['near']}"
        for r in summary
    )
    details = (
        "Example 1's network against the central member's PID; a point is won when PID + NN's azimuth mean error is"
        f" below the PID's; near the line = within {NEAR_LINE_DEG:g}° of y = -3x + 14.\n\n"
        + md_table(
            ["seed", "init", "training points won", "near-line points won"],
            [
                [r["seed"], r["init"], f"{r['training_won']}/{r['training']}", f"{r['near_won']}/{r['near']}"]
                for r in summary
            ],
        )
    )
    return judged_outcome(
        by_criterion("fig24", cls, f"the criterion holds in {sum(holds)} of {len(holds)} runs ({text})"),
        {"pid_mlp_better_on_training_input": True, "pid_mlp_better_outside": True},
        {"runs": summary},
        {"runs": summary, "holds": holds, "grid": rows},
        files,
        details,
        ("PID + NN better on the training input and outside it", f"criterion in {sum(holds)}/{len(holds)} runs"),
    )


def _analogue_outcome(
    item: str,
    cls: str,
    within: str,
    paper: dict[str, Any],
    holds: list[bool],
    rows: list[list[Any]],
    files: list[str],
    details: str,
    headline: tuple[str, str],
    rows_as: str = "rows",
) -> Outcome:
    """The Outcome of a hardware figure's simulated analogue, judged run by run: the criterion
    (``within``) ``holds`` or not in each run, which has a row of ``rows`` (ours, named ``rows_as``);
    ``headline`` is the hardware's figure and ours."""
    text = f"simulated analogue of a hardware figure: {within} in {sum(holds)} of {len(holds)} runs"
    hardware, simulated = headline
    return judged_outcome(
        by_criterion(item, cls, text),
        paper,
        {rows_as: rows},
        {"holds": holds, "rows": rows},
        files,
        details,
        (f"{hardware} (hardware)", f"{simulated} (simulated)"),
    )


def _example_response(ctx: Context, item: str, amp: float, freq: float, axes: tuple[int, ...], fig: str) -> Outcome:
    holds, rows = [], []
    pid = controllers_of(proto.members()[0])["pid"]
    traces: dict[str, Any] = {}
    for m, s, i in example_runs(ctx):
        nn = pid_nn(ctx, key("example1", m, s, i))
        tp = ctx.run(pid, ctx.sine_ref(amp, freq), SET_S, s)
        tn = ctx.run(nn, ctx.sine_ref(amp, freq), SET_S, s)
        if not traces:
            traces = {"pid": tp, "pid+mlp": tn}
        red = [decrease(tracking_deg(tp, a)["mean_abs_deg"], tracking_deg(tn, a)["mean_abs_deg"]) for a in axes]
        holds.append(all(r is not None and r >= REDUCTION_PCT for r in red))
        rows.append([s, i, *[("n/a" if r is None else f"{r:.1f}") for r in red]])
    ctx.step()
    cls = proto.criterion_verdict(holds, every_run=True)
    names = [("azimuth", "elevation")[a] for a in axes]
    files = [
        responses_figure(
            ctx,
            f"{item}_example1_{amp:g}deg_{freq:g}hz.png",
            f"{fig}: {amp:g}° @ {freq:g} Hz, Example 1 (simulated analogue)",
            traces,
            axes,
        )
    ]
    within = f"PID + NN reduces the mean error by at least {REDUCTION_PCT:g}%"
    details = (
        f"{fig} is a measurement on the physical set-up; here simulated, Example 1's network per run.\n\n"
        + md_table(["seed", "init", *[f"{n} reduction (%)" for n in names]], rows)
    )
    headline = ("PID + NN better than PID", f"≥ {REDUCTION_PCT:g}% in {sum(holds)}/{len(holds)} runs")
    paper = {"pid_mlp_better_than_pid": True}
    return _analogue_outcome(item, cls, within, paper, holds, rows, files, details, headline, rows_as="reductions")


def fig25(ctx: Context) -> Outcome:
    """Fig. 25: the training input 5 deg @ 3 Hz, azimuth."""
    return _example_response(ctx, "fig25", 5.0, 3.0, (0,), "Fig. 25")


def fig26(ctx: Context) -> Outcome:
    """Fig. 26: 6 deg @ 2 Hz, azimuth and elevation."""
    return _example_response(ctx, "fig26", 6.0, 2.0, (0, 1), "Fig. 26")


FIG27_PAPER = {"gain_at_3hz": 0.95, "gain_at_5hz": 0.75}
FIG27_TOLERANCE = 0.05


def fig27(ctx: Context) -> Outcome:
    """Fig. 27: the PID's elevation on the 2 deg chirp (a prediction: the elevation loop is the
    azimuth loop per unit inertia, never fitted to it)."""
    holds, rows = [], []
    for m, s in controller_runs(ctx):
        g = controller_results(ctx, m, s)["pid"]["chirp2_elevation"]
        ok = all(g[k] is not None and abs(g[k] - v) <= FIG27_TOLERANCE for k, v in FIG27_PAPER.items())
        holds.append(ok)
        rows.append([m, s, *[("n/a" if g[k] is None else f"{2 * g[k]:.3f}") for k in FIG27_PAPER]])
    cls = proto.criterion_verdict(holds, every_run=True)
    tr = ctx.cache["traces"]["pid"]
    fig, axs = new_figure(2, 1, (9.0, 6.5))
    t = tr["chirp2"]
    axs[0, 0].plot(t["t"], np.degrees(t["reference"][:, 1, 0]), "k--", lw=0.8, label="reference")
    axs[0, 0].plot(t["t"], np.degrees(t["state"][:, 2]), lw=0.9, label="PID")
    axs[0, 0].set_ylabel("Elevation (deg)")
    axs[0, 0].legend(fontsize=8)
    fr = tr["chirp2_fr"]
    axs[1, 0].plot(fr["freq_hz"], 2.0 * np.asarray(fr["gain"]), lw=1.0, label="PID")
    axs[1, 0].plot([3.0, 5.0], [1.9, 1.5], "r*", ms=12, label="paper (hardware): 1.9° @ 3 Hz, 1.5° @ 5 Hz")
    axs[1, 0].set_xlabel("Chirp frequency (Hz)")
    axs[1, 0].set_ylabel("Elevation amplitude (deg)")
    axs[1, 0].legend(fontsize=8)
    for a in axs[:, 0]:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 27: the elevation's response to the 2° chirp (central member, first run)", fontsize=10)
    files = [ctx.figure("fig27_chirp_elevation.png", fig)]
    within = f"the PID's elevation within {2 * FIG27_TOLERANCE:g}° of 1.9° at 3 Hz and 1.5° at 5 Hz"
    details = (
        "The 2° protocol chirp on both axes, 6 s; amplitude = 2° x the gain of one-cycle sine fits.\n\n"
        + md_table(["member", "seed", "at 3 Hz (deg)", "at 5 Hz (deg)"], rows)
    )
    headline = ("PID 1.9° near 3 Hz, 1.5° near 5 Hz", f"{rows[0][2]}°, {rows[0][3]}°")
    paper = {"pid_deg_at_3hz": 1.9, "pid_deg_at_5hz": 1.5}
    return _analogue_outcome("fig27", cls, within, paper, holds, rows, files, details, headline)


FIG28_TOLERANCE_DEG = 0.1


def fig28(ctx: Context) -> Outcome:
    """Fig. 28: 2 deg @ 5 Hz on the elevation (cosine), PID vs PID + NN (Example 2's network)."""
    holds, rows = [], []
    pid = controllers_of(proto.members()[0])["pid"]
    traces: dict[str, Any] = {}
    for m, s, i in example_runs(ctx, inits=False):
        tp = ctx.run(pid, ctx.sine_ref(2.0, 5.0), SET_S, s)
        tn = ctx.run(pid_nn(ctx, key("example2", m, s, i)), ctx.sine_ref(2.0, 5.0), SET_S, s)
        if not traces:
            traces = {"pid": tp, "pid+mlp": tn}
        rp, rn = reached_amplitude_deg(tp["t"], tp["state"][:, 2]), reached_amplitude_deg(tn["t"], tn["state"][:, 2])
        holds.append(abs(rn - 2.0) <= FIG28_TOLERANCE_DEG and abs(rn - 2.0) < abs(rp - 2.0))
        rows.append([s, i, f"{rp:.3f}", f"{rn:.3f}"])
    ctx.step()
    cls = proto.criterion_verdict(holds)
    files = [
        responses_figure(
            ctx,
            "fig28_example2_2deg_5hz.png",
            "Fig. 28: elevation, 2° @ 5 Hz, Example 2 (simulated analogue)",
            traces,
            (1,),
            until_s=1.5,
        )
    ]
    within = f"PID + NN within {FIG28_TOLERANCE_DEG:g}° of 2° and closer than the PID"
    details = "2° @ 5 Hz (azimuth sine, elevation cosine), 3 s; reached = max |elevation| for t >= 1 s.\n\n" + md_table(
        ["seed", "init", "PID reached (deg)", "PID + NN reached (deg)"], rows
    )
    headline = ("PID 1.55°, PID + NN 1.95°", f"PID {rows[0][2]}°, PID + NN {rows[0][3]}°")
    paper = {"pid_reached_deg": 1.55, "pid_mlp_reached_deg": 1.95}
    return _analogue_outcome("fig28", cls, within, paper, holds, rows, files, details, headline)


__all__ = ["example_runs", "fig24", "fig25", "fig26", "fig27", "fig28", "grid", "member_named"]
