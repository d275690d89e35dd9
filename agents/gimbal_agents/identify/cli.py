"""Identify the disturbance polynomial of Eqn 14 by least squares (Sec. III-B, Table I, Figs.
10-12) on the simulated real plant, open loop as Fig. 10 draws it or, for a plant whose
disturbance makes the open loop diverge, with the paper regime's PID in the loop.

    gimbal-gym identify --out results/ident
    gimbal-gym identify --out DIR --plant plant.json --loop closed --duration 10 --no-plots
    python -m gimbal_agents.identify_disturbance --out DIR      (the same command)

writes ``DIR/identification.json`` (its schema: ``gimbal_agents.identify``), ``DIR/fig11_torques.png``
and ``DIR/fig12_estimated_vs_real.png``.

Exit status: 0 done; 1 the disturbance cannot be identified (no excitation, a rank-deficient
regression, a diverging or unsupported plant); 2 usage errors (arguments, a bad ``--plant`` or
``--experiments`` file, an unwritable ``--out``). Errors are one line on stderr; a failed run
writes nothing (an earlier identification.json stays as it was). Every file is written
atomically (temporary file in the same directory, fsync, rename).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence

from gimbal_gym import atomic, cli_args

from .basis import AXES
from .experiments import PAPER_EXPERIMENTS, load_experiments
from .figures import figures, write_json
from .identification import LOOP_MODES, identify_with_traces, table_i_markdown
from .plant import plant_from_file

__all__ = ["PROG", "main"]

PROG = "gimbal-gym identify"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors that name the option (exit status 2)."""

    def error(self, message: str):  # type: ignore[override]
        print(f"{self.prog}: error: {message} ({self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def _fraction(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The command line's parser."""
    ap = _Parser(prog=prog, description=cli_args.description(__doc__), formatter_class=cli_args.HelpFormatter)
    ap.add_argument("--out", required=True, help="the output directory: identification.json and the figures (required)")
    ap.add_argument(
        "--plant",
        default=None,
        help="a params JSON (gg.Params.to_json) or a full plant JSON "
        "(gg.randomize.sample); default: the 'paper' preset's plant for --seed",
    )
    ap.add_argument("--seed", type=cli_args.seed, default=0, help="plant and sensor-noise seed (default 0)")
    ap.add_argument(
        "--duration", type=cli_args.float_in(0.05, 600.0, " s"), default=5.0, help="seconds per experiment (default 5)"
    )
    ap.add_argument(
        "--experiments",
        default=None,
        help="a JSON file holding a list of experiments, instead of the paper's three (default: the paper's) "
        "([{'name', 'reference': {'azimuth', 'elevation'}}], gg.reference dicts in rad)",
    )
    ap.add_argument(
        "--signals",
        choices=("measured", "true"),
        default="measured",
        help="fit the measured residual on the measured state (the paper's, default) or the true ones",
    )
    ap.add_argument(
        "--loop",
        choices=LOOP_MODES,
        default="auto",
        help="run the experiments open loop (Fig. 10), closed loop (the paper regime's PID in the loop), "
        "or auto: open loop unless an experiment diverges there, then all closed loop (default auto)",
    )
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    cli_args.add_debug(ap)
    return ap


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """The command line; returns the exit status (0 done, 1 not identifiable, 2 bad usage)."""
    args = build_parser(prog).parse_args(argv)
    t0 = time.perf_counter()

    def fail(code: int, e: BaseException | str) -> int:
        print(
            f"{prog}: error: {cli_args.one_line(e, with_type=False) if isinstance(e, BaseException) else e}",
            file=sys.stderr,
        )
        return code

    why = atomic.check_out_dir(args.out)  # (nothing is created before the inputs are read)
    if why is not None:
        return fail(2, f"--out {args.out!r} {why}")
    try:
        plant, described = (None, None) if args.plant is None else plant_from_file(args.plant, args.seed)
        if described is not None:
            described = {
                "source": f"--plant {described['plant_file']} ({described['plant_file_kind']} file, "
                f"randomization '{described['randomization']}', seed {args.seed})",
                **described,
            }
        experiments = PAPER_EXPERIMENTS if args.experiments is None else tuple(load_experiments(args.experiments))
    except ValueError as e:
        return fail(2, e)
    try:
        result, runs = identify_with_traces(
            plant,
            experiments,
            args.duration,
            args.seed,
            signals=args.signals,
            progress=not args.no_progress,
            plant_description=described,
            loop=args.loop,
        )
        pngs = {} if args.no_plots else figures(result, runs)
    except (ValueError, ArithmeticError) as e:
        return fail(1, e)
    try:
        # (staged: a run that fails while writing, or moving in, leaves the earlier run's files)
        with atomic.staged_outputs(args.out, last=("identification.json",)) as staging:
            for name, data in pngs.items():
                atomic.write_bytes(os.path.join(staging, name), data)
            result["files"] = ["identification.json", *pngs]
            result["wall_time_s"] = time.perf_counter() - t0
            write_json(result, os.path.join(staging, "identification.json"))
    except OSError as e:
        return fail(1, f"cannot write the results into {args.out!r} ({cli_args.one_line(e, with_type=False)})")
    s = result["settings"]
    print(
        f"Eqn 14 identified on {result['plant']['source']} from {', '.join(e.name for e in experiments)}, "
        f"{s['loop']} loop ({s['loop_reason']}): rank {result['fit']['rank']}, "
        f"condition number {result['fit']['cond']:.3g}"
    )
    print(table_i_markdown(result))
    ho = result["held_out"]
    if ho:
        for a in AXES:
            print(
                f"held-out {ho['name']} {a}: true disturbance RMS {ho[a]['true_disturbance_rms']:.4g} N m, "
                f"model error RMS {ho[a]['model_error_rms']:.4g} N m (variance explained "
                f"{_fraction(ho[a]['variance_explained'])}; R^2 on the measured residual {_fraction(ho['r2'][a])})"
            )
    path = os.path.join(args.out, "identification.json")
    print(f"wrote {path}" + (f" and {len(pngs)} figures" if pngs else "") + f" in {result['wall_time_s']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(cli_args.run_main(PROG, main))
