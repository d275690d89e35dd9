"""Every controller of the benchmark suite behind one interface, ``Runner``: the Rust controllers
(``pid``, ``adrc``, ``inverse``, ``pid+mlp:PATH``) and learned or user policies that act
through an environment (``sb3:PATH``, ``rllib:PATH``, ``py:MODULE:CALLABLE``).

A runner's ``run(reference, duration, spec, seed)`` returns the trace of one closed-loop run
(``t``, ``reference`` [n, 2, 3], ``state`` [n, 4], ``torque`` [n, 2], entry ``k`` at
``t = (k + 1) dt``) on the plant that ``spec`` samples for ``(seed, 0, 0)``, starting on the
reference. A policy runs in a single environment of its task (``reference={"fixed": ...}``,
``randomization=spec``, reset with ``seed``), which samples that same plant and the same sensor
noise: ``pid`` through ``gg.controllers.run`` and a zero-action policy in Compensation-v0 give
identical traces (tested).

Policies:

- ``sb3:PATH``: a saved Stable-Baselines3 model (PPO, SAC, TD3, A2C or DDPG). ``meta.json``
  (or one level up, for ``checkpoints/``; written by ``python -m gimbal_agents.sb3_train``)
  names the algorithm, the env id and its kwargs. Without it the algorithm is found by trying
  each, and a 16-value observation means Compensation-v0 (14 values are ambiguous: give a
  meta.json). Observation statistics (``{"mean", "var", "epsilon", "clip_obs"}``, SB3's
  ``VecNormalize``) are applied to the observations: ``<model>.obs_normalization.json`` for a
  checkpoint, the file ``meta.json`` names for the final model (``null``: none), or
  ``obs_normalization.json`` beside a model without meta.json. Actions are deterministic.
- ``rllib:PATH``: an RLlib (new API stack) policy: the run directory of
  ``python -m gimbal_agents.rllib_train`` (``meta.json`` beside ``checkpoint/``), its algorithm
  checkpoint, or an RLModule directory inside one. The RLModule is loaded from the checkpoint
  (``RLModule.from_checkpoint``, on the CPU) and acts deterministically: its inference action
  distribution's deterministic action (the mean), unsquashed to the action space as RLlib's
  env runners do (``normalize_actions``). ``meta.json`` names the env id and its kwargs; without
  one, the observation size decides as for ``sb3:``. Needs ray[rllib] and torch (the ``rllib``
  extra), imported only for such a spec.
- ``py:MODULE:CALLABLE`` (or ``py:path/to/file.py:CALLABLE``): a user's policy. A class is
  instantiated with no arguments. The object either has an SB3-style
  ``predict(obs, deterministic=True) -> (action, state)`` or is called as ``f(obs) -> action``
  (a float array of 2 in [-1, 1]). Optional attributes: ``env_id`` (default
  ``"gimbal_gym/Compensation-v0"``), ``env_kwargs`` (a dict of environment arguments, e.g.
  ``privileged``, ``action_scale``) and ``reset()``, called before every run.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

import gimbal_gym as gg
from gimbal_gym import controllers as ctl
from gimbal_gym._core import CONTROLLERS, OBS_DIMS

__all__ = [
    "BUILTIN",
    "KINDS",
    "PID_MLP",
    "PY",
    "RLLIB",
    "SB3",
    "ControllerRunner",
    "SpecKind",
    "NormalizedPolicy",
    "PolicyRunner",
    "RLlibPolicy",
    "RunDiverged",
    "load_runner",
    "runner_name",
    "runner_names",
    "specs_help",
]


class SpecKind(NamedTuple):
    """One form of controller spec: a built-in controller's name (``prefix`` is the whole spec)
    or a prefix followed by its argument (``"sb3:"`` + a path)."""

    prefix: str
    """The spec (a built-in) or the prefix its argument follows."""
    form: str
    """How it is written in help texts: ``"pid"``, ``"sb3:PATH"``."""
    about: str
    """What the argument is (empty for a built-in)."""


PID_MLP = SpecKind("pid+mlp:", "pid+mlp:PATH", "MLP weights")
"""The core's PID + MLP (kind ``pid_mlp``) with the weights of a compensator file."""
SB3 = SpecKind("sb3:", "sb3:PATH", "SB3 model.zip")
RLLIB = SpecKind("rllib:", "rllib:PATH", "RLlib checkpoint")
PY = SpecKind("py:", "py:MODULE:CALLABLE", "your policy")

