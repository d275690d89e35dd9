"""The compensator studies of Sec. IV-D and beyond (a benchmark, not a test):

1. Fig. 29: a compensator trained with the *simple* inverse model (decoupled rotating inertias)
   against one trained with the *proposed* model, compared on the elevation axis, Sets 1-5.
2. Generalization: a compensator trained on plants sampled from ``wide`` against the fixed-plant
   one, both evaluated on ``wide`` plants with seeds never used in training.

    python -m gimbal_agents.compensator_study --out study/
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from typing import Any

import gimbal_gym as gg
import numpy as np
from gimbal_gym import _args, atomic, bench

from gimbal_agents.train_compensator import train


def mean_errors(results: dict, controller: str, axis: str) -> list[float]:
    """Mean-over-seeds mean absolute error (deg) on Sets 1-5 for ``controller`` / ``axis``."""
    out = []
    for k in range(1, 6):
        sel = [
            c["mean_abs_error_deg"]
            for c in results["cases"]
            if c["reference"] == f"set{k}" and c["axis"] == axis and c["controller"] == controller
        ]
        out.append(float(np.mean(sel)))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gimbal_agents.compensator_study",
        description=_args.description(__doc__),
        formatter_class=_args.HelpFormatter,
    )
    ap.add_argument("--out", required=True, help="the output directory: the compensators, study.json, study.png")
    ap.add_argument(
        "--wide-episodes",
        type=_args.positive_int,
        default=4,
        help="training plants sampled from wide (default: %(default)s)",
    )
    ap.add_argument(
        "--eval-seeds",
        type=_args.positive_int,
        default=5,
        help="held-out wide plants for evaluation (default: %(default)s)",
    )
    _args.add_debug(ap)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    paths = {}
    for name, kw in {
        "proposed": dict(inverse_model="proposed"),
        "simple": dict(inverse_model="simple"),
        "wide": dict(randomization="wide", episodes=args.wide_episodes, decimate=20, seed=1_000_000),
    }.items():
        mlp, rep = train(progress=False, **kw)
        paths[name] = os.path.join(args.out, f"compensator_{name}.json")
        gg.nn.save(mlp, paths[name])
        print(
            f"trained {name}: {rep['samples']} samples, {rep['train_s']:.1f} s, {rep['iterations']} iterations",
            file=sys.stderr,
        )
    # 1. Fig. 29 on the paper plant
    fig29, _ = bench.run_suite("paper", ["pid", f"pid+mlp:{paths['proposed']}"], progress=False)
    simple, _ = bench.run_suite("paper", [f"pid+mlp:{paths['simple']}"], progress=False)
    study: dict[str, Any] = {
        "fig29_elevation_mean_error_deg": {
            "pid": mean_errors(fig29, "pid", "elevation"),
            "pid+mlp (proposed inverse model)": mean_errors(fig29, "pid+mlp", "elevation"),
            "pid+mlp (simple inverse model)": mean_errors(simple, "pid+mlp", "elevation"),
        }
    }
    # 2. generalization: evaluation seeds 0..n-1 of `wide` (training used seed 1_000_000 and the
    # paper plant), so every evaluated plant is new to both compensators
    fixed, _ = bench.run_suite(
        "paper", ["pid", f"pid+mlp:{paths['proposed']}"], "wide", seeds=args.eval_seeds, progress=False
    )
    wide, _ = bench.run_suite("paper", [f"pid+mlp:{paths['wide']}"], "wide", seeds=args.eval_seeds, progress=False)
    study["generalization_mean_error_deg"] = {
        axis: {
            "pid": mean_errors(fixed, "pid", axis),
            "pid+mlp trained on the paper plant": mean_errors(fixed, "pid+mlp", axis),
            "pid+mlp trained on wide plants": mean_errors(wide, "pid+mlp", axis),
        }
        for axis in ("azimuth", "elevation")
    }
    atomic.write_json(os.path.join(args.out, "study.json"), study, sort_keys=False)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 3, figsize=(13, 3.8))
    for name, v in study["fig29_elevation_mean_error_deg"].items():
        axs[0].plot(range(1, 6), v, "o-", label=name)
    axs[0].set_title("Fig. 29: elevation, paper plant")
    for j, axis in enumerate(("azimuth", "elevation")):
        for name, v in study["generalization_mean_error_deg"][axis].items():
            axs[j + 1].plot(range(1, 6), v, "o-", label=name)
        axs[j + 1].set_title(f"held-out wide plants: {axis}")
    for a in axs:
        a.set_xlabel("reference set (Hz)")
        a.set_ylabel("mean tracking error (deg)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    atomic.save_figure(fig, os.path.join(args.out, "study.png"))
    print(json.dumps(study, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(_args.run_main("python -m gimbal_agents.compensator_study", main))
