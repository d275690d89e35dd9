"""Train an RLlib policy (PPO or SAC, RLlib's new API stack) on a gimbal-gym task, with the native
vector env on every env runner (install the ``rllib`` extra: ``bash scripts/setup.sh rllib``).

    .venv-rllib/bin/python -m gimbal_agents.rllib_train --algo ppo --env gimbal_gym/Compensation-v0 \\
        --iterations 50 --num-env-runners 2 --envs-per-runner 64 --out runs/rllib-ppo --seed 0
    .venv-rllib/bin/gimbal-gym bench --suite paper --controllers pid,rllib:runs/rllib-ppo --out results/rllib

The route to the env runners (see :mod:`gimbal_gym.rllib`): ``gimbal_gym.rllib.register_envs()``
registers every task with RLlib's env registry under its plain id, and the config asks for
``gym_env_vectorize_mode="vector_entry_point"``, so that each env runner, local or remote, builds
one native vector env (``gimbal_gym.vector``) of ``--envs-per-runner`` envs, stepped in Rust.
``--num-env-runners 0`` samples in the driver process. Ray is started locally for the run unless
``--ray-address`` names a cluster (every node needs gimbal-gym installed).

Hyperparameters: the defaults below (:data:`DEFAULTS`), with ``--hyperparams`` (a JSON file or
string) merged over them one level deep per section:

- ``training``: arguments of the algorithm config's ``.training()`` (RLlib names, e.g.
  ``train_batch_size_per_learner``, ``minibatch_size``, ``num_epochs``, ``lr``).
- ``model``: the RLModule's ``model_config`` (``fcnet_hiddens``, ``fcnet_activation``, ...).
- ``env_kwargs``: environment arguments (e.g. ``episode_steps``; ``--randomization`` sets
  ``randomization``).

Writes to ``--out``: ``checkpoint/`` (RLlib's algorithm checkpoint, ``Algorithm.save_to_path``;
the policy is ``checkpoint/learner_group/learner/rl_module/default_policy``), ``meta.json``
(algorithm, env id and kwargs, seed, the merged hyperparameters, timings; the benchmark reads it
to rebuild the policy's environment), ``progress.csv`` and ``learning_curve.json`` (per iteration:
env steps sampled so far, episodes finished so far, the mean return and length of the episodes
finished in that iteration, seconds so far) and ``learning_curve.png``.
"""

from __future__ import annotations

import copy
import csv
import io
import math
import os
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

from gimbal_gym import atomic, cli_args

from gimbal_agents.learning_curve import finish

from . import trainer_args
from .trainer_args import load_json_arg, plants_name, randomization_value

ALGOS = ("ppo", "sac")
SECTIONS = ("training", "model", "env_kwargs")
#: The route ``rllib_train`` takes to the env runners (recorded in meta.json).
ROUTE = "register_envs + plain id + gym_env_vectorize_mode=vector_entry_point"
CHECKPOINT = "checkpoint"
#: The RLModule inside an algorithm checkpoint.
MODULE_PATH = ("learner_group", "learner", "rl_module", "default_policy")
MISSING = (
    "install the rllib extra: bash scripts/setup.sh rllib (a separate .venv-rllib), or pip install 'gimbal-gym[rllib]'"
)