BUILTIN = tuple(k for k in CONTROLLERS if k != "pid_mlp")
"""The core's controllers that run by name (``gimbal_gym._core.CONTROLLERS`` but PID + MLP,
whose weights come with ``pid+mlp:PATH``)."""
KINDS = (*(SpecKind(k, k, "") for k in BUILTIN), PID_MLP, SB3, RLLIB, PY)
"""Every form of controller spec the suites accept: the one registry that the runners, the
command line's help and the error messages read."""


def specs_help() -> str:
    """The forms of :data:`KINDS` for a help text: ``pid, adrc, ..., sb3:PATH (SB3 model.zip)``."""
    return ", ".join(k.form + (f" ({k.about})" if k.about else "") for k in KINDS)


DEFAULT_ENV = "gimbal_gym/Compensation-v0"
TRACKING_TASKS = ("gimbal_gym/Compensation-v0", "gimbal_gym/Tracking-v0")
_SB3_ALGOS = ("PPO", "SAC", "TD3", "A2C", "DDPG")
# the observation sizes that only one tracking task has (Tracking-v0 and Stabilization-v0 share theirs)
_OBS_DIM_ENV = {
    dim: f"gimbal_gym/{task.capitalize()}-v0"
    for task, dim in OBS_DIMS.items()
    if list(OBS_DIMS.values()).count(dim) == 1
}
# environment arguments a suite sets itself
_SUITE_KEYS = ("randomization", "reference", "episode_steps", "render_mode")


class RunDiverged(RuntimeError):
    """The simulation diverged during a run (the suite records the run as diverged)."""


class ControllerRunner:
    """A Rust controller (``gg.controllers.Controller``) run by ``gg.controllers.run``."""

    def __init__(self, name: str, make: Callable[[], Any]):
        self.name = name
        self.controller = make()
        cfg = self.controller.config
        self.torque_limit = list(cfg["torque_limit"] if "torque_limit" in cfg else cfg["pid"]["torque_limit"])

    def run(
        self, reference: Mapping[str, Any], duration: float, spec: gg.RandomizationSpec, seed: int
    ) -> dict[str, Any]:
        self.controller.reset()
        try:
            return ctl.run(self.controller, dict(reference), duration, spec=spec, seed=seed, env_index=0, episode=0)
        except (gg.NonFiniteError, gg.SingularSystemError) as e:
            raise RunDiverged(f"{self.name}: {e}") from e


