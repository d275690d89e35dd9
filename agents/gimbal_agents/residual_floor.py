"""How much of the tuned PID's tracking error a compensator of the residual can remove: the
figures behind the "PID variant" table of docs/compensator.md and the choice of the measured residual in
``train_compensator``.

    gimbal-gym residual-floor            # Sets 4 and 5 (about 10 s)
    gimbal-gym residual-floor --sets 1 2 3 4 5
    python -m gimbal_agents.residual_floor --sets 4 5      (the same command)

For each reference set, the mean absolute tracking error (deg, per axis) of the cascaded PID:

- ``none``: on the plant without any disturbance (the ``none`` preset);
- ``paper``: on the default plant (Eqns 18-19);
- ``exact``: on the default plant, with the true residual cancelled by its exact feedforward
  model along this very trajectory: a least-squares fit, linear in the compensator's inputs,
  of the residual the zero-action run records (from 0.3 s on), applied as the
  Compensation-v0 action ``-fit / action_scale``. The fit's RMS error is reported too.

If ``exact`` is not below ``paper``, no compensator of the true residual can beat the PID on
that set: the remaining error is the loop's own lag, which only the measured residual holds.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import Any

import gimbal_gym as gg
import gymnasium as gym
import numpy as np
from gimbal_gym import atomic, cli_args
from gimbal_gym.envs import CompensationEnv

STEPS = 3000  # the suite's 3 s per reference set
FIT_FROM = 300  # leave out the first 0.3 s (the start-up transient)


def _run(k: int, randomization: str, action: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One 3 s run of Set k in Compensation-v0 (seed 0): inputs, true residuals, errors (rad)."""
    env = gym.make(
        "gimbal_gym/Compensation-v0",
        randomization=randomization,
        reference={"fixed": gg.reference.paper_set(k)},
        episode_steps=STEPS,
    ).unwrapped
    obs, _ = env.reset(seed=0)
    xs, residuals, errors = [], [], []
    for _ in range(STEPS):
        x = gg.nn.compensator_inputs(obs)[0]
        a = np.zeros(2) if action is None else action(x)
        obs, _, _, _, info = env.step(np.asarray(a, np.float32))
        xs.append(x)
        residuals.append(info["delta_u_true"])
        errors.append(info["error"])
    return np.array(xs), np.array(residuals), np.array(errors)


def mean_error_deg(errors: np.ndarray) -> list[float]:
    return [gg.metrics.tracking(np.ascontiguousarray(np.degrees(errors[:, i])))["mean_abs"] for i in range(2)]


def floor(k: int) -> dict[str, Any]:
    """The three PID variants on Set k."""
    scale = np.asarray(CompensationEnv().action_scale, dtype=np.float64)
    x, du, err = _run(k, "paper")
    feats = np.c_[x, np.ones(len(x))]
    coef, *_ = np.linalg.lstsq(feats[FIT_FROM:], du[FIT_FROM:], rcond=None)
    fit_rms = np.sqrt(np.mean((feats[FIT_FROM:] @ coef - du[FIT_FROM:]) ** 2, axis=0))
    _, _, err_exact = _run(k, "paper", lambda xi: np.clip(-(np.r_[xi, 1.0] @ coef) / scale, -1.0, 1.0))
    return {
        "set": k,
        "none": mean_error_deg(_run(k, "none")[2]),
        "paper": mean_error_deg(err),
        "exact": mean_error_deg(err_exact),
        "residual_rms_nm": np.sqrt(np.mean(du[FIT_FROM:] ** 2, axis=0)).tolist(),
        "fit_rms_nm": fit_rms.tolist(),
    }


PROG = "gimbal-gym residual-floor"


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """The command line (``gimbal-gym residual-floor``); returns the exit status."""
    ap = argparse.ArgumentParser(
        prog=prog,
        description=cli_args.description(__doc__),
        formatter_class=cli_args.HelpFormatter,
    )
    ap.add_argument(
        "--sets", type=int, nargs="+", default=[4, 5], choices=[1, 2, 3, 4, 5], help="the reference sets (default: 4 5)"
    )
    ap.add_argument("--json", default=None, help="also write the rows to this file (default: stdout only)")
    cli_args.add_debug(ap)
    args = ap.parse_args(argv)
    why = None if args.json is None else atomic.check_out_file(args.json)
    if why:  # before the runs
        print(f"{prog}: error: --json {args.json!r}: {why}", file=sys.stderr)
        return 2
    rows = [floor(k) for k in dict.fromkeys(args.sets)]  # (each set once, as --cases and --only)
    print(
        "| set | axis | PID without disturbance | PID | PID + exact true-residual model | fit RMS / residual RMS (N m) |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        for i, axis in enumerate(("azimuth", "elevation")):
            print(
                f"| {r['set']} | {axis} | {r['none'][i]:.4f} | {r['paper'][i]:.4f} | {r['exact'][i]:.4f} | {r['fit_rms_nm'][i]:.4f} / {r['residual_rms_nm'][i]:.3f} |"
            )
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        atomic.write_json(args.json, rows, sort_keys=False)
    return 0


if __name__ == "__main__":
    prog = "python -m gimbal_agents.residual_floor"
    sys.exit(cli_args.run_main(prog, lambda argv: main(argv, prog=prog)))
