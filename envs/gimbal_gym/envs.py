"""Gymnasium environments of the two-axis gimbal (one env; see ``gimbal_gym.vector`` for the
native vector env). Every step runs in Rust: a control period (1 ms) of the randomized,
disturbed plant of ``randomization=`` (default ``"paper"``: the paper's gimbal with Eqns 18-19).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._attributes import make_late_attributes
from ._core import EPISODE_INFO, OBS_BOUND, PLANT_PARAM_NAMES, Batch
from ._gym_errors import SeedError
from ._options import current_options, flag_option, reset_info_keys_option, step_info_keys_option
from ._outputs import RESET_INFO_KEYS, reset_options, single_reset_info
from ._task import ENV_KEYS, spec_property, task_config

__all__ = ["CompensationEnv", "GimbalEnv", "StabilizationEnv", "TrackingEnv"]


def _random_seed() -> int:
    return int(np.random.SeedSequence().generate_state(2, np.uint64)[0] >> np.uint64(1))


# the arguments the single env takes itself (the others make the task configuration)
_OWN_KEYS = (*ENV_KEYS, "kernel")

# the action dtypes the Batch's steps read directly (anything else goes through np.asarray)
_FLOAT_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def _check_seed(seed: Any, name: str = "seed") -> int:
    """``seed`` as an int in [0, 2**64), or a SeedError (gymnasium's ``error.Error`` and a
    ValueError) naming ``name``."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**64:
        raise SeedError(f"{name} must be an int in [0, 2**64) or None, got {seed!r}")
    return int(seed)


