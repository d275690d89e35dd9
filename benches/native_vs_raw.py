"""Native vector env against the raw Rust loop, interleaved (issue 16's native/raw target): for each
``NxT`` configuration, ``--slices`` pairs of a native slice (``CompensationVectorEnv.step`` in a
Python loop) and a raw slice (``_core.raw_throughput``: the same configuration stepped in Rust,
no Python), each about ``--seconds`` long, back to back in one process. It prints the median of
each loop's env-steps/s and the median of the pairs' ratios. On a shared machine whose speed
drifts, the paired median is steadier than the best of a few long runs (the throughput suite's
figure); run it several times and compare builds by alternating processes.

    PYTHONPATH=envs .venv/bin/python benches/native_vs_raw.py 256x2 4096x2 256x1 4096x1
    PYTHONPATH=envs .venv/bin/python benches/native_vs_raw.py --copy 256x2
"""

from __future__ import annotations

import argparse
import functools
import statistics

import numpy as np


def _config(spec: str) -> tuple[int, int]:
    try:
        n, t = (int(x) for x in spec.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NUM_ENVSxTHREADS such as 256x2, got {spec!r}") from None
    if n < 1 or t < 1:
        raise argparse.ArgumentTypeError(f"num_envs and threads must be >= 1, got {spec!r}")
    return n, t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("configs", nargs="+", type=_config, metavar="NxT", help="e.g. 256x2")
    ap.add_argument("--slices", type=int, default=9, help="native/raw pairs per configuration (default 9)")
    ap.add_argument("--seconds", type=float, default=0.25, help="length of one slice (default 0.25)")
    ap.add_argument("--copy", action="store_true", help="copy=True (gymnasium's default; the suite uses False)")
    args = ap.parse_args()
    if args.slices < 1 or not args.seconds > 0:
        ap.error("--slices must be >= 1 and --seconds > 0")

    from gimbal_gym._core import raw_throughput
    from gimbal_gym.bench.costs import timed as _timed
    from gimbal_gym.envs import task_config
    from gimbal_gym.vector import CompensationVectorEnv

    cfg = task_config("compensation", "paper")
    for n, t in args.configs:
        v = CompensationVectorEnv(num_envs=n, num_threads=t, copy=args.copy, randomization="paper")
        v.reset(seed=0)
        actions = np.zeros((n, 2))
        raw_steps = max(3, int(args.seconds * 2e6 / n))
        pairs = []
        try:
            for _ in range(args.slices):
                native = _timed(functools.partial(v.step, actions), n, args.seconds)
                raw = raw_throughput(cfg, n, t, raw_steps)
                pairs.append((native, raw))
        finally:
            v.close()
        med = statistics.median
        print(
            f"{n} x {t}{' copy' if args.copy else ''}: native {med(p[0] for p in pairs):,.0f}, "
            f"raw {med(p[1] for p in pairs):,.0f} env-steps/s; native/raw median "
            f"{med(p[0] / p[1] for p in pairs):.3f} (min {min(p[0] / p[1] for p in pairs):.3f}, "
            f"max {max(p[0] / p[1] for p in pairs):.3f}) over {len(pairs)} pairs"
        )


if __name__ == "__main__":
    main()
