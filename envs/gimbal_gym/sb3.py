"""A Stable-Baselines3 ``VecEnv`` over the native batch (install the ``sb3`` extra).

    venv = gg.sb3.make_vec_env("gimbal_gym/Compensation-v0", n_envs=16, seed=0, randomization="wide")
    model = stable_baselines3.PPO("MlpPolicy", venv).learn(10_000)

Episodes reset in the same step they end (SB3's convention): ``infos[i]["terminal_observation"]``
holds the last observation, ``infos[i]["TimeLimit.truncated"]`` (on every step, as SB3's
``DummyVecEnv``) is true for episodes that hit their length (all episodes of these tasks end by
truncation), and ``reset_infos[i]`` is the reset info of env ``i``'s current episode (with its
``plant_params``). ``set_options([{"plant_params": p_i}, ...])`` before ``reset()`` sets env
``i``'s plant parameters (``p_i`` of ``K`` values, NaN: as sampled), as SB3's ``DummyVecEnv``
passes per-env options to its envs' ``reset``; ``env_method("reset", indices=...,
options={"plant_params": p})`` gives the row ``p`` to each selected env, as ``DummyVecEnv`` does.

Episode statistics come by default, as SB3's own ``make_vec_env`` wraps every env in its
``Monitor``: the info of the step that ends an episode carries ``info["episode"] = {"r": return,
"l": length, "t": seconds since the env was made}`` (``Monitor``'s values: the return summed in
float64 and rounded to 6 digits), so SB3 logs ``rollout/ep_rew_mean`` without a ``VecMonitor``, and
``env_is_wrapped(Monitor)`` is true (``evaluate_policy`` then counts episodes from these infos).
Beside them it passes the native batch's control metrics of the episode through, per axis (arrays
of 2): ``mean_abs_error_deg``, ``max_abs_error_deg``, ``rms_error_deg``, ``effort_rms_nm``,
``saturation_fraction`` (the native vector env's ``info["episode"]``). ``make_vec_env(...,
monitor=False)`` leaves them out (a ``VecMonitor`` then adds its own ``r``, ``l``, ``t``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("gimbal_gym.sb3 needs stable-baselines3: pip install 'gimbal-gym[sb3]'") from e

from gymnasium.vector import AutoresetMode

from ._core import EPISODE_INFO, EPISODE_SOURCES, INFO_KEYS
from ._outputs import stack_reset_options
from .envs import _check_seed, float_actions
from .vector import GimbalVectorEnv

__all__ = ["GimbalSb3VecEnv", "make_vec_env"]

_INFO_KEYS = INFO_KEYS  # the step infos' keys, from the batch's field table
_MONITOR_KEYS = ("r", "l", "t")  # SB3 Monitor's (and gymnasium's) episode keys
# the control metrics of the native episode statistics, passed through beside Monitor's keys
_METRIC_KEYS = tuple(k for k, _ in EPISODE_SOURCES if k not in _MONITOR_KEYS)


def _env_info(info: dict[str, Any], i: int, keys: Sequence[str]) -> dict[str, Any]:
    """Env ``i``'s entries of a gymnasium vector info dict, as the single env gives them."""
    out: dict[str, Any] = {}
    for k in keys:
        if k in info and info["_" + k][i]:
            v = info[k][i]
            out[k] = v.copy() if isinstance(v, np.ndarray) else v.item() if isinstance(v, np.generic) else v
    return out


