"""Train a Stable-Baselines3 policy (PPO or SAC) on a gimbal-gym task (install the ``sb3`` extra).

    python -m gimbal_agents.sb3_train --algo ppo --env gimbal_gym/Compensation-v0 \\
        --timesteps 1000000 --seed 0 --out runs/ppo --randomization paper
    gimbal-gym bench --suite paper --controllers pid,sb3:runs/ppo/model.zip --out results/ppo

The recipes are JSON files in ``gimbal_agents/recipes/`` (``ppo.json``, ``sac.json``):

- ``n_envs``: native envs stepped together (``gg.sb3.make_vec_env``).
- ``normalize_reward``: divide rewards by a running estimate of the return's standard deviation
  (SB3's ``VecNormalize(norm_obs=False)``). The tracking reward ``-(error in deg)^2`` spans
  orders of magnitude across randomized plants; unnormalized, PPO's value function does not
  learn (explained variance about 0). Observations are not normalized, so the saved model
  needs no statistics to run.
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
environment), ``checkpoints/model_<steps>_steps.zip``, ``progress.csv`` (SB3's training log),
``monitor.csv`` (every episode's return and length) and ``learning_curve.png``.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from importlib import resources
from typing import Any

ALGOS = ("ppo", "sac")
ACTIVATIONS = ("tanh", "relu", "elu")
SECTIONS = ("description", "n_envs", "normalize_reward", "env_kwargs", "algo_kwargs", "policy_kwargs")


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


def _load_json_arg(value: str | None, what: str) -> dict[str, Any]:
    if not value:
        return {}
    text = value
    if not value.lstrip().startswith("{"):
        with open(value, encoding="utf-8") as f:
            text = f.read()
    try:
        out = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{what}: not valid JSON: {e}") from e
    if not isinstance(out, dict):
        raise ValueError(f"{what}: must be a JSON object")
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


def _randomization_value(randomization: str) -> Any:
    """A preset name, or the JSON text of a spec file."""
    if os.path.isfile(randomization):
        with open(randomization, encoding="utf-8") as f:
            return f.read()
    return randomization


def learning_curve(monitor_csv: str, png: str, title: str) -> None:
    """Episode return against environment steps (and its running mean) from ``monitor.csv``."""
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
        ax.plot(steps, np.convolve(r, np.ones(w) / w, mode="same"), lw=1.5, label=f"running mean ({w} episodes)")
        lo, hi = np.percentile(r, [5, 100])
        ax.set_ylim(lo - 0.1 * (hi - lo + 1e-12), hi + 0.1 * (hi - lo + 1e-12))
        ax.legend()
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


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
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    import gimbal_gym as gg

    if timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {timesteps}")
    if seed < 0:
        raise ValueError(f"--seed must be >= 0, got {seed}")
    if checkpoint_every < 1:
        raise ValueError(f"--checkpoint-every must be >= 1, got {checkpoint_every}")
    if env_id not in gym.registry or not str(env_id).startswith("gimbal_gym/"):
        raise ValueError(f"--env: {env_id!r} is not a gimbal_gym environment; available: {', '.join(k for k in gym.registry if k.startswith('gimbal_gym/'))}")
    hp = merge(recipe(algo), hyperparams or {})
    n_envs = int(hp.get("n_envs", 1))
    if n_envs < 1:
        raise ValueError("hyperparams: n_envs must be >= 1")
    env_kwargs = dict(hp.get("env_kwargs", {}))
    if randomization is not None:
        env_kwargs["randomization"] = _randomization_value(randomization)
    os.makedirs(out, exist_ok=True)
    venv: Any = VecMonitor(gg.sb3.make_vec_env(env_id, n_envs=n_envs, seed=seed, **env_kwargs), filename=os.path.join(out, "monitor.csv"))
    if hp.get("normalize_reward", False):
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=float(hp.get("algo_kwargs", {}).get("gamma", 0.99)))
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC}[algo]
    model = cls("MlpPolicy", venv, seed=seed, device=device, verbose=0, policy_kwargs=_policy_kwargs(hp.get("policy_kwargs", {})), **hp.get("algo_kwargs", {}))
    model.set_logger(configure(out, ["csv"]))

    class Tqdm(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            from tqdm import tqdm

            self.bar = tqdm(total=timesteps, desc=f"{algo} {env_id}", unit="step", disable=not progress, file=sys.stderr)

        def _on_step(self) -> bool:
            self.bar.n = min(self.num_timesteps, timesteps)
            if self.n_calls % 50 == 0:
                self.bar.refresh()
            return True

        def _on_training_end(self) -> None:
            self.bar.n = min(self.num_timesteps, timesteps)
            self.bar.close()

    ckpt = CheckpointCallback(save_freq=max(checkpoint_every // n_envs, 1), save_path=os.path.join(out, "checkpoints"), name_prefix="model")
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=CallbackList([ckpt, Tqdm()]))
    train_s = time.perf_counter() - t0
    model.save(os.path.join(out, "model.zip"))
    venv.close()
    meta = {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": {k: v for k, v in env_kwargs.items() if k != "randomization"},
        "randomization": randomization or "paper",
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "train_s": train_s,
        "steps_per_s": model.num_timesteps / max(train_s, 1e-9),
        "hyperparams": hp,
        "stable_baselines3": sb3.__version__,
        "gimbal_gym": gg.__version__,
    }
    with open(os.path.join(out, "meta.json"), "w", encoding="utf-8") as f:
        json.dump(meta, f, indent=1)
    learning_curve(os.path.join(out, "monitor.csv"), os.path.join(out, "learning_curve.png"), f"{algo.upper()} on {env_id} ({meta['randomization']} plants)")
    return meta


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gimbal_agents.sb3_train", description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--algo", required=True, choices=ALGOS)
    ap.add_argument("--env", default="gimbal_gym/Compensation-v0", help="environment id (default gimbal_gym/Compensation-v0)")
    ap.add_argument("--timesteps", type=int, required=True, help="environment steps to train for")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="run directory (model.zip, meta.json, checkpoints/, progress.csv, monitor.csv, learning_curve.png)")
    ap.add_argument("--randomization", default=None, help="plants: preset (none, paper, wide) or a spec JSON file (default: the env's, paper)")
    ap.add_argument("--hyperparams", default=None, help="JSON file or string merged over the recipe")
    ap.add_argument("--checkpoint-every", type=int, default=100_000, help="environment steps between checkpoints")
    ap.add_argument("--device", default="cpu", help="torch device (default cpu: these networks are small)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        hp = _load_json_arg(args.hyperparams, "--hyperparams")
        meta = train(args.algo, args.env, args.timesteps, args.seed, args.out, args.randomization, hp, args.checkpoint_every, args.device, not args.no_progress)
    except ImportError as e:
        print(f"sb3_train: error: {e} (install the sb3 extra: pip install 'gimbal-gym[sb3]')", file=sys.stderr)
        return 2
    except (ValueError, TypeError, OSError) as e:
        print(f"sb3_train: error: {e}", file=sys.stderr)
        return 2
    print(f"trained {args.algo} on {args.env} for {meta['timesteps']} steps in {meta['train_s']:.1f} s ({meta['steps_per_s']:.0f} steps/s); wrote {os.path.join(args.out, 'model.zip')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
