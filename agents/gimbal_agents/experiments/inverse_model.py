"""Sec. IV-D, Fig. 29: NNs trained with the simple inverse model (decoupled rotating inertias,
``T_a = J_azz psi_dd``, ``T_e = J_myy theta_dd``) and with the proposed one (the Newton-Euler
inverse of Sec. II) for the residual of Fig. 13: the elevation's mean tracking error over Reference
Sets 1-5 with each, in both regimes."""

from __future__ import annotations

from typing import Any

from gimbal_gym import bench

from .comparison import SETS
from .context import REGIMES, Context, new_figure
from .measures import tracking_deg
from .outcome import REPRODUCED, Outcome, differs, md_table
from .training import pid_nn

KINDS = (("pid", "PID"), ("simple", "PID + NN, simple inverse model"), ("proposed", "PID + NN, proposed inverse model"))


def fig29(ctx: Context) -> Outcome:
    """Fig. 29: elevation mean errors of the simple- and proposed-model NNs over Sets 1-5."""
    cases = {c.name: c for c in bench.paper_cases()}
    ours: dict[str, Any] = {}
    for regime in REGIMES:
        ctrls = {
            "pid": ctx.controller("pid", regime),
            "simple": pid_nn(ctx, "simple", regime),
            "proposed": pid_nn(ctx, "main", regime),
        }
        ours[regime] = {
            k: [tracking_deg(ctx.run(c, cases[s].reference, cases[s].duration), 1)["mean_abs_deg"] for s in SETS]
            for k, c in ctrls.items()
        }
        ctx.step()
    fig, axs = new_figure(1, 2, (11.0, 4.2))
    freqs = list(range(1, 6))
    for j, regime in enumerate(REGIMES):
        for k, label in KINDS:
            axs[0, j].plot(freqs, ours[regime][k], "o-", label=label)
        axs[0, j].set_yscale("log")
        axs[0, j].set_title(f"{regime} regime", fontsize=9)
        axs[0, j].set_xlabel("Reference Set frequency (Hz)")
        axs[0, j].grid(alpha=0.3, which="both")
    axs[0, 0].set_ylabel("Elevation mean tracking error (deg)")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(
        "Fig. 29: elevation, NNs trained with the simple and the proposed inverse dynamics models", fontsize=10
    )
    files = [ctx.figure("fig29_inverse_models.png", fig)]
    p = ours["paper"]
    better = [k + 1 for k in range(5) if p["proposed"][k] < p["simple"][k]]
    text = (
        f"the proposed model's NN has the lower elevation mean error on sets {better or 'none'} of 1-5 (mean over the"
        f" sets {sum(p['proposed']) / 5:.4f} deg against {sum(p['simple']) / 5:.4f} deg with the simple model)"
    )
    verdict = f"{REPRODUCED}: {text}" if len(better) == 5 else differs(text)
    rows = [[regime, label] + [f"{v:.4f}" for v in ours[regime][k]] for regime in REGIMES for k, label in KINDS]
    details = (
        "Elevation mean tracking error (deg) per Reference Set (3 s, azimuth sine and elevation cosine). Both networks "
        "use the main recipe (the paper's training sweep plus 2, 5, 8° sweeps), only the inverse model of the residual "
        "differs.\n\n" + md_table(["regime", "controller"] + [f"Set {k}" for k in freqs], rows)
    )
    o = Outcome({"proposed_better_than_simple": True}, ours, verdict, files, details)

    def lower(r: str) -> list[int] | str:
        return [k + 1 for k in range(5) if ours[r]["proposed"][k] < ours[r]["simple"][k]] or "none"

    o.headline = (
        "the proposed model's NN is better",
        {
            r: f"proposed lower on sets {lower(r)}; "
            f"mean {sum(ours[r]['proposed']) / 5:.4f}° vs {sum(ours[r]['simple']) / 5:.4f}°"
            for r in REGIMES
        },
    )
    return o