#: Default hyperparameters per algorithm (RLlib names).
DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {
        "training": {
            "train_batch_size_per_learner": 4000,
            "minibatch_size": 256,
            "num_epochs": 10,
            "lr": 3e-4,
            "gamma": 0.99,
            "lambda_": 0.95,
            # the tracking reward -(error in deg)^2 spans orders of magnitude: RLlib's default
            # value-target clip (10) would cut the value function's loss off
            "vf_clip_param": 1e6,
        },
        "model": {"fcnet_hiddens": [64, 64], "fcnet_activation": "tanh"},
        "env_kwargs": {},
    },
    "sac": {
        "training": {
            "train_batch_size_per_learner": 256,
            "actor_lr": 3e-4,
            "critic_lr": 3e-4,
            "alpha_lr": 3e-4,
            "gamma": 0.99,
            "num_steps_sampled_before_learning_starts": 1000,
            "replay_buffer_config": {"type": "PrioritizedEpisodeReplayBuffer", "capacity": 200_000},
        },
        "model": {"fcnet_hiddens": [256, 256], "fcnet_activation": "relu"},
        "env_kwargs": {},
    },
}


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``override`` merged over ``base`` one level deep per section (``SECTIONS``)."""
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if key not in SECTIONS:
            raise ValueError(f"hyperparams: unknown section {key!r}; sections: {', '.join(SECTIONS)}")
        if not isinstance(value, Mapping):
            raise ValueError(f"hyperparams: section {key!r} must be a JSON object, got {value!r}")
        out[key] = {**out.get(key, {}), **copy.deepcopy(dict(value))}
    return out


def plain_id(env_id: str) -> str:
    """The plain task id of ``env_id`` (``"gimbal_gym:gimbal_gym/X-v0"`` is accepted too); a
    ``ValueError`` naming the tasks otherwise."""
    from gimbal_gym.rllib import ENV_IDS

    plain = env_id[len("gimbal_gym:") :] if env_id.startswith("gimbal_gym:") else env_id
    if plain not in ENV_IDS:
        raise ValueError(f"--env: {env_id!r} is not a gimbal_gym task; available: {', '.join(ENV_IDS)}")
    return plain


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def learning_curve(rows: Sequence[Mapping[str, Any]], png: str, title: str) -> int:
    """The mean episode return of each iteration against env steps sampled; returns the number
    of iterations with a finished episode. With none, the plot says so instead of empty axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = [(r["env_steps"], r["episode_return_mean"]) for r in rows if r["episode_return_mean"] is not None]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    if pts:
        xs, ys = zip(*pts)
        ax.plot(xs, ys, "o-", ms=3, lw=1.5, label="mean return of the episodes finished in the iteration")
        typical = sorted(abs(y) for y in ys)[len(ys) // 2]
        if typical > 0 and max(abs(y) for y in ys) > 100 * typical:
            ax.set_yscale("symlog", linthresh=typical)  # heavy-tailed returns (randomized plants)
        ax.legend()
    steps = rows[-1]["env_steps"] if rows else 0
    empty = None if pts else f"no episode finished in {steps} steps;\nraise --iterations or lower episode_steps"
    finish(fig, ax, png, title, "environment steps sampled", empty)
    return len(pts)


def build_config(
    algo: str, env_id: str, num_env_runners: int, envs_per_runner: int, seed: int, hp: Mapping[str, Any]
) -> Any:
    """The RLlib algorithm config (new API stack) that ``train`` builds: the plain id (after
    ``register_envs()``), the native vector env on every env runner, torch, one local learner."""
    from ray.rllib.algorithms.ppo import PPOConfig  # type: ignore[import-not-found, unused-ignore]
    from ray.rllib.algorithms.sac import SACConfig  # type: ignore[import-not-found, unused-ignore]

    cls = {"ppo": PPOConfig, "sac": SACConfig}[algo]
    return (
        cls()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .framework("torch")
        .environment(env_id, env_config=dict(hp["env_kwargs"]))
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=envs_per_runner,
            gym_env_vectorize_mode="vector_entry_point",
        )
        .learners(num_learners=0)
        .training(**hp["training"])
        .rl_module(model_config=dict(hp["model"]))
        .debugging(seed=seed)
    )


def _vector_env_class(runner: Any) -> str:
    """The class of the vector env an env runner steps, ``module.Class`` (run on the runner)."""
    env = runner.env.unwrapped
    return f"{type(env).__module__}.{type(env).__name__}"


