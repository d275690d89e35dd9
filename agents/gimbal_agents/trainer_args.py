"""What the training commands (``sb3_train``, ``rllib_train``) do with their command lines the
same way: the options they share (``--algo``, ``--env``, ``--seed``, ``--randomization``,
``--hyperparams``), a JSON argument given inline or as a file (:func:`read_json`, which
``train_compensator``'s ``--references`` reads too), the ``--randomization`` value, the
name meta.json records for the training plants, and the run of ``main`` (the ``--out`` check, the
errors' exit statuses, the summary line)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from gimbal_gym import atomic, cli_args


def parser(prog: str, doc: str | None, algos: Sequence[str]) -> argparse.ArgumentParser:
    """The trainer's parser (description from its module docstring ``doc``) with ``--algo`` and
    ``--env``."""
    ap = argparse.ArgumentParser(
        prog=prog, description=cli_args.description(doc), formatter_class=cli_args.HelpFormatter
    )
    ap.add_argument("--algo", required=True, choices=algos, help="the algorithm")
    ap.add_argument(
        "--env", default="gimbal_gym/Compensation-v0", help="environment id (default gimbal_gym/Compensation-v0)"
    )
    return ap


def add_seed(ap: argparse.ArgumentParser) -> None:
    """``--seed``: of the envs and the policy."""
    ap.add_argument(
        "--seed", type=cli_args.seed, default=0, help="seed of the envs and the policy (default: %(default)s)"
    )


def add_plants(ap: argparse.ArgumentParser, hyperparams_help: str) -> None:
    """``--randomization`` (the training plants) and ``--hyperparams`` (``hyperparams_help``: what
    it is merged over)."""
    ap.add_argument(
        "--randomization",
        default=None,
        help="plants: preset (none, paper, wide) or a spec JSON file (default: the env's, paper)",
    )
    ap.add_argument("--hyperparams", default=None, help=hyperparams_help)


def run(
    prog: str, out: str, train: Callable[[], dict[str, Any]], missing: str, summary: Callable[[dict[str, Any]], str]
) -> int:
    """``main``'s run: refuse a bad ``out`` before the (long) training (2), run ``train``, print
    ``summary(meta)`` and return 0; an error is one line on stderr: 1 for a missing extra
    (``missing`` says how to install it) or a failed write, 2 for a bad argument."""
    why = atomic.check_out_dir(out)
    if why:
        print(f"{prog}: error: --out {out!r}: {why}", file=sys.stderr)
        return 2
    try:
        meta = train()
    except ImportError as e:
        print(f"{prog}: error: {e} ({missing})", file=sys.stderr)
        return 1
    except (ValueError, TypeError) as e:  # a bad --env, --hyperparams, --randomization, recipe value
        print(f"{prog}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"{prog}: error: writing {out!r}: {e}", file=sys.stderr)
        return 1
    print(summary(meta))
    return 0


def read_json(value: str, from_file: bool, error: Callable[[json.JSONDecodeError], str]) -> Any:
    """The JSON value of the text of the file ``value`` names (``from_file``) or of ``value``
    itself; a ``ValueError`` of ``error(e)`` (chained to ``e``) when that text is not JSON."""
    text = value
    if from_file:
        with open(value, encoding="utf-8") as f:
            text = f.read()
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(error(e)) from e


def load_json_arg(value: str | None, what: str) -> dict[str, Any]:
    """A JSON object given as text (starting with ``{``) or as the path of a file holding it;
    ``{}`` for none; a ``ValueError`` naming ``what`` otherwise."""
    if not value:
        return {}
    out = read_json(value, not value.lstrip().startswith("{"), lambda e: f"{what}: not valid JSON: {e}")
    if not isinstance(out, dict):
        raise ValueError(f"{what}: must be a JSON object")
    return out


def randomization_value(randomization: str) -> Any:
    """A preset name, or the JSON text of a spec file."""
    if os.path.isfile(randomization):
        with open(randomization, encoding="utf-8") as f:
            return f.read()
    return randomization


def plants_name(flag: str | None, env_value: Any) -> str:
    """What meta.json records as the training plants: the --randomization value, else a preset
    named in the env kwargs, "custom" for a spec there, else the env default "paper"."""
    if flag is not None:
        return flag
    if env_value is None:
        return "paper"
    if isinstance(env_value, str) and not env_value.lstrip().startswith("{"):
        return env_value
    return "custom"
