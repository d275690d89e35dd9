"""The paper's remark that the "ADRC requires tuning and design effort for different reference sets
(Fig. 23)": the protocol's ADRC search (the grid at the PID's bandwidth) rerun with each Reference
Set's own cost instead of the pulse's, against the one pulse tuning for all sets."""

from __future__ import annotations

from typing import Any

import gimbal_gym as gg

from . import protocol as proto
from .context import Context, new_figure
from .measures import tracking_deg
from .outcome import Outcome, by_criterion, judged_outcome, md_table
from .runs import SET_S, SETS, decrease, run_seeds

RETUNE_GAIN_PCT = 10.0
"""A retuning counts on a set when it lowers that set's azimuth mean error by this much."""


def retuned(ctx: Context, k: int) -> dict[str, Any]:
    """The ADRC tuned on Reference Set ``k``'s own cost (``gg.controllers.tune_adrc``, computed once)."""

    def make() -> dict[str, Any]:
        r = gg.controllers.tune_adrc(
            f"set{k}", feedforward=bool(gg.controllers.preset("adrc", "paper")["feedforward"]), elevation=ctx.elevation
        )
        ctx.step()
        return r

    return ctx.shared(f"adrc_retuned:{k}", make)


def adrc_retuning(ctx: Context) -> Outcome:
    """The ADRC retuned per Reference Set against the single pulse tuning."""
    seeds = run_seeds(ctx)
    single = gg.controllers.make("adrc", None, "paper")
    table: dict[int, list[dict[str, Any]]] = {}
    holds = []
    for s in seeds:
        gains = []
        for k in SETS:
            cfg = retuned(ctx, k)["config"]
            one = tracking_deg(ctx.run(single, ctx.set_ref(k), SET_S, s), 0)["mean_abs_deg"]
            per = tracking_deg(ctx.run(gg.controllers.make("adrc", cfg, "paper"), ctx.set_ref(k), SET_S, s), 0)[
                "mean_abs_deg"
            ]
            g = decrease(one, per)
            gains.append(g)
            table.setdefault(k, []).append({"seed": s, "single_deg": one, "retuned_deg": per, "gain_pct": g})
        holds.append(sum(g is not None and g >= RETUNE_GAIN_PCT for g in gains) >= 2)
    cls = proto.criterion_verdict(holds)
    shipped = gg.controllers.preset("adrc", "paper")["azimuth"]
    fig, axs = new_figure(1, 1, (7.0, 4.0))
    ax = axs[0, 0]
    ax.bar([k - 0.2 for k in SETS], [table[k][0]["single_deg"] for k in SETS], width=0.4, label="one pulse tuning")
    ax.bar([k + 0.2 for k in SETS], [table[k][0]["retuned_deg"] for k in SETS], width=0.4, label="retuned per set")
    ax.set_xlabel("Reference Set")
    ax.set_ylabel("Azimuth mean error (deg)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.suptitle("The ADRC retuned for each Reference Set (first noise seed)", fontsize=10)
    files = [ctx.figure("adrc_retuning.png", fig)]
    rows = [
        [
            f"Set {k}",
            f"{retuned(ctx, k)['chosen']['wc']:.1f} / {retuned(ctx, k)['chosen']['wo']:.1f}",
            f"{table[k][0]['single_deg']:.4f}",
            f"{table[k][0]['retuned_deg']:.4f}",
            ", ".join("n/a" if r["gain_pct"] is None else f"{r['gain_pct']:.1f}" for r in table[k]),
        ]
        for k in SETS
    ]
    n_sets = [
        sum(r["gain_pct"] is not None and r["gain_pct"] >= RETUNE_GAIN_PCT for r in (table[k][j] for k in SETS))
        for j in range(len(seeds))
    ]
    text = f"retuning gains at least {RETUNE_GAIN_PCT:g}% on {', '.join(map(str, n_sets))} of 5 sets (per noise seed)"
    details = (
        f"The pulse tuning (wc / wo = {shipped['wc']:.1f} / {shipped['wo']:.1f} rad/s) against the same grid and band"
        " searched with each set's own cost (mean |e| / A + the effort term).\n\n"
        + md_table(
            ["set", "retuned wc / wo (rad/s)", "one tuning (deg)", "retuned (deg, first seed)", "gain per seed (%)"],
            rows,
        )
    )
    return judged_outcome(
        by_criterion("adrc_retuning", cls, text),
        {"adrc_needs_retuning_per_set": True},
        {"sets_gaining_per_seed": n_sets},
        {"per_set": {str(k): v for k, v in table.items()}, "holds": holds},
        files,
        details,
        ("ADRC needs retuning per reference set", text),
    )
