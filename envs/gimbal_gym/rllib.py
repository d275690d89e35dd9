"""RLlib's env registry, so that the plain ids work on remote env runners (install the ``rllib``
extra into its own venv: ``bash scripts/setup.sh rllib``, see docs/rllib.md).

An RLlib env runner on another process or machine (``num_env_runners >= 1``) is a fresh Python
interpreter that has never imported gimbal_gym, so gymnasium does not know
``"gimbal_gym/Compensation-v0"`` there (``NamespaceNotFound``; RLlib shows it as an
``IndexError`` in ``get_spaces``). Gymnasium 1.x has no plugin entry points, and this package does
not hook interpreter start-up. Two routes work, both stepping the native vector env
(:mod:`gimbal_gym.vector`, one Rust batch per env runner) when the config says
``gym_env_vectorize_mode="vector_entry_point"`` (``gymnasium.VectorizeMode.VECTOR_ENTRY_POINT``):

1. ``register_envs()`` in the driver, then the plain id (what ``gimbal_agents.rllib_train`` does)::

       from gimbal_gym.rllib import register_envs
       register_envs()
       config = (
           PPOConfig()
           .environment("gimbal_gym/Compensation-v0", env_config={"episode_steps": 500})
           .env_runners(num_env_runners=2, num_envs_per_env_runner=64,
                        gym_env_vectorize_mode="vector_entry_point")
       )

   ``ray.tune.registry.register_env`` stores a creator per id in Ray's cluster-wide key-value
   store; each env runner unpickles it (importing this module, hence gimbal_gym) and registers it
   with gymnasium as an env whose ``vector_entry_point`` gets ``env_config`` plus ``num_envs``
   (``SingleAgentEnvRunner.make_env``). The creator then builds the native vector env. Call
   ``register_envs()`` before ``config.build_algo()``, in the process that builds the algorithm.

2. The ``"gimbal_gym:gimbal_gym/Compensation-v0"`` id, no registration: gymnasium imports the
   module before the ``:`` (here ``gimbal_gym``, which registers its ids) and then makes the id;
   ``vector_entry_point`` mode calls the id's registered vector entry point, the native vector env.

Without ``gym_env_vectorize_mode="vector_entry_point"`` (RLlib's default is ``"sync"``), both
routes still work, but RLlib wraps ``num_envs_per_env_runner`` single envs in a gymnasium
``SyncVectorEnv`` and steps them one by one in Python.

The ``"gimbal_gym:..."`` form is the one to use wherever a fresh process makes the env by id:
gymnasium's ``AsyncVectorEnv`` subprocesses, Ray tasks and actors, RLlib env runners without
``register_envs()``.

Ray is imported only by :func:`register_envs`; importing this module does not need it.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

__all__ = ["ENV_IDS", "make_env", "register_envs"]

#: Every task's id (the ids ``gimbal_gym/__init__.py`` registers with gymnasium).
ENV_IDS = ("gimbal_gym/Compensation-v0", "gimbal_gym/Tracking-v0", "gimbal_gym/Stabilization-v0")


def make_env(env_id: str, config: Mapping[str, Any]) -> Any:
    """RLlib's env creator for ``env_id``: with ``num_envs`` in ``config`` (RLlib's
    ``vector_entry_point`` mode adds it) the native vector env of that many envs, otherwise one
    gymnasium env; the other keys of ``config`` (RLlib's ``env_config``) are the env's arguments
    (``episode_steps``, ``randomization``, ...)."""
    import gymnasium as gym

    import gimbal_gym  # noqa: F401 - registers the gymnasium ids in this (possibly fresh) process

    kwargs = dict(config)  # an EnvContext is a dict with extra attributes; the env wants the keys only
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is None:
        return gym.make(env_id, **kwargs)
    return gym.make_vec(env_id, num_envs=int(num_envs), vectorization_mode="vector_entry_point", **kwargs)


def register_envs() -> list[str]:
    """Register every task with RLlib's env registry (``ray.tune.registry.register_env``) under
    its plain id (``"gimbal_gym/Compensation-v0"``, ...), so that ``config.environment(id)``
    works on remote env runners; returns the ids. Idempotent. Raises ``ImportError`` naming the
    ``rllib`` extra when Ray is not installed."""
    try:
        from ray.tune.registry import register_env  # type: ignore[import-not-found, unused-ignore]
    except ImportError as e:
        raise ImportError(
            f"gimbal_gym.rllib needs ray[rllib] ({e}); install the rllib extra: bash scripts/setup.sh rllib"
        ) from e
    for env_id in ENV_IDS:
        # a partial of a module-level function pickles by reference: an env runner that unpickles
        # it imports gimbal_gym.rllib, and with it gimbal_gym
        register_env(env_id, functools.partial(make_env, env_id))
    return list(ENV_IDS)
