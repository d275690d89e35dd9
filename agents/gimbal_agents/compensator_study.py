"""The compensator studies of Sec. IV-D and beyond (a benchmark, not a test).

1. Fig. 29: a compensator trained with the *simple* inverse model (decoupled rotating inertias)
   against one trained with the *proposed* model, compared on the elevation axis, Sets 1-5.
2. Generalization: a compensator trained on plants sampled from ``wide`` against the fixed-plant
   one, both evaluated on the held-out ``wide`` plants: the robustness suite's, seeds from
   ``gimbal_gym.bench.HELDOUT_SEED`` (900000), never used in training.

    gimbal-gym study --out runs/study
    python -m gimbal_agents.compensator_study --out runs/study      (the same command)

Prints a line per stage on stderr and the tables at the end; writes the three compensators,
``study.json`` and ``study.png`` to ``--out`` (each atomically; ``--out`` is checked before the
first training).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

import gimbal_gym as gg
import numpy as np
from gimbal_gym import atomic, bench, cli_args

from gimbal_agents.train_compensator import add_episodes, train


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


def markdown(study: dict[str, Any], seeds: list[int]) -> str:
    """The study's tables: mean absolute tracking error (deg) per reference set."""
    lines = ["", "**Fig. 29: elevation, paper plant, mean absolute error (deg)**", ""]

    def table(rows: dict[str, list[float]]) -> None:
        lines.append("| controller | " + " | ".join(f"Set {k}" for k in range(1, 6)) + " |")
        lines.append("|---|" + "---|" * 5)
        for name, v in rows.items():
            lines.append(f"| {name} | " + " | ".join(f"{x:.4g}" for x in v) + " |")

    table(study["fig29_elevation_mean_error_deg"])
    for axis, rows in study["generalization_mean_error_deg"].items():
        lines += [
            "",
            f"**Held-out wide plants (seeds {seeds[0]}..{seeds[-1]}), {axis}: mean absolute error (deg), mean over plants**",
            "",
        ]
        table(rows)
    return "\n".join(lines)


PROG = "gimbal-gym study"


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """The command line (``gimbal-gym study``); returns the exit status."""
    ap = argparse.ArgumentParser(
        prog=prog, description=cli_args.description(__doc__), formatter_class=cli_args.HelpFormatter
    )
    ap.add_argument("--out", required=True, help="the output directory: the compensators, study.json, study.png")
    add_episodes(ap, "--wide-episodes", 4, "training plants sampled from wide")
    ap.add_argument(
        "--eval-seeds",
        type=cli_args.int_in(1, 10_000),
        default=5,
        help=f"held-out wide plants for evaluation, seeds {bench.HELDOUT_SEED}.. (default: %(default)s)",
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    cli_args.add_debug(ap)
    args = ap.parse_args(argv)
    why = atomic.check_out_dir(args.out)
    if why:  # before the trainings: a bad --out fails at once
        print(f"{prog}: error: --out {args.out!r}: {why}", file=sys.stderr)
        return 2
    seeds = bench.heldout_seeds(args.eval_seeds)
    stages = 7
    t0 = time.perf_counter()

    def stage(k: int, text: str) -> None:
        if not args.no_progress:
            print(f"[{k}/{stages}] {text} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    # all or nothing: the compensators, study.json and study.png move into --out together at the
    # end, so a failed or interrupted study leaves the earlier one's files as they were
    # (the trainings too: a failed evaluation keeps none of them)
    try:
        with atomic.staged_outputs(args.out, last=("study.json",)) as staging:
            paths = {}
            for k, (name, kw) in enumerate(
                {
                    "proposed": dict(inverse_model="proposed"),
                    "simple": dict(inverse_model="simple"),
                    "wide": dict(randomization="wide", episodes=args.wide_episodes, decimate=20, seed=1_000_000),
                }.items(),
                start=1,
            ):
                stage(k, f"training the {name} compensator")
                mlp, rep = train(progress=False, **kw)
                paths[name] = os.path.join(staging, f"compensator_{name}.json")
                gg.nn.save(mlp, paths[name])
                if not args.no_progress:
                    print(
                        f"      trained {name}: {rep['samples']} samples, {rep['train_s']:.1f} s, {rep['iterations']} iterations",
                        file=sys.stderr,
                    )
            # 1. Fig. 29 on the paper plant
            stage(4, "Fig. 29: the paper suite on the paper plant (proposed inverse model)")
            fig29, _ = bench.run_suite("paper", ["pid", f"pid+mlp:{paths['proposed']}"], progress=False)
            stage(5, "Fig. 29: the paper suite on the paper plant (simple inverse model)")
            simple, _ = bench.run_suite("paper", [f"pid+mlp:{paths['simple']}"], progress=False)
            study: dict[str, Any] = {
                "options": {"wide_episodes": args.wide_episodes, "eval_seeds": args.eval_seeds},
                "fig29_elevation_mean_error_deg": {
                    "pid": mean_errors(fig29, "pid", "elevation"),
                    "pid+mlp (proposed inverse model)": mean_errors(fig29, "pid+mlp", "elevation"),
                    "pid+mlp (simple inverse model)": mean_errors(simple, "pid+mlp", "elevation"),
                },
            }
            # 2. generalization on the held-out wide plants (the robustness suite's seeds; training used
            # seed 1_000_000 and the paper plant), so every evaluated plant is new to both compensators
            stage(6, f"generalization: {len(seeds)} held-out wide plants, the paper-plant compensator")
            fixed, _ = bench.run_suite(
                "paper", ["pid", f"pid+mlp:{paths['proposed']}"], "wide", seeds=seeds, progress=False, aggregate=False
            )
            stage(7, f"generalization: {len(seeds)} held-out wide plants, the wide-plant compensator")
            wide, _ = bench.run_suite(
                "paper", [f"pid+mlp:{paths['wide']}"], "wide", seeds=seeds, progress=False, aggregate=False
            )
            study["heldout_seeds"] = seeds
            study["generalization_mean_error_deg"] = {
                axis: {
                    "pid": mean_errors(fixed, "pid", axis),
                    "pid+mlp trained on the paper plant": mean_errors(fixed, "pid+mlp", axis),
                    "pid+mlp trained on wide plants": mean_errors(wide, "pid+mlp", axis),
                }
                for axis in ("azimuth", "elevation")
            }
            atomic.write_json(os.path.join(staging, "study.json"), study, sort_keys=False)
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
                axs[j + 1].set_title(f"held-out wide plants (seeds {seeds[0]}..{seeds[-1]}): {axis}")
            for a in axs:
                a.set_xlabel("reference set (Hz)")
                a.set_ylabel("mean tracking error (deg)")
                a.grid(alpha=0.3)
                a.legend(fontsize=7)
            fig.tight_layout()
            atomic.save_figure(fig, os.path.join(staging, "study.png"))
    except OSError as e:
        print(f"{prog}: error: writing to --out {args.out!r}: {e}", file=sys.stderr)
        return 1
    print(markdown(study, seeds))
    print(
        f"\nwrote {os.path.join(args.out, 'study.json')}, study.png and 3 compensators"
        f" ({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    prog = "python -m gimbal_agents.compensator_study"
    sys.exit(cli_args.run_main(prog, lambda argv: main(argv, prog=prog)))