class PolicyRunner:
    """A policy acting in an environment of task ``env_id`` (Compensation-v0 or Tracking-v0)."""

    def __init__(self, name: str, policy: Any, env_id: str = DEFAULT_ENV, env_kwargs: Mapping[str, Any] | None = None):
        if env_id not in TRACKING_TASKS:
            raise ValueError(
                f"{name}: the suite runs tracking tasks ({', '.join(TRACKING_TASKS)}); the policy's env is {env_id!r}"
            )
        if not (hasattr(policy, "predict") or callable(policy)):
            raise ValueError(f"{name}: a policy needs predict(obs) or __call__(obs)")
        self.name = name
        self.policy = policy
        self.env_id = env_id
        self.env_kwargs = {k: v for k, v in dict(env_kwargs or {}).items() if k not in _SUITE_KEYS}
        paper, ref = gg.RandomizationSpec.preset("paper"), {"fixed": gg.reference.paper_set(1)}
        try:
            probe = self._env(ref, paper, 1)  # validates the environment arguments
        except TypeError as e:  # unknown environment arguments
            raise ValueError(f"{name}: {e}") from e
        self.action_space = probe.action_space
        # the drive limit (Kt I_max; the default action scale), as the Rust controllers'
        # torque_limit, for saturated_fraction
        if "action_scale" in self.env_kwargs:
            probe = self._env(ref, paper, 1, {k: v for k, v in self.env_kwargs.items() if k != "action_scale"})
        self.torque_limit = list(probe._batch.action_scale)

    def _env(
        self,
        reference: Mapping[str, Any],
        spec: gg.RandomizationSpec,
        steps: int,
        env_kwargs: Mapping[str, Any] | None = None,
    ) -> Any:
        import gymnasium as gym

        env = gym.spec(self.env_id)
        entry = env.entry_point
        assert isinstance(entry, str)
        module, cls = entry.split(":")
        extra = self.env_kwargs if env_kwargs is None else env_kwargs
        kwargs = {**env.kwargs, **extra, "randomization": spec, "reference": dict(reference), "episode_steps": steps}
        return getattr(importlib.import_module(module), cls)(**kwargs)

    def act(self, obs: np.ndarray) -> np.ndarray:
        try:
            out = self.policy.predict(obs, deterministic=True) if hasattr(self.policy, "predict") else self.policy(obs)
        except Exception as e:  # noqa: BLE001 - a user's policy may raise anything
            raise ValueError(f"{self.name}: the policy raised {type(e).__name__}: {e}") from e
        action = out[0] if isinstance(out, tuple) else out  # SB3-style (action, state)
        try:
            a = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{self.name}: the policy returned {action!r}; expected 2 finite values in [-1, 1]") from e
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"{self.name}: the policy returned {action!r}; expected 2 finite values in [-1, 1]")
        return a

    def run(
        self, reference: Mapping[str, Any], duration: float, spec: gg.RandomizationSpec, seed: int
    ) -> dict[str, Any]:
        dt = spec.to_dict()["nominal"]["options"]["control_dt"]
        n = int(round(duration / dt))
        env = self._env({"fixed": dict(reference)}, spec, n)
        if hasattr(self.policy, "reset"):
            self.policy.reset()
        obs, _ = env.reset(seed=seed)
        state = np.empty((n, 4))
        torque = np.empty((n, 2))
        saturated = np.empty((n, 2), dtype=bool)
        t = np.empty(n)
        for k in range(n):
            obs, _, _, _, info = env.step(self.act(obs).astype(np.float32))
            if info["diverged"]:
                raise RunDiverged(f"{self.name}: the simulation diverged at t = {(k + 1) * dt:.3f} s")
            state[k] = info["state"]
            torque[k] = info["torque"]
            saturated[k] = info["saturated"]
            t[k] = env._batch.snapshot(0)[1]  # the plant's clock, as gg.controllers.run records it
        reference_arr = np.empty((n, 2, 3))
        for i, axis in enumerate(("azimuth", "elevation")):
            p, v, a = gg.reference.evaluate(reference[axis], t)
            reference_arr[:, i] = np.stack([p, v, a], axis=1)
        return {"t": t, "reference": reference_arr, "state": state, "torque": torque, "saturated": saturated}


class NormalizedPolicy:
    """A policy that sees observations standardized as in training: ``clip((obs - mean) /
    sqrt(var + epsilon), -clip_obs, clip_obs)`` (SB3's ``VecNormalize``)."""

    def __init__(self, policy: Any, mean: Any, var: Any, epsilon: float = 1e-8, clip_obs: float = 10.0):
        self.policy = policy
        self.mean = np.asarray(mean, dtype=np.float64)
        self.std = np.sqrt(np.asarray(var, dtype=np.float64) + float(epsilon))
        self.clip_obs = float(clip_obs)
        if self.mean.shape != self.std.shape or not (np.all(np.isfinite(self.mean)) and np.all(np.isfinite(self.std))):
            raise ValueError("obs_normalization: mean and var must be finite arrays of one shape")

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return np.clip(
            (np.asarray(obs, dtype=np.float64) - self.mean) / self.std, -self.clip_obs, self.clip_obs
        ).astype(np.float32)

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> Any:
        return self.policy.predict(self.normalize(obs), deterministic=deterministic)


