"""Building task configurations (the Rust ``TaskConfig`` JSON) from environment kwargs."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from ._core import TASK_KEYS, InvalidConfigError, RandomizationSpec

#: The output options every env takes (the same for every sub-env of a vector env).
OUTPUT_KEYS = ("info_plant", "episode_statistics", "reset_info_keys", "step_info_keys")

# the arguments the env classes take themselves (not part of the task configuration)
ENV_KEYS = ("render_mode", *OUTPUT_KEYS)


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


def unexpected_kwarg(names: list[str], caller: str, accepts: tuple[str, ...] = ENV_KEYS) -> TypeError:
    """Python's own wording for an unknown keyword argument, which clients match on (TorchRL's
    ``GymEnv`` retries without ``frameskip`` only on "unexpected keyword argument 'frameskip'"),
    followed by the accepted ones."""
    more = "".join(f", '{n}'" for n in names[1:])
    also = f" (and {more[2:]})" if more else ""
    return TypeError(
        f"{caller}() got an unexpected keyword argument '{names[0]}'{also}; accepted: "
        f"{', '.join(accepts)}, randomization, config, {', '.join(TASK_KEYS)}"
    )


def task_config(
    task: str,
    randomization: Any = None,
    config: Mapping[str, Any] | str | None = None,
    *,
    _caller: str = "make",
    _accepts: tuple[str, ...] = ENV_KEYS,
    **kwargs: Any,
) -> str:
    """The task configuration JSON for ``task`` ("compensation", "tracking", "stabilization");
    ``_caller`` names the constructor and ``_accepts`` its own arguments in the error on an
    unknown one."""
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
    unknown = sorted(set(kwargs) - set(TASK_KEYS))
    if unknown:
        raise unexpected_kwarg(unknown, _caller, _accepts)
    base.update({k: v for k, v in kwargs.items() if v is not None})
    base["task"] = task
    if randomization is not None or "randomization" not in base:
        base["randomization"] = _spec_value(randomization)
    check_finite_config(base)
    return json.dumps(base, default=_json_number)


def check_finite_config(config: Mapping[str, Any]) -> None:
    """An ``InvalidConfigError`` naming the first NaN or infinity among a configuration's
    numbers (``action_scale[0]``, ``randomization.mass.low``): JSON holds none, so the core's
    reader would say "expected value" at a position of text the caller never wrote."""
    bad = _first_non_finite(config)
    if bad is not None:
        err = InvalidConfigError(f"invalid `{bad[0]}`: must be finite, got {bad[1]!r}")
        err.field = bad[0]  # type: ignore[attr-defined]
        raise err


def _first_non_finite(value: Any, path: str = "") -> tuple[str, float] | None:
    """The path (``action_scale[0]``, ``randomization.mass.low``) and value of the first NaN or
    infinity in a configuration's numbers, or None."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (float, np.floating)):
        return None if math.isfinite(value) else (path, float(value))
    if isinstance(value, Mapping):
        items: Any = ((f"{path}.{k}" if path else str(k), v) for k, v in value.items())
    elif isinstance(value, (list, tuple, np.ndarray)):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(value))
    else:
        return None
    for sub, v in items:
        found = _first_non_finite(v, sub)
        if found is not None:
            return found
    return None


def _json_number(value: Any) -> Any:
    """A numpy scalar or array of numbers in a configuration (``episode_steps=np.int64(5)``,
    ``action_scale=np.array([1.0, 0.5])``) as the Python numbers it holds; anything else JSON
    cannot hold is a TypeError naming its type."""
    if isinstance(value, np.generic) and isinstance(value.item(), (bool, int, float)):
        return value.item()
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value.tolist()
    raise TypeError(f"a configuration value must be a number, a string, a list or a dict, got {type(value).__name__}")


def spec_property(made_by: str) -> Any:
    """The envs' ``spec`` property: the gymnasium ``EnvSpec`` (``made_by``, ``gym.make`` or
    ``gym.make_vec``, sets it), kept as :func:`jsonable_spec` makes it, so that
    ``spec.to_json()`` round-trips the arguments the env takes. It lives in ``_spec``, a plain
    attribute made in ``__init__`` (``_attributes.make_late_attributes(env, "_spec")``), never
    through the instance's ``__dict__``, whose use makes CPython drop the instance's fast
    attribute loads (``_attributes``)."""

    def get(self: Any) -> Any:
        return self._spec

    def put(self: Any, value: Any) -> None:
        self._spec = jsonable_spec(value)

    return property(get, put, doc=f"The gymnasium ``EnvSpec`` (``{made_by}`` sets it), JSON-able.")


def jsonable_spec(spec: Any) -> Any:
    """A gymnasium ``EnvSpec`` whose kwargs JSON can hold, so that ``EnvSpec.to_json`` and
    ``from_json`` round-trip what the envs accept: a ``RandomizationSpec`` becomes its JSON
    object, a numpy number or array of numbers the Python numbers it holds, an
    ``AutoresetMode`` its value (each builds the same env). The env classes apply it when
    gymnasium sets their ``spec``; a spec with nothing to replace is returned as it is."""
    kwargs = getattr(spec, "kwargs", None)
    if not isinstance(kwargs, Mapping):
        return spec
    replaced = {k: _jsonable(v) for k, v in kwargs.items()}
    if all(replaced[k] is v for k, v in kwargs.items()):
        return spec
    return dataclasses.replace(spec, kwargs=replaced)


def _jsonable(value: Any) -> Any:
    """``value`` as JSON holds it (see :func:`jsonable_spec`); the object itself when it has
    nothing to replace, or is nothing the envs take."""
    if isinstance(value, RandomizationSpec):
        return json.loads(value.to_json())
    if isinstance(value, AutoresetMode):
        return value.value
    if isinstance(value, (np.generic, np.ndarray)):
        try:
            return _json_number(value)
        except TypeError:
            return value
    if isinstance(value, Mapping):
        items = {k: _jsonable(v) for k, v in value.items()}
        return value if all(items[k] is v for k, v in value.items()) else items
    if isinstance(value, (list, tuple)):
        elements = [_jsonable(v) for v in value]
        return value if all(a is b for a, b in zip(elements, value)) else elements
    return value
