"""Train a Stable-Baselines3 policy (PPO or SAC) on a gimbal-gym task (install the ``sb3`` extra).

    python -m gimbal_agents.sb3_train --algo ppo --env gimbal_gym/Compensation-v0 \\
        --timesteps 1000000 --seed 0 --out runs/ppo --randomization paper
    gimbal-gym bench --suite paper --controllers pid,sb3:runs/ppo/model.zip --out results/ppo

The recipes are JSON files in ``gimbal_agents/recipes/`` (``ppo.json``, ``sac.json``):

- ``n_envs``: native envs stepped together (``gg.sb3.make_vec_env``).
- ``normalize_reward``: divide rewards by a running estimate of the return's standard deviation
  (SB3's ``VecNormalize(norm_obs=False)``). The tracking reward ``-(error in deg)^2`` spans
  orders of magnitude across randomized plants; unnormalized, PPO's value function does not
  learn (explained variance about 0). Reward normalization affects training only.
- ``log_tracking_reward``: if set to a scale ``e0`` in degrees, the tracking term
  ``-w (e_az^2 + e_el^2)`` (deg^2) is replaced for learning by ``-w log(1 + (e_az^2 +
  e_el^2) / e0^2)``; the action and smoothness terms are kept. The squared-degree reward is
  heavy-tailed: a fast 20 deg reference that saturates the drive costs 10^4 times more than a
  well-tracked one. Then the few hopeless episodes dominate PPO's gradient, and the policy gets
  worse on the rest. ``monitor.csv`` still records the environment's own reward.
- ``normalize_obs``: standardize observations by running mean and variance (SB3's
  ``VecNormalize``, clipped at 10). The statistics, frozen at the end of training, are written
  to ``obs_normalization.json`` (mean, var, epsilon, clip_obs) and the benchmark applies them to
  the policy's observations.
- ``env_kwargs``: environment arguments (e.g. ``episode_steps``; ``--randomization`` sets
  ``randomization``: domain randomization over the plants of that preset or spec file, a new
  plant per episode).
- ``algo_kwargs``: the algorithm's constructor arguments (SB3 names).
- ``policy_kwargs``: the policy's (``net_arch``, ``log_std_init``; ``activation_fn`` by name:
  ``tanh``, ``relu``, ``elu``).

``--hyperparams`` takes a JSON file or string merged over the recipe (one level deep per
section), e.g. ``--hyperparams '{"algo_kwargs": {"learning_rate": 1e-4}}'``.

Writes to ``--out``: ``model.zip`` (the final model), ``meta.json`` (algorithm, env id and
kwargs, seed, the merged recipe, timings; the benchmark reads it to rebuild the policy's
environment), ``obs_normalization.json`` (with ``normalize_obs``), ``checkpoints/model_<steps>_steps.zip``, ``progress.csv`` (SB3's training log),
``monitor.csv`` (every episode's return and length) and ``learning_curve.png``.
"""

from __future__ import annotations

import copy
import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any

from gimbal_gym import atomic, cli_args

from gimbal_agents.learning_curve import finish

from . import trainer_args
from .trainer_args import load_json_arg, plants_name, randomization_value

try:
    from stable_baselines3.common.vec_env import VecEnvWrapper
except ImportError:  # the sb3 extra is missing: train() reports it; --help still works
    VecEnvWrapper = object  # type: ignore[misc, assignment]

ALGOS = ("ppo", "sac")
ACTIVATIONS = ("tanh", "relu", "elu")
SECTIONS = (
    "description",
    "n_envs",
    "normalize_reward",
    "normalize_obs",
    "log_tracking_reward",
    "env_kwargs",
    "algo_kwargs",
    "policy_kwargs",
)


def recipe(algo: str) -> dict[str, Any]:
    """The shipped recipe of ``algo`` ("ppo" or "sac")."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; available: {', '.join(ALGOS)}")
    text = resources.files("gimbal_agents").joinpath("recipes", f"{algo}.json").read_text(encoding="utf-8")
    return dict(json.loads(text))


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``override`` merged over ``base``: dict sections are merged key by key, others replaced."""
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if key not in SECTIONS:
            raise ValueError(f"hyperparams: unknown section {key!r}; sections: {', '.join(SECTIONS[1:])}")
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = {**out[key], **value}
        else:
            out[key] = copy.deepcopy(value)
    return out


