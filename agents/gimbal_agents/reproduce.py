"""``gimbal-gym reproduce``: regenerate the paper's experiments on the simulated plant and write a
report of the paper's figures beside ours.

    gimbal-gym reproduce --out results/reproduce
    gimbal-gym reproduce --out /tmp/r --quick --no-progress
    gimbal-gym reproduce --out DIR --plant plant.json --seed 3
    gimbal-gym reproduce --out DIR --only fig16,table2 --workers 2

The plant: by default the ``paper`` randomization preset's plant for ``--seed`` (0): the nominal
gimbal (Tables B.I-B.III) with the disturbance torques of Eqns 18-19, 16-bit encoders, the 100 Hz
gyro filter and the 10-sample backward difference. ``--plant FILE`` takes a bare params JSON (it
replaces the gimbal of that plant) or a full plant JSON as ``gg.randomize.sample`` returns it (used
as it is), see ``gimbal_gym.plantfile``.

The protocol (docs/PROTOCOL.md): the paper regime's controllers are the calibration shipped in
``src/control/presets/paper.json`` (``gimbal-gym tune --regime paper`` reruns it); its targets are
``calibrated``, never counted as reproductions; every other figure is a prediction over the
admissible set's members x noise seeds x network initialisations, judged against the band the
protocol file registered before any prediction ran. Every verdict starts with its class:
``verified``, ``calibrated``, ``reproduced``, ``differs`` or ``inconclusive``; the headline counts
only ``reproduced`` items.

The items (ids): fig7, sec3b, table1, fig12, fig15, fig16, fig17a, fig17b, fig17_current, fig20,
fig21, fig22, table2, table3, fig23, adrc_retuning, fig24, fig25, fig26, fig27, fig28, fig29
(:mod:`gimbal_agents.experiments`). ``--quick`` runs every item on one noise seed and one
initialisation per member, with smaller trainings and a coarser grid. The LM iterations are
capped, so the results do not depend on the machine's speed
(:mod:`gimbal_agents.experiments.training`). ``--workers N`` (``--ray-address`` for a Ray cluster)
trains the networks in parallel before the items run
(:func:`gimbal_agents.experiments.training.pretrain`); reproduce.json is the serial run's apart
from its timings. ``--only IDS`` runs some items.

Outputs (in ``--out``): ``report.md`` (the items with the paper's figure or number beside ours,
the criterion, the verdict and the plots), ``reproduce.json`` (``{"items": [{"id", "title",
"paper", "ours", "criterion", "measured", "verdict", "class", "files", ...}], "protocol": {"file",
"targets": [{"id", "paper", "ours", "tolerance", "met", ...}], "predictions": [{"id", "cell",
"paper", "band", "ours": {"mean", "min", "max", "runs"}, "verdict", ...}], "sensitivity"},
"counts", "quick", "seed", "plant", "wall_time_s", "versions", ...}``) and the PNGs. All or nothing: the files are written into a staging directory inside ``--out`` and moved in
only when every item has succeeded, report.md last; a failed run leaves an earlier report intact.

Exit status: 0 done; 1 an experiment failed; 2 usage errors (arguments, a bad ``--plant`` file, an
unwritable ``--out``). Errors are one line on stderr.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

import gimbal_gym as gg
from gimbal_gym import cli_args
from gimbal_gym.bench.cli import add_parallel_options

PROG = "gimbal-gym reproduce"


class UsageError(ValueError):
    """A bad argument (exit status 2)."""


def load_plant(path: str | None) -> tuple[gg.RandomizationSpec, dict[str, Any]]:
    """The randomization spec of the run's plant and its description: the ``paper`` preset, with a
    params file's gimbal; or a full plant file as it is (the ``none`` preset). Raises
    ``UsageError`` naming the file for a bad one."""
    if path is None:
        return gg.RandomizationSpec.preset("paper"), {
            "source": "the 'paper' randomization preset",
            "randomization": "paper",
        }
    from gimbal_gym.plantfile import apply_plant_file, load_plant_file

    try:
        _, kind = load_plant_file(path)
        base = "paper" if kind == "params" else "none"
        spec, described = apply_plant_file(gg.RandomizationSpec.preset(base), path)
    except ValueError as e:
        raise UsageError(f"--plant: {e}") from None
    what = "the gimbal of" if kind == "params" else "the full plant of"
    source = f"{what} {os.path.basename(path)}" + (" in the 'paper' preset's plant" if kind == "params" else "")
    return spec, {"source": source, "randomization": base, **described}


def check_out(out: str) -> str:
    """Create ``out`` if needed and a staging directory inside it (that it is writable); returns the
    staging directory. Raises ``UsageError``."""
    try:
        os.makedirs(out, exist_ok=True)
        return tempfile.mkdtemp(prefix=".reproduce-staging-", dir=out)
    except OSError as e:
        raise UsageError(f"--out {out!r} is not a writable directory ({e.strerror or e})") from None


def versions() -> dict[str, str]:
    """The versions that produced a report."""
    import matplotlib
    import numpy

    return {
        "gimbal_gym": gg.__version__,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "matplotlib": matplotlib.__version__,
        "platform": platform.platform(terse=True),
    }


def run(
    out: str,
    quick: bool = False,
    plant: str | None = None,
    seed: int = 0,
    progress: bool = True,
    command: str = PROG,
    only: Sequence[str] | None = None,
    workers: int = 1,
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Run the items (all, or ``only`` those ids) and publish the report into ``out``; returns
    the reproduce.json document. ``workers`` > 1 or ``ray_address`` first trains the networks the
    items need in parallel (:func:`gimbal_agents.experiments.training.pretrain`: Ray when
    installed, else local processes), then runs the items; the document is the serial run's apart
    from its timings. Raises ``UsageError`` for bad arguments and lets an experiment's exception
    through (after removing the staging directory: nothing is published)."""
    from gimbal_gym.bench import parallel

    from gimbal_agents.experiments import ITEMS, Context
    from gimbal_agents.experiments.context import Progress
    from gimbal_agents.experiments.protocol import (
        CLASSES,
        PROTOCOL_FILE,
        calibration,
        members,
        runs,
        target_entries,
        verdict_class,
    )
    from gimbal_agents.experiments.report import publish
    from gimbal_agents.experiments.runs import run_seeds
    from gimbal_agents.experiments.training import TRAIN_STEPS, pretrain

    if not (0 <= seed < 2**63):
        raise UsageError(f"--seed must be in [0, 2^63), got {seed}")
    items = [i for i in ITEMS if only is None or i.id in only]
    if only is not None and len(items) != len(set(only)):
        raise UsageError(f"unknown item(s): {', '.join(sorted(set(only) - {i.id for i in ITEMS}))}")
    try:
        kind = parallel.backend(workers, ray_address)
    except ValueError as e:
        raise UsageError(str(e)) from None
    spec, described = load_plant(plant)
    try:
        spec.sample(seed)
    except ValueError as e:
        raise UsageError(f"the plant cannot be sampled: {e}") from None
    created = not os.path.exists(out)
    staging = check_out(out)
    published = False
    t_start = time.perf_counter()
    ctx = Context(spec=spec, seed=seed, quick=quick, staging=staging, plant_description=described)
    networks = [] if kind == "serial" else list(dict.fromkeys(k for i in items for k in i.trainings(ctx)))
    bar = Progress(sum(i.steps for i in items) + TRAIN_STEPS * len(networks) + 3, progress)
    ctx.progress = bar
    try:
        import matplotlib

        matplotlib.use("Agg")
        entries, walls, predictions = [], {}, []
        if networks:
            bar.item("trainings", TRAIN_STEPS * len(networks))
            try:
                pretrain(ctx, networks, workers, ray_address)
            except Exception as e:  # noqa: BLE001 - reported as one line, naming the step
                raise ItemFailed(f"training the networks: {type(e).__name__}: {e}") from e
            bar.end_item()
        for item in items:
            bar.item(item.id, item.steps)
            t0 = time.perf_counter()
            try:
                o = item.run(ctx)
            except Exception as e:  # noqa: BLE001 - reported as one line, naming the item
                raise ItemFailed(f"{item.id}: {type(e).__name__}: {e}") from e
            walls[item.id] = time.perf_counter() - t0
            bar.end_item()
            entries.append(
                {
                    "id": item.id,
                    "title": item.title,
                    "source": item.source,
                    "paper": o.paper,
                    "ours": o.ours,
                    "criterion": o.criterion,
                    "measured": o.measured,
                    "verdict": o.verdict,
                    "class": verdict_class(o.verdict),
                    "predictions": [p["id"] for p in o.predictions],
                    "files": list(o.files),
                    "details": o.data,
                    "details_md": o.details,
                    "headline": o.headline,
                }
            )
            predictions += o.predictions
        bar.item("protocol", 3)
        protocol_block = {
            "file": PROTOCOL_FILE,
            "targets": target_entries(
                {
                    m.name: gg.controllers.calibration(
                        gg.controllers.PID(m.pid, regime="paper"), elevation=ctx.elevation
                    )["measured"]
                    for m in members()
                }
            ),
            "predictions": predictions,
            "peak_metric": calibration()["peak_metric"],
            "members": [{"name": m.name, "pid": m.pid} for m in members()],
            "runs": {
                "noise_seeds": runs(quick)[0],
                "distinct_noise_seeds": run_seeds(ctx),
                "nn_inits": runs(quick)[1],
            },
        }
        if only is None:
            from gimbal_agents.experiments.sensitivity import elevation_waveforms

            protocol_block["sensitivity"] = elevation_waveforms(ctx)
        bar.end_item()
        bar.close()
        figures = sorted({f for e in entries for f in e["files"]})
        doc = {
            "items": entries,
            "protocol": protocol_block,
            "counts": {c: sum(e["class"] == c for e in entries) for c in CLASSES},
            "quick": quick,
            "seed": seed,
            "plant": {**described, "sample": ctx.plant},
            "wall_time_s": walls,
            "total_wall_time_s": time.perf_counter() - t_start,
            "trainings": ctx.cache.get("trainings", {}),
            "versions": versions(),
            "command": command,
        }
        publish(doc, staging, out, figures)
        published = True
        return doc
    finally:
        bar.close()
        shutil.rmtree(staging, ignore_errors=True)
        if created and not published:
            try:
                os.rmdir(out)  # a failed run leaves no trace of a directory it created
            except OSError:
                pass


