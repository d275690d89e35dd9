"""The ``gimbal-gym`` command and its subcommands (``gimbal-gym --help`` lists them; ``gimbal-gym
COMMAND --help`` gives each one's options).

Errors are one line on stderr: exit status 2 for usage errors, 1 for failures, 130 for Ctrl-C.
``--debug`` (anywhere on the command line) shows the traceback of an unexpected error instead."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from gimbal_gym import atomic, cli_args
from gimbal_gym.cli_args import HelpFormatter


def _admissible_table(preset: dict[str, Any]) -> str:
    """The paper regime's calibration as text: the structures, the members with their targets,
    the admissible set's ranges, the peak metric and the ADRC."""
    cal = preset["pid"]["calibration"]
    lines = [f"protocol {cal['protocol']} (elevation reference: {cal['elevation']})"]
    for s in cal["structures"]:
        lines.append(
            f"  structure {s['structure']}: {s['evaluations']} points, {s['admissible_points']} admissible,"
            f" least miss {s['least_miss']:.3g}"
        )
    lines.append(f"chosen structure: {cal['structure']}; Fig. 16 compatible with the others: {cal['fig16_compatible']}")
    ids = ("fig17a_gain", "fig17a_bw", "fig17b_pid", "table2_inverse_mean", "fig16_pid")
    lines.append("  member                  kp       kv       ki  " + "  ".join(f"{i:>19}" for i in ids))
    for m in cal["members"]:
        g, meas = m["gains"], m["measured"]
        vals = "  ".join(f"{meas[i]:19.4g}" if meas.get(i) is not None else f"{'n/a':>19}" for i in ids)
        lines.append(f"  {m['name']:<20} {g['kp']:8.3f} {g['kv']:8.3f} {g['ki']:8.3f}  {vals}")
    rows = cal["admissible_points"]["rows"]
    if rows:
        cols = cal["admissible_points"]["columns"]
        lines.append(f"admissible set ({len(rows)} points):")
        for k, name in enumerate(cols):
            v = [r[k] for r in rows if r[k] is not None]
            lines.append(f"  {name:<20} {min(v):10.4g} .. {max(v):10.4g}")
    pm = cal["peak_metric"]
    lines.append(
        f"peak metric: {pm['chosen']} (median Inverse Model Set 1 peak gain per candidate, paper {pm['paper']}%: "
        + ", ".join(f"{k} {v:.1f}%" for k, v in pm["median_inverse_gain"].items())
        + ")"
    )
    a = preset["adrc"]["tuning"]
    lines.append(
        f"ADRC: wc {a['chosen']['wc']:.3f}, wo {a['chosen']['wo']:.3f} rad/s, -3 dB {a['chosen']['bandwidth_hz']}"
        f" Hz, pulse cost {a['chosen']['cost']:.4f} ({a['in_band']} of {a['evaluations']} grid points in the band"
        f" {a['band_hz']} Hz)"
    )
    return "\n".join(lines)


def tune(argv: Sequence[str]) -> int:
    """``gimbal-gym tune``: the tuning of a regime's PID or ADRC preset (see its ``--help``)."""
    ap = argparse.ArgumentParser(
        prog="gimbal-gym tune",
        description=(
            "Rerun the tuning that produced a regime's preset: under --regime tuned, PID or ADRC on the paper's "
            "tuning pulse (src/control/tune.rs); under --regime paper, the reproduction protocol's calibration "
            "(docs/PROTOCOL.md, src/control/calibrate/): the PID fit with its admissible set and the ADRC at the "
            "PID's bandwidth, printed as a table, the preset file as JSON (--out src/control/presets/paper.json "
            "regenerates the shipped one)."
        ),
        formatter_class=HelpFormatter,
    )
    ap.add_argument(
        "--controller",
        default="pid",
        choices=["pid", "adrc"],
        help="the controller to tune (default pid); under --regime paper the calibration makes both.",
    )
    cli_args.add_regime(ap, "the preset to reproduce (default tuned).")
    ap.add_argument(
        "--evaluations",
        type=cli_args.int_in(1, (1 << 24) + 1),
        default=None,
        help="cost evaluations of the pulse tuning, at most 2^24 (default 300, which gave the shipped tuned presets); the paper "
        "regime's calibration evaluates the protocol's fixed grids and takes none.",
    )
    ap.add_argument("--out", default=None, help="also write the result JSON to this file (default: stdout only).")
    args = ap.parse_args(argv)
    paper = args.regime == "paper"
    if paper and args.evaluations is not None:
        ap.error("--evaluations: the paper regime's calibration evaluates the protocol's fixed grids")
    if args.evaluations is None:
        args.evaluations = 300
    least = 7 if args.controller == "pid" else 5  # the initial simplex
    if args.evaluations < least:
        ap.error(
            f"--evaluations must be >= {least} for {args.controller} (the initial simplex), got {args.evaluations}"
        )
    if args.out is not None:
        why = atomic.check_out_file(args.out)  # (its directory is made when the result is written)
        if why is not None:
            ap.error(f"--out {args.out!r}: {why}")
    from tqdm import tqdm

    from gimbal_gym import controllers

    if paper:
        p = controllers.protocol()
        s1, s2 = p["fit"]["stage1"], p["fit"]["stage2"]
        per = s1["kp"]["geomspace"][2] * s1["kv"]["geomspace"][2] * len(s1["ki"])
        per += s2["points"] ** 2 * len(s2["ki"])
        total = per * len(p["fit"]["structures"]) + p["adrc"]["budget_evaluations"]
    else:
        total = args.evaluations
    bar = tqdm(
        total=total, desc=f"tune {'paper protocol' if paper else args.controller} ({args.regime})", file=sys.stderr
    )

    def progress(n: int, cost: float) -> None:
        bar.n = min(n, total)
        if cost == cost and not paper:  # NaN under the paper regime: no cost to show
            bar.set_postfix(cost=f"{cost:.5f}")
        bar.refresh()

    result = controllers.tune(args.controller, args.evaluations, progress, regime=args.regime)
    bar.close()
    if not paper and args.controller == "pid":
        result["calibration"] = controllers.calibration(controllers.PID(result["config"]))["targets"]
    text = json.dumps(result, indent=2)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        atomic.write_text(args.out, text + "\n")
    if paper:
        print(_admissible_table(result))
        if not args.out:
            print(text)
    else:
        print(text)
    return 0