def _policy_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    out = dict(kwargs)
    act = out.get("activation_fn")
    if isinstance(act, str):
        table = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}
        if act not in table:
            raise ValueError(f"policy_kwargs.activation_fn: unknown {act!r}; available: {', '.join(ACTIVATIONS)}")
        out["activation_fn"] = table[act]
    return out


#: SB3's defaults where a recipe leaves them out: PPO's rollout length per env, SAC's random steps.
SB3_DEFAULTS = {"ppo": {"n_steps": 2048}, "sac": {"learning_starts": 100}}


def rollout_note(algo: str, timesteps: int, hp: Mapping[str, Any]) -> str | None:
    """What SB3 will do with fewer ``timesteps`` than its unit of work, as one line (``None``
    otherwise): PPO collects whole rollouts of ``n_steps`` x ``n_envs`` steps, so it runs one
    rollout; SAC acts at random for its first ``learning_starts`` steps, so it never learns."""
    n_envs = int(hp.get("n_envs", 1))
    kw = hp.get("algo_kwargs", {})
    if algo == "ppo":
        n_steps = int(kw.get("n_steps", SB3_DEFAULTS["ppo"]["n_steps"]))
        rollout = n_steps * n_envs
        if timesteps < rollout:
            return (
                f"note: --timesteps {timesteps} is less than one PPO rollout ({n_steps} steps x {n_envs} envs); "
                f"SB3 will run one rollout of {rollout} steps"
            )
    elif algo == "sac":
        starts = int(kw.get("learning_starts", SB3_DEFAULTS["sac"]["learning_starts"]))
        if timesteps <= starts:
            return (
                f"note: --timesteps {timesteps} is within SAC's learning_starts ({starts} steps of random actions); "
                "no gradient step will run and the policy stays untrained"
            )
    return None


