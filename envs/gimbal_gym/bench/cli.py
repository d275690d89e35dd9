"""``gimbal-gym bench``: the command line of the suites (``gimbal-gym bench {paper,robustness,
throughput} --help``) and of the measurement tools (``TOOLS``: ``gimbal-gym bench server-load
--help``, ...). Every Python-level benchmark of the project is one of these; ``benches/`` holds
only cargo's Rust benches."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

from gimbal_gym import atomic, cli_args
from gimbal_gym._core import MAX_ENVS, MAX_THREADS
from gimbal_gym.cli_args import HelpFormatter, int_list, positive_float
from gimbal_gym.policies import BUILTIN, specs_help

from . import aggregate, parallel, report, robustness, throughput
from .paper import CASE_ORDER, run_suite
from .runners import table_names

WORKERS_HELP = (
    "run {what} in N parallel workers: a local Ray with N CPUs when Ray is installed, "
    "local processes otherwise; the results are the serial run's (default: %(default)s, serial)"
)
RAY_ADDRESS_HELP = (
    "run the workers on the Ray cluster at ADDRESS (ray.init(address=...); every node needs the same "
    "gimbal-gym installed); needs Ray (default: a local Ray or local processes, as --workers says)"
)


def add_parallel_options(p: argparse.ArgumentParser, what: str = "the independent runs") -> None:
    """``--workers N`` and ``--ray-address ADDRESS`` (:mod:`gimbal_gym.bench.parallel`), which
    parallelize ``what``."""
    p.add_argument("--workers", type=cli_args.positive_int, default=1, metavar="N", help=WORKERS_HELP.format(what=what))
    p.add_argument("--ray-address", default=None, metavar="ADDRESS", help=RAY_ADDRESS_HELP)


CONTROLLER_HELP = "comma-separated: " + specs_help()
OTHER_SUITES = ("robustness", "throughput")
"""The suites besides those of ``SUITES`` (which ``run_suite`` runs)."""


def parse_controller_configs(items: Sequence[str] | None, controllers: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``--controller-config NAME=FILE.json`` values: ``{NAME: the file's JSON object}``. NAME
    must be the table name of one of ``controllers`` (e.g. ``pid``, ``pid+mlp``, ``sb3:model``)
    and appear once; raises ``ValueError`` naming what is wrong (the keys themselves are checked
    when the controllers are built, before any run)."""
    names = table_names(controllers)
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


SUITE_HELP = {
    "paper": "The paper's suite: Reference Sets 1-5, the tuning pulse, the chirp and Fig. 17b (Tables II-III, Figs. 15-23).",
    "robustness": "Every controller on held-out randomized plants and on sweeps of single plant parameters.",
    "throughput": "Env-steps/s of Compensation-v0: the native vector env, the raw Rust loop, SyncVectorEnv and more (--parts).",
}


TOOLS = {
    "server-load": "server_load",
    "soak": "soak",
    "parallel": "parallel_speedup",
    "rollout-hash": "rollout_hash",
    "step-loop": "step_loop",
}
"""The measurement tools of ``gimbal-gym bench`` beside the suites: command name -> module of
:mod:`gimbal_gym.bench`. Each module has ``HELP`` (a sentence), ``add_arguments(parser)`` and
``run(args)``, which returns the exit status; its docstring is the tool's epilog."""


def _tool(name: str) -> Any:
    return importlib.import_module(f"{__package__}.{TOOLS[name]}")


def _points(text: str) -> tuple[tuple[int, float], ...]:
    """An argparse ``type``: ``BATCH:LATENCY_MS,...`` (batch >= 2, latency >= 0)."""
    out = []
    for item in text.split(","):
        batch, sep, latency = item.strip().partition(":")
        try:
            b, ms = int(batch), float(latency)
        except ValueError:
            b, ms = 0, -1.0
        if not sep or b < 2 or not ms >= 0:
            raise argparse.ArgumentTypeError(f"expected BATCH:LATENCY_MS,... with BATCH >= 2, got {item!r}")
        out.append((b, ms))
    return tuple(out)


