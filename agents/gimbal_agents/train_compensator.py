"""Train the MLP disturbance compensator (Sec. IV-A, Figs. 13-14) and write its compensator file.

    python -m gimbal_agents.train_compensator --out results/compensator.json
    python -m gimbal_agents.train_compensator --out paper.json --regime paper
    python -m gimbal_agents.train_compensator --out literal.json --regime paper --paper-literal
    python -m gimbal_agents.train_compensator --out drawn.json --regime paper --rollout open_loop
    python -m gimbal_agents.train_compensator --out wide.json --randomization wide --episodes 8
    python -m gimbal_agents.train_compensator --out simple.json --inverse-model simple

The data come from zero-action Compensation-v0 rollouts with the ``--regime``'s PID inside the
environment (``tuned``, the default, or ``paper``, the reproduction protocol's calibrated PID), the
target is the inverse-forward-inverse residual, and the network (2 x 20 tanh, as in the paper)
is trained with Levenberg-Marquardt (``--method lm``, the paper's method) or Adam. The output
file holds the weights with the settings the controller needs to run them as trained (the input
mode and the regime); it loads in the benchmark as ``pid+mlp:FILE``, on the suite's own regime's
PID (``gimbal_gym.nn`` documents the file).

Two recipes (the training sweep: 30 -> 1 deg azimuth, 15 -> 1 deg elevation, 0.5 -> 5 Hz, 20 s):

| | default recipe | ``--paper-literal`` (the text taken literally) |
|---|---|---|
| data | the training sweep + constant 2, 5, 8 deg sweeps 0.5 -> 5 Hz | the training sweep only |
| residual | measured (encoders, filtered gyro, backward difference) | true (true state and acceleration) |
| NN input ``u_d`` | ideal inverse torque of the desired motion | the PID's torque (Fig. 14) |
| LM limits | 100 iterations, 6 validation checks | trainlm's: 1000 epochs, 6 checks, min_grad 1e-7 |

Both: every 10th control step (``--decimate``), mu 1e-3 (x0.1 on an accepted step, x10 on a
rejected one, up to 1e10), goal 0, 15% of the samples (blocks of 50) held out for validation,
the best validation weights kept; ``--max-seconds`` caps the training's wall time in either.
Explicit ``--residual``, ``--coverage`` and ``--nn-input`` override what a recipe picks; the
history file records what was used. ``references=`` (Python) or ``--references`` replaces the
sweeps by a list of two-axis references, each rolled out for ``reference_duration`` s per plant
(the paper's Examples 1 and 2).

The literal input. The paper trains on ``{(r_d, r_d_dot, u_d), delta_u}`` (Fig. 13), with ``u_d``
the torque that enters the disturbed plant, and says of Fig. 14 that the NN "also works as a
feedforward torque estimator; because torque output of PID controller (Ideal Inverse Gimbal
Dynamics) enters the NN": in Fig. 14 the ``u_d`` slot is the PID's torque (its commanded
acceleration through the ideal inverse dynamics). In our closed-loop rollouts the torque that
enters the plant is that same PID torque, so ``--paper-literal`` trains and runs on it
(``nn_input="pid_torque"``). The default recipe feeds the ideal inverse torque of the desired
motion instead: a function of the reference alone, so the network stays a feedforward term and
does not see its own effect on the PID.

What each recipe gains in the paper regime (the reproduction protocol's calibration) is measured by
``gimbal-gym reproduce`` (item table2's variants), over the admissible set's members, noise seeds
and initialisations; docs/PROTOCOL.md explains why the calibration decides it.

Why the measured residual by default: the measured residual also holds the lag of the sensing
chain, so the compensator learns to cancel it along with the disturbance. On the default plant
with the tuned PID, that lag, not the disturbance, sets the azimuth error at 4-5 Hz (the PID
without any disturbance: 0.0320 / 0.0502 deg mean error on Sets 4 / 5, against 0.0357 / 0.0500
deg with it). A compensator of the *true* residual cancels only the disturbance. Even an exact
one then leaves 0.0335 / 0.0519 deg, so it cannot beat the PID on Set 5. Trained on the measured
residual, PID + MLP beats the PID on all five sets and both axes for every seed we tried (0-3).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import gimbal_gym as gg
from gimbal_gym import atomic, cli_args

from .trainer_args import read_json

#: The default recipe's coverage sweeps, deg.
DEFAULT_COVERAGE = (2.0, 5.0, 8.0)
#: The paper's training sweep lasts 20 s.
SWEEP_DURATION_S = 20.0


def _check_args(
    regime: str,
    seed: int,
    episodes: int,
    decimate: int,
    method: str,
    max_seconds: float | None,
    references: Sequence[Mapping[str, Any]] | None,
    reference_duration: float,
    nn_input: str | None,
) -> None:
    """Raise ValueError naming the first bad argument."""
    if regime not in gg.controllers.REGIMES:
        raise ValueError(f"regime: unknown regime {regime!r}; expected {' or '.join(gg.controllers.REGIMES)}")
    for name, v, lo in (("seed", seed, 0), ("episodes", episodes, 1), ("decimate", decimate, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ValueError(f"{name}: must be an integer >= {lo}, got {v!r}")
    if method not in ("lm", "adam"):
        raise ValueError(f"method: unknown method {method!r}; expected lm or adam")
    finite_positive = isinstance(max_seconds, (int, float)) and math.isfinite(max_seconds) and max_seconds > 0
    if max_seconds is not None and not finite_positive:
        raise ValueError(f"max_seconds: must be finite and > 0 s (or None for no cap), got {max_seconds!r}")
    if not (math.isfinite(reference_duration) and reference_duration > 0):
        raise ValueError(f"reference_duration: must be finite and > 0 s, got {reference_duration!r}")
    if nn_input is not None and nn_input not in gg.nn.NN_INPUTS:
        raise ValueError(f"nn_input: unknown input {nn_input!r}; expected {' or '.join(gg.nn.NN_INPUTS)}")
    if references is not None:
        if isinstance(references, (str, bytes, Mapping)) or not isinstance(references, Sequence) or not references:
            raise ValueError(
                "references: must be a non-empty list of two-axis references {'azimuth': ..., 'elevation': ...}"
            )
        for i, r in enumerate(references):
            if not isinstance(r, Mapping) or set(r) != {"azimuth", "elevation"}:
                got = sorted(r) if isinstance(r, Mapping) else type(r).__name__
                raise ValueError(f"references[{i}]: must be a dict with exactly 'azimuth' and 'elevation', got {got}")


def train(
    randomization: str = "paper",
    inverse_model: str = "proposed",
    seed: int = 0,
    episodes: int = 1,
    decimate: int = 10,
    method: str = "lm",
    coverage: Sequence[float] | None = None,
    hidden: Sequence[int] = (20, 20),
    progress: bool = True,
    residual: str | None = None,
    *,
    regime: str = "tuned",
    references: Sequence[Mapping[str, Any]] | None = None,
    reference_duration: float = SWEEP_DURATION_S,
    paper_literal: bool = False,
    max_seconds: float | None = None,
    nn_input: str | None = None,
    controller: Mapping[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
    init_seed: int | None = None,
    rollout: str = "closed_loop",
) -> tuple[gg.nn.MLP, dict[str, Any]]:
    """Generate the data set and train; returns the network and a report.

    ``randomization``: preset name or spec JSON of the training plants (``episodes`` of them,
    drawn from ``seed``); ``regime``: the PID inside the rollouts ("tuned" or "paper"), with
    ``controller`` (a partial PID configuration) merged over it; ``paper_literal``: the recipe of
    Fig. 13 as drawn (see the module docs) instead of the default; ``coverage`` (deg),
    ``residual`` ("measured" or "true") and ``nn_input`` ("desired_inverse" or "pid_torque")
    override the recipe's choice when given; ``references``: two-axis references replacing the
    sweeps, each rolled out for ``reference_duration`` s per plant; ``decimate``: keep every n-th
    control step (1 ms); ``max_seconds``: wall-time cap of the training (s); ``options``: further
    LM / Adam options merged over the recipe's limits; ``init_seed``: the seed of the network's
    initial weights (default ``seed``); ``rollout``: "closed_loop" (the PID drives the plant) or
    "open_loop" (Fig. 13 as drawn). Bad arguments raise ValueError naming them; a training run whose loss turns non-finite raises ``gg.NonFiniteError``.

    The report: ``samples``, ``dataset_s``, ``train_s``, ``wall_s`` (s), ``iterations``,
    ``best_val_loss`` (normalized MSE), ``stop_reason``, the recipe's settings (``regime``,
    ``nn_input``, ``residual``, ``paper_literal``, ``coverage_deg``, ``references``, the LM /
    Adam ``options`` used, ...) and the loss ``history``.
    """
    t0 = time.perf_counter()
    _check_args(regime, seed, episodes, decimate, method, max_seconds, references, reference_duration, nn_input)
    if init_seed is None:
        init_seed = seed
    if isinstance(init_seed, bool) or not isinstance(init_seed, int) or not 0 <= init_seed < 2**64:
        raise ValueError(f"init_seed: must be an integer in [0, 2^64), got {init_seed!r}")
    if rollout not in ("closed_loop", "open_loop"):
        raise ValueError(f"rollout: unknown rollout {rollout!r}; expected closed_loop or open_loop")
    if residual is None:
        residual = "true" if paper_literal else "measured"
    if nn_input is None:
        nn_input = "pid_torque" if paper_literal else "desired_inverse"
    if coverage is not None and references is not None:
        raise ValueError("coverage: its sweeps are replaced by references, which ignore it; give one of the two")
    if coverage is None:
        coverage = () if paper_literal else DEFAULT_COVERAGE
    refs = [dict(r) for r in references] if references is not None else None
    x, y = gg.nn.dataset(
        randomization=randomization,
        episodes=episodes,
        seed=seed,
        inverse_model=inverse_model,
        decimate=decimate,
        coverage_deg=list(coverage),
        residual=residual,
        regime=regime,
        controller=dict(controller) if controller else None,
        references=refs,
        nn_input=nn_input,
        duration=reference_duration if refs is not None else SWEEP_DURATION_S,
        rollout=rollout,
    )
    t_data = time.perf_counter() - t0
    opts: dict[str, Any] = dict(options or {})
    if max_seconds is not None:
        opts["max_seconds"] = float(max_seconds)
    preset = "trainlm" if paper_literal and method == "lm" else "default"
    from tqdm import tqdm

    if method == "lm":
        limit = int(opts.get("max_iter", 1000 if preset == "trainlm" else 100))
    else:
        limit = int(opts.get("epochs", 100))
    bar = tqdm(total=limit, desc=f"train ({method})", unit="it", disable=not progress, file=sys.stderr)

    def cb(it: int, train_loss: float, val_loss: float) -> None:
        bar.n = min(it, limit)
        bar.set_postfix(train=f"{train_loss:.2e}", val=f"{val_loss:.2e}")
        bar.refresh()

    t1 = time.perf_counter()
    try:
        net = gg.nn.MLP([6, *hidden, 2], seed=init_seed)
        mlp, rep = gg.nn.train(net, x, y, method=method, options=opts or None, progress=cb, preset=preset)
    finally:
        bar.close()
    if not math.isfinite(rep["best_val_loss"]):
        raise gg.NonFiniteError(f"training ended with a non-finite validation loss ({rep['best_val_loss']})")
    report = {
        "samples": int(x.shape[0]),
        "dataset_s": t_data,
        "train_s": time.perf_counter() - t1,
        "wall_s": time.perf_counter() - t0,
        "iterations": len(rep["history"]),
        "best_val_loss": rep["best_val_loss"],
        "stop_reason": rep["stop_reason"],
        "randomization": randomization,
        "inverse_model": inverse_model,
        "residual": residual,
        "method": method,
        "seed": seed,
        "init_seed": init_seed,
        "rollout": rollout,
        "regime": regime,
        "nn_input": nn_input,
        "paper_literal": paper_literal,
        "coverage_deg": list(coverage) if refs is None else [],
        "references": refs,
        "reference_duration_s": reference_duration if refs is not None else SWEEP_DURATION_S,
        "episodes": episodes,
        "decimate": decimate,
        "controller": dict(controller) if controller else None,
        "options": rep["options"],
        "history": rep["history"],
    }
    return mlp, report


def history_path(out: str | os.PathLike[str]) -> str:
    """The training history's path beside the compensator file ``out``:
    ``<out without .json>.history.json``."""
    return os.path.splitext(os.fspath(out))[0] + ".history.json"


def write_compensator(out: str | os.PathLike[str], mlp: gg.nn.MLP, report: Mapping[str, Any]) -> str:
    """Write the compensator file ``out`` (the weights with ``report``'s input mode and regime,
    and its recipe under ``training``) and its training history beside it
    (:func:`history_path`), both or neither (staged, then moved in together: a failed write
    leaves the earlier pair as it was); returns the history's path."""
    training = {k: v for k, v in report.items() if k not in ("history", "dataset_s", "train_s", "wall_s")}
    nn_input, regime = report.get("nn_input", "desired_inverse"), report.get("regime", "tuned")
    out, hist = os.path.abspath(os.fspath(out)), history_path(os.path.abspath(os.fspath(out)))
    with atomic.staged_outputs(os.path.dirname(out), last=(os.path.basename(out),)) as staging:
        atomic.write_json(os.path.join(staging, os.path.basename(hist)), dict(report), sort_keys=False)
        gg.nn.save_compensator(
            os.path.join(staging, os.path.basename(out)), mlp, nn_input=nn_input, regime=regime, training=training
        )
    return hist


