"""The native vector environment: ``num_envs`` environments stepped together in Rust (above 64
envs by the calling thread and ``num_threads - 1`` worker threads), the GIL released,
observations written straight into numpy buffers. Sub-env ``i`` of ``reset(seed=s)`` equals a
single env reset with ``seed = s + i``, step for step, for any thread count and batch size.

With ``batch_size=B`` the envs are stepped by a pool of worker threads instead, EnvPool-style:
``async_reset()`` sends the resets of every env, ``send(actions, env_ids)`` queues the steps of
some envs and returns at once, and ``recv()`` waits for the first ``B`` envs that finished and
returns ``(obs, rewards, terminated, truncated, infos, env_ids)`` of those, in completion order.
Each env's results are bitwise the same as synchronous stepping, in any order (see
``GimbalVectorEnv``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ._attributes import make_late_attributes
from ._core import MAX_ENVS, MAX_THREADS, PLANT_PARAM_NAMES, Batch
from ._gym_errors import ClosedEnvError, reset_mask_arg
from ._options import current_options, flag_option, reset_info_keys_option, step_info_keys_option
from ._outputs import (
    buffer_mask,
    buffers_read,
    merge_reset_infos,
    reset_options,
    results,
    vector_step_infos,
)
from ._sub_envs import sub_env_call, sub_env_set
from ._task import ENV_KEYS, spec_property, task_config
from .envs import (
    _FLOAT_DTYPES,
    OBS_BOUND,
    _vector_seed,
    _vector_seeds,
    check_kernel,
    float_actions,
    render_frame,
    reset_info,
    seeding_kept,
)

__all__ = ["CompensationVectorEnv", "GimbalVectorEnv", "StabilizationVectorEnv", "TrackingVectorEnv"]

_MODES = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}


_OWN_KEYS = ("num_envs", "autoreset_mode", "num_threads", "copy", "batch_size", "kernel", *ENV_KEYS)


def autoreset_mode_arg(value: Any) -> AutoresetMode:
    """The ``autoreset_mode`` argument: an ``AutoresetMode``, or its name or value in any case
    ("next_step", "NextStep"), else a ValueError naming the modes."""
    if isinstance(value, AutoresetMode):
        return value
    if isinstance(value, str):
        key = value.lower()
        mode = next((m for m in AutoresetMode if key in (m.name.lower(), m.value.lower())), None)
        if mode is not None:
            return mode
    raise ValueError(f"unknown autoreset_mode {value!r}; one of {[m.value for m in AutoresetMode]}")


class GimbalVectorEnv(gym.vector.VectorEnv):
    """A batch of ``TASK`` environments (see the single-env classes for the tables).

    ``num_threads``: the threads that step the synchronous batch, the calling thread included
    (None: ``RAYON_NUM_THREADS`` or all cores), or the worker threads of the asynchronous pool
    (None: the cores, at most ``num_envs``). ``kernel``: ``"simd"`` (four envs per instruction
    stream; bitwise the scalar kernel's results), ``"scalar"``, or None (the fastest this CPU
    supports: SIMD with AVX2 and FMA).

    **Asynchronous stepping** (``batch_size=B``, 1 <= B <= num_envs; default None: synchronous),
    as EnvPool's ``async_reset``/``send``/``recv``:

    - ``async_reset(seed=None)`` sends the resets of every env (``seed`` as in ``reset``) and
      returns at once;
    - ``send(actions, env_ids=None)`` queues steps of the envs ``env_ids`` (distinct ints, none in
      flight; None: every env) with ``actions`` of shape ``(len(env_ids), 2)`` and returns at once;
      worker threads step them without the GIL while Python computes the next actions;
    - ``recv()`` waits for the first ``B`` envs that finished (Ctrl-C interrupts the wait; the envs
      stay in flight) and returns ``(obs, rewards, terminated, truncated, infos, env_ids)``, arrays
      of ``B`` rows in completion order, ``env_ids`` int64; ``infos`` are the numeric infos of
      ``step`` for those rows (an env's reset result looks like an autoreset row: ``stepped``
      False, its ``episode_key``). It raises when fewer than ``B`` envs are in flight.

    Per env the results are bitwise those of synchronous stepping with the same actions, in any
    completion order, for any ``B`` and thread count; the autoreset modes act per env as in
    ``step``. ``reset`` and ``step`` still work (all envs, rows in env order; ``step`` equals
    ``send(actions)`` + ``recv()`` sorted by env id when B == num_envs) but are refused while envs
    are in flight. Bad input (shapes, non-finite actions, ids out of range, repeated or in flight,
    a send before any reset) raises naming the problem, with nothing sent. ``close()`` with envs
    in flight stops and joins the workers. Not with ``render_mode`` or ``info_plant=True``.

    **Plant parameters and episode statistics** (as the single env, per env): the reset infos
    carry ``plant_params``, float64 ``(num_envs, K)``, each env's sampled parameters in the order
    of ``plant_param_names`` (docs/OUTPUTS.md: units; NaN for a part the plant lacks), and
    ``reset(seed=..., options={"plant_params": P})`` sets the non-NaN entries of ``P`` (shape
    ``(num_envs, K)``, or ``(K,)`` for every env) over the sampled plants of the envs it resets.
    At the step that ends an env's episode ``info["episode"]`` holds, per env, ``r``, ``l``, ``t``
    (gymnasium's RecordEpisodeStatistics) and per axis ``(num_envs, 2)`` ``mean_abs_error_deg``,
    ``max_abs_error_deg``, ``rms_error_deg``, ``effort_rms_nm``, ``saturation_fraction``
    (zero for the other envs; the mask ``_episode``). ``episode_statistics=False`` leaves it out
    (gymnasium's RecordEpisodeStatistics refuses infos that have it; these envs record the
    same ``r``, ``l``, ``t``, so the wrapper is not needed). ``reset_info_keys`` (None: all)
    chooses the numeric reset infos, some of ``episode_key`` and ``plant_params``: TorchRL's
    ``GymWrapper`` under SAME_STEP reads every reset info key from every step's info, which
    carries ``episode_key`` but not the plant parameters, so it takes ``["episode_key"]``.
    ``step_info_keys`` (None: all) chooses the step infos (``()``: none; the results and
    ``info["episode"]`` stay), as the remote env's, which then receives only those.
    """

    TASK: ClassVar[str] = "compensation"
    # the output options, checked whenever they are assigned (`_options`; `_outputs_changed`)
    info_plant = flag_option("info_plant")
    episode_statistics = flag_option("episode_statistics")
    reset_info_keys = reset_info_keys_option()
    step_info_keys = step_info_keys_option()
    _info_bits: int | None  # (the bits of step_info_keys, kept by its setter)

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        copy: bool = True,
        render_mode: str | None = None,
        randomization: Any = None,
        config: Any = None,
        info_plant: bool = False,
        batch_size: int | None = None,
        episode_statistics: bool = True,
        reset_info_keys: Any = None,
        step_info_keys: Any = None,
        kernel: str | None = None,
        **kwargs: Any,
    ):
        make_late_attributes(self)  # (every attribute is made here: `_attributes`)
        # gymnasium.make_vec passes `max_episode_steps` to a vector entry point (a TimeLimit of the
        # single env); -1 means "no limit" as in gymnasium.make.
        if kwargs.get("max_episode_steps") == -1:
            kwargs.pop("max_episode_steps")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= num_envs <= MAX_ENVS:
            raise ValueError(f"num_envs must be an int in [1, {MAX_ENVS}], got {num_envs!r}")
        mode = autoreset_mode_arg(autoreset_mode)
        if num_threads is not None and (
            isinstance(num_threads, bool)
            or not isinstance(num_threads, (int, np.integer))
            or not 1 <= num_threads <= MAX_THREADS
        ):
            raise ValueError(
                f"num_threads must be an int in [1, {MAX_THREADS}] or None (all cores), got {num_threads!r}"
            )
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode must be 'rgb_array' or None, got {render_mode!r}")
        self.info_plant = info_plant
        self.episode_statistics = episode_statistics
        self.reset_info_keys = reset_info_keys
        self.step_info_keys = step_info_keys
        if batch_size is not None:
            if (
                isinstance(batch_size, bool)
                or not isinstance(batch_size, (int, np.integer))
                or not 1 <= batch_size <= num_envs
            ):
                raise ValueError(
                    f"batch_size must be an int in [1, num_envs = {num_envs}] or None (synchronous), got {batch_size!r}"
                )
            if render_mode is not None:
                raise ValueError("render_mode is not supported with batch_size (asynchronous stepping)")
        self.batch_size = None if batch_size is None else int(batch_size)
        self._check_options()  # (before the batch is built; `_outputs_changed` at the end)
        # (the output options are the pickle's as they are when pickled: `__getstate__`)
        self._kwargs = dict(
            num_envs=num_envs,
            autoreset_mode=mode.value,
            num_threads=num_threads,
            copy=copy,
            render_mode=render_mode,
            randomization=randomization,
            config=config,
            batch_size=batch_size,
            kernel=kernel,
            **kwargs,
        )
        cfg = task_config(self.TASK, randomization, config, _caller=type(self).__name__, _accepts=_OWN_KEYS, **kwargs)
        self._batch = Batch(cfg, int(num_envs), _MODES[mode], num_threads, self.batch_size, check_kernel(kernel))
        self.num_envs = int(num_envs)
        self.copy = copy
        self.render_mode = render_mode
        self.metadata = {"autoreset_mode": mode, "render_modes": ["rgb_array"], "render_fps": 50}
        d = self._batch.obs_dim
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(d,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = np.zeros(self.num_envs, dtype=bool)
        self._reset_once = False  # step() before the first reset() raises ResetNeeded, as the single env
        # what a recv() reads of the output options, kept in one tuple (`_outputs_changed`), as
        # the SB3 adapter changes episode_statistics: (the outputs it copies out, `buffer_mask`:
        # those the results and infos read; the bits of the infos; the options `_results`
        # assembles with). A recv reads it once before its wait, so an option assigned by
        # another thread during the wait applies from the next call.
        self._recv_outputs: tuple[int, int | None, tuple[tuple[str, ...], bool, tuple[str, ...]]] = (
            0,
            None,
            ((), True, ()),
        )
        # The reset infos of autoreset envs in step()'s info (as SyncVectorEnv); the SB3 adapter,
        # which reads them per env with reset_info(i), turns this off.
        self._reset_infos_in_step = True
        self._histories: list[list[tuple[float, float, float, float, float]]] = (
            [[] for _ in range(self.num_envs)] if render_mode else []
        )
        self._outputs_changed()
        self._built = True  # (an output option assigned from now on goes through `_outputs_changed`)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        with seeding_kept(self) as taken:  # (a refused reset leaves the seeding as it was)
            return self._reset(seed, options, taken)

    def _reset(self, seed: int | list[int | None] | None, options: dict[str, Any] | None, taken: Callable[[], None]):
        if self.batch_size is not None:
            self._pool("reset")  # (a closed one: ClosedEnvError)
        m = reset_mask_arg(options, self.num_envs)
        mask = None if m is None else [bool(v) for v in m]
        which = np.ones(self.num_envs, dtype=bool) if m is None else m
        options_set = reset_options(options, self.num_envs)  # plant_params, NaN: as sampled
        seed = _vector_seed(self, seed, self._seeded[which])  # (a list: given, or only some were seeded)
        if isinstance(seed, list):
            seeds = _vector_seeds(seed, which, self._seeded)
            # one call, O(num_envs): sub-env i starts seeds[i] itself (a single env reset with it)
            self._batch.reset_each(seeds, mask, **options_set)
            taken()
            self._seeded |= which & np.array([s is not None for s in seeds])
        else:
            self._batch.reset(seed, mask, **options_set)
            taken()
            if seed is not None:
                self._seeded[which] = True
        self._reset_once = True
        self._record(which, which)  # (the envs a masked reset leaves have not moved)
        obs = self._batch.obs
        return (obs.copy() if self.copy else obs), self._reset_infos({}, which)

    def step(self, actions):
        a = actions
        if type(a) is not np.ndarray or a.dtype not in _FLOAT_DTYPES:
            a = float_actions(actions)
        b = self._batch
        if self.batch_size is None and self._reset_infos_in_step:
            # one call into Rust: the shape check, the step and, in the common case (every env
            # stepped, none ended under SAME_STEP), the results; () asks for the masked cases,
            # which _results builds from the output arrays
            fast = b.step_vector(a, self._reset_once, self.copy, self._info_bits)
            if fast is None:
                raise gym.error.ResetNeeded("the vector env has not been reset: call reset() before step()")
            result = fast or self._results(None)
        else:
            if a.shape != (self.num_envs, 2):
                raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
            if not self._reset_once:
                raise gym.error.ResetNeeded("the vector env has not been reset: call reset() before step()")
            if self.batch_size is not None:
                self._pool("step")  # (a closed one: ClosedEnvError)
            b.step(np.ascontiguousarray(a, dtype=np.float64))
            result = self._results(None)
        if self.render_mode:
            mode = self.metadata["autoreset_mode"]
            if mode == AutoresetMode.NEXT_STEP:
                self._record(~self._batch.stepped)  # (an env that did not step autoreset)
            elif mode == AutoresetMode.SAME_STEP:
                self._record(self._batch.has_final)  # (an env whose episode ended started anew)
            else:
                self._record(np.zeros(self.num_envs, dtype=bool))
        return result

    def _results(
        self,
        env_ids: np.ndarray | None,
        arrays: dict[str, np.ndarray] | None = None,
        options: tuple[tuple[str, ...], bool, tuple[str, ...]] | None = None,
    ):
        """``step``'s return values from the output rows: every env (``env_ids`` None) or, for
        a ``recv``, the rows of ``arrays`` (``Batch.recv_arrays``: new arrays, one row per env
        of ``env_ids``, which are returned without copying) or the first ``len(env_ids)`` rows
        of the batch's arrays (the common synchronous case comes from ``Batch.step_vector``
        instead), assembled from the field table (``_outputs``). ``options``: the step info
        keys, the episode statistics and the reset info keys that ``arrays`` were copied for
        (None: the env's)."""
        if options is None:
            options = (self.step_info_keys, self.episode_statistics, self.reset_info_keys)
        keys, statistics, reset_keys = options
        b = self._batch
        n = self.num_envs if env_ids is None else len(env_ids)
        owned = arrays is not None
        if arrays is not None:
            get = arrays.__getitem__
        elif env_ids is None:  # (the synchronous step reads whole arrays: no slicing)

            def get(field: str) -> np.ndarray:
                return getattr(b, field)
        else:

            def get(field: str) -> np.ndarray:
                return getattr(b, field)[:n]

        same_step = self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        reset = (
            (lambda infos, which: self._reset_infos(infos, which, env_ids, reset_keys))
            if self._reset_infos_in_step
            else None
        )
        infos = vector_step_infos(get, n, same_step, reset, statistics, keys, not owned)
        obs, reward, terminated, truncated = results(get)
        if owned:
            return obs, reward, terminated, truncated, infos
        return (
            obs.copy() if self.copy else obs,
            reward.copy(),
            terminated.copy(),
            truncated.copy(),
            infos,
        )

    # ---- asynchronous stepping (batch_size) ---------------------------------------------------
    def _pool(self, what: str) -> Batch:
        if self.batch_size is None:
            raise RuntimeError(
                f"{what}() needs asynchronous stepping: create the vector env with batch_size=B "
                "(gymnasium.make_vec(id, num_envs=N, batch_size=B))"
            )
        if self._batch.closed:
            raise ClosedEnvError(f"{what}(): the vector env is closed (its workers are stopped): make a new one")
        return self._batch

    def _env_ids(self, env_ids: Any) -> np.ndarray:
        if env_ids is None:
            return np.arange(self.num_envs, dtype=np.int64)
        ids = np.asarray(env_ids)
        if ids.ndim == 0:
            ids = ids.reshape(1)
        if ids.size == 0:  # (before the dtype: an empty list reads as float64)
            raise ValueError("env_ids must not be empty")
        # (the kinds of signed and unsigned ints; bool is its own kind)
        if ids.ndim != 1 or ids.dtype.kind not in "iu":
            raise ValueError(f"env_ids must be a 1-D sequence of ints, got {ids.dtype} values of shape {ids.shape}")
        if ids.dtype == np.int64 and ids.flags.c_contiguous:
            # (the ids a recv returned, the common case: the batch checks that they are in
            # range, distinct and not in flight, naming the first that is not)
            return ids
        if ids.dtype.kind == "u" and int(ids.max()) >= self.num_envs:
            # (an unsigned id past int64's range would wrap to a negative one)
            bad = ids[ids >= self.num_envs][0]
            raise ValueError(f"env_ids: env {int(bad)} is out of range (num_envs = {self.num_envs})")
        return np.ascontiguousarray(ids, dtype=np.int64)

    def async_reset(self, *, seed: int | list[int | None] | None = None) -> None:
        """Send the resets of every env and return at once (``seed`` as in ``reset``: env ``i``
        gets ``seed + i``, or ``seed[i]`` from a list); ``recv()`` then returns them."""
        pool = self._pool("async_reset")
        n = self.num_envs
        with seeding_kept(self):  # (a refused reset, e.g. with envs in flight, leaves it as it was)
            seed = _vector_seed(self, seed, self._seeded)
            if isinstance(seed, list):
                seeds = _vector_seeds(seed, np.ones(n, dtype=bool), self._seeded)
            else:
                seeds = [None if seed is None else (seed + i) % 2**64 for i in range(n)]
            pool.send_reset(np.arange(n, dtype=np.int64), seeds)
        self._seeded |= np.array([s is not None for s in seeds])
        self._reset_once = True

    def send(self, actions: Any, env_ids: Any = None) -> None:
        """Queue steps of the envs ``env_ids`` (None: every env) with ``actions`` of shape
        ``(len(env_ids), 2)`` and return at once; nothing is sent if any of it is invalid."""
        pool = self._pool("send")
        if not self._reset_once:
            raise gym.error.ResetNeeded(
                "the vector env has not been reset: call async_reset() or reset() before send()"
            )
        ids = self._env_ids(env_ids)
        a = float_actions(actions)
        if a.shape != (len(ids), 2):
            raise ValueError(f"actions must have shape ({len(ids)}, 2) (one row per env id), got {a.shape}")
        pool.send(np.ascontiguousarray(a), ids)

    def recv(self):
        """Wait for the first ``batch_size`` envs that finished; ``(obs, rewards, terminated,
        truncated, infos, env_ids)`` of those, in completion order."""
        pool = self._pool("recv")
        # (into new arrays, which the results are: one copy of the rows, not two; the common
        # case, every env stepped and none ended, comes back assembled)
        fields, bits, options = self._recv_outputs  # (read once: see `__init__`)
        got = pool.recv_vector(None, fields, bits)
        if len(got) == 6:
            return got
        ids, arrays = got
        return (*self._results(ids, arrays, options), ids)

    @property
    def in_flight(self) -> int:
        """Envs sent and not yet received (0 for the synchronous env)."""
        return 0 if self.batch_size is None else self._batch.in_flight

    def _reset_infos(
        self,
        infos: dict[str, Any],
        which: np.ndarray,
        env_ids: np.ndarray | None = None,
        reset_keys: tuple[str, ...] | None = None,
    ) -> dict[str, Any]:
        """``infos`` with the reset infos of the envs in ``which`` added as SyncVectorEnv adds
        the single envs' (``_add_info``): the table's queries (``episode_key``, an ``int64``
        array ``(num_envs, 2)``, whose rows of the envs in ``which`` become their new episodes'
        keys, the step infos carrying the key too, so the other rows keep theirs; the plant
        parameters), queried in one call each for those envs (row ``j`` of a ``recv`` is env
        ``env_ids[j]``); with ``info_plant`` also the plant and reference dicts, env by env."""
        b = self._batch

        def query(name: str, ids: np.ndarray) -> np.ndarray:
            return b.query(name, ids if env_ids is None else env_ids[ids])

        infos = merge_reset_infos(infos, query, which, self.reset_info_keys if reset_keys is None else reset_keys)
        if self.info_plant and self.batch_size is None:  # (an asynchronous env refuses info_plant)
            for j in map(int, np.flatnonzero(which)):
                full = reset_info(self._batch, j, True)
                infos = self._add_info(infos, {"plant": full["plant"], "reference": full["reference"]}, j)
        return infos

    def render(self):
        if self.render_mode != "rgb_array":
            return (None,) * self.num_envs
        return tuple(render_frame(h, self.TASK) for h in self._histories)

    def close_extras(self, **kwargs: Any) -> None:
        for history in self._histories:  # (as a single env's close: the env can reset again)
            history.clear()
        if self.batch_size is not None:
            self._batch.close()  # stops and joins the workers, envs in flight or not

    def _record(self, restarted: np.ndarray, moved: np.ndarray | None = None) -> None:
        """The render histories after a call, as each sub-env of a SyncVectorEnv keeps its own:
        an env that started an episode in the call (``restarted``: reset, or autoreset) begins
        its history again at its first point, as a single env's reset clears it; the others
        that ``moved`` (None: every env) add their point."""
        if not self.render_mode:
            return
        for i in range(self.num_envs):
            if restarted[i]:
                self._histories[i].clear()
            elif moved is not None and not moved[i]:
                continue
            state, t, ref = self._batch.snapshot(i)
            self._histories[i].append((t, ref[0], ref[1], state[0], state[2]))
            del self._histories[i][:-500]

    # ---- attributes used by adapters ---------------------------------------------------------
    spec = spec_property("gym.make_vec")  # type: ignore[assignment]

    @property
    def autoreset_mode(self) -> AutoresetMode:
        """The autoreset mode (as ``metadata["autoreset_mode"]``; TorchRL's ``GymWrapper`` reads
        this attribute)."""
        return self.metadata["autoreset_mode"]

    def __len__(self) -> int:
        """The number of sub-envs (tianshou sizes its buffers with ``len(env)``)."""
        return self.num_envs

    @property
    def kernel(self) -> str:
        """The kernel that steps the envs: "simd" (blocks of four envs per instruction stream) or
        "scalar" (the task's envs cannot use the lanes: Stabilization), as ``kernel=`` chose."""
        return self._batch.kernel

    @property
    def action_scale(self) -> list[float]:
        return list(self._batch.action_scale)

    #: The names of the ``plant_params`` columns (docs/OUTPUTS.md: their units and meanings).
    plant_param_names: ClassVar[tuple[str, ...]] = PLANT_PARAM_NAMES

    def plant(self, i: int) -> dict[str, Any]:
        """The sampled plant of sub-env ``i``'s current episode."""
        return self._batch.plant_config(self._index(i))

    def _index(self, i: Any) -> Any:
        """``i``, or a ValueError for an int out of range (a negative one or one past 64 bits
        would otherwise fail its conversion with a message that does not name the env index)."""
        if isinstance(i, (int, np.integer)) and not isinstance(i, bool) and not 0 <= i < self.num_envs:
            raise ValueError(f"env index {i} out of range (num_envs = {self.num_envs})")
        return i

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """As ``SyncVectorEnv.call``: one result per sub-env (``_sub_envs``). ``plant`` and
        ``reset_info`` are per-env; ``render`` gives the frames; an attribute is what a single
        env of this configuration holds; other methods act on the whole batch and are refused."""
        return sub_env_call(self, self._single_class(), name, *args, **kwargs)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """As ``SyncVectorEnv.get_attr``: the attribute of every sub-env (``_sub_envs``)."""
        return sub_env_call(self, self._single_class(), name)

    def set_attr(self, name: str, values: Any) -> None:
        """As ``SyncVectorEnv.set_attr``, for the output options, one value for every sub-env
        (``_sub_envs``); anything else is refused: the sub-envs share one configuration."""
        sub_env_set(self, name, values)

    @classmethod
    def _single_class(cls) -> type:
        from . import envs

        return {e.TASK: e for e in (envs.CompensationEnv, envs.TrackingEnv, envs.StabilizationEnv)}[cls.TASK]

    def reset_info(self, i: int, info_plant: bool = True) -> dict[str, Any]:
        """Sub-env ``i``'s reset info of its current episode: with the plant and reference dicts
        (the single env's with ``info_plant=True``), or, with ``info_plant=False``, numeric; the
        numeric ones are the env's ``reset_info_keys``; ``ResetNeeded`` for an env not yet reset,
        as the single env's."""
        k = self._index(i)
        if not self._seeded[k]:  # (every reset seeds the envs it resets: a seed given, or drawn)
            raise gym.error.ResetNeeded(f"sub-env {k} has no episode yet: reset it before reset_info({k})")
        return reset_info(self._batch, k, info_plant, self.reset_info_keys)

    def _check_options(self) -> None:
        """Refuse output options that an asynchronous env cannot give."""
        if self.batch_size is not None and self.info_plant:
            raise ValueError(
                "info_plant=True is not supported with batch_size: recv()'s infos are numeric; read reset_info(i) instead"
            )

    def _outputs_changed(self) -> None:
        """:meth:`_check_options` (a refusal keeps the option's old value:
        `_options.output_option`), then keep the outputs a ``recv`` copies out."""
        self._check_options()
        same_step = self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        keys, statistics = self.step_info_keys, self.episode_statistics
        fields = buffer_mask(buffers_read(same_step, statistics, keys))
        self._recv_outputs = (fields, self._info_bits, (keys, statistics, self.reset_info_keys))

    def __getstate__(self):
        """What a pickle (or a copy) holds: the configuration, the output options as they are, and
        the spec; not the episodes' state, so the copy starts unreset (docs/environments.md)."""
        return {"kwargs": {**self._kwargs, "copy": self.copy, **current_options(self)}, "spec": self._spec}

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])
        self.spec = state.get("spec")


class CompensationVectorEnv(GimbalVectorEnv):
    __doc__ = "Native vector env of `gimbal_gym/Compensation-v0` (see `gimbal_gym.envs.CompensationEnv`)."
    TASK = "compensation"


class TrackingVectorEnv(GimbalVectorEnv):
    __doc__ = "Native vector env of `gimbal_gym/Tracking-v0` (see `gimbal_gym.envs.TrackingEnv`)."
    TASK = "tracking"


class StabilizationVectorEnv(GimbalVectorEnv):
    __doc__ = "Native vector env of `gimbal_gym/Stabilization-v0` (see `gimbal_gym.envs.StabilizationEnv`)."
    TASK = "stabilization"
