"""Sec. III-B: the least-squares identification of Eqn 14's disturbance polynomial from the paper's
three open-loop data sets (Fig. 10, Eqns 15-17), Table I and Figs. 11-12, with
``gimbal_agents.identify_disturbance`` on the run's plant. The paper's point: each data set gives a
very different coefficient set, which fits its own data and fails on the others. No controller
runs here (open loop), so the regimes do not enter."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from .context import Context
from .outcome import REPRODUCED, Outcome, differs, md_table

FITS_OWN = 0.5
"""A coefficient set fits a data set when its error's RMS is below this fraction of the
disturbance torque's RMS."""


def identification(ctx: Context) -> tuple[dict[str, Any], list[str]]:
    """The identification's result (``identify_disturbance``'s JSON) and its figures (file names
    in the staging directory; Fig. 11 first), computed once per run."""

    def make() -> tuple[dict[str, Any], list[str]]:
        from gimbal_agents import identify_disturbance as ident

        result, runs = ident.identify_with_traces(
            plant=ctx.plant, seed=ctx.seed, progress=False, plant_description=ctx.plant_description
        )
        files = []
        for name, data in ident.figures(result, runs).items():
            with open(os.path.join(ctx.staging, name), "wb") as f:
                f.write(data)
            files.append(name)
        ctx.step()
        return result, sorted(files, key=lambda n: not n.startswith("fig11"))

    return ctx.shared("identification", make)


def _spread(values: list[float]) -> dict[str, Any]:
    a = np.abs(values)
    return {
        "sign_changes": bool(min(values) < 0 < max(values)),
        "ratio": float(a.max() / a.min()) if a.min() > 0 else float("inf"),
    }


def table1(ctx: Context) -> Outcome:
    """Table I: ``k1_a`` and ``k37_a`` identified from each data set."""
    result, files = identification(ctx)
    rows = result["table_i"]
    ours = {r["experiment"]: {"k1_a": r["k1_a"], "k37_a": r["k37_a"]} for r in rows}
    paper = {r["experiment"]: {"k1_a": r["paper_k1_a"], "k37_a": r["paper_k37_a"]} for r in rows if "paper_k1_a" in r}
    spread = {k: _spread([r[k] for r in rows]) for k in ("k1_a", "k37_a")}
    wild = {k: s["sign_changes"] or s["ratio"] > 3.0 for k, s in spread.items()}
    vals = "; ".join(
        f"{k}: ours {_list([r[k] for r in rows])} (paper {_list([r['paper_' + k] for r in rows if 'paper_' + k in r])})"
        for k in ("k1_a", "k37_a")
    )
    true = rows[0].get("true_k1_a"), rows[0].get("true_k37_a")
    true_text = "" if true[0] is None else f"; the plant's true k1_a, k37_a are {true[0]:g}, {true[1]:g}"
    desc = "; ".join(
        f"{k} {'changes sign' if s['sign_changes'] else 'keeps its sign'}, largest/smallest |value| {s['ratio']:.1f}"
        for k, s in spread.items()
    )
    if any(wild.values()):
        verdict = (
            f"{REPRODUCED} (the finding, not the values, which belong to the paper's hardware): the data sets give very"
            f" different coefficients ({desc}); {vals}{true_text}"
        )
    else:
        verdict = differs(f"the coefficient sets are alike ({desc}); {vals}")
    md_rows = [
        [
            r["experiment"],
            f"{r['k1_a']:.4g}",
            _g(r.get("paper_k1_a")),
            f"{r['k37_a']:.4g}",
            _g(r.get("paper_k37_a")),
            r["rank"],
            _g(r["cond"]),
        ]
        for r in rows
    ]
    joint = result["coefficients"]["yaw"]
    header = ["data set", "k1_a ours (N m s/rad)", "k1_a paper", "k37_a ours (N m)", "k37_a paper", "rank", "cond"]
    true_joint = "" if true[0] is None else f" (true {true[0]:g}, {true[1]:g})"
    details = (
        "Data sets (Sec. III-B): (1) 10° @ 2 Hz azimuth and 7° @ 2 Hz elevation, (2) 3° @ 5 Hz, (3) 5° @ 4 Hz on both"
        " axes, azimuth sines and elevation cosines, run open loop (Fig. 10) on the run's plant; the measured residual"
        " T_da is fitted on the measured state by least squares, one coefficient set per data set"
        " (gimbal_agents.identify_disturbance).\n\n"
        + md_table(header, md_rows)
        + f"\n\nThe joint fit over the three data sets: k1_a = {joint[0]:.4g}, k37_a = {joint[36]:.4g}{true_joint}."
        + " Each single data set's regression is badly conditioned (cond, the condition number above), which is why the"
        + " coefficient sets differ. Fig. 11 (the azimuth's T_ac, T_ma and T_da for data set (1)) is the file of this"
        + " item."
    )
    o = Outcome(paper, ours, verdict, files[:1], details, {"spread": spread})
    o.headline = (
        "k1_a "
        + " / ".join(f"{v['k1_a']:g}" for v in paper.values())
        + "; k37_a "
        + " / ".join(f"{v['k37_a']:g}" for v in paper.values()),
        "k1_a "
        + " / ".join(f"{v['k1_a']:.3g}" for v in ours.values())
        + "; k37_a "
        + " / ".join(f"{v['k37_a']:.3g}" for v in ours.values()),
    )
    return o