def _first_meta(spec: str, dirs: Sequence[str]) -> tuple[dict[str, Any], str | None]:
    """The first ``meta.json`` of ``dirs`` (a JSON object) with its directory, or ``({}, None)``;
    an unreadable one raises ``ValueError`` naming ``spec`` (e.g. ``sb3:PATH``) and the file."""
    for d in dirs:
        m = os.path.join(d, "meta.json")
        if os.path.isfile(m):
            try:
                with open(m, encoding="utf-8") as f:
                    meta = json.load(f)
            except (OSError, json.JSONDecodeError) as e:
                raise ValueError(f"{spec}: unreadable {m}: {e}") from e
            if not isinstance(meta, dict):
                raise ValueError(f"{spec}: {m} is not a JSON object")
            return meta, d
    return {}, None


def _run_dir_meta(path: str) -> tuple[dict[str, Any], str | None]:
    """``meta.json`` of the run a model belongs to: beside it, or one level up (checkpoints/)."""
    here = os.path.dirname(os.path.abspath(path))
    return _first_meta(f"{SB3.prefix}{path}", (here, os.path.dirname(here)))


def _normalization_file(path: str, meta: Mapping[str, Any], run_dir: str | None) -> str | None:
    """The observation statistics of the model at ``path``: ``<model>.obs_normalization.json``
    (checkpoints), else the run's (``meta.json``'s ``obs_normalization``; ``null`` means none),
    else ``obs_normalization.json`` beside a model without ``meta.json``."""
    stem = os.path.splitext(os.path.abspath(path))[0]
    own = stem + ".obs_normalization.json"
    if os.path.isfile(own):
        return own
    if run_dir is not None:
        name = meta.get("obs_normalization")
        if not name:
            return None
        if os.path.dirname(os.path.abspath(path)) != run_dir:
            raise ValueError(
                f"sb3:{path}: the run normalizes observations but this checkpoint has no {os.path.basename(own)}"
            )
        f = os.path.join(run_dir, name)
        if not os.path.isfile(f):
            raise ValueError(f"sb3:{path}: meta.json names {name!r}, which is missing")
        return f
    f = os.path.join(os.path.dirname(os.path.abspath(path)), "obs_normalization.json")
    return f if os.path.isfile(f) else None


def _sb3_policy(path: str) -> tuple[Any, str, dict[str, Any]]:
    if not os.path.isfile(path):
        raise ValueError(f"sb3: no model file {path!r}")
    try:
        import stable_baselines3 as sb3
    except ImportError as e:
        raise ValueError(f"sb3:{path}: stable-baselines3 is not installed (pip install 'gimbal-gym[sb3]')") from e
    meta, run_dir = _run_dir_meta(path)
    algos = [str(meta["algo"]).upper()] if "algo" in meta else list(_SB3_ALGOS)
    errors = []
    for algo in algos:
        cls = getattr(sb3, algo, None)
        if cls is None:
            raise ValueError(f"sb3:{path}: unknown algorithm {algo!r} in meta.json")
        try:
            model = cls.load(path, device="cpu")
            break
        except Exception as e:  # noqa: BLE001 - SB3 raises assorted errors for the wrong class
            errors.append(f"{algo}: {type(e).__name__}")
    else:
        raise ValueError(f"sb3:{path}: not a loadable Stable-Baselines3 model ({'; '.join(errors)})")
    env_id = meta.get("env_id")
    if env_id is None:
        dim = int(np.prod(model.observation_space.shape))
        if dim not in _OBS_DIM_ENV:
            raise ValueError(
                f"sb3:{path}: cannot tell the policy's environment from its observation size {dim} (14 fits Tracking-v0 and Stabilization-v0); write a meta.json with env_id"
            )
        env_id = _OBS_DIM_ENV[dim]
    norm_path = _normalization_file(path, meta, run_dir)
    policy: Any = model
    if norm_path is not None:
        try:
            with open(norm_path, encoding="utf-8") as f:
                st = json.load(f)
            policy = NormalizedPolicy(model, st["mean"], st["var"], st.get("epsilon", 1e-8), st.get("clip_obs", 10.0))
        except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            raise ValueError(f"sb3:{path}: bad {os.path.basename(norm_path)}: {e}") from e
        if policy.mean.shape != model.observation_space.shape:
            raise ValueError(
                f"sb3:{path}: {os.path.basename(norm_path)} has {policy.mean.shape} statistics for observations of shape {model.observation_space.shape}"
            )
    return policy, str(env_id), dict(meta.get("env_kwargs", {}))


