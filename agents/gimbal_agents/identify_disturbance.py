"""The disturbance identification of Sec. III-B (Eqns 14-17, Table I, Figs. 10-12) under its
former module name: ``python -m gimbal_agents.identify_disturbance`` runs ``gimbal-gym identify``,
and the names here are those of the package ``gimbal_agents.identify`` (its ``__all__``), whose
docstring documents the procedure and identification.json's schema.
"""

from __future__ import annotations

import sys

from gimbal_gym import cli_args

from . import identify as _package
from .identify import *  # noqa: F403 - this module re-exports the package's public names
from .identify import cli as _cli

__all__ = list(_package.__all__)

PROG = "python -m gimbal_agents.identify_disturbance"


def main(argv: list[str] | None = None, prog: str = PROG) -> int:  # type: ignore[no-redef]  # its own prog
    """The command line of ``gimbal-gym identify`` under this module's name."""
    return _cli.main(argv, prog=prog)


if __name__ == "__main__":
    sys.exit(cli_args.run_main(PROG, main))