class ItemFailed(RuntimeError):
    """An experiment raised (exit status 1)."""


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Regenerate the paper's experiments on the simulated plant: report.md, "
            "reproduce.json and the plots in --out."
        ),
        formatter_class=cli_args.HelpFormatter,
    )
    ap.add_argument("--out", required=True, help="the output directory, created if needed (required)")
    ap.add_argument(
        "--quick", action="store_true", help="smaller trainings, shorter runs, a coarser grid (every item still runs)"
    )
    ap.add_argument(
        "--plant", default=None, help="a params JSON or a full plant JSON (default: the 'paper' preset's plant)"
    )
    ap.add_argument(
        "--seed", type=cli_args.seed, default=0, help="seed of the plant sample and the sensor noise (default 0)"
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument(
        "--only",
        default=None,
        metavar="IDS",
        help="comma-separated item ids to run, e.g. fig16,table2 (default: every item)",
    )
    add_parallel_options(ap, "the network trainings the items need")
    args = ap.parse_args(argv)
    only = None if args.only is None else [i.strip() for i in args.only.split(",") if i.strip()]
    if only is not None and not only:
        ap.error(f"--only names no item: {args.only!r}")
    command = " ".join([PROG, *(sys.argv[1:] if argv is None else argv)])
    try:
        doc = run(
            args.out,
            args.quick,
            args.plant,
            args.seed,
            not args.no_progress,
            command,
            only,
            args.workers,
            args.ray_address,
        )
    except UsageError as e:
        print(f"{PROG}: error: {cli_args.one_line(e, with_type=False)}", file=sys.stderr)
        return 2
    except ItemFailed as e:
        print(f"{PROG}: error: {cli_args.one_line(e, with_type=False)}", file=sys.stderr)
        return 1
    except (OSError, ValueError, RuntimeError) as e:
        print(f"{PROG}: error: {cli_args.one_line(e)}", file=sys.stderr)
        return 1
    counts = doc["counts"]
    others = ", ".join(f"{n} {c}" for c, n in counts.items() if c != "reproduced" and n)
    print(
        f"{counts['reproduced']} of {len(doc['items'])} items reproduced ({others}) in"
        f" {doc['total_wall_time_s']:.1f} s; wrote {os.path.join(args.out, 'report.md')} and"
        f" {os.path.join(args.out, 'reproduce.json')}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