def _read_references(arg: str) -> list[Any]:
    """A JSON list of two-axis references, from a file or inline."""
    refs = read_json(
        arg,
        os.path.isfile(arg),
        lambda e: f"--references: neither a readable file nor JSON ({e.msg} at position {e.pos})",
    )
    if not isinstance(refs, list):
        raise ValueError(f"--references: must be a JSON list of two-axis references, got {type(refs).__name__}")
    return refs


def add_episodes(ap: argparse.ArgumentParser, flag: str, default: int, help_text: str) -> None:
    """The option ``flag`` of how many training plants are sampled (:func:`train`'s ``episodes``);
    ``help_text`` says from what (the default is added)."""
    ap.add_argument(flag, type=cli_args.positive_int, default=default, help=f"{help_text} (default: %(default)s)")


def main(argv: Sequence[str] | None = None, prog: str = "python -m gimbal_agents.train_compensator") -> int:
    """The command line; returns the exit status (0 ok, 2 bad usage, 1 a failed run)."""
    ap = argparse.ArgumentParser(
        prog=prog, description=cli_args.description(__doc__), formatter_class=cli_args.HelpFormatter
    )
    ap.add_argument("--out", required=True, help="compensator file to write (a .history.json goes beside it)")
    cli_args.add_regime(ap, "the PID inside the data rollouts (default tuned)")
    ap.add_argument(
        "--paper-literal",
        action="store_true",
        help="the paper's text taken literally: the training sweep only, the true residual, the PID-torque input, "
        "trainlm's limits",
    )
    ap.add_argument(
        "--rollout",
        default="closed_loop",
        choices=["closed_loop", "open_loop"],
        help="closed_loop: the PID drives the plant (default); open_loop: Fig. 13 as drawn, the ideal inverse torque "
        "of the reference drives it with no controller",
    )
    ap.add_argument(
        "--randomization", default="paper", help="preset or spec JSON file of the training plants (default paper)"
    )
    ap.add_argument(
        "--inverse-model",
        default="proposed",
        choices=["proposed", "simple"],
        help="the inverse model of the residual, Fig. 29 (default: %(default)s)",
    )
    ap.add_argument(
        "--residual",
        default=None,
        choices=["measured", "true"],
        help="the target (default: measured; true with --paper-literal)",
    )
    ap.add_argument(
        "--nn-input",
        default=None,
        choices=list(gg.nn.NN_INPUTS),
        help="the u_d inputs (default: desired_inverse; pid_torque with --paper-literal)",
    )
    ap.add_argument(
        "--seed", type=cli_args.seed, default=0, help="seed of the plants, the noise and the network (default 0)"
    )
    add_episodes(ap, "--episodes", 1, "plants sampled from the randomization")
    ap.add_argument(
        "--decimate", type=cli_args.positive_int, default=10, help="keep every n-th control step (default: %(default)s)"
    )
    ap.add_argument("--method", default="lm", choices=["lm", "adam"], help="the training method (default: %(default)s)")
    ap.add_argument(
        "--coverage",
        type=cli_args.any_positive_float,
        nargs="*",
        default=None,
        help="amplitudes (deg) of extra constant-amplitude sweeps (default 2 5 8; none with --paper-literal)",
    )
    ap.add_argument(
        "--references",
        default=None,
        help="a JSON list (or a file of it) of two-axis references replacing the sweeps (default: the sweeps)",
    )
    ap.add_argument(
        "--reference-duration",
        type=cli_args.any_positive_float,
        default=None,
        help="s per --references entry (default 20; only with --references)",
    )
    ap.add_argument(
        "--max-seconds",
        type=cli_args.any_positive_float,
        default=None,
        help="wall-time cap of the training, s (default: no cap)",
    )
    ap.add_argument(
        "--max-iter",
        type=cli_args.positive_int,
        default=None,
        help="iteration limit: LM iterations or Adam epochs (default: the recipe's; LM: 100, trainlm's "
        "1000 with --paper-literal)",
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    cli_args.add_debug(ap)
    args = ap.parse_args(argv)

    def usage(msg: str) -> int:
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return 2

    if args.reference_duration is not None and args.references is None:
        return usage("--reference-duration: it sets the duration of --references entries; give --references too")
    if args.coverage is not None and args.references is not None:
        return usage("--coverage: its sweeps are replaced by --references, which ignore it; give one of the two")
    # (nothing is created before the inputs are read)
    for path, what in ((args.out, "--out"), (history_path(args.out), "--out's history file")):
        why = atomic.check_out_file(path)
        if why:
            return usage(f"{what} {path}: {why}")
    randomization = args.randomization
    try:
        with open(randomization, encoding="utf-8") as f:
            randomization = f.read()
    except OSError:
        pass
    else:  # (a spec file: read as one here, so that an error names the file, not a preset)
        try:
            gg.RandomizationSpec.from_json(randomization)
        except (ValueError, TypeError) as e:
            return usage(f"--randomization {args.randomization}: {cli_args.one_line(e, with_type=False)}")
    try:
        references = _read_references(args.references) if args.references is not None else None
    except (OSError, ValueError) as e:
        return usage(str(e))
    try:
        mlp, report = train(
            randomization,
            args.inverse_model,
            args.seed,
            args.episodes,
            args.decimate,
            args.method,
            args.coverage,
            progress=not args.no_progress,
            residual=args.residual,
            regime=args.regime,
            references=references,
            reference_duration=SWEEP_DURATION_S if args.reference_duration is None else args.reference_duration,
            paper_literal=args.paper_literal,
            max_seconds=args.max_seconds,
            nn_input=args.nn_input,
            rollout=args.rollout,
            options=None
            if args.max_iter is None
            else {("max_iter" if args.method == "lm" else "epochs"): args.max_iter},
        )
    except gg.NonFiniteError as e:
        print(f"{prog}: training failed: {e}", file=sys.stderr)
        return 1
    except ValueError as e:
        return usage(cli_args.one_line(e, with_type=False))
    try:
        write_compensator(args.out, mlp, report)
    except OSError as e:
        print(
            f"{prog}: cannot write {args.out} and {history_path(args.out)} (neither was replaced): {e.strerror or e}",
            file=sys.stderr,
        )
        return 1
    print(
        f"trained the compensator on {report['samples']} samples in {report['train_s']:.1f} s "
        f"({report['iterations']} {args.method} iterations, best validation loss {report['best_val_loss']:.3e}, "
        f"{report['stop_reason']}; "
        f"regime {report['regime']}, input {report['nn_input']}, residual {report['residual']}); wrote {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(cli_args.run_main("python -m gimbal_agents.train_compensator", main))