def _parts(text: str) -> tuple[str, ...]:
    """An argparse ``type``: :func:`throughput.parse_parts`."""
    try:
        return throughput.parse_parts(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _throughput_options(t: argparse.ArgumentParser) -> None:
    """The throughput suite's options beside --out, --seconds and the grid."""
    t.add_argument(
        "--parts",
        type=_parts,
        default=throughput.PARTS,
        metavar="P1,P2,...",
        help=f"the parts to measure, of {', '.join(throughput.PARTS)} (default: all)",
    )
    t.add_argument(
        "--rounds",
        type=cli_args.positive_int,
        default=2,
        help="interleaved rounds of each measurement; the grid's native / raw is the median of the rounds' "
        "ratios (default: %(default)s)",
    )
    t.add_argument(
        "--kernel",
        choices=("simd", "scalar"),
        default=None,
        help="the kernel of the native vector env and of the raw loop's raw_rust rows (raw_rust_scalar stays "
        "scalar) (default: the fastest this CPU supports)",
    )
    t.add_argument("--copy", action="store_true", help="the native vector env with copy=True (gymnasium's default)")
    t.add_argument(
        "--async-points",
        type=_points,
        default=throughput.ASYNC_POINTS,
        metavar="BATCH:LATENCY_MS,...",
        help="the async part's points: envs per inference call and the simulated policy's latency "
        f"(default: {','.join(f'{b}:{ms:g}' for b, ms in throughput.ASYNC_POINTS)})",
    )
    t.add_argument(
        "--async-wait",
        choices=("sleep", "busy"),
        default=throughput.ASYNC_WAIT,
        help="how the async part's policy waits: sleep frees the core (an accelerator), busy spins "
        "(a policy on the CPU) (default: %(default)s)",
    )


def _common(p: argparse.ArgumentParser, randomization_help: str, randomization_default: str | None) -> None:
    """The options that the paper and robustness suites share."""
    p.add_argument("--controllers", default=",".join(BUILTIN), help=CONTROLLER_HELP + " (default: %(default)s)")
    cli_args.add_regime(
        p, "the controllers' presets: tuned, or paper (the reproduction protocol's calibration) (default: %(default)s)"
    )
    p.add_argument(
        "--controller-config",
        action="append",
        default=None,
        metavar="NAME=FILE.json",
        help="a partial configuration merged over the regime's preset of controller NAME "
        "(pid+mlp and policies: the PID's); repeatable (default: the presets as they are)",
    )
    p.add_argument("--randomization", default=randomization_default, help=randomization_help)
    p.add_argument("--out", required=True, help="the output directory (created if missing; required)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots (default: plots are written)")
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bar (default: a bar on stderr when it is a terminal)"
    )
    add_parallel_options(p)


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``gimbal-gym bench SUITE [options]``, one subcommand per suite."""
    ap = argparse.ArgumentParser(
        prog="gimbal-gym bench",
        description="Run a benchmark suite on any controller or policy and write its results and plots to --out, "
        "or a measurement tool (server-load, soak, parallel, rollout-hash, step-loop).",
        epilog="gimbal-gym bench SUITE --help lists a suite's options, gimbal-gym bench TOOL --help a tool's. "
        "The old spelling gimbal-gym bench --suite SUITE [options] still works; without a suite, the paper suite runs.",
        formatter_class=HelpFormatter,
    )
    sub = ap.add_subparsers(dest="suite", metavar="{" + ",".join([*SUITE_HELP, *TOOLS]) + "}", required=True)
    p = sub.add_parser(
        "paper", help=SUITE_HELP["paper"], description=SUITE_HELP["paper"], formatter_class=HelpFormatter
    )
    _common(
        p,
        "the plants: a preset (none, paper, wide) or a spec JSON file (default: paper; none with a full plant file)",
        None,
    )
    p.add_argument(
        "--plant",
        default=None,
        help="a plant file: a gg.Params JSON (the gimbal's parameters) or a full plant JSON, "
        "after which the default randomization is none (default: the preset's nominal plant)",
    )
    p.add_argument(
        "--seeds",
        type=cli_args.int_in(1, 100_000),
        default=1,
        help="plants sampled per case, seeds 0..N-1; with 2 or more, results.json gains rliable's aggregates "
        "with confidence intervals (the benchmark extra), and a claim needs 5 or more "
        "(gimbal_gym.bench.aggregate) (default: %(default)s)",
    )
    p.add_argument(
        "--cases",
        default=None,
        help=f"comma-separated case names, of {', '.join(CASE_ORDER)} (default: all)",
    )
    r = sub.add_parser(
        "robustness", help=SUITE_HELP["robustness"], description=SUITE_HELP["robustness"], formatter_class=HelpFormatter
    )
    _common(r, "the held-out plants: a preset (none, paper, wide) or a spec JSON file (default: %(default)s)", "wide")
    r.add_argument(
        "--cases",
        default=None,
        help=f"comma-separated case names, of {', '.join(CASE_ORDER)} (default: {','.join(robustness.DEFAULT_CASES)})",
    )
    r.add_argument(
        "--plants", type=cli_args.int_in(0), default=5, help="held-out plants; 0 skips them (default: %(default)s)"
    )
    r.add_argument(
        "--heldout-seed",
        type=cli_args.seed,
        default=robustness.DEFAULT_HELDOUT_SEED,
        help="the seed of the first held-out plant (default: %(default)s)",
    )
    r.add_argument(
        "--sweep",
        action="append",
        default=None,
        metavar="NAME[=V1,V2,...]",
        help=f"a parameter sweep, repeatable (default: all of {', '.join(robustness.SWEEPS)}, each with its default values)",
    )
    r.add_argument("--sweep-base", default="paper", help="the plant the sweeps start from (default: %(default)s)")
    t = sub.add_parser(
        "throughput", help=SUITE_HELP["throughput"], description=SUITE_HELP["throughput"], formatter_class=HelpFormatter
    )
    t.add_argument("--out", required=True, help="the output directory for throughput.json (required)")
    t.add_argument(
        "--seconds",
        type=positive_float(3600, " s"),
        default=1.0,
        help="seconds per measurement, at most 3600 (default: %(default)s)",
    )
    for flag, most, default, metavar, what in (  # the grid's two axes
        ("--num-envs", MAX_ENVS, throughput.NUM_ENVS, "N1,N2,...", "batch sizes"),
        ("--threads", MAX_THREADS, throughput.THREADS, "T1,T2,...", "thread counts"),
    ):
        t.add_argument(
            flag,
            type=int_list(1, most),
            default=default,
            metavar=metavar,
            help=f"the {what} of the grid (default: {','.join(map(str, default))})",
        )
    _throughput_options(t)
    for name in TOOLS:
        mod = _tool(name)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP, epilog=mod.__doc__, formatter_class=HelpFormatter)
        mod.add_arguments(p)
    return ap


def _with_suite(argv: list[str]) -> list[str]:
    """``argv`` with the suite first: the old ``--suite NAME`` / ``--suite=NAME`` moved to the
    front, and ``paper`` where no suite is named (``gimbal-gym bench --out DIR``)."""
    if argv and (argv[0] in SUITE_HELP or argv[0] in TOOLS or argv[0] in ("-h", "--help")):
        return argv
    for k, a in enumerate(argv):
        if a == "--suite" and k + 1 < len(argv):
            return [argv[k + 1], *argv[:k], *argv[k + 2 :]]
        if a.startswith("--suite="):
            return [a.partition("=")[2], *argv[:k], *argv[k + 1 :]]
    return ["paper", *argv]


def main(argv: Sequence[str] | None = None) -> int:
    """``gimbal-gym bench``; returns the exit status (argparse exits with 2 on a usage error)."""
    ap = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and not argv[0].startswith("-") and argv[0] not in SUITE_HELP and argv[0] not in TOOLS:
        import difflib

        close = difflib.get_close_matches(argv[0], [*SUITE_HELP, *TOOLS], n=1)
        ap.error(
            f"unknown suite or tool {argv[0]!r}"
            + (f" (did you mean {close[0]!r}?)" if close else "")
            + f"; suites: {', '.join(SUITE_HELP)}; tools: {', '.join(TOOLS)}"
        )
    args = ap.parse_args(_with_suite(argv))

    def fail(msg: str) -> int:
        print(f"gimbal-gym bench: error: {msg}", file=sys.stderr)
        return 2

    def write_failed(e: OSError) -> int:
        print(f"gimbal-gym bench: error: writing to --out {args.out!r}: {e}", file=sys.stderr)
        return 1

    if args.suite in TOOLS:
        return int(_tool(args.suite).run(args))
    why = atomic.check_out_dir(args.out)
    if why:  # before the runs: a bad --out fails at once, and nothing is written on bad input
        return fail(f"--out {args.out!r}: {why}")
    if args.suite == "throughput":
        options = {
            "parts": args.parts,
            "rounds": args.rounds,
            "kernel": args.kernel,
            "copy": args.copy,
            "async_points": args.async_points,
            "async_wait": args.async_wait,
        }
        rows = throughput.run_throughput(
            num_envs=args.num_envs, threads=args.threads, seconds=args.seconds, **throughput.part_options(**options)
        )
        os.makedirs(args.out, exist_ok=True)
        atomic.write_json(
            os.path.join(args.out, "throughput.json"),
            {
                "suite": "throughput",
                "task": "gimbal_gym/Compensation-v0",
                "randomization": "paper",
                "cpus": os.cpu_count(),
                "options": {**options, "parts": list(args.parts)},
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
    try:
        parallel.backend(args.workers, args.ray_address)
    except ValueError as e:
        return fail(str(e))
    controllers = [c for c in args.controllers.split(",") if c.strip()]
    try:
        configs = parse_controller_configs(args.controller_config, controllers)
    except ValueError as e:
        return fail(str(e))
    # what both suites are run with
    common: dict[str, Any] = {
        "progress": not args.no_progress,
        "regime": args.regime,
        "controller_configs": configs,
        "workers": args.workers,
        "ray_address": args.ray_address,
    }
    start = time.perf_counter()
    if args.suite == "robustness":
        try:
            sweeps = None if args.sweep is None else [robustness.parse_sweep(s) for s in args.sweep]
            rob = robustness.run_robustness(
                controllers,
                args.randomization,
                args.plants,
                args.heldout_seed,
                sweeps,
                args.sweep_base,
                cases or robustness.DEFAULT_CASES,
                **common,
            )
        except (ValueError, TypeError, OSError) as e:
            return fail(str(e))
        try:  # (all or nothing: a failed write leaves the earlier run's files as they were)
            with atomic.staged_outputs(args.out, last=("robustness.json",)) as staging:
                files = [] if args.no_plots else robustness.write_plots(rob, staging)
                rob["files"] = sorted(os.path.basename(f) for f in files)  # (this run's plots)
                robustness.save(rob, staging)
            path = os.path.join(args.out, "robustness.json")
            files = [os.path.join(args.out, os.path.basename(f)) for f in files]
        except OSError as e:
            return write_failed(e)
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
            keep_traces=not args.no_plots,
            cases=cases,
            **common,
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
    try:  # (all or nothing: a failed write leaves the earlier run's files as they were)
        with atomic.staged_outputs(args.out, last=("results.json",)) as staging:
            files = [] if args.no_plots else report.write_plots(results, traces, staging)
            files += [] if args.no_plots else aggregate.write_plots(results, staging)  # the performance profile
            # the plots this run wrote (an earlier run's, of other cases, may lie beside them)
            results["files"] = sorted(os.path.basename(f) for f in files)
            atomic.write_json(os.path.join(staging, "results.json"), results)
        files = [os.path.join(args.out, os.path.basename(f)) for f in files]
    except OSError as e:
        return write_failed(e)
    print(report.header(results))
    print(report.markdown_tables(results))
    cmp = report.paper_comparison(results)
    if cmp:
        print("\n**Azimuth, Tables II (Set 1) and III (Set 5): the paper's figures beside ours**\n")
        print(cmp)
    if "aggregate" in results:
        print(aggregate.markdown(results["aggregate"]))
    elif args.seeds > 1:
        why = aggregate.unavailable_reason() or "every task was left out: " + "; ".join(
            aggregate.left_out_tasks(results)
        )
        print(f"gimbal-gym bench: note: no aggregate block: {why}", file=sys.stderr)
    print(
        f"\nwrote {os.path.join(args.out, 'results.json')}"
        + (f" and {len(files)} plots" if files else "")
        + f" ({time.perf_counter() - start:.1f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
