"""The ``gimbal-gym`` command: ``bench`` (the benchmark suite), ``tune`` (rerun the automatic
tuning of the PID or ADRC defaults) and ``demo`` (the open-loop demo)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence


def _tune(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="gimbal-gym tune",
        description=(
            "Rerun the tuning that produced a regime's preset: under --regime tuned, PID or ADRC on the paper's "
            "tuning pulse (src/control/tune.rs); under --regime paper, the PID's fit to the responses the paper "
            "reports (src/control/calibrate.rs) or the setpoint-law ADRC on the pulse."
        ),
    )
    ap.add_argument("--controller", default="pid", choices=["pid", "adrc"], help="the controller to tune (default pid).")
    ap.add_argument("--regime", default="tuned", choices=["tuned", "paper"], help="the preset to reproduce (default tuned).")
    ap.add_argument(
        "--evaluations",
        type=int,
        default=None,
        help="cost evaluations (default 300; the paper PID's fit: 1500). These gave the shipped presets.",
    )
    ap.add_argument("--out", default=None, help="write the result JSON here")
    args = ap.parse_args(argv)
    if args.evaluations is None:
        args.evaluations = 1500 if (args.regime, args.controller) == ("paper", "pid") else 300
    if args.evaluations < 1:
        ap.error("--evaluations must be >= 1")
    from tqdm import tqdm

    from gimbal_gym import controllers

    bar = tqdm(total=args.evaluations, desc=f"tune {args.controller}", file=sys.stderr)

    def progress(n: int, cost: float) -> None:
        bar.n = min(n, args.evaluations)
        bar.set_postfix(cost=f"{cost:.5f}")
        bar.refresh()

    result = controllers.tune(args.controller, args.evaluations, progress, regime=args.regime)
    bar.close()
    if args.controller == "pid":
        result["calibration"] = controllers.calibration(controllers.PID(result["config"]))
    text = json.dumps(result, indent=1)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text)
    print(text)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"bench", "tune", "demo", "reproduce"}
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in commands:
        print("usage: gimbal-gym {bench,tune,demo,reproduce} [options]   (gimbal-gym COMMAND --help for each)", file=sys.stderr)
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    cmd, rest = argv[0], argv[1:]
    if cmd == "bench":
        from gimbal_gym.bench import main as bench_main

        return bench_main(rest)
    if cmd == "tune":
        return _tune(rest)
    if cmd == "reproduce":
        from gimbal_gym.reproduce import main as reproduce_main

        return reproduce_main(rest)
    from gimbal_gym.demo import main as demo_main

    return demo_main(rest)


if __name__ == "__main__":
    sys.exit(main())
