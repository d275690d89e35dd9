"""``gimbal-gym bench``: the command line of the suites (``gimbal-gym bench {paper,robustness,
throughput} --help``)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

import gimbal_gym as gg
from gimbal_gym import atomic
from gimbal_gym._args import positive_float
from gimbal_gym.policies import runner_name

from . import report, robustness, throughput
from .paper import CASE_ORDER, SUITES, run_suite

CONTROLLER_HELP = "comma-separated: pid, adrc, inverse, pid+mlp:PATH (MLP weights), sb3:PATH (SB3 model.zip), py:MODULE:CALLABLE (your policy)"
OTHER_SUITES = ("robustness", "throughput")


def parse_controller_configs(items: Sequence[str] | None, controllers: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``--controller-config NAME=FILE.json`` values: ``{NAME: the file's JSON object}``. NAME
    must be the table name of one of ``controllers`` (e.g. ``pid``, ``pid+mlp``, ``sb3:model``)
    and appear once; raises ``ValueError`` naming what is wrong (the keys themselves are checked
    when the controllers are built, before any run)."""
    names = [runner_name(c) for c in controllers]
    out: dict[str, dict[str, Any]] = {}
    for item in items or []:
        name, sep, path = item.partition("=")
        name, path = name.strip(), path.strip()
        if not sep or not name or not path:
            raise ValueError(f"--controller-config {item!r}: expected NAME=FILE.json")
        if name not in names:
            raise ValueError(f"--controller-config {item!r}: {name!r} is not one of --controllers ({', '.join(names)})")
        if name in out:
            raise ValueError(f"--controller-config: {name!r} given twice")
        try:
            with open(path, encoding="utf-8") as f:
                cfg = json.load(f)
        except FileNotFoundError:
            raise ValueError(f"--controller-config {item!r}: no file {path!r}") from None
        except (OSError, UnicodeDecodeError) as e:
            raise ValueError(f"--controller-config {item!r}: cannot read {path!r} ({e})") from None
        except json.JSONDecodeError as e:
            raise ValueError(f"--controller-config {item!r}: {path!r} is not JSON ({e})") from None
        if not isinstance(cfg, dict):
            raise ValueError(
                f"--controller-config {item!r}: {path!r} must hold a JSON object, got {type(cfg).__name__}"
            )
        out[name] = cfg
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="gimbal-gym bench", description="Run the paper's benchmark suite.")
    ap.add_argument("--suite", default="paper", choices=sorted(SUITES) + list(OTHER_SUITES))
    ap.add_argument("--controllers", default="pid,adrc,inverse", help=CONTROLLER_HELP)
    ap.add_argument(
        "--regime",
        default="tuned",
        choices=list(gg.controllers.REGIMES),
        help="the controllers' presets: tuned (default) or paper (fitted to the paper's responses)",
    )
    ap.add_argument(
        "--controller-config",
        action="append",
        default=None,
        metavar="NAME=FILE.json",
        help="a partial configuration merged over the regime's preset of controller NAME "
        "(pid+mlp and policies: the PID's); repeatable",
    )
    ap.add_argument(
        "--plant",
        default=None,
        help="a plant file: a gg.Params JSON (the gimbal's parameters) or a full plant JSON "
        "(then the default randomization is none)",
    )
    ap.add_argument(
        "--randomization",
        default=None,
        help="preset (none, paper, wide) or a spec JSON file (default paper, none with a full plant file; "
        "robustness: the held-out plants, default wide)",
    )
    ap.add_argument("--seeds", type=int, default=1, help="plants sampled per case (default 1)")
    ap.add_argument(
        "--cases",
        default=None,
        help="comma-separated case names (paper: set1..set5, pulse, chirp, fig17b; robustness default set1,set3,set5)",
    )
    ap.add_argument("--plants", type=int, default=5, help="robustness: held-out plants (default 5; 0 skips them)")
    ap.add_argument(
        "--heldout-seed",
        type=int,
        default=900_000,
        help="robustness: seed of the first held-out plant (default 900000)",
    )
    ap.add_argument(
        "--sweep",
        action="append",
        default=None,
        metavar="NAME[=V1,V2,...]",
        help="robustness: a parameter sweep (repeatable; default all: cog_offset_mm, friction_scale, base_rate_rms, disturbance_scale)",
    )
    ap.add_argument("--sweep-base", default="paper", help="robustness: the plant the sweeps start from (default paper)")
    ap.add_argument("--out", required=True, help="output directory (results.json and plots)")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument(
        "--seconds",
        type=positive_float(3600, " s"),
        default=1.0,
        help="throughput suite: seconds per measurement (at most 3600)",
    )
    args = ap.parse_args(argv)

    def fail(msg: str) -> int:
        print(f"gimbal-gym bench: error: {msg}", file=sys.stderr)
        return 2

    why = atomic.check_out_dir(args.out)
    if why:  # before the runs: a bad --out fails at once, and nothing is written on bad input
        return fail(f"--out {args.out!r}: {why}")
    if args.suite == "throughput":
        rows = throughput.run_throughput(seconds=args.seconds)
        os.makedirs(args.out, exist_ok=True)
        atomic.write_json(
            os.path.join(args.out, "throughput.json"),
            {
                "suite": "throughput",
                "task": "gimbal_gym/Compensation-v0",
                "randomization": "paper",
                "cpus": os.cpu_count(),
                "results": rows,
            },
        )
        print("Throughput of Compensation-v0 (randomization='paper'), env-steps/s:\n")
        print(throughput.throughput_table(rows))
        print(f"\nwrote {os.path.join(args.out, 'throughput.json')}")
        return 0
    cases = [c.strip() for c in args.cases.split(",") if c.strip()] if args.cases is not None else None
    if cases is not None and not cases:
        ap.error(f"--cases names no case: {args.cases!r}")
    if cases is not None:
        unknown = [c for c in dict.fromkeys(cases) if c not in CASE_ORDER]
        if unknown:
            return fail(f"unknown case(s) {', '.join(unknown)}; available: {', '.join(CASE_ORDER)}")
    controllers = [c for c in args.controllers.split(",") if c.strip()]
    try:
        configs = parse_controller_configs(args.controller_config, controllers)
    except ValueError as e:
        return fail(str(e))
    if args.suite == "robustness" and (args.plant is not None or args.seeds != 1):
        return fail(
            "the robustness suite takes --plants, --heldout-seed, --sweep and --sweep-base, not --plant or --seeds"
        )
    start = time.perf_counter()
    if args.suite == "robustness":
        try:
            sweeps = None if args.sweep is None else [robustness.parse_sweep(s) for s in args.sweep]
            rob = robustness.run_robustness(
                controllers,
                args.randomization or "wide",
                args.plants,
                args.heldout_seed,
                sweeps,
                args.sweep_base,
                cases or robustness.DEFAULT_CASES,
                progress=not args.no_progress,
                regime=args.regime,
                controller_configs=configs,
            )
        except (ValueError, TypeError, OSError) as e:
            return fail(str(e))
        try:
            path = robustness.save(rob, args.out)
            files = [] if args.no_plots else robustness.write_plots(rob, args.out)
        except OSError as e:
            print(f"gimbal-gym bench: error: writing to --out {args.out!r}: {e}", file=sys.stderr)
            return 1
        print(f"Robustness suite, regime '{rob['regime']}': {', '.join(rob['controllers'])}")
        print(robustness.markdown(rob))
        print(
            f"\nwrote {path}"
            + (f" and {len(files)} plots" if files else "")
            + f" ({time.perf_counter() - start:.1f} s)"
        )
        return 0
    try:
        results, traces = run_suite(
            args.suite,
            controllers,
            args.randomization,
            args.plant,
            args.seeds,
            progress=not args.no_progress,
            keep_traces=not args.no_plots,
            cases=cases,
            regime=args.regime,
            controller_configs=configs,
        )
    except (ValueError, TypeError, OSError) as e:
        return fail(str(e))
    replaced = results["plant"].get("spec_replaces")
    if replaced:
        print(
            f"gimbal-gym bench: note: randomization '{results['plant']['randomization']}' replaces the plant "
            f"file's {', '.join(replaced)} (--randomization none keeps the file's plant)",
            file=sys.stderr,
        )
    try:
        os.makedirs(args.out, exist_ok=True)
        atomic.write_json(os.path.join(args.out, "results.json"), results)
        files = [] if args.no_plots else report.write_plots(results, traces, args.out)
    except OSError as e:
        print(f"gimbal-gym bench: error: writing to --out {args.out!r}: {e}", file=sys.stderr)
        return 1
    print(report.header(results))
    print(report.markdown_tables(results))
    cmp = report.paper_comparison(results)
    if cmp:
        print("\n**Azimuth, Tables II (Set 1) and III (Set 5): the paper's figures beside ours**\n")
        print(cmp)
    print(
        f"\nwrote {os.path.join(args.out, 'results.json')}"
        + (f" and {len(files)} plots" if files else "")
        + f" ({time.perf_counter() - start:.1f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
