"""Asynchronous stepping against a synchronous step loop under a simulated policy latency.

    .venv/bin/python benches/async_overlap.py [--points 256:0.5,1024:2] [--seconds 1] [--threads N] [--wait busy|sleep]

Prints env-steps/s of each loop and the overlap gains (see gimbal_gym.bench.async_overlap).
"""

from __future__ import annotations

import argparse
import json
import os

from gimbal_gym.bench.async_overlap import DEFAULT_POINTS, markdown, measure


def points(text: str) -> list[tuple[int, float]]:
    out = []
    for item in text.split(","):
        batch, latency = item.split(":")
        out.append((int(batch), float(latency)))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument(
        "--points",
        type=points,
        default=list(DEFAULT_POINTS),
        help="BATCH:LATENCY_MS,... (envs per inference call, busy-wait per call)",
    )
    p.add_argument("--seconds", type=float, default=1.0, help="measured time per loop")
    p.add_argument("--threads", type=int, default=None, help="worker threads (default: the cores)")
    p.add_argument("--env", default="gimbal_gym/Compensation-v0")
    p.add_argument(
        "--wait",
        choices=["busy", "sleep"],
        default="busy",
        help="busy: the policy spins (holds a core, CPU inference); sleep: it sleeps (frees the core, accelerator inference)",
    )
    p.add_argument("--json", action="store_true", help="print the rows as JSON too")
    a = p.parse_args()
    rows = measure(a.points, env_id=a.env, seconds=a.seconds, num_threads=a.threads, wait=a.wait)
    print(f"{a.env}, {os.cpu_count()} cores")
    print(markdown(rows))
    if a.json:
        print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
