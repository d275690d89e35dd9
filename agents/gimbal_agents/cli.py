"""The ``gimbal-gym`` subcommands that gimbal_agents adds: ``train {compensator,sb3,rllib}``,
``reproduce``, ``identify``, ``study`` (the compensator studies) and ``residual-floor``.

gimbal_gym does not import gimbal_agents (the layer above it): its command line finds these
through the entry-point group ``gimbal_gym.commands`` (``[project.entry-points."gimbal_gym.commands"]``
in pyproject.toml), as Gymnasium finds third-party environments. Each entry point is a function
``(argv) -> exit status`` whose docstring's first line is the one line ``gimbal-gym --help`` shows.
This module imports the front ends only when a command runs, so listing the commands stays cheap.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

#: ``gimbal-gym train NAME``: the module whose ``main(argv, prog=...)`` runs it, and its one line.
TRAINERS = {
    "compensator": (
        "gimbal_agents.train_compensator",
        "Train the paper's MLP compensator (Levenberg-Marquardt on the residual) and write its JSON weights.",
    ),
    "sb3": (
        "gimbal_agents.sb3_train",
        "Train a Stable-Baselines3 policy (PPO or SAC) on a gimbal-gym task; needs the sb3 extra.",
    ),
    "rllib": (
        "gimbal_agents.rllib_train",
        "Train an RLlib policy (PPO or SAC) with the native vector env on every env runner; needs the rllib extra.",
    ),
}


def _train_usage() -> str:
    lines = [f"usage: gimbal-gym train {{{','.join(TRAINERS)}}} [options]", "", "what to train:"]
    lines += [f"  {name:<12} {text}" for name, (_, text) in TRAINERS.items()]
    lines += ["", "gimbal-gym train NAME --help lists its options."]
    return "\n".join(lines)


def train(argv: Sequence[str]) -> int:
    """Train the MLP compensator (train compensator), a Stable-Baselines3 policy (train sb3) or an RLlib policy (train rllib)."""
    argv = list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_train_usage(), file=sys.stdout if argv else sys.stderr)
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in TRAINERS:
        print(
            f"gimbal-gym train: error: unknown trainer {name!r}; one of {', '.join(TRAINERS)} (gimbal-gym train --help)",
            file=sys.stderr,
        )
        return 2
    module = importlib.import_module(TRAINERS[name][0])
    return int(module.main(rest, prog=f"gimbal-gym train {name}"))


def reproduce(argv: Sequence[str]) -> int:
    """Regenerate the paper's experiments in both regimes and write a report, the paper beside ours."""
    from gimbal_agents.reproduce import main

    return main(argv)


def identify(argv: Sequence[str]) -> int:
    """Identify the disturbance polynomial of Eqn 14 by least squares (Table I, Figs. 10-12), open or closed loop."""
    from gimbal_agents.identify.cli import main

    return main(list(argv))


def study(argv: Sequence[str]) -> int:
    """Compare compensators: the simple against the proposed inverse model (Fig. 29), and trained on wide plants against one plant."""
    from gimbal_agents.compensator_study import main

    return main(list(argv))


def residual_floor(argv: Sequence[str]) -> int:
    """Measure how much of the PID's tracking error a compensator of the true residual can remove, per reference set."""
    from gimbal_agents.residual_floor import main

    return main(list(argv))