def learning_curve(monitor_csv: str, png: str, title: str, trained_steps: int | None = None) -> int:
    """Episode return against environment steps, with its running mean and median, from
    ``monitor.csv``; returns the number of finished episodes. With none, the plot says so
    (``trained_steps``: the steps trained, for that message) instead of showing empty axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    returns, lengths = [], []
    with open(monitor_csv, encoding="utf-8") as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    header = lines[0].strip().split(",") if lines else []
    for ln in lines[1:]:
        cells = ln.strip().split(",")
        if len(cells) >= 2:
            returns.append(float(cells[header.index("r")]))
            lengths.append(int(float(cells[header.index("l")])))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    if returns:
        steps = np.cumsum(lengths)
        r = np.asarray(returns)
        w = max(1, len(r) // 20)
        ax.plot(steps, r, ".", ms=2, alpha=0.4, label="episode return")
        if len(r) >= w:
            windows = np.lib.stride_tricks.sliding_window_view(r, w)
            ax.plot(steps[w - 1 :], windows.mean(axis=1), lw=1.5, label=f"mean of the last {w} episodes")
            ax.plot(steps[w - 1 :], np.median(windows, axis=1), lw=1.5, label=f"median of the last {w} episodes")
        typical = float(np.median(np.abs(r)))
        if typical > 0 and np.max(np.abs(r)) > 100 * typical:
            ax.set_yscale("symlog", linthresh=typical)  # heavy-tailed returns (randomized plants)
        ax.legend()
    ran = f"{trained_steps} steps" if trained_steps is not None else "this run"
    empty = None if returns else f"no episode finished in {ran};\nraise --timesteps or lower episode_steps"
    finish(fig, ax, png, title, "environment steps", empty)
    return len(returns)


class LogTrackingReward(VecEnvWrapper):
    """The learning reward with a log-compressed tracking term (see ``log_tracking_reward``),
    computed from the reward terms each env reports in ``info``."""

    def __init__(self, venv: Any, e0_deg: float, w_tracking: float):
        super().__init__(venv)
        self.e0_sq = e0_deg**2
        self.w = w_tracking

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        import numpy as np

        obs, rewards, dones, infos = self.venv.step_wait()
        out = np.empty_like(rewards)
        for i, info in enumerate(infos):
            err_sq = -float(info["reward_tracking"]) / self.w if self.w > 0 else 0.0
            out[i] = (
                -self.w * np.log1p(max(err_sq, 0.0) / self.e0_sq)
                + float(info["reward_action"])
                + float(info["reward_smoothness"])
            )
        return obs, out, dones, infos


def _write_obs_stats(venv: Any, path: str) -> None:
    stats = {
        "mean": venv.obs_rms.mean.tolist(),
        "var": venv.obs_rms.var.tolist(),
        "epsilon": float(venv.epsilon),
        "clip_obs": float(venv.clip_obs),
    }
    atomic.write_json(path, stats, sort_keys=False)


def train(
    algo: str,
    env_id: str,
    timesteps: int,
    seed: int,
    out: str,
    randomization: str | None = None,
    hyperparams: Mapping[str, Any] | None = None,
    checkpoint_every: int = 100_000,
    device: str = "cpu",
    progress: bool = True,
) -> dict[str, Any]:
    """Train and write the run directory ``out``; returns the metadata written to meta.json."""
    import gimbal_gym as gg
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    if timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {timesteps}")
    if seed < 0:
        raise ValueError(f"--seed must be >= 0, got {seed}")
    if checkpoint_every < 1:
        raise ValueError(f"--checkpoint-every must be >= 1, got {checkpoint_every}")
    if env_id not in gym.registry or not str(env_id).startswith("gimbal_gym/"):
        raise ValueError(
            f"--env: {env_id!r} is not a gimbal_gym environment; available: {', '.join(k for k in gym.registry if k.startswith('gimbal_gym/'))}"
        )
    hp = merge(recipe(algo), hyperparams or {})
    n_envs = int(hp.get("n_envs", 1))
    if n_envs < 1:
        raise ValueError("hyperparams: n_envs must be >= 1")
    e0 = hp.get("log_tracking_reward")
    if e0 is not None and not (isinstance(e0, (int, float)) and not isinstance(e0, bool) and e0 > 0):
        raise ValueError(f"hyperparams: log_tracking_reward must be a positive number (deg), got {e0!r}")
    env_kwargs = dict(hp.get("env_kwargs", {}))
    if randomization is not None:
        env_kwargs["randomization"] = randomization_value(randomization)
    plants = plants_name(randomization, env_kwargs.get("randomization"))
    os.makedirs(out, exist_ok=True)
    venv: Any = VecMonitor(
        gg.sb3.make_vec_env(env_id, n_envs=n_envs, seed=seed, monitor=False, **env_kwargs),
        filename=os.path.join(out, "monitor.csv"),
    )
    if e0 is not None:
        venv = LogTrackingReward(venv, float(e0), float(env_kwargs.get("reward", {}).get("tracking", 1.0)))
    norm_obs, norm_reward = bool(hp.get("normalize_obs", False)), bool(hp.get("normalize_reward", False))
    if norm_obs or norm_reward:
        venv = VecNormalize(
            venv,
            norm_obs=norm_obs,
            norm_reward=norm_reward,
            clip_obs=10.0,
            gamma=float(hp.get("algo_kwargs", {}).get("gamma", 0.99)),
        )
    note = rollout_note(algo, timesteps, hp)
    if note:
        print(note, file=sys.stderr)
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC}[algo]
    model = cls(
        "MlpPolicy",
        venv,
        seed=seed,
        device=device,
        verbose=0,
        policy_kwargs=_policy_kwargs(hp.get("policy_kwargs", {})),
        **hp.get("algo_kwargs", {}),
    )
    logger = configure(out, ["csv"])
    model.set_logger(logger)

    class Tqdm(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            from tqdm import tqdm

            self.bar = tqdm(
                total=timesteps, desc=f"{algo} {env_id}", unit="step", disable=not progress, file=sys.stderr
            )

        def _on_step(self) -> bool:
            self.bar.n = min(self.num_timesteps, timesteps)
            if self.n_calls % 50 == 0:
                self.bar.refresh()
            return True

        def _on_training_end(self) -> None:
            self.bar.n = min(self.num_timesteps, timesteps)
            self.bar.close()

    class Checkpoints(CheckpointCallback):
        """SB3's checkpoints plus, with ``normalize_obs``, the statistics of that moment as
        ``model_<steps>_steps.obs_normalization.json`` (read by the benchmark)."""

        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                path = self._checkpoint_path(extension="zip")
                atomic.write_atomic(path, self.model.save)
                if norm_obs:
                    _write_obs_stats(venv, os.path.splitext(path)[0] + ".obs_normalization.json")
            return True

    ckpt = Checkpoints(
        save_freq=max(checkpoint_every // n_envs, 1), save_path=os.path.join(out, "checkpoints"), name_prefix="model"
    )
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=timesteps, callback=CallbackList([ckpt, Tqdm()]))
    finally:
        logger.close()  # (progress.csv written out and its file closed: it was left to the collector)
    train_s = time.perf_counter() - t0
    atomic.write_atomic(os.path.join(out, "model.zip"), model.save)
    stats_path = os.path.join(out, "obs_normalization.json")
    if norm_obs:
        _write_obs_stats(venv, stats_path)
    elif os.path.exists(stats_path):
        os.remove(stats_path)  # a previous run's, which this model must not use
    venv.close()
    meta = {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": {k: v for k, v in env_kwargs.items() if k != "randomization"},
        "randomization": plants,
        "obs_normalization": "obs_normalization.json" if norm_obs else None,
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "train_s": train_s,
        "steps_per_s": model.num_timesteps / max(train_s, 1e-9),
        "hyperparams": hp,
        "stable_baselines3": sb3.__version__,
        "gimbal_gym": gg.__version__,
    }
    atomic.write_json(os.path.join(out, "meta.json"), meta, sort_keys=False)
    episodes = learning_curve(
        os.path.join(out, "monitor.csv"),
        os.path.join(out, "learning_curve.png"),
        f"{algo.upper()} on {env_id} ({meta['randomization']} plants)",
        trained_steps=int(model.num_timesteps),
    )
    if episodes == 0:
        print(
            f"note: no episode finished in {model.num_timesteps} steps, so learning_curve.png has no curve; "
            "raise --timesteps or lower episode_steps",
            file=sys.stderr,
        )
    return meta


def main(argv: Sequence[str] | None = None, prog: str = "python -m gimbal_agents.sb3_train") -> int:
    ap = trainer_args.parser(prog, __doc__, ALGOS)
    ap.add_argument("--timesteps", type=cli_args.positive_int, required=True, help="environment steps to train for")
    trainer_args.add_seed(ap)
    ap.add_argument(
        "--out",
        required=True,
        help="the run directory: model.zip, meta.json, checkpoints/, progress.csv, monitor.csv, learning_curve.png",
    )
    trainer_args.add_plants(ap, "a JSON file or string merged over the recipe (default: the recipe as it is)")
    ap.add_argument(
        "--checkpoint-every",
        type=cli_args.positive_int,
        default=100_000,
        help="environment steps between checkpoints (default: %(default)s)",
    )
    ap.add_argument("--device", default="cpu", help="torch device (default cpu: these networks are small)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    cli_args.add_debug(ap)
    args = ap.parse_args(argv)

    def run() -> dict[str, Any]:
        return train(
            args.algo,
            args.env,
            args.timesteps,
            args.seed,
            args.out,
            args.randomization,
            load_json_arg(args.hyperparams, "--hyperparams"),
            args.checkpoint_every,
            args.device,
            not args.no_progress,
        )

    return trainer_args.run(
        prog,
        args.out,
        run,
        "install the sb3 extra: bash scripts/setup.sh sb3, or pip install 'gimbal-gym[sb3]'",
        lambda meta: (
            f"trained {args.algo} on {args.env} for {meta['timesteps']} steps in {meta['train_s']:.1f} s ({meta['steps_per_s']:.0f} steps/s); wrote {os.path.join(args.out, 'model.zip')}"
        ),
    )


if __name__ == "__main__":
    sys.exit(cli_args.run_main("python -m gimbal_agents.sb3_train", main))