def _vector_seeds(seed: list[Any] | tuple[Any, ...], which: np.ndarray, seeded: np.ndarray) -> list[int | None]:
    """A vector reset's ``seed`` list (entry i for sub-env i), checked; a sub-env the reset resets
    (``which``) that gets None and was never ``seeded`` draws a random seed (as gymnasium's)."""
    if len(seed) != len(which):
        raise ValueError(f"seed list must have {len(which)} entries, got {len(seed)}")
    seeds = [None if s is None else _check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
    for i, s in enumerate(seeds):
        if which[i] and s is None and not seeded[i]:
            seeds[i] = _random_seed()
    return seeds


def _vector_seed(env: gym.vector.VectorEnv, seed: Any, seeded: np.ndarray) -> int | list[int | None] | None:
    """A vector reset's one ``seed``, checked, which also seeds ``env``'s own ``np_random`` (as
    gymnasium's reset does, so that ``np_random_seed`` is the seed that reproduces the reset);
    for None: None when every sub-env the reset resets was ``seeded`` before (they go on from
    their own streams), a random seed when none was, and when only some were, a list of Nones
    for :func:`_vector_seeds` (the seeded go on, each other one draws its own seed). A list is
    given back as it is, for :func:`_vector_seeds`."""
    if isinstance(seed, (list, tuple)):
        return list(seed)
    if seed is None:
        if seeded.all():
            return None
        if seeded.any():
            return [None] * env.num_envs
        seed = _random_seed()
    seed = _check_seed(seed, "seed")
    gym.vector.VectorEnv.reset(env, seed=seed)
    return seed


def float_actions(actions: Any, name: str = "actions") -> np.ndarray:
    """``actions`` as a float64 array (``np.asarray``'s conversion), a complex array refused
    with a TypeError naming ``name`` (NumPy would drop its imaginary parts with only a
    warning)."""
    a = np.asarray(actions)
    if a.dtype.kind == "c":
        raise TypeError(f"{name} must be real numbers, got an array of dtype {a.dtype}")
    return np.asarray(a, dtype=np.float64)


def autoreset_rows_zeroed(actions: np.ndarray, resets: np.ndarray | None) -> np.ndarray | None:
    """``actions`` (``(n, 2)``) with the rows ``resets`` zeroed, the envs that the step resets
    instead of stepping (None: none), when every NaN or inf of ``actions`` is in such a row: their
    actions are ignored, as SyncVectorEnv ignores them (docs/ARCHITECTURE.md §4, on actions);
    else None."""
    if resets is None or np.any(~np.isfinite(actions).all(axis=1) & ~resets):
        return None
    return np.where(resets[:, None], 0.0, actions)


@contextlib.contextmanager
def seeding_kept(env: Any) -> Iterator[Callable[[], None]]:
    """A reset in the ``with`` block that raises before it is applied leaves ``env``'s seeding as
    it was: its generator (``np_random``, which a seeded reset reseeds before the reset is
    checked) and which sub-envs were seeded (``_seeded``, which decides whether an unseeded reset
    draws a random seed). The block calls the function it is given once the batch (or the
    server) has taken the reset: from then on an exception (a Ctrl-C while the observations
    are read) keeps the new seeding, which the envs now run on."""
    kept = (env._np_random, env._np_random_seed, np.copy(env._seeded))
    applied = False

    def taken() -> None:
        nonlocal applied
        applied = True

    try:
        yield taken
    except BaseException:
        if not applied:
            env._np_random, env._np_random_seed = kept[0], kept[1]
            env._seeded = kept[2] if isinstance(env._seeded, np.ndarray) else bool(kept[2])
        raise


def check_kernel(kernel: Any) -> str | None:
    """``kernel`` ("simd", "scalar", or None / "auto": the fastest this CPU supports), or a
    ValueError."""
    if kernel is not None and kernel not in ("simd", "scalar", "auto"):
        raise ValueError(
            f"kernel must be 'simd', 'scalar' or None / 'auto' (the fastest this CPU supports), got {kernel!r}"
        )
    return kernel


def reset_info(
    batch: Batch, i: int, info_plant: bool = False, keys: tuple[str, ...] = RESET_INFO_KEYS
) -> dict[str, Any]:
    """The reset info of env ``i`` of ``batch``, the field table's reset infos: ``episode_key``,
    the ``(env seed, episode index)`` of the randomization stream that drew the episode, as an
    ``int64`` array of 2 (the form every step info carries too; a seed of 2**63 or more reads as
    ``seed - 2**64``, and ``.view(np.uint64)`` gives it back), and ``plant_params``, the sampled
    plant's parameters (float64, ``plant_param_names``); with ``info_plant`` first its sampled
    ``plant`` and its ``reference`` (nested dicts, which gymnasium's vector envs turn into
    object arrays). ``keys``: the numeric reset infos to give (an env's ``reset_info_keys``)."""
    numeric = single_reset_info(batch.query, i, keys)
    if not info_plant:
        return numeric
    return {"plant": batch.plant_config(i), "reference": batch.references(i), **numeric}


class GimbalEnv(gym.Env):
    """Base class: one environment of task ``TASK`` stepped in Rust."""

    TASK: ClassVar[str] = "compensation"
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 50}
    # the output options, checked whenever they are assigned (`_options`)
    info_plant = flag_option("info_plant")
    episode_statistics = flag_option("episode_statistics")
    reset_info_keys = reset_info_keys_option()
    step_info_keys = step_info_keys_option()

    def __init__(
        self,
        render_mode: str | None = None,
        randomization: Any = None,
        config: Any = None,
        info_plant: bool = False,
        episode_statistics: bool = True,
        reset_info_keys: Any = None,
        step_info_keys: Any = None,
        kernel: str | None = None,
        **kwargs: Any,
    ):
        make_late_attributes(self)  # (every attribute is made here: `_attributes`)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.info_plant = info_plant
        self.episode_statistics = episode_statistics
        self.reset_info_keys = reset_info_keys
        self.step_info_keys = step_info_keys
        # (the output options are the pickle's as they are when pickled: `__getstate__`)
        self._kwargs = dict(
            render_mode=render_mode,
            randomization=randomization,
            config=config,
            kernel=kernel,
            **kwargs,
        )
        cfg = task_config(self.TASK, randomization, config, _caller=type(self).__name__, _accepts=_OWN_KEYS, **kwargs)
        self._batch = Batch(cfg, 1, "disabled", 1, None, check_kernel(kernel))
        self.render_mode = render_mode
        d = self._batch.obs_dim
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(d,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._seeded = False
        self._needs_reset = True
        self._history: list[tuple[float, float, float, float, float]] = []

    # ---- gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        with seeding_kept(self) as taken:  # (a refused reset leaves the seeding as it was)
            return self._reset(seed, options, taken)

    def _reset(self, seed: int | None, options: dict[str, Any] | None, taken: Callable[[], None]):
        if seed is not None:
            seed = _check_seed(seed)
        elif not self._seeded:
            seed = _random_seed()
        # np_random is seeded with the episode's own seed, so that `np_random_seed` is the seed
        # that reproduces the run (the episodes are drawn from the counter-based streams of
        # that seed, not from np_random: ARCHITECTURE.md §5)
        super().reset(seed=seed)
        if seed is not None:
            self._seeded = True
        # plant_params: (K,), NaN where sampled as usual (the core checks the values)
        options_set = {k: v.reshape(1, -1) for k, v in reset_options(options, 1, single=True).items()}
        self._batch.reset(seed, None, **options_set)
        taken()
        self._needs_reset = False
        self._history.clear()
        self._record()
        return self._batch.obs[0].copy(), reset_info(self._batch, 0, self.info_plant, self.reset_info_keys)

    def step(self, action):
        # one call into Rust: checks the shape, steps, and builds (obs, reward, terminated,
        # truncated, info); anything but a float32/float64 array is converted first
        bits = self._info_bits  # (the bits of step_info_keys, kept by its setter)
        try:
            results = self._batch.step_single(action, self._needs_reset, bits)
        except TypeError:
            results = self._batch.step_single(float_actions(action, "action"), self._needs_reset, bits)
        if results is None:
            raise gym.error.ResetNeeded("the episode has ended (or never started): call reset() before step()")
        self._needs_reset = results[3]
        if not self._episode_statistics:  # (the option's value: `_options.output_option`)
            results[4].pop(EPISODE_INFO, None)
        if self.render_mode is not None:
            self._record()
        return results

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return render_frame(self._history, self.TASK)

    def close(self):
        self._history.clear()

    # ---- helpers ---------------------------------------------------------------------------
    spec = spec_property("gym.make")  # type: ignore[assignment]

    def _record(self) -> None:
        if self.render_mode is None:
            return
        state, t, ref = self._batch.snapshot(0)
        self._history.append((t, ref[0], ref[1], state[0], state[2]))
        del self._history[:-500]

    @property
    def action_scale(self) -> list[float]:
        """Torque per unit action `[yaw, pitch]`, N m."""
        return list(self._batch.action_scale)

    @property
    def kernel(self) -> str:
        """The kernel that steps the env: "simd" or "scalar" (ARCHITECTURE.md §6, "Kernels")."""
        return self._batch.kernel

    @property
    def plant(self) -> dict[str, Any]:
        """The sampled plant of the current episode."""
        return self._batch.plant_config(0)

    #: The names of the reset info's ``plant_params`` (docs/OUTPUTS.md: their units and meanings).
    plant_param_names: ClassVar[tuple[str, ...]] = PLANT_PARAM_NAMES

    def reset_info(self) -> dict[str, Any]:
        """The current episode's reset info with the plant and reference dicts (as
        ``info_plant=True`` gives them at reset; the numeric ones are ``reset_info_keys``);
        before the first reset there is no episode: ``ResetNeeded``."""
        if not self._seeded:
            raise gym.error.ResetNeeded("no episode yet: call reset() before reset_info()")
        return reset_info(self._batch, 0, True, self.reset_info_keys)

    def __getstate__(self):
        """What a pickle (or a copy) holds: the configuration, the output options as they are, and
        the spec; not the episodes' state, so the copy starts unreset (docs/environments.md)."""
        return {"kwargs": {**self._kwargs, **current_options(self)}, "spec": self._spec}

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])
        self.spec = state.get("spec")


