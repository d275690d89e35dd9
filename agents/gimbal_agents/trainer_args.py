"""What the training commands (``sb3_train``, ``rllib_train``) read from their command lines the
same way: a JSON argument given inline or as a file, the ``--randomization`` value, and the name
meta.json records for the training plants."""

from __future__ import annotations

import json
import os
from typing import Any


def load_json_arg(value: str | None, what: str) -> dict[str, Any]:
    """A JSON object given as text (starting with ``{``) or as the path of a file holding it;
    ``{}`` for none; a ``ValueError`` naming ``what`` otherwise."""
    if not value:
        return {}
    text = value
    if not value.lstrip().startswith("{"):
        with open(value, encoding="utf-8") as f:
            text = f.read()
    try:
        out = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{what}: not valid JSON: {e}") from e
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
