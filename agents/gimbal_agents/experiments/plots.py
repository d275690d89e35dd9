"""Figures the items share: a prediction cell's runs against its pre-registered band, and time
responses of several controllers."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .context import Context, deg, finish_panel, new_figure

LABELS = {"pid": "PID", "pid+mlp": "PID + NN", "adrc": "ADRC", "inverse": "Inverse Model"}
"""The controllers' names in the paper."""


def cells_figure(ctx: Context, name: str, title: str, entries: Sequence[Mapping[str, Any]]) -> str:
    """One panel per prediction cell: every run's value, the band shaded, the paper's figure as a
    star; written as ``name``."""
    n = len(entries)
    fig, axs = new_figure(1, n, (3.2 * n, 3.6))
    for ax, e in zip(axs[0], entries, strict=True):
        vals = [v for v in e["values"] if v is not None]
        lo, hi = e["band"]
        span = [v for v in [*vals, lo, hi] if v is not None]
        if isinstance(e["paper"], (int, float)):
            span.append(float(e["paper"]))
        ymin, ymax = (min(span), max(span)) if span else (0.0, 1.0)
        pad = 0.1 * (ymax - ymin or 1.0)
        ax.axhspan(ymin - pad if lo is None else lo, ymax + pad if hi is None else hi, color="tab:green", alpha=0.15)
        ax.plot(np.zeros(len(vals)) + np.linspace(-0.15, 0.15, max(len(vals), 1))[: len(vals)], vals, "o", ms=4)
        if isinstance(e["paper"], (int, float)):
            ax.plot([0], [e["paper"]], "r*", ms=12, label="paper")
        else:
            ax.text(0.0, ymax + 0.5 * pad, f"paper: {e['paper']}", ha="center", fontsize=7)
        ax.set_xlim(-0.5, 0.5)
        ax.set_xticks([])
        ax.set_ylim(ymin - pad, ymax + pad)
        ax.set_title(f"{e['id']}: {e['class']}", fontsize=8)
        ax.grid(alpha=0.3)
    if any(isinstance(e["paper"], (int, float)) for e in entries):
        axs[0, 0].legend(fontsize=7)
    fig.suptitle(title + " (runs as dots, the pre-registered band shaded; the paper as a star)", fontsize=9)
    return ctx.figure(name, fig)


def responses_figure(
    ctx: Context,
    name: str,
    title: str,
    traces: Mapping[str, Mapping[str, Any]],
    axes: Sequence[int] = (0,),
    until_s: float | None = None,
) -> str:
    """Time responses of several controllers (``{label key: trace}``) on the same reference, one
    panel per axis; written as ``name``."""
    fig, axs = new_figure(len(axes), 1, (9.0, 3.4 * len(axes)), sharex=True)
    for row, axis in enumerate(axes):
        ax = axs[row, 0]
        first = True
        for k, tr in traces.items():
            t = np.asarray(tr["t"])
            sel = t <= until_s if until_s is not None else np.ones(len(t), bool)
            if first:
                ax.plot(t[sel], deg(tr["reference"][sel, axis, 0]), "k--", lw=1.0, label="reference")
                first = False
            ax.plot(t[sel], deg(tr["state"][sel, 2 * axis]), lw=1.0, label=LABELS.get(k, k))
        ax.set_ylabel(("Azimuth", "Elevation")[axis] + " (deg)")
        finish_panel(ax, ("azimuth", "elevation")[axis])
    fig.suptitle(title, fontsize=10)
    return ctx.figure(name, fig)