def train(
    algo: str,
    env_id: str,
    iterations: int,
    num_env_runners: int,
    envs_per_runner: int,
    out: str,
    seed: int = 0,
    randomization: str | None = None,
    hyperparams: Mapping[str, Any] | None = None,
    ray_address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Train and write the run directory ``out``; returns the metadata written to meta.json.
    Starts a local Ray (and shuts it down) unless one is running or ``ray_address`` is given."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; available: {', '.join(ALGOS)}")
    for name, value, low in (
        ("--iterations", iterations, 1),
        ("--num-env-runners", num_env_runners, 0),
        ("--envs-per-runner", envs_per_runner, 1),
        ("--seed", seed, 0),
    ):
        if value < low:
            raise ValueError(f"{name} must be >= {low}, got {value}")
    env_id = plain_id(env_id)
    hp = merge(DEFAULTS[algo], hyperparams or {})
    env_kwargs = dict(hp["env_kwargs"])
    if randomization is not None:
        env_kwargs["randomization"] = randomization_value(randomization)
    hp_run = {**hp, "env_kwargs": env_kwargs}

    import gimbal_gym as gg
    import ray  # type: ignore[import-not-found, unused-ignore]  # the rllib extra; main() reports its absence
    from gimbal_gym.rllib import register_envs
    from ray.rllib.utils.metrics import (  # type: ignore[import-not-found, unused-ignore]
        ENV_RUNNER_RESULTS,
        EPISODE_LEN_MEAN,
        EPISODE_RETURN_MEAN,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
        NUM_EPISODES_LIFETIME,
    )
    from tqdm import tqdm

    config = build_config(algo, env_id, num_env_runners, envs_per_runner, seed, hp_run)
    os.makedirs(out, exist_ok=True)
    started = False
    if not ray.is_initialized():
        if ray_address is None:
            # enough CPUs for every env runner (one each) on a small machine: oversubscribed
            # rather than waiting forever for a CPU
            ray.init(num_cpus=max(os.cpu_count() or 1, num_env_runners), include_dashboard=False)
        else:
            ray.init(address=ray_address)
        started = True
    register_envs()  # after ray.init: straight into the cluster's registry
    rows: list[dict[str, Any]] = []
    try:
        algorithm = config.build_algo()
        # what each env runner steps (the route's proof: the native vector env, not a SyncVectorEnv)
        vector_envs = sorted(
            set(algorithm.env_runner_group.foreach_env_runner(_vector_env_class, local_env_runner=num_env_runners == 0))
        )
        t0 = time.perf_counter()
        with tqdm(total=iterations, desc=f"{algo} {env_id}", unit="it", disable=not progress, file=sys.stderr) as bar:
            for i in range(iterations):
                result = algorithm.train()
                runners = result.get(ENV_RUNNER_RESULTS, {})
                rows.append(
                    {
                        "iteration": i + 1,
                        "env_steps": int(
                            result.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, runners.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0))
                        ),
                        "episodes": int(runners.get(NUM_EPISODES_LIFETIME, 0)),
                        "episode_return_mean": _finite(runners.get(EPISODE_RETURN_MEAN)),
                        "episode_len_mean": _finite(runners.get(EPISODE_LEN_MEAN)),
                        "time_s": time.perf_counter() - t0,
                    }
                )
                bar.update(1)
                ret = rows[-1]["episode_return_mean"]
                bar.set_postfix(steps=rows[-1]["env_steps"], ret="n/a" if ret is None else f"{ret:.4g}")
        train_s = time.perf_counter() - t0
        ckpt = os.path.abspath(os.path.join(out, CHECKPOINT))
        if os.path.exists(ckpt):
            shutil.rmtree(ckpt)  # a previous run's, whose files the new checkpoint must not mix with
        algorithm.save_to_path(ckpt)
        algorithm.stop()
    finally:
        if started:
            ray.shutdown()
    steps = rows[-1]["env_steps"] if rows else 0
    meta = {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": meta_env(env_kwargs),
        "randomization": plants_name(randomization, env_kwargs.get("randomization")),
        "seed": seed,
        "iterations": iterations,
        "num_env_runners": num_env_runners,
        "envs_per_runner": envs_per_runner,
        "route": ROUTE,
        "vector_env": vector_envs,
        "timesteps": steps,
        "train_s": train_s,
        "steps_per_s": steps / max(train_s, 1e-9),
        # how the module's actions reach the env (rllib:PATH acts the same way)
        "normalize_actions": bool(config.normalize_actions),
        "clip_actions": bool(config.clip_actions),
        "checkpoint": CHECKPOINT,
        "module": "/".join((CHECKPOINT, *MODULE_PATH)),
        "hyperparams": {**hp_run, "env_kwargs": meta_env(env_kwargs)},
        "ray": ray.__version__,
        "gimbal_gym": gg.__version__,
    }
    atomic.write_json(os.path.join(out, "meta.json"), meta, sort_keys=False)
    atomic.write_json(os.path.join(out, "learning_curve.json"), rows, sort_keys=False)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    atomic.write_text(os.path.join(out, "progress.csv"), buf.getvalue())
    curves = learning_curve(
        rows,
        os.path.join(out, "learning_curve.png"),
        f"RLlib {algo.upper()} on {env_id} ({meta['randomization']} plants)",
    )
    if curves == 0:
        print(
            f"note: no episode finished in {steps} steps, so learning_curve.png has no curve; "
            "raise --iterations or lower episode_steps",
            file=sys.stderr,
        )
    return meta