class GimbalSb3VecEnv(VecEnv):
    """SB3 ``VecEnv`` backed by a :class:`GimbalVectorEnv` in SAME_STEP autoreset mode;
    ``monitor``: episode statistics in the infos, as SB3's ``Monitor`` adds them."""

    def __init__(self, venv: GimbalVectorEnv, monitor: bool = True):
        if venv.metadata["autoreset_mode"] != AutoresetMode.SAME_STEP:
            raise ValueError("GimbalSb3VecEnv needs a GimbalVectorEnv with autoreset_mode=SAME_STEP")
        self.venv = venv
        venv._reset_infos_in_step = False  # this adapter reads reset infos per env (reset_info)
        self.monitor = bool(monitor)
        if self.monitor:
            venv.episode_statistics = True  # the native statistics, read at each episode's end
        self._t_start = time.time()
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._next_seed: int | None = None

    def _reset_info(self, i: int) -> dict[str, Any]:
        """Env ``i``'s reset info as the single env gives it (``info_plant`` as the venv's)."""
        return self.venv.reset_info(i, self.venv.info_plant)

    def reset(self):
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else self._next_seed
        # SB3's per-env options (set_options), used once as DummyVecEnv uses them
        options = stack_reset_options(getattr(self, "_options", None) or [], self.num_envs)
        obs, _ = self.venv.reset(seed=seed, options=options or None)
        self._reset_seeds()
        if hasattr(self, "_reset_options"):
            self._reset_options()
        self._next_seed = None
        self.reset_infos = [self._reset_info(i) for i in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = float_actions(actions).reshape(self.num_envs, 2)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_async must be called before step_wait")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            if dones[i]:
                d = _env_info(info["final_info"], i, _INFO_KEYS)
                if self.monitor:
                    # Monitor's values: the return summed in float64 in step order (the native
                    # sum), rounded to 6 digits; the time since the env was made
                    ep = info[EPISODE_INFO]
                    d[EPISODE_INFO] = {
                        "r": round(float(ep["r"][i]), 6),
                        "l": int(ep["l"][i]),
                        "t": round(time.time() - self._t_start, 6),
                        **{k: ep[k][i].copy() for k in _METRIC_KEYS},
                    }
                d["terminal_observation"] = info["final_obs"][i]
                self.reset_infos[i] = self._reset_info(i)
            else:
                d = _env_info(info, i, _INFO_KEYS)
            d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            infos.append(d)
        return obs, rewards.astype(np.float32), dones, infos

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Seeds for the next reset: env ``i`` gets ``seed + i``."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        seed = _check_seed(seed)
        self._next_seed = seed
        self._seeds = [int(seed) + i for i in range(self.num_envs)]
        return list(self._seeds)

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """Each sub-env's attribute, as the native vector env's ``get_attr`` gives it."""
        if attr_name == "plant":  # (per env: only the envs asked for)
            return [self.venv.plant(i) for i in self._indices(indices)]
        values = self.venv.get_attr(attr_name)
        return [values[i] for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(
            f"cannot set {attr_name!r}: the native batch shares one configuration; create a new env with other arguments instead"
        )

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        """Per-env methods: ``plant``, ``render`` (env i's frame) and ``reset`` (resets only the
        selected envs; returns their ``(obs, info)``). Other methods of the native batch act
        on every env at once and are refused for a proper subset of ``indices``."""
        idx = self._indices(indices)
        if method_name == "plant":
            return [self.venv.plant(i) for i in idx]
        if method_name == "render":
            frames = self.venv.render()
            return [frames[i] for i in idx]
        if method_name == "reset":
            seed = method_kwargs.pop("seed", method_args[0] if method_args else None)
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[idx] = True
            seeds = None if seed is None else [int(seed) if i in idx else None for i in range(self.num_envs)]
            obs, _ = self.venv.reset(seed=seeds, options={**method_kwargs.get("options", {}), "reset_mask": mask})
            out = []
            for i in idx:
                self.reset_infos[i] = self._reset_info(i)  # (a new episode: its statistics restart)
                out.append((obs[i].copy(), dict(self.reset_infos[i])))
            return out
        if sorted(set(idx)) != list(range(self.num_envs)):
            raise ValueError(
                f"env_method({method_name!r}) acts on the whole native batch; it cannot be called for indices {idx}"
            )
        method = getattr(self.venv, method_name)
        result = method(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        """As ``DummyVecEnv`` over ``Monitor``-wrapped envs (SB3's ``make_vec_env``): true for
        ``Monitor`` (and its bases) when the episode statistics are on."""
        wrapped = self.monitor and isinstance(wrapper_class, type) and issubclass(Monitor, wrapper_class)
        return [wrapped for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs


def make_vec_env(
    env_id: str, n_envs: int, seed: int | None = None, monitor: bool = True, **env_kwargs: Any
) -> GimbalSb3VecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` native envs of ``env_id`` (a ``gimbal_gym/...`` id), with
    ``Monitor``'s episode statistics in the infos unless ``monitor=False``."""
    spec = gym.spec(env_id)
    if not isinstance(spec.vector_entry_point, str) or not spec.vector_entry_point.startswith("gimbal_gym."):
        raise ValueError(f"{env_id!r} is not a gimbal_gym environment")
    env_kwargs = {**spec.kwargs, **env_kwargs}
    env_kwargs["autoreset_mode"] = AutoresetMode.SAME_STEP
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **env_kwargs)
    out = GimbalSb3VecEnv(venv.unwrapped if hasattr(venv, "unwrapped") else venv, monitor=monitor)  # type: ignore[arg-type]
    if seed is not None:
        out.seed(seed)
    return out
