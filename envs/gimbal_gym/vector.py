"""The native vector environment: ``num_envs`` environments stepped together in Rust (rayon
above 64 envs; ``num_threads`` sets the pool), the GIL released, observations written straight
into numpy buffers. Sub-env ``i`` of ``reset(seed=s)`` equals a single env reset with
``seed = s + i``, step for step, for any thread count and batch size.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ._core import Batch
from ._task import task_config
from .envs import OBS_BOUND, _random_seed, render_frame

__all__ = ["CompensationVectorEnv", "GimbalVectorEnv", "StabilizationVectorEnv", "TrackingVectorEnv"]

_MODES = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step", AutoresetMode.DISABLED: "disabled"}
_STEP_KEYS = ("delta_u_true", "delta_u_measured", "u_d", "torque", "error", "state", "qdd")


class GimbalVectorEnv(gym.vector.VectorEnv):
    """A batch of ``TASK`` environments (see the single-env classes for the tables)."""

    TASK: ClassVar[str] = "compensation"

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        copy: bool = True,
        render_mode: str | None = None,
        randomization: Any = None,
        config: Any = None,
        **kwargs: Any,
    ):
        kwargs.pop("max_episode_steps", None)
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        if isinstance(autoreset_mode, str):
            names = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP, "disabled": AutoresetMode.DISABLED}
            key = autoreset_mode.lower()
            mode = names.get(key) or next((m for m in AutoresetMode if m.value.lower() == key), None)
            if mode is None:
                raise ValueError(f"unknown autoreset_mode {autoreset_mode!r}; one of {[m.value for m in AutoresetMode]}")
        else:
            mode = AutoresetMode(autoreset_mode)
        if num_threads is not None and (not isinstance(num_threads, (int, np.integer)) or num_threads < 1):
            raise ValueError(f"num_threads must be a positive int or None, got {num_threads!r}")
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self._kwargs = dict(num_envs=num_envs, autoreset_mode=mode.value, num_threads=num_threads, copy=copy, render_mode=render_mode, randomization=randomization, config=config, **kwargs)
        self._batch = Batch(task_config(self.TASK, randomization, config, **kwargs), int(num_envs), _MODES[mode], num_threads)
        self.num_envs = int(num_envs)
        self.copy = copy
        self.render_mode = render_mode
        self.metadata = {"autoreset_mode": mode, "render_modes": ["rgb_array"], "render_fps": 50}
        d = self._batch.obs_dim
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(d,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = False
        self._histories: list[list[tuple[float, float, float, float, float]]] = [[] for _ in range(self.num_envs)] if render_mode else []

    def reset(self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None):
        mask = None
        if options is not None and "reset_mask" in options:
            m = options["reset_mask"]
            if not isinstance(m, np.ndarray) or m.dtype != np.bool_ or m.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape ({self.num_envs},)")
            if not m.any():
                raise ValueError("options['reset_mask'] must contain at least one True value")
            mask = [bool(v) for v in m]
        if seed is None and not self._seeded:
            seed = _random_seed()
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed list must have {self.num_envs} entries")
            for i, s in enumerate(seed):
                if mask is None or mask[i]:
                    one = [j == i for j in range(self.num_envs)]
                    self._batch.reset(None if s is None else (int(s) - i) % 2**64, one)
        else:
            if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
                raise ValueError(f"seed must be a non-negative int, a list of ints or None, got {seed!r}")
            self._batch.reset(None if seed is None else int(seed), mask)
        if seed is not None:
            self._seeded = True
        self._record(mask)
        obs = self._batch.obs
        which = range(self.num_envs) if mask is None else [i for i in range(self.num_envs) if mask[i]]
        plants = np.full(self.num_envs, None, dtype=object)
        for i in which:
            plants[i] = self._batch.plant_config(i)
        infos = {"plant": plants, "_plant": np.array([mask is None or mask[i] for i in range(self.num_envs)])}
        return (obs.copy() if self.copy else obs), infos

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
        self._batch.step(np.ascontiguousarray(a))
        b = self._batch
        stepped = b.stepped.copy()
        infos: dict[str, Any] = {}
        terms = b.terms
        for k, name in enumerate(("reward_tracking", "reward_action", "reward_smoothness")):
            infos[name] = terms[:, k].copy()
            infos["_" + name] = stepped
        for name in _STEP_KEYS:
            infos[name] = getattr(b, name).copy()
            infos["_" + name] = stepped
        infos["diverged"] = b.diverged.copy()
        infos["_diverged"] = stepped
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP and b.has_final.any():
            has = b.has_final.copy()
            final_obs = np.full(self.num_envs, None, dtype=object)
            fo = b.final_obs
            for i in np.flatnonzero(has):
                final_obs[i] = fo[i].copy()
            infos["final_obs"] = final_obs
            infos["_final_obs"] = has
            infos["final_info"] = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in infos.items() if k not in ("final_obs", "_final_obs")}
            for k in list(infos["final_info"]):
                if k.startswith("_"):
                    infos["final_info"][k] = has
            infos["_final_info"] = has
        self._record(None)
        obs = b.obs
        return (
            obs.copy() if self.copy else obs,
            b.reward.copy(),
            b.terminated.copy(),
            b.truncated.copy(),
            infos,
        )

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(render_frame(h, self.TASK) for h in self._histories)

    def close_extras(self, **kwargs: Any) -> None:
        self._histories = []

    def _record(self, mask) -> None:
        if not self.render_mode:
            return
        for i in range(self.num_envs):
            if mask is not None and mask[i]:
                self._histories[i].clear()
            state, t, ref = self._batch.snapshot(i)
            self._histories[i].append((t, ref[0], ref[1], state[0], state[2]))
            del self._histories[i][:-500]

    # ---- attributes used by adapters ---------------------------------------------------------
    @property
    def action_scale(self) -> list[float]:
        return list(self._batch.action_scale)

    def plant(self, i: int) -> dict[str, Any]:
        """The sampled plant of sub-env ``i``'s current episode."""
        return self._batch.plant_config(i)

    def __getstate__(self):
        return {"kwargs": self._kwargs}

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])


class CompensationVectorEnv(GimbalVectorEnv):
    __doc__ = "Native vector env of `gimbal_gym/Compensation-v0` (see `gimbal_gym.envs.CompensationEnv`)."
    TASK = "compensation"


class TrackingVectorEnv(GimbalVectorEnv):
    __doc__ = "Native vector env of `gimbal_gym/Tracking-v0` (see `gimbal_gym.envs.TrackingEnv`)."
    TASK = "tracking"


class StabilizationVectorEnv(GimbalVectorEnv):
    __doc__ = "Native vector env of `gimbal_gym/Stabilization-v0` (see `gimbal_gym.envs.StabilizationEnv`)."
    TASK = "stabilization"