def meta_env(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` for meta.json: a spec file's text is left out (meta.json's ``randomization``
    names the plants)."""
    return {k: v for k, v in env_kwargs.items() if k != "randomization"}


def main(argv: Sequence[str] | None = None, prog: str = "python -m gimbal_agents.rllib_train") -> int:
    ap = trainer_args.parser(prog, __doc__, ALGOS)
    ap.add_argument(
        "--iterations", type=cli_args.positive_int, required=True, help="training iterations (algo.train())"
    )
    ap.add_argument(
        "--num-env-runners",
        type=cli_args.int_in(0),
        default=1,
        help="remote env runners, one Ray actor (and CPU) each; 0 samples in the driver",
    )
    ap.add_argument(
        "--envs-per-runner", type=cli_args.positive_int, default=16, help="native envs stepped together per env runner"
    )
    ap.add_argument(
        "--out",
        required=True,
        help="the run directory: checkpoint/, meta.json, progress.csv, learning_curve.json, learning_curve.png",
    )
    trainer_args.add_seed(ap)
    trainer_args.add_plants(
        ap, "a JSON file or string merged over the defaults, sections training, model, env_kwargs (default: none)"
    )
    ap.add_argument(
        "--ray-address", default=None, help="a running Ray cluster to join (default: start a local Ray for the run)"
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    cli_args.add_debug(ap)
    args = ap.parse_args(argv)

    def run() -> dict[str, Any]:
        hp = load_json_arg(args.hyperparams, "--hyperparams")
        plain_id(args.env)  # a bad --env fails before Ray starts
        return train(
            args.algo,
            args.env,
            args.iterations,
            args.num_env_runners,
            args.envs_per_runner,
            args.out,
            args.seed,
            args.randomization,
            hp,
            args.ray_address,
            not args.no_progress,
        )

    return trainer_args.run(
        prog,
        args.out,
        run,
        MISSING,
        lambda meta: (
            f"trained {args.algo} on {meta['env_id']} for {meta['iterations']} iterations, {meta['timesteps']} env steps in {meta['train_s']:.1f} s ({meta['steps_per_s']:.0f} steps/s); wrote {os.path.join(args.out, CHECKPOINT)}"
        ),
    )


if __name__ == "__main__":
    sys.exit(cli_args.run_main("python -m gimbal_agents.rllib_train", main))