#: The RLModule of the default policy inside an RLlib algorithm checkpoint.
_RLLIB_MODULE = ("learner_group", "learner", "rl_module", "default_policy")


class RLlibPolicy:
    """An RLlib RLModule acting deterministically on one observation: the deterministic action
    of its inference action distribution, unsquashed to ``action_space`` when
    ``normalize_actions`` (RLlib's default: the module acts in [-1, 1])."""

    def __init__(self, module: Any, action_space: Any, normalize_actions: bool = True, clip_actions: bool = False):
        self.module = module
        self.action_space = action_space
        self.normalize_actions = normalize_actions
        self.clip_actions = clip_actions
        self.dist_cls = module.get_inference_action_dist_cls()

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        import torch  # type: ignore[import-not-found, unused-ignore]
        from ray.rllib.utils.spaces.space_utils import clip_action, unsquash_action  # type: ignore[import-not-found, unused-ignore]

        batch = {"obs": torch.as_tensor(np.asarray(obs, dtype=np.float32)[None])}
        with torch.no_grad():
            out = self.module.forward_inference(batch)
            dist = self.dist_cls.from_logits(out["action_dist_inputs"])
            if deterministic:
                dist = dist.to_deterministic()
            action = dist.sample()[0].cpu().numpy().astype(np.float64)
        if self.normalize_actions:
            action = unsquash_action(action, self.action_space)
        elif self.clip_actions:
            action = clip_action(action, self.action_space)
        return np.asarray(action, dtype=np.float64), None


def _rllib_paths(path: str) -> tuple[str, dict[str, Any]]:
    """The RLModule directory of ``rllib:PATH`` (a run directory, an algorithm checkpoint or a
    module directory) and the run's meta.json (``{}`` without one)."""
    p = os.path.abspath(path)
    if not os.path.isdir(p):
        raise ValueError(f"rllib: no checkpoint directory {path!r}")
    # the RLModule inside a run directory, inside an algorithm checkpoint, or PATH itself (an
    # algorithm checkpoint has a class_and_ctor_args.pkl of its own, so the module dirs go first)
    candidates = [os.path.join(p, "checkpoint", *_RLLIB_MODULE), os.path.join(p, *_RLLIB_MODULE), p]
    module_dir = next((c for c in candidates if os.path.isfile(os.path.join(c, "class_and_ctor_args.pkl"))), None)
    if module_dir is None:
        raise ValueError(
            f"rllib:{path}: not an RLlib checkpoint: expected a run directory of gimbal_agents.rllib_train, an algorithm checkpoint (with {'/'.join(_RLLIB_MODULE)}) or an RLModule directory"
        )
    ups = [module_dir]  # the module dir up to the run dir
    for _ in range(len(_RLLIB_MODULE) + 1):
        ups.append(os.path.dirname(ups[-1]))
    meta, _ = _first_meta(f"{RLLIB.prefix}{path}", ups)
    return module_dir, meta


def _rllib_policy(path: str) -> tuple[Any, str, dict[str, Any]]:
    module_dir, meta = _rllib_paths(path)
    try:
        from ray.rllib.core.rl_module.rl_module import RLModule  # type: ignore[import-not-found, unused-ignore]
    except ImportError as e:
        raise ValueError(
            f"rllib:{path}: ray[rllib] is not installed (install the rllib extra: bash scripts/setup.sh rllib)"
        ) from e
    try:
        module: Any = RLModule.from_checkpoint(module_dir)  # Any: typed alike with and without ray installed
    except Exception as e:  # noqa: BLE001 - RLlib raises assorted errors for a broken checkpoint
        raise ValueError(f"rllib:{path}: cannot load the RLModule in {module_dir}: {type(e).__name__}: {e}") from e
    module.eval()
    obs_space, action_space = module.observation_space, module.action_space
    if obs_space is None or action_space is None or action_space.shape != (2,):
        raise ValueError(f"rllib:{path}: the module acts in {action_space}; the gimbal tasks take 2 actions")
    env_id = meta.get("env_id")
    if env_id is None:
        dim = int(np.prod(obs_space.shape))
        if dim not in _OBS_DIM_ENV:
            raise ValueError(
                f"rllib:{path}: cannot tell the policy's environment from its observation size {dim}; write a meta.json with env_id"
            )
        env_id = _OBS_DIM_ENV[dim]
    policy = RLlibPolicy(
        module, action_space, bool(meta.get("normalize_actions", True)), bool(meta.get("clip_actions", False))
    )
    return policy, str(env_id), dict(meta.get("env_kwargs", {}))


