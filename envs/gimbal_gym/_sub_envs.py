"""What the native vector env shows of its sub-envs through gymnasium's ``call``, ``get_attr`` and
``set_attr``, as ``SyncVectorEnv`` shows its sub-envs' (docs/ARCHITECTURE.md §6).

The native batch has no sub-env objects: its envs share one configuration. So an attribute of
a sub-env is what a single env of that configuration holds: the single spaces, the single env's
``metadata``, a spec that ``gymnasium.make`` turns into such a single env (the vector spec less
its vector arguments); a plain option is the vector env's, the same for every sub-env. Some
things differ per env and have no per-env object here: the sub-envs' generators
(``np_random``, ``np_random_seed``: the batch draws from counter-based streams) and per-env
methods other than ``plant`` and ``reset_info``; those are refused, with the reason.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ._task import OUTPUT_KEYS

#: The vector env's own arguments, which a single env does not take (``gymnasium.make_vec`` adds
#: ``num_envs`` and ``vectorization_mode`` to the spec's kwargs).
VECTOR_ARGUMENTS = ("num_envs", "vectorization_mode", "autoreset_mode", "num_threads", "copy", "batch_size")

#: The methods whose per-env results the vector env gives (``plant(i)``, ``reset_info(i)``).
PER_ENV_METHODS = ("plant", "reset_info")

#: The output options: the same for every sub-env, so ``set_attr`` may set them to one value.
OUTPUT_OPTIONS = OUTPUT_KEYS


def single_spec(spec: Any) -> Any:
    """The spec of one sub-env of a vector env of ``spec``: its kwargs less the vector arguments,
    its ``max_episode_steps`` the limit the vector env was given (``-1``: none); None for None."""
    if spec is None:
        return None
    kwargs = {k: v for k, v in spec.kwargs.items() if k not in VECTOR_ARGUMENTS}
    limit = kwargs.pop("max_episode_steps", spec.max_episode_steps)
    return dataclasses.replace(spec, kwargs=kwargs, max_episode_steps=None if limit == -1 else limit)


def sub_env_call(env: Any, single: Any, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
    """``env.call(name, *args, **kwargs)`` / ``env.get_attr(name)`` of vector env ``env`` whose
    sub-envs are of class ``single``: one value per sub-env (a per-env method called with the
    arguments, after the env index; an attribute as it is, the arguments ignored, as
    SyncVectorEnv's ``call`` takes them)."""
    n = env.num_envs
    if name in PER_ENV_METHODS:
        return tuple(getattr(env, name)(i, *args, **kwargs) for i in range(n))
    if name == "render":
        return env.render()
    if name == "observation_space":
        return (env.single_observation_space,) * n
    if name == "action_space":
        return (env.single_action_space,) * n
    if name == "metadata":
        return (single.metadata,) * n
    if name == "spec":
        return (single_spec(env.spec),) * n
    if name in ("np_random", "np_random_seed", "_np_random", "_np_random_seed"):
        raise AttributeError(
            f"{name!r}: the native batch's sub-envs have no generators of their own (they draw from "
            "the batch's counter-based streams, seeded by reset); the vector env's own is env."
            f"{name.lstrip('_')}"
        )
    value = getattr(env, name)
    if callable(value):
        raise ValueError(f"call({name!r}): the native batch has no per-env {name}(); call it on the vector env itself")
    return (value,) * n


def sub_env_set(env: Any, name: str, values: Any) -> None:
    """``env.set_attr(name, values)``: ``values`` one per sub-env (or one for all, as
    ``SyncVectorEnv`` takes it). Only an output option may be set, to one value for every
    sub-env: the sub-envs share one configuration."""
    n = env.num_envs
    if not isinstance(values, (list, tuple)):
        values = [values] * n
    if len(values) != n:
        raise ValueError(f"set_attr({name!r}): values must have length num_envs = {n}, got {len(values)}")
    if name not in OUTPUT_OPTIONS:
        raise AttributeError(
            f"cannot set {name!r}: the sub-envs of the native batch share one configuration; create a new "
            f"vector env with other arguments instead (the output options {', '.join(OUTPUT_OPTIONS)} may be set)"
        )
    first = values[0]
    if any(not _same(v, first) for v in values[1:]):
        raise ValueError(
            f"set_attr({name!r}): the sub-envs of the native batch share one configuration: give every "
            f"sub-env the same value, got {list(values)!r}"
        )
    setattr(env, name, first)


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(a == b)
    except Exception:  # (an array, say: not one value)
        return a is b
