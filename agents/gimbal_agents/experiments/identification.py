"""Sec. III-B: the least-squares identification of Eqn 14's disturbance polynomial from the paper's
three data sets (Fig. 10, Eqns 15-17), Table I and Figs. 11-12, with ``gimbal_agents.identify`` on
the run's plant. The paper's point is a conclusion: each data set gives a very different coefficient
set, which fits its own data and fails on the others, so no polynomial represents the disturbance
over the operating range, hence the NN. The protocol judges that conclusion by held-out R²: the
joint fit's on an experiment no coefficient set was fitted on, against the single sets'."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import protocol as proto
from .context import Context
from .outcome import Outcome, md_table, verdict

FAILS = 0.5
"""The conclusion holds when the joint fit's held-out R² is below this (the protocol)."""
FITS = 0.9
"""A polynomial fits (the conclusion differs) when the joint fit's held-out R² reaches this."""
OWN_FITS = 0.5
"""Fig. 12: a data set's own coefficients fit it when their R² exceeds this (the protocol)."""
AXES = ("yaw", "pitch")


def identification(ctx: Context) -> tuple[dict[str, Any], list[str]]:
    """The identification's result (``identify``'s JSON) and its figures (file names in the staging
    directory; Fig. 11 first), computed once per run."""

    def make() -> tuple[dict[str, Any], list[str]]:
        from gimbal_agents import identify as ident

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


def _g(v: Any) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def table1(ctx: Context) -> Outcome:
    """Table I: ``k1_a`` and ``k37_a`` per data set, and the conclusion the paper draws from them."""
    result, files = identification(ctx)
    rows = result["table_i"]
    ours = {r["experiment"]: {"k1_a": r["k1_a"], "k37_a": r["k37_a"]} for r in rows}
    paper = {r["experiment"]: {"k1_a": r["paper_k1_a"], "k37_a": r["paper_k37_a"]} for r in rows if "paper_k1_a" in r}
    spread = {k: _spread([r[k] for r in rows]) for k in ("k1_a", "k37_a")}
    disagree = any(s["sign_changes"] or s["ratio"] > 3.0 for s in spread.values())
    r2 = result["held_out"]["r2"]
    single = result["held_out"]["single_r2"]
    joint_az = float(r2["yaw"])
    desc = "; ".join(
        f"{k} {'changes sign' if s['sign_changes'] else 'keeps its sign'}, largest/smallest |value| {s['ratio']:.1f}"
        for k, s in spread.items()
    )
    held = result["held_out"]["label"] or result["held_out"]["name"]
    singles = ", ".join(f"{n} {_g(v['yaw'])}" for n, v in single.items())
    text = (
        f"the single-set coefficients {'disagree' if disagree else 'agree'} ({desc}); on the held-out experiment ({held})"
        f" the joint fit explains R² {joint_az:.3f} of the azimuth's measured residual (pitch {_g(r2['pitch'])}),"
        f" the single sets {singles}"
    )
    if disagree and joint_az < FAILS:
        cls = proto.REPRODUCED
        why = f"{text}: no polynomial represents the disturbance, as the paper concludes"
    elif joint_az >= FITS:
        cls = proto.DIFFERS
        why = (
            f"{text}: a polynomial fitted jointly does represent this plant's disturbance, which contradicts the paper's"
            " conclusion (this plant's disturbance is Eqns 18-19, itself a polynomial of Eqn 14; the single sets"
            " disagree because each alone is badly conditioned, cond "
            + ", ".join(f"{r['cond']:.2g}" for r in rows if r["cond"] is not None)
            + ")"
        )
    else:
        cls = proto.INCONCLUSIVE
        why = text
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
    details = (
        "Data sets (Sec. III-B): (1) 10° @ 2 Hz azimuth and 7° @ 2 Hz elevation, (2) 3° @ 5 Hz, (3) 5° @ 4 Hz on both"
        f" axes, run as `gimbal_agents.identify` decides (loop: {result['settings'].get('loop', 'open')}); the"
        " measured residual T_da fitted on the measured state by least squares, one coefficient set per data set.\n\n"
        + md_table(
            ["data set", "k1_a ours (N m s/rad)", "k1_a paper", "k37_a ours (N m)", "k37_a paper", "rank", "cond"],
            md_rows,
        )
        + f"\n\nHeld-out R² on {held} (azimuth / pitch): joint fit {joint_az:.4f} / {_g(r2['pitch'])}; "
        + "; ".join(f"{n} alone {_g(v['yaw'])} / {_g(v['pitch'])}" for n, v in single.items())
        + ". The values of Table I belong to the paper's hardware; what is judged is the conclusion."
    )
    measured = {
        "held_out_r2": r2,
        "single_held_out_r2": single,
        "spread": spread,
        "coefficient_sets_disagree": disagree,
    }
    o = Outcome(paper, ours, verdict(cls, why), proto.item_criterion("table1"), measured, files[:1], details)
    o.headline = (
        "the sets disagree: no polynomial fits (hence the NN)",
        f"sets disagree: {disagree}; joint held-out R² {joint_az:.3f}",
    )
    return o


def fig12(ctx: Context) -> Outcome:
    """Fig. 12: the coefficients of (1) and of (2) applied to data set (1)."""
    result, files = identification(ctx)
    names = [e["name"] for e in result["experiments"]]
    r2 = result["cross_application"]["r2"]["yaw"]
    own, other = r2[0][0], r2[1][0]
    text = (
        f"azimuth R² on data set {names[0]}: {own:.3f} with its own coefficients (a fit of 37 parameters to its own"
        f" data, trivially good), {other:.3g} with those of {names[1]}"
    )
    holds = own > OWN_FITS and other < 0.0
    cls = proto.REPRODUCED if holds else proto.DIFFERS
    md_rows = [[f"from {names[i]}"] + [_g(v) for v in r2[i]] for i in range(len(names))]
    details = (
        "R² (1 - SSE/SST about the mean) of the azimuth estimate against the measured T_da, each data set's"
        " coefficients (rows) applied to each data set (columns); the diagonal is each set's own fit:\n\n"
        + md_table(["coefficients"] + [f"on {n}" for n in names], md_rows)
    )
    measured = {"own_r2": own, "cross_r2": other, "r2_matrix": result["cross_application"]["r2"]}
    paper = {f"{names[0]}_on_{names[0]}": "fits", f"{names[1]}_on_{names[0]}": "fails"}
    o = Outcome(paper, measured, verdict(cls, text), proto.item_criterion("fig12"), measured, files[1:], details)
    o.headline = (f"{names[0]} fits {names[0]}; {names[1]} fails on {names[0]}", f"R² {own:.3f} / {other:.3g}")
    return o