def _import_object(target: str) -> Any:
    module, sep, attr = target.rpartition(":")
    if not sep or not module or not attr:
        raise ValueError(f"py:{target}: expected py:MODULE:CALLABLE or py:FILE.py:CALLABLE")
    try:
        if module.endswith(".py"):
            if not os.path.isfile(module):
                raise ValueError(f"py:{target}: no file {module!r}")
            name = "gimbal_gym_user_policy_" + os.path.splitext(os.path.basename(module))[0]
            spec = importlib.util.spec_from_file_location(name, module)
            assert spec is not None and spec.loader is not None
            mod = importlib.util.module_from_spec(spec)
            sys.modules[name] = mod
            spec.loader.exec_module(mod)
        else:
            # like `python -m`, modules in the current directory are importable (console scripts
            # do not put it on sys.path)
            cwd_added = os.getcwd() not in sys.path and "" not in sys.path
            if cwd_added:
                sys.path.insert(0, os.getcwd())
            try:
                mod = importlib.import_module(module)
            finally:
                if cwd_added:
                    sys.path.remove(os.getcwd())
    except ImportError as e:
        raise ValueError(f"py:{target}: cannot import {module!r}: {e}") from e
    except ValueError:
        raise
    except Exception as e:  # noqa: BLE001 - the user's module raised while importing
        raise ValueError(f"py:{target}: importing {module!r} raised {type(e).__name__}: {e}") from e
    obj: Any = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"py:{target}: {module!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if isinstance(obj, type):
        try:
            return obj()
        except Exception as e:  # noqa: BLE001
            raise ValueError(
                f"py:{target}: {attr} cannot be instantiated without arguments ({type(e).__name__}: {e})"
            ) from e
    return obj


def _with_regime(env_kwargs: Mapping[str, Any] | None, regime: str, config: Mapping[str, Any]) -> dict[str, Any]:
    """A policy's environment arguments under the suite's ``regime``: the suite runs every
    controller in one regime, so a policy's own ``regime`` (e.g. from its training run's
    meta.json) gives way to it, and ``config`` to its ``controller``."""
    kw = dict(env_kwargs or {})
    kw["regime"] = regime
    if config:
        kw["controller"] = dict(config)
    return kw


def runner_name(spec: str) -> str:
    """The short name used in tables: "pid+mlp" for "pid+mlp:PATH", "sb3:model" for
    "sb3:runs/x/model.zip" (the parent directory's name for ``model.zip``), "rllib:x" for
    "rllib:runs/x" (the run directory's name, also for its checkpoint or module directory), the
    callable's name for "py:MODULE:CALLABLE"."""
    s = spec.strip()
    if s.startswith(RLLIB.prefix):
        parts = os.path.abspath(s[len(RLLIB.prefix) :]).split(os.sep)
        for tail in (("checkpoint", *_RLLIB_MODULE), _RLLIB_MODULE, ("checkpoint",)):
            if len(parts) > len(tail) + 1 and tuple(parts[-len(tail) :]) == tail:
                parts = parts[: -len(tail)]
                break
        return f"{RLLIB.prefix}{parts[-1]}"
    if s.startswith(SB3.prefix):
        path = s[len(SB3.prefix) :]
        base = os.path.splitext(os.path.basename(path))[0]
        if base == "model":
            base = os.path.basename(os.path.dirname(os.path.abspath(path))) or base
        return f"{SB3.prefix}{base}"
    if s.startswith(PY.prefix):
        return PY.prefix + s.rpartition(":")[2]
    return s.split(":", 1)[0]