def _list(values: list[float]) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def _g(v: Any) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def fig12(ctx: Context) -> Outcome:
    """Fig. 12: the coefficients of (1) and of (2) applied to data set (1)."""
    result, files = identification(ctx)
    cross = result["cross_application"]
    f12 = {(e["coefficients_from"], e["applied_to"]): e for e in cross["fig12"]}
    names = [e["name"] for e in result["experiments"]]
    own = f12[names[0], names[0]]["yaw"]
    other = f12[names[1], names[0]]["yaw"]
    rel_own = own["error_rms"] / own["real_rms"]
    rel_other = other["error_rms"] / other["real_rms"]
    ours = {
        f"{names[0]}_on_{names[0]}": rel_own,
        f"{names[1]}_on_{names[0]}": rel_other,
        "relative_error_yaw": cross["relative_error"]["yaw"],
    }
    text = (
        f"relative RMS error of the azimuth estimate on data set {names[0]}: {rel_own:.3f} with its own coefficients, "
        f"{rel_other:.3f} with those of {names[1]}"
    )
    off = [
        v for i, row in enumerate(cross["relative_error"]["yaw"]) for j, v in enumerate(row) if i != j and v is not None
    ]
    if rel_own < FITS_OWN and rel_other > 1.0:
        verdict = (
            f"{REPRODUCED}: {text}: each set fits its own data and fails on another (every cross-application: relative "
            f"error {min(off):.2f} to {max(off):.2f})"
        )
    else:
        verdict = differs(text)
    rel = cross["relative_error"]["yaw"]
    md_rows = [[f"from {names[i]}"] + [_g(v) for v in rel[i]] for i in range(len(names))]
    details = (
        "Relative RMS error (estimate minus measured T_da, over the RMS of T_da) of the azimuth disturbance estimate,"
        " each data set's coefficients (rows) applied to each data set (columns):\n\n"
        + md_table(["coefficients"] + [f"on {n}" for n in names], md_rows)
    )
    paper = {f"{names[0]}_on_{names[0]}": "fits", f"{names[1]}_on_{names[0]}": "fails"}
    o = Outcome(paper, ours, verdict, files[1:], details)
    o.headline = (
        f"{names[0]} fits {names[0]}; {names[1]} fails on {names[0]}",
        f"relative error {rel_own:.3f} / {rel_other:.3g}",
    )
    return o