@dataclass(frozen=True)
class Command:
    """A subcommand: ``gimbal-gym NAME`` runs the function ``target`` (``"module:function"``,
    the function ``(argv) -> exit status``); ``summary`` is its line in ``gimbal-gym --help``
    (``None``: the first line of the function's docstring)."""

    name: str
    target: str
    summary: str | None = None

    def load(self) -> Callable[[list[str]], int]:
        """The function, imported now (when the command runs, or when ``--help`` reads a plugin's
        docstring)."""
        from importlib.metadata import EntryPoint

        return EntryPoint(name=self.name, value=self.target, group=ENTRY_POINT_GROUP).load()


BUILTIN = (
    Command(
        "bench",
        "gimbal_gym.bench:main",
        "Run a benchmark suite (paper: Tables II-III, Figs. 15-23; robustness; throughput) or a measurement tool.",
    ),
    Command("tune", "gimbal_gym.cli:tune", "Rerun the tuning that produced a regime's PID or ADRC preset."),
    Command(
        "demo",
        "gimbal_gym.demo:main",
        "Drive the gimbal open loop with ideal-inverse torques and print how each plant drifts.",
    ),
    Command(
        "serve",
        "gimbal_gym.serve:main",
        "Serve the environments over gRPC with DeepMind's dm_env_rpc v1 protocol (docs/SERVER.md).",
    ),
)
"""gimbal-gym's own commands, in the order ``--help`` lists them."""

ENTRY_POINT_GROUP = "gimbal_gym.commands"
"""Commands that other packages add (gimbal_agents: ``train``, ``reproduce``, ``identify``,
``study``, ``residual-floor``): entry points whose object is a function ``(argv) -> exit
status``; its docstring's first line is its summary. gimbal_gym never imports those packages
itself (docs/ARCHITECTURE.md §2)."""


def registry() -> dict[str, Command]:
    """The one table of commands: the built-in ones (:data:`BUILTIN`), then those of the entry
    points of :data:`ENTRY_POINT_GROUP` (``train`` first; a built-in name wins)."""
    from importlib.metadata import entry_points

    out = {c.name: c for c in BUILTIN}
    plugins = sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda ep: (ep.name != "train", ep.name))
    for ep in plugins:
        out.setdefault(ep.name, Command(ep.name, ep.value))
    return out


def commands() -> dict[str, str]:
    """Every command with its one-line summary (a plugin's is its function's docstring's first
    line, so it is loaded; one that cannot be says why instead)."""
    out = {}
    for name, c in registry().items():
        if c.summary is not None:
            out[name] = c.summary
            continue
        try:
            doc = (c.load().__doc__ or "").strip()
            out[name] = doc.splitlines()[0] if doc else f"(no description; {c.target})"
        except Exception as e:  # noqa: BLE001 - a broken plugin must not break --help
            out[name] = f"(cannot be loaded: {c.target}: {cli_args.one_line(e)})"
    return out


def _usage() -> str:
    listed = commands()
    width = max(10, *(len(n) for n in listed))
    lines = ["usage: gimbal-gym COMMAND [options] [--debug]", "", "commands:"]
    lines += [f"  {name:<{width}} {text}" for name, text in listed.items()]
    lines += ["", "gimbal-gym COMMAND --help lists a command's options. --debug shows tracebacks."]
    return "\n".join(lines)


def _run(cmd: str, rest: list[str]) -> int:
    return int(registry()[cmd].load()(rest))


def main(argv: Sequence[str] | None = None) -> int:
    """``gimbal-gym COMMAND [options] [--debug]``; returns the exit status. The command runs
    under :func:`gimbal_gym.cli_args.run_main` (one-line errors unless ``--debug``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage(), file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    cmd, rest = argv[0], argv[1:]
    if cmd not in registry():
        print(
            f"gimbal-gym: error: unknown command {cmd!r}; one of {', '.join(registry())} (gimbal-gym --help)",
            file=sys.stderr,
        )
        return 2
    return cli_args.run_main(f"gimbal-gym {cmd}", lambda args: _run(cmd, args), rest + ["--debug"] * debug)


if __name__ == "__main__":
    sys.exit(main())
