"""Train the MLP disturbance compensator (Sec. IV-A, Figs. 13-14) and write its JSON weights.

    python -m gimbal_agents.train_compensator --out results/compensator.json
    python -m gimbal_agents.train_compensator --out wide.json --randomization wide --episodes 8
    python -m gimbal_agents.train_compensator --out simple.json --inverse-model simple

The data come from zero-action Compensation-v0 rollouts over the paper's training sweep (plus
constant-amplitude sweeps, ``--coverage``), the target is the inverse-forward-inverse residual,
by default the *measured* one (``--residual measured``: from the encoders, the filtered gyro and
its backward difference, as on the real gimbal), and the network (2 x 20 tanh, as in the paper) is trained with Levenberg-Marquardt (``--method
lm``, the paper's method) or Adam. The weights load in the benchmark as ``pid+mlp:FILE``.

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
import json
import sys
import time
from collections.abc import Sequence

import gimbal_gym as gg


def train(
    randomization: str = "paper",
    inverse_model: str = "proposed",
    seed: int = 0,
    episodes: int = 1,
    decimate: int = 10,
    method: str = "lm",
    coverage: Sequence[float] = (2.0, 5.0, 8.0),
    hidden: Sequence[int] = (20, 20),
    progress: bool = True,
    residual: str = "measured",
) -> tuple[gg.nn.MLP, dict]:
    """Generate the data set and train; returns the network and a report."""
    t0 = time.perf_counter()
    x, y = gg.nn.dataset(randomization=randomization, episodes=episodes, seed=seed, inverse_model=inverse_model, decimate=decimate, coverage_deg=list(coverage), residual=residual)
    t_data = time.perf_counter() - t0
    from tqdm import tqdm

    limit = 100 if method == "lm" else 100
    bar = tqdm(total=limit, desc=f"train ({method})", unit="it", disable=not progress, file=sys.stderr)

    def cb(it: int, train_loss: float, val_loss: float) -> None:
        bar.n = min(it, limit)
        bar.set_postfix(train=f"{train_loss:.2e}", val=f"{val_loss:.2e}")
        bar.refresh()

    t1 = time.perf_counter()
    mlp, rep = gg.nn.train(gg.nn.MLP([6, *hidden, 2], seed=seed), x, y, method=method, progress=cb)
    bar.close()
    report = {
        "samples": int(x.shape[0]),
        "dataset_s": t_data,
        "train_s": time.perf_counter() - t1,
        "iterations": len(rep["history"]),
        "best_val_loss": rep["best_val_loss"],
        "stop_reason": rep["stop_reason"],
        "randomization": randomization,
        "inverse_model": inverse_model,
        "residual": residual,
        "method": method,
        "seed": seed,
        "history": rep["history"],
    }
    return mlp, report


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gimbal_agents.train_compensator", description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="weights JSON to write (a .history.json goes beside it)")
    ap.add_argument("--randomization", default="paper", help="preset or spec JSON file of the training plants (default paper)")
    ap.add_argument("--inverse-model", default="proposed", choices=["proposed", "simple"], help="inverse model of the residual (Fig. 29)")
    ap.add_argument("--residual", default="measured", choices=["measured", "true"], help="the target: measured (default) or true residual")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=1, help="plants sampled from the randomization")
    ap.add_argument("--decimate", type=int, default=10, help="keep every n-th control step")
    ap.add_argument("--method", default="lm", choices=["lm", "adam"])
    ap.add_argument("--coverage", type=float, nargs="*", default=[2.0, 5.0, 8.0], help="amplitudes (deg) of extra constant-amplitude sweeps")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    randomization = args.randomization
    try:
        with open(randomization, encoding="utf-8") as f:
            randomization = f.read()
    except OSError:
        pass
    try:
        mlp, report = train(randomization, args.inverse_model, args.seed, args.episodes, args.decimate, args.method, args.coverage, progress=not args.no_progress, residual=args.residual)
    except ValueError as e:
        print(f"train_compensator: error: {e}", file=sys.stderr)
        return 2
    import os

    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    gg.nn.save(mlp, args.out)
    with open(os.path.splitext(args.out)[0] + ".history.json", "w", encoding="utf-8") as f:
        json.dump(report, f, indent=1)
    print(
        f"trained the compensator on {report['samples']} samples in {report['train_s']:.1f} s "
        f"({report['iterations']} {args.method} iterations, best validation loss {report['best_val_loss']:.3e}, {report['stop_reason']}); wrote {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
