"""A tianshou ``BaseVectorEnv`` over the native batch (tianshou 2.x; in the ``clients`` extra).

    envs = gg.tianshou.make_vec("gimbal_gym/Compensation-v0", num_envs=16, randomization="wide")
    envs.seed(0)
    collector = tianshou.data.Collector(policy, envs, VectorReplayBuffer(20_000, 16))

tianshou's collectors step a subset of the envs (``step(actions, id)``: the envs still
collecting, or under ``AsyncCollector`` the ones that are ready) and reset the envs that ended
themselves (``reset(env_id=...)``), so the envs never autoreset here (gymnasium's DISABLED mode)
and each call steps or resets exactly the envs it names. The envs run on the native batch's
worker pool (``batch_size``, ``gimbal_gym.vector``): an env's results are bitwise those of the
synchronous vector env, whichever subsets it was stepped in.

- ``wait_num=None`` (default): synchronous, as tianshou's ``DummyVectorEnv``: ``step`` returns
  the results of the envs ``id`` in that order.
- ``wait_num=W`` (``1 <= W < num_envs``): asynchronous, as tianshou's ``SubprocVectorEnv(...,
  wait_num=W)`` for its ``AsyncCollector``: ``step`` sends the envs ``id`` and returns the first
  ``W`` envs that finished (of every env in flight), ``info["env_id"]`` naming them.

Infos are tianshou's array of per-env dicts: the single env's keys (numeric; ``episode_key`` at
reset) and ``env_id``. ``seed(s)`` sets the seeds of the next reset (env ``i`` gets ``s + i``),
as ``BaseVectorEnv.seed``; ``reset(seed=...)`` works too.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

try:
    from tianshou.env import BaseVectorEnv
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("gimbal_gym.tianshou needs tianshou 2.x: pip install 'gimbal-gym[clients]'") from e

from gymnasium.vector import AutoresetMode

from ._core import Batch
from .envs import _check_seed, _random_seed, float_actions, reset_info
from .vector import GimbalVectorEnv

__all__ = ["GimbalTianshouVectorEnv", "make_vec"]

# the attributes BaseVectorEnv reads from its sub-envs (tianshou.env.venvs.GYM_RESERVED_KEYS)
_SPACES = {"action_space": "single_action_space", "observation_space": "single_observation_space"}


class GimbalTianshouVectorEnv(BaseVectorEnv):
    """tianshou's vector env interface over a native ``GimbalVectorEnv`` created with
    ``autoreset_mode=DISABLED`` and ``batch_size`` (its worker pool steps any subset of envs).
    Built by :func:`make_vec`; the tianshou worker machinery (``workers``) is not used."""

    def __init__(self, venv: GimbalVectorEnv, wait_num: int | None = None) -> None:
        # (BaseVectorEnv.__init__ is not called: it builds one worker per env)
        if venv.batch_size is None or venv.autoreset_mode != AutoresetMode.DISABLED:
            raise ValueError(
                "GimbalTianshouVectorEnv needs a GimbalVectorEnv with autoreset_mode=DISABLED and batch_size"
            )
        n = venv.num_envs
        if wait_num is not None and (
            isinstance(wait_num, bool) or not isinstance(wait_num, (int, np.integer)) or not 1 <= wait_num <= n
        ):
            raise ValueError(f"wait_num must be an int in [1, num_envs = {n}] or None, got {wait_num!r}")
        self.venv = venv
        self._pool: Batch = venv._batch
        self.env_num = n
        self.wait_num = n if wait_num is None else int(wait_num)
        self.timeout = None
        self.is_async = self.wait_num != n
        self.waiting_id: list[int] = []  # sent, not yet returned (async)
        self.ready_id = list(range(n))
        self.is_closed = False
        self.workers: list[Any] = []
        self._next_seeds: list[int | None] = [None] * n  # from seed(), for the next reset
        self._seeded = np.zeros(n, dtype=bool)

    # ---- attributes ------------------------------------------------------------------------
    def get_env_attr(self, key: str, id: int | list[int] | np.ndarray | None = None) -> list[Any]:
        """The attribute ``key`` of the sub-envs ``id`` (they share one configuration; the
        spaces are the single env's)."""
        self._assert_is_not_closed()
        ids = self._ids(id)
        if key == "reward_range":
            value: Any = (-float("inf"), float("inf"))
        else:
            value = getattr(self.venv, _SPACES.get(key, key))
        return [value for _ in ids]

    def set_env_attr(self, key: str, value: Any, id: int | list[int] | np.ndarray | None = None) -> None:
        raise AttributeError(
            f"cannot set {key!r}: the sub-envs of the native batch share one configuration; make a new vector env instead"
        )

    # ---- tianshou API ----------------------------------------------------------------------
    def seed(self, seed: int | list[int] | None = None) -> list[list[int] | None]:
        """The seeds of each env's next reset: ``seed + i`` for env ``i``, one per env from a
        list, or none (the next episode of each env's stream)."""
        self._assert_is_not_closed()
        if seed is None:
            seeds: list[int | None] = [None] * self.env_num
        elif isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != self.env_num:
                raise ValueError(f"seed list must have {self.env_num} entries, got {len(seed)}")
            seeds = [None if s is None else _check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
        else:
            s = _check_seed(seed, "seed")
            seeds = [(s + i) % 2**64 for i in range(self.env_num)]
        self._next_seeds = seeds
        return [None if s is None else [s] for s in seeds]

    def reset(self, env_id: int | list[int] | np.ndarray | None = None, **kwargs: Any) -> tuple[np.ndarray, np.ndarray]:
        """Reset the envs ``env_id`` (None: all); ``seed`` (int: env ``env_id[k]`` gets ``seed +
        k``, or a list) overrides ``seed()``'s. Returns their observations and infos in the order
        of ``env_id``."""
        self._assert_is_not_closed()
        ids = self._ids(env_id)
        if self.is_async:
            self._assert_id(ids)
        seed = kwargs.pop("seed", None)
        kwargs.pop("options", None)  # (no reset options: the plant is drawn from the env's stream)
        if kwargs:
            raise TypeError(f"reset() got an unexpected keyword argument {next(iter(kwargs))!r}")
        if seed is None:
            seeds = [self._next_seeds[j] for j in ids]
        elif isinstance(seed, (list, tuple, np.ndarray)):
            if len(seed) != len(ids):
                raise ValueError(f"seed list must have {len(ids)} entries (one per env id), got {len(seed)}")
            seeds = [None if s is None else _check_seed(s, f"seed[{k}]") for k, s in enumerate(seed)]
        else:
            s = _check_seed(seed, "seed")
            seeds = [(s + k) % 2**64 for k in range(len(ids))]
        # as gymnasium: an env never seeded draws a random seed
        seeds = [_random_seed() if s is None and not self._seeded[j] else s for j, s in zip(ids, seeds)]
        pool = self._pool
        arr = np.asarray(ids, dtype=np.int64)
        pool.send_reset(arr, seeds)
        # exactly these envs, rows in their order (under wait_num others may be in flight)
        pool.recv_ids(arr)
        for j, given in zip(ids, seeds):
            self._next_seeds[j] = None
            self._seeded[j] |= given is not None
        obs = pool.obs[: len(ids)].copy()
        infos = np.array(
            [{**reset_info(pool, j, self.venv.info_plant, self.venv.reset_info_keys), "env_id": j} for j in ids],
            dtype=object,
        )
        self.venv._reset_once = True
        return obs, infos

    def step(
        self, action: np.ndarray | Any | None, id: int | list[int] | np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step the envs ``id`` (None: all) with ``action`` (one row per id). Synchronous: their
        results in the order of ``id``. Asynchronous: the first ``wait_num`` envs that finished
        (``action`` None: only fetch), ``info["env_id"]`` naming them."""
        self._assert_is_not_closed()
        ids = self._ids(id)
        pool = self._pool
        if action is None:
            if not self.is_async:
                raise ValueError("action must be not-None for non-async")
        else:
            if self.is_async:
                self._assert_id(ids)
            a = float_actions(action.detach().cpu().numpy() if hasattr(action, "detach") else action, "action")
            if a.shape != (len(ids), 2):
                raise ValueError(f"action must have shape ({len(ids)}, 2) (one row per env id), got {a.shape}")
            self.venv.send(a, np.asarray(ids, dtype=np.int64))
            if self.is_async:
                self.waiting_id.extend(ids)
                sent = set(ids)
                self.ready_id = [j for j in self.ready_id if j not in sent]
        if self.is_async:
            if not self.waiting_id:
                raise ValueError("step(None) with no env in flight")
            got = pool.recv(min(self.wait_num, len(self.waiting_id)))
            order = [int(j) for j in got]
            done = set(order)
            self.waiting_id = [j for j in self.waiting_id if j not in done]
            self.ready_id.extend(order)
        else:
            got = np.asarray(ids, dtype=np.int64)
            pool.recv_ids(got)
            order = ids
        obs, reward, terminated, truncated, vinfo = self.venv._results(got)
        infos = np.array([self._env_info(vinfo, r, j) for r, j in enumerate(order)], dtype=object)
        return (obs if self.venv.copy else obs.copy()), reward, terminated, truncated, infos

    def render(self, **kwargs: Any) -> list[Any]:
        self._assert_is_not_closed()
        return list(self.venv.render())

    def close(self) -> None:
        """Close the native vector env (envs in flight included); idempotent."""
        if not self.is_closed:
            self.venv.close()
            self.is_closed = True

    # ---- helpers ---------------------------------------------------------------------------
    def _ids(self, id: int | list[int] | np.ndarray | None) -> list[int]:
        if id is None:
            return list(range(self.env_num))
        raw = np.atleast_1d(np.asarray(id))
        if raw.ndim != 1 or raw.dtype == np.bool_ or not np.issubdtype(raw.dtype, np.integer) or raw.size == 0:
            raise ValueError(f"env ids must be a non-empty 1-D sequence of ints, got {id!r}")
        ids = [int(j) for j in raw]
        bad = [j for j in ids if not 0 <= j < self.env_num]
        if bad:
            raise ValueError(f"env id {bad[0]} is out of range (num_envs = {self.env_num})")
        if len(set(ids)) != len(ids):
            raise ValueError(f"env ids must be distinct, got {ids}")
        return ids

    @staticmethod
    def _env_info(vinfo: dict[str, Any], r: int, j: int) -> dict[str, Any]:
        """Row ``r`` of the vector infos as the single env's info dict (``info["episode"]``: a
        dict of its row's entries), with ``env_id``."""
        d = {
            k: ({kk: vv[r] for kk, vv in v.items()} if isinstance(v, dict) else v[r])
            for k, v in vinfo.items()
            if not k.startswith("_") and vinfo["_" + k][r]
        }
        d["env_id"] = j
        return d


def make_vec(env_id: str, num_envs: int, wait_num: int | None = None, **env_kwargs: Any) -> GimbalTianshouVectorEnv:
    """A tianshou vector env of ``num_envs`` native envs of ``env_id`` (a ``gimbal_gym/...``
    id; ``env_kwargs`` as ``gymnasium.make_vec``'s, e.g. ``randomization``, ``num_threads``);
    ``wait_num`` as tianshou's (None: synchronous)."""
    spec = gym.spec(env_id)
    if not isinstance(spec.vector_entry_point, str) or not spec.vector_entry_point.startswith("gimbal_gym."):
        raise ValueError(f"{env_id!r} is not a gimbal_gym environment")
    for own in ("autoreset_mode", "batch_size"):
        if own in env_kwargs:
            raise TypeError(f"make_vec() sets {own} itself (tianshou resets the envs that end; any subset steps)")
    env_kwargs = {**spec.kwargs, **env_kwargs}
    venv = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.DISABLED,
        batch_size=num_envs,
        **env_kwargs,
    )
    return GimbalTianshouVectorEnv(venv.unwrapped if hasattr(venv, "unwrapped") else venv, wait_num)  # type: ignore[arg-type]
