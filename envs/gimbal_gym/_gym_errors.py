"""The envs' errors where gymnasium's own envs raise a class of their own (docs/ARCHITECTURE.md §4,
"Errors of the gymnasium API"). Each is also the builtin class the env raised before, so a caller
catching either catches it:

- :class:`SeedError`: a seed that is not an int in ``[0, 2**64)``, as gymnasium's seeding raises
  ``gymnasium.error.Error`` (and a ``ValueError``);
- :class:`ResetMaskTypeError`: an ``options["reset_mask"]`` that is not a bool numpy array, as
  SyncVectorEnv raises ``TypeError`` (and a ``ValueError``, as for its shape);
- :class:`ClosedEnvError`: a call of a closed asynchronous or remote vector env, as
  AsyncVectorEnv raises ``gymnasium.error.ClosedEnvironmentError`` (and the ``ValueError`` or
  ``RuntimeError`` those envs raised).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["ClosedEnvError", "ClosedRemoteError", "ResetMaskTypeError", "SeedError", "reset_mask_arg"]


class SeedError(gym.error.Error, ValueError):
    """A seed that is not an int in ``[0, 2**64)``."""


class ResetMaskTypeError(TypeError, ValueError):
    """An ``options["reset_mask"]`` that is not a numpy array of dtype bool."""


class ClosedEnvError(gym.error.ClosedEnvironmentError, ValueError):
    """A call of a closed asynchronous vector env."""


class ClosedRemoteError(gym.error.ClosedEnvironmentError, RuntimeError):
    """A call of a closed remote vector env."""


def reset_mask_arg(options: dict[str, Any] | None, n: int) -> np.ndarray | None:
    """``options["reset_mask"]`` of a vector env of ``n`` envs, checked as SyncVectorEnv checks
    it (its type and dtype: :class:`ResetMaskTypeError`; its shape, or no True value: a
    ``ValueError``), copied; None when there is none."""
    if not isinstance(options, Mapping) or "reset_mask" not in options:
        return None  # (options that are no mapping are refused with the other options' check)
    m = options["reset_mask"]
    if not isinstance(m, np.ndarray) or m.dtype != np.bool_:
        got = type(m).__name__ if not isinstance(m, np.ndarray) else f"an array of dtype {m.dtype}"
        raise ResetMaskTypeError(f"options['reset_mask'] must be a bool numpy array of shape ({n},), got {got}")
    if m.shape != (n,):
        raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape ({n},), got shape {m.shape}")
    if not m.any():
        raise ValueError("options['reset_mask'] must contain at least one True value")
    return m.copy()
