"""Building task configurations (the Rust ``TaskConfig`` JSON) from environment kwargs."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from ._core import RandomizationSpec

TASK_KEYS = (
    "episode_steps",
    "max_episode_steps",
    "reference",
    "reward",
    "privileged",
    "action_scale",
    "regime",
    "controller",
    "stabilization_base",
)


def _json(text: str, name: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"`{name}` is not valid JSON: {e}") from None


def _spec_value(randomization: Any) -> Any:
    if randomization is None:
        return "paper"
    if isinstance(randomization, RandomizationSpec):
        return json.loads(randomization.to_json())
    if isinstance(randomization, str):
        s = randomization.strip()
        return _json(s, "randomization") if s.startswith("{") else s
    if isinstance(randomization, Mapping):
        return dict(randomization)
    raise TypeError(
        f"`randomization` must be a preset name, a JSON string, a dict or a RandomizationSpec, got {type(randomization).__name__}"
    )


def task_config(
    task: str, randomization: Any = None, config: Mapping[str, Any] | str | None = None, **kwargs: Any
) -> str:
    """The task configuration JSON for ``task`` ("compensation", "tracking", "stabilization")."""
    base: dict[str, Any] = {}
    if config is not None:
        if isinstance(config, str):
            base = _json(config, "config")
        elif isinstance(config, Mapping):
            base = dict(config)
        else:
            raise TypeError(f"`config` must be a dict or a JSON string, got {type(config).__name__}")
        if not isinstance(base, dict):
            raise TypeError(f"`config` must be a JSON object, got {type(base).__name__}")
    unknown = set(kwargs) - set(TASK_KEYS)
    if unknown:
        raise TypeError(
            f"unknown environment argument(s): {', '.join(sorted(unknown))}; accepted: randomization, config, {', '.join(TASK_KEYS)}"
        )
    base.update({k: v for k, v in kwargs.items() if v is not None})
    base["task"] = task
    if randomization is not None or "randomization" not in base:
        base["randomization"] = _spec_value(randomization)
    return json.dumps(base)