def runner_names(specs: Sequence[str | None]) -> list[str | None]:
    """The table names of ``specs`` run together (None: a ready runner, named by itself): each
    :func:`runner_name`, except where two specs share one: then each of those is told apart by
    its file, ``pid+mlp:wide`` for ``pid+mlp:runs/wide.json``, ``py:FILE:CALLABLE`` for
    ``py:FILE.py:CALLABLE`` (``py:MODULE:CALLABLE`` for a module). Names that are still the same are left so (a caller refuses them)."""
    short = [None if s is None else runner_name(s) for s in specs]
    counts: dict[str, int] = {}
    for n in short:
        if n is not None:
            counts[n] = counts.get(n, 0) + 1
    return [n if n is None or counts[n] == 1 else _long_runner_name(str(s)) for n, s in zip(short, specs)]


def _long_runner_name(spec: str) -> str:
    s = spec.strip()
    if s.startswith(PID_MLP.prefix):
        return PID_MLP.prefix + os.path.splitext(os.path.basename(s[len(PID_MLP.prefix) :]))[0]
    if s.startswith(PY.prefix):
        module, _, attr = s[len(PY.prefix) :].rpartition(":")
        if module.endswith(".py"):  # a file: its name; a module keeps its dotted name
            module = os.path.splitext(os.path.basename(module))[0]
        return f"{PY.prefix}{module}:{attr}"
    return runner_name(s)


def load_runner(
    spec: str, regime: str = "tuned", config: Mapping[str, Any] | None = None, name: str | None = None
) -> ControllerRunner | PolicyRunner:
    """The runner for ``spec``, one of :data:`KINDS`: "pid", "adrc", "inverse", "pid+mlp:PATH",
    "sb3:PATH", "rllib:PATH" or "py:MODULE:CALLABLE". The built-in controllers start from ``regime``'s preset ("tuned" or
    "paper", see :mod:`gimbal_gym.controllers`) with ``config`` (a partial configuration of that
    controller; for ``pid+mlp`` its ``pid``) merged over it; policies acting in Compensation-v0
    get the regime's PID inside the environment. ``name``: the runner's name (default
    :func:`runner_name`)."""
    s = spec.strip()
    name = runner_name(s) if name is None else name
    if regime not in ctl.REGIMES:
        raise ValueError(f"unknown regime {regime!r}; expected {' or '.join(ctl.REGIMES)}")
    if config is not None and not isinstance(config, Mapping):
        raise ValueError(f"{name}: the controller configuration must be a JSON object, got {type(config).__name__}")
    user = dict(config or {})
    if s in BUILTIN:
        return ControllerRunner(name, lambda: ctl.make(s, user, regime))
    if s.startswith(PID_MLP.prefix):
        # A compensator file records its input mode (honoured: the network only works on the input
        # it was trained with) and the regime it was trained against; the suite's `regime` decides
        # the PID all the same, so a file trained against another regime runs on this one's PID
        # (nothing is recorded or refused). A bare weights file runs with the default input.
        path = s[len(PID_MLP.prefix) :]
        if not os.path.isfile(path):
            raise ValueError(f"pid+mlp: no weights file {path!r}")
        comp = gg.nn.load_compensator(path)  # validate early, naming the file on error
        trained = comp.controller_config()
        comp_config = {**trained, **user, "mlp": trained["mlp"]}
        return ControllerRunner(name, lambda: ctl.Controller("pid_mlp", comp_config, regime))
    if s.startswith(SB3.prefix):
        model, env_id, env_kwargs = _sb3_policy(s[len(SB3.prefix) :])
        return PolicyRunner(name, model, env_id, _with_regime(env_kwargs, regime, user))
    if s.startswith(RLLIB.prefix):
        policy, env_id, env_kwargs = _rllib_policy(s[len(RLLIB.prefix) :])
        return PolicyRunner(name, policy, env_id, _with_regime(env_kwargs, regime, user))
    if s.startswith(PY.prefix):
        obj = _import_object(s[len(PY.prefix) :])
        return PolicyRunner(
            name, obj, getattr(obj, "env_id", DEFAULT_ENV), _with_regime(getattr(obj, "env_kwargs", None), regime, user)
        )
    raise ValueError(f"unknown controller {spec!r}; available: {', '.join(k.form for k in KINDS)}")
