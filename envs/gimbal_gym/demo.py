"""Open-loop demo: the paper's gimbal driven by ideal-inverse-dynamics torques.

For a 5 deg azimuth sine and a 5 deg elevation cosine, the torques that the *ideal* model
(Table values without inertia off-diagonals, static level base) needs are computed with the
inverse dynamics (Eqn 13) and applied open loop to several plants with the forward dynamics
(Eqn 12). On the ideal model itself the motion reproduces the reference (the "double integral
plant" of Sec. II); inertia cross-terms, base motion and the paper's printed equations make the
real motion drift away, which is the disturbance the paper's compensator learns to cancel.

Run ``python -m gimbal_gym.demo`` (or ``gimbal-gym-demo``); it prints a markdown table.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence

import numpy as np

import gimbal_gym as gg
from gimbal_gym import cli_args
from gimbal_gym.cli_args import positive_float


def reference(t: np.ndarray, amp: float, freq: float) -> tuple[np.ndarray, np.ndarray]:
    """Sine (azimuth) / cosine (elevation) reference: states (N, 4) and accelerations (N, 2)."""
    w = 2.0 * math.pi * freq
    s, c = np.sin(w * t), np.cos(w * t)
    state = np.stack([amp * s, amp * w * c, amp * c, -amp * w * s], axis=1)
    qdd = np.stack([-amp * w * w * s, -amp * w * w * c], axis=1)
    return np.ascontiguousarray(state), np.ascontiguousarray(qdd)


def run(
    duration: float = 2.0, freqs: Sequence[float] = (1.0, 5.0), amp_deg: float = 5.0, dt: float = 1e-3
) -> list[dict]:
    """Simulate every (plant, reference) case; returns one dict of metrics per row."""
    amp = math.radians(amp_deg)
    ideal = gg.Params.default().ideal()
    paper = gg.Params.default()
    rolling = {"omega": [0.3, 0.0, 0.0]}  # the host vehicle rolls at 0.3 rad/s
    plants = [
        ("ideal model", ideal, None, "consistent", "torque"),
        ("Table B.III inertias", paper, None, "consistent", "torque"),
        ("Table B.III, via motors (T2V)", paper, None, "consistent", "voltage"),
        ("Table B.III, rolling base", paper, rolling, "consistent", "torque"),
        ("Table B.III, rolling base", paper, rolling, "paper", "torque"),
    ]
    n = int(round(duration / dt))
    rows = []
    for freq in freqs:
        t_mid = (np.arange(n) + 0.5) * dt  # zero-order hold of the mid-sample torque
        ref_mid, qdd_mid = reference(t_mid, amp, freq)
        u_d, _ = gg.dynamics.inverse(ref_mid, qdd_mid, params=ideal)
        ref_grid, _ = reference(np.arange(n + 1) * dt, amp, freq)
        for name, params, base, model, kind in plants:
            inputs = u_d
            if model == "paper":
                inputs = u_d * np.array([1.0, -1.0])  # the paper's sign of T_e (ARCHITECTURE.md §3)
            if kind == "voltage":
                col = lambda a, k: np.ascontiguousarray(a[:, k])  # noqa: E731
                inputs = np.stack(
                    [
                        gg.motor.t2v(col(inputs, 0), col(ref_mid, 1), axis="yaw", params=params),
                        gg.motor.t2v(col(inputs, 1), col(ref_mid, 3), axis="pitch", params=params),
                    ],
                    axis=1,
                )
            start = time.perf_counter()
            out = gg.dynamics.simulate(
                ref_grid[0], np.ascontiguousarray(inputs), dt=dt, input=kind, params=params, base=base, model=model
            )
            elapsed = time.perf_counter() - start
            err = np.degrees(out["state"][:, [0, 2]] - ref_grid[:, [0, 2]])
            rows.append(
                {
                    "plant": name,
                    "model": model,
                    "input": kind,
                    "reference": f"{amp_deg:g}°@{freq:g} Hz",
                    "max_err_az_deg": float(np.max(np.abs(err[:, 0]))),
                    "max_err_el_deg": float(np.max(np.abs(err[:, 1]))),
                    "rms_err_az_deg": float(np.sqrt(np.mean(err[:, 0] ** 2))),
                    "rms_err_el_deg": float(np.sqrt(np.mean(err[:, 1] ** 2))),
                    "peak_torque_nm": [float(v) for v in np.max(np.abs(out["torque"]), axis=0)],
                    "steps_per_s": n / elapsed,
                }
            )
    return rows


def markdown(rows: list[dict]) -> str:
    """The rows as a markdown table."""
    head = "| plant | model | input | reference | max err az (°) | max err el (°) | RMS err az (°) | RMS err el (°) | peak T_a, T_e (N m) |"
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        lines.append(
            f"| {r['plant']} | {r['model']} | {r['input']} | {r['reference']} | {r['max_err_az_deg']:.3g} | {r['max_err_el_deg']:.3g} "
            f"| {r['rms_err_az_deg']:.3g} | {r['rms_err_el_deg']:.3g} | {r['peak_torque_nm'][0]:.3f}, {r['peak_torque_nm'][1]:.3f} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="gimbal-gym demo", description=cli_args.description(__doc__), formatter_class=cli_args.HelpFormatter
    )
    ap.add_argument(
        "--duration",
        type=cli_args.float_in(0.01, 600, " s"),
        default=2.0,
        help="seconds per run, 0.01 to 600 (default 2)",
    )
    ap.add_argument(
        "--freqs",
        type=positive_float(100, " Hz"),
        nargs="+",
        default=[1.0, 5.0],
        help="reference frequencies, Hz (at most 100)",
    )
    ap.add_argument(
        "--amplitude",
        type=positive_float(45, " deg"),
        default=5.0,
        help="reference amplitude, degrees (at most 45: the field of regard)",
    )
    args = ap.parse_args(argv)
    rows = run(args.duration, args.freqs, args.amplitude)
    print("Open loop under the ideal model's inverse-dynamics torques (Eqn 13 -> Eqn 12), dt = 1 ms:\n")
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