def render_frame(history: list[tuple[float, float, float, float, float]], task: str) -> np.ndarray:
    """An RGB frame: the gimbal's attitude (left) and the last 0.5 s of tracking (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.2), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax0 = fig.add_subplot(1, 2, 1)
    ax1 = fig.add_subplot(1, 2, 2)
    if history:
        t, r_az, r_el, y_az, y_el = history[-1]
        for ang, color, label in ((y_az, "tab:blue", "azimuth"), (y_el, "tab:orange", "elevation")):
            ax0.plot([0, math.cos(ang)], [0, math.sin(ang)], color=color, lw=3, label=label)
        for ang, color in ((r_az, "tab:blue"), (r_el, "tab:orange")):
            ax0.plot([0, math.cos(ang)], [0, math.sin(ang)], color=color, lw=1, ls="--")
        h = np.array(history)
        ax1.plot(h[:, 0], np.degrees(h[:, 1]), "k--", lw=1)
        ax1.plot(h[:, 0], np.degrees(h[:, 3]), color="tab:blue", lw=1.2)
        ax1.plot(h[:, 0], np.degrees(h[:, 2]), "k:", lw=1)
        ax1.plot(h[:, 0], np.degrees(h[:, 4]), color="tab:orange", lw=1.2)
    ax0.set_xlim(-0.2, 1.2)
    ax0.set_ylim(-1.0, 1.0)
    ax0.set_aspect("equal")
    ax0.set_title(f"{task}: attitude")
    if history:  # (before the first reset, or after close(), the frame is empty: no legend)
        ax0.legend(fontsize=6, loc="lower left")
    ax1.set_title("tracking (deg)")
    ax1.set_xlabel("t (s)")
    fig.tight_layout()
    canvas.draw()
    frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    return frame


_COMMON_DOC = """
    ## Arguments

    | argument | default | meaning |
    |---|---|---|
    | `randomization` | `"paper"` | preset (`none`, `paper`, `wide`), JSON string, dict or `RandomizationSpec` |
    | `episode_steps` | 2000 | control periods (1 ms) per episode |
    | `reference` | mix | reference distribution (dict, see `task::ReferenceDistribution`) |
    | `reward` | `{tracking: 1, action: 0.01, smoothness: 0.01}` | reward weights |
    | `privileged` | False | append 8 plant parameters to the observation |
    | `action_scale` | drive limit | torque per unit action `[yaw, pitch]`, N m |
    | `regime` | `"tuned"` | controller regime of Compensation's inner PID: `"tuned"` or `"paper"` (the reproduction protocol's calibrated PID, docs/PROTOCOL.md) |
    | `controller` | the regime's PID | a (partial) PID configuration merged over the regime's preset |
    | `max_episode_steps` | None | a time limit, steps (as gymnasium's `TimeLimit`); the episode also ends at `episode_steps` |
    | `stabilization_base` | see Stabilization-v0 | the band-limited base motion of Stabilization-v0 (read by that task alone) |
    | `config` | None | a whole task configuration (dict or JSON) under the arguments above, which override its keys |
    | `render_mode` | None | `"rgb_array"`: attitude and the last 0.5 s of tracking |
    | `kernel` | None | `"simd"` (four envs per instruction stream, bitwise the scalar results) or `"scalar"`; None or `"auto"`: the fastest this CPU supports (SIMD with AVX2 and FMA) |
    | `info_plant` | False | put the sampled `plant` and the `reference` (nested dicts) in the reset info; else they stay reachable through `env.plant` / `env.reset_info()` (vector env: `call("plant")`, `reset_info(i)`) |
    | `episode_statistics` | True | `info["episode"]` at the step that ends an episode (False: left out, e.g. under gymnasium's `RecordEpisodeStatistics`, which refuses it) |
    | `reset_info_keys` | None (all) | the numeric reset infos to give, some of `episode_key`, `plant_params` (TorchRL's `GymWrapper` under SAME_STEP needs every reset info key in every step's info: `["episode_key"]`) |
    | `step_info_keys` | None (all) | the step infos to give, some of `reward_tracking`, ..., `episode_key` (docs/OUTPUTS.md); `()`: none, for a loop that reads only the results and `info["episode"]` (a remote env then receives only those; TorchRL's `GymWrapper` under SAME_STEP needs `episode_key` among them, see `reset_info_keys`) |

    ## Starting state

    The plant is sampled for `(seed, episode)`; the reference is drawn from the reference
    distribution (sines, chirps, pulses, sweeps, multisines inside the ±45° / ±20° field of
    regard) and the gimbal starts on the reference.

    ## Episode end

    Never terminated; truncated after `episode_steps`, or at once with `info["diverged"]` if
    the simulation diverges (reward term `tracking` then carries the penalty
    `-(45^2 + 20^2)` and the observation is the last finite one).

    ## Reward

    `reward = reward_tracking + reward_action + reward_smoothness` (all in `info`):
    `-w_tracking * sum(error_deg^2) - w_action * |a|^2 - w_smoothness * |a - a_prev|^2`.

    ## Info

    `reward_*`, `delta_u_true` and `delta_u_measured` (the inverse-forward-inverse residual,
    N m, ARCHITECTURE.md §3), `u_d` (baseline torque), `torque` (sent to the plant), `saturated`
    (the drive limited the command, per axis), `error` (rad), `state` and `qdd` (the true motion
    at the end of the step), `diverged`, `episode_key`; at the step that ends an episode
    `episode`: `r`, `l`, `t` (gymnasium's `RecordEpisodeStatistics`) and per axis
    `mean_abs_error_deg`, `max_abs_error_deg`, `rms_error_deg`, `effort_rms_nm`,
    `saturation_fraction`. At reset `episode_key` (`(env seed, episode index)` of the
    randomization stream, an `int64` array of 2 with the u64s' bits) and `plant_params` (the
    sampled plant's parameters, float64, named by `env.plant_param_names`; NaN for a part the
    plant lacks), and with `info_plant=True` also `plant` (the sampled plant) and `reference`
    (dicts). `reset(options={"plant_params": p})` sets the non-NaN entries of `p` over the
    sampled plant. Every info value is numeric by default (scalars, numpy arrays), so that
    vector infos are numeric arrays and bool masks. The tables: docs/OUTPUTS.md.
"""


class CompensationEnv(GimbalEnv):
    __doc__ = (
        """Learn the torque that cancels the disturbance (the paper's compensator, Fig. 14).

    Inside the env the cascaded PID with ideal inverse dynamics produces `u_d`; the action,
    scaled by `action_scale` (default the drive limit, 0.9225 and 0.54 N m), is *added* to it.
    The supervised-optimal action is `-delta_u / action_scale`.

    ## Action Space

    `Box(-1, 1, (2,), float32)`: added torque `[T_a, T_e] / action_scale`.

    ## Observation Space

    `Box(-10, 10, (16,), float32)` (24 with `privileged=True`), clipped:

    | index | observation | one unit is |
    |---|---|---|
    | 0-1 | reference position az, el | rad |
    | 2-3 | reference velocity | 10 rad/s |
    | 4-5 | reference acceleration | 1000 rad/s^2 |
    | 6-7 | encoder angles | rad |
    | 8-9 | gyro joint rates | 10 rad/s |
    | 10-11 | tracking error (reference - encoder) | 0.1 rad |
    | 12-13 | `u_d / action_scale` | 1 |
    | 14-15 | previous action | 1 |
    | 16-23 | privileged: mass scales - 1 (2), Gm offset (3, cm), Eqn 18-19 scale, Coulomb friction (2, 0.1 N m) | |
"""
        + _COMMON_DOC
        + """
    ## Version History

    * v0: initial version.
    """
    )
    TASK = "compensation"


class TrackingEnv(GimbalEnv):
    __doc__ = (
        """Track the reference with the drive command alone (no inner controller).

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the drive *torque* `[T_a, T_e] / action_scale`, converted to
    motor voltages by T2V (Fig. 9) and passed through the motors and the drive's limits.

    ## Observation Space

    `Box(-10, 10, (14,), float32)` (22 with `privileged=True`): as Compensation-v0 without
    `u_d` (indices 12-13 are the previous action).
"""
        + _COMMON_DOC
        + """
    ## Version History

    * v0: initial version.
    """
    )
    TASK = "tracking"


class StabilizationEnv(GimbalEnv):
    __doc__ = (
        """Hold the camera's line of sight still in inertial space while the base moves.

    The base rotates with band-limited random rates (`stabilization_base`, default 0.2 rad/s
    RMS per axis over 0.2-2 Hz, unless the sampled plant moves already); the target is the
    line of sight at the start of the episode, from a random pose inside half the field of
    regard. The error is the angle between the line of sight and its target.

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the drive torque `[T_a, T_e] / action_scale`.

    ## Observation Space

    `Box(-10, 10, (14,), float32)` (22 with `privileged=True`):

    | index | observation | one unit is |
    |---|---|---|
    | 0-1 | target direction in camera axes, y and z components | 0.1 (a component of the unit vector: about 0.1 rad of pointing error) |
    | 2-4 | filtered gyro (pitch gimbal) | 10 rad/s |
    | 5-6 | encoder angles | rad |
    | 7-8 | gyro joint rates | 10 rad/s |
    | 9-11 | base body rates | 10 rad/s |
    | 12-13 | previous action | 1 |
"""
        + _COMMON_DOC
        + """
    ## Version History

    * v0: initial version.
    """
    )
    TASK = "stabilization"
