"""Figs. 11 and 12 as PNGs, and the atomic writers of the outputs."""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from gimbal_gym import atomic

from .basis import regressors
from .runs import Run

__all__ = ["figures", "write_figures", "write_json"]


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def figures(result: Mapping[str, Any], runs: Mapping[str, Run]) -> dict[str, bytes]:
    """The PNGs of Figs. 11 and 12 (file name -> bytes), for the first two experiments."""
    from matplotlib.figure import Figure

    names = [e["name"] for e in result["experiments"]]
    first = runs[names[0]]
    loop = f", {first.loop} loop"
    out: dict[str, bytes] = {}
    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(first.t_cmd, first.u_d[:, 0], lw=1.0, label=r"$T_{ac}$ (ideal inverse of the command)")
    ax.plot(first.t, first.t_ma[:, 0], lw=1.0, label=r"$T_{ma}$ (ideal inverse of the measured motion)")
    ax.plot(first.t, first.t_da[:, 0], lw=1.0, label=r"$T_{da} = T_{ma} - T_{applied}$")
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Torque (N m)")
    ax.set_title(
        f"Fig. 11: azimuth torques, experiment {first.experiment.name} ({first.experiment.label}{loop})", fontsize=9
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    out["fig11_torques.png"] = _png(fig)
    if len(names) >= 2:
        fig = Figure(figsize=(8.0, 6.0), layout="constrained")
        axs = fig.subplots(2, 1, sharex=True)
        for ax, src, tag in zip(axs, names[:2], "ab"):
            k = np.asarray(next(e for e in result["experiments"] if e["name"] == src)["fit"]["coefficients"]["yaw"])
            est = regressors(first.measured) @ k
            ax.plot(first.t, first.t_da[:, 0], lw=1.0, label="real disturbance torque (measured $T_{da}$)")
            ax.plot(first.t, est, lw=1.0, ls="--", label=f"estimated, coefficients of {src}")
            ax.set_title(f"({tag}) azimuth, coefficients from {src} on the data of {names[0]}{loop}", fontsize=9)
            ax.set_ylabel("Torque (N m)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        axs[-1].set_xlabel("Time (s)")
        out["fig12_estimated_vs_real.png"] = _png(fig)
    return out


def write_figures(result: Mapping[str, Any], runs: Mapping[str, Run], out_dir: str) -> list[str]:
    """Write Figs. 11 and 12 into ``out_dir`` (atomically); returns the paths."""
    paths = []
    for name, data in figures(result, runs).items():
        path = os.path.join(out_dir, name)
        atomic.write_bytes(path, data)
        paths.append(path)
    return paths


def write_json(result: Mapping[str, Any], path: str) -> None:
    """Write ``result`` as JSON to ``path`` atomically."""
    atomic.write_json(path, result, sort_keys=False)
