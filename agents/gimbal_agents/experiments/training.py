"""The NN compensators the experiments need (Sec. IV), trained with
``gimbal_agents.train_compensator.train`` on the run's plant, one per run of the protocol
(docs/PROTOCOL.md): a member of the admissible set (its PID inside the data rollouts), a noise
seed (the plant's sensor noise and the data set) and a network initialisation. The paper's network
throughout: 2 hidden layers of 20 tanh neurons, Levenberg-Marquardt; the target is the
inverse-forward-inverse residual of Fig. 13.

Recipes:

- ``main``: ``train_compensator``'s default recipe: the paper's training sweep (30 -> 1 deg azimuth,
  15 -> 1 deg elevation, 0.5 -> 5 Hz, 20 s) plus constant-amplitude sweeps at 2, 5, 8 deg, the
  measured residual, the ideal inverse torque of the desired motion as the ``u_d`` input, closed
  loop. Tables II-III, Figs. 16-17, 21-23.
- ``literal``: the paper's text taken literally (``paper_literal=True``: the training sweep only,
  the true residual, the PID's torque as the ``u_d`` input); a variant of Tables II-III.
- ``drawn``: Fig. 13 as drawn: the main recipe's references fed open loop (the ideal inverse torque
  of the reference drives the plant, no controller); a variant of Tables II-III.
- ``example1``: Example 1 (Sec. IV-C, Fig. 24): sines (azimuth) and cosines (elevation) on the line
  ``y = -3x + 14`` (x the frequency in Hz, y the amplitude in deg) at 1, 2, 3 and 4 Hz: 11 deg @ 1 Hz,
  8 deg @ 2 Hz, 5 deg @ 3 Hz (the text's "training input") and 2 deg @ 4 Hz, 10 s each.
- ``example2``: Example 2 (Sec. IV-C): 2 and 3 deg @ 5 Hz, azimuth sines, elevation cosines, 10 s each.

A network is named by its key ``recipe:member:seed:init`` (:func:`key`). Limits, so that the
networks do not depend on the machine's speed: at most ``Recipe.max_iter`` LM iterations
(``--quick``: 10, on every 50th control step instead of every 10th and references half as long);
the training's own early stop, 6 validation checks, applies as well. The wall-time cap
``max_seconds`` (200 s; quick 20 s) only guards against a machine far slower than ours; a training
it stops says so in its ``stop_reason`` (reported).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gimbal_gym as gg

from .context import Context, sine_ref
from .protocol import Member, members

EXAMPLE1_FREQS_HZ = (1.0, 2.0, 3.0, 4.0)
TRAIN_STEPS = 10
"""Progress steps a training counts (a closed-loop run counts one)."""


def example1_line(freq_hz: float) -> float:
    """The orange line of Fig. 24: the amplitude (deg) ``-3 f + 14`` at frequency ``f`` (Hz)."""
    return -3.0 * freq_hz + 14.0


def example1_training_points() -> list[tuple[float, float]]:
    """Example 1's training inputs ``(amplitude deg, frequency Hz)``: our reading of Fig. 24's red
    crosses, points on ``y = -3x + 14`` at 1-4 Hz."""
    return [(example1_line(f), f) for f in EXAMPLE1_FREQS_HZ]


EXAMPLE2_POINTS = ((2.0, 5.0), (3.0, 5.0))
"""Example 2's training inputs ``(amplitude deg, frequency Hz)``."""


@dataclass(frozen=True)
class Recipe:
    """How one network is trained: ``points`` (amplitude deg, frequency Hz) of the training
    references (None: the sweeps), ``duration`` (s) of each reference, ``paper_literal`` (the
    paper's text taken literally), ``rollout`` (``closed_loop`` or ``open_loop``: Fig. 13 as
    drawn) and ``max_iter`` (the LM iterations of a full run; ``--quick``: ``QUICK_MAX_ITER``)."""

    name: str
    description: str
    points: tuple[tuple[float, float], ...] | None
    duration: float = 10.0
    paper_literal: bool = False
    rollout: str = "closed_loop"
    max_iter: int = 50


SWEEPS = "the paper's training sweep plus 2, 5, 8° sweeps"
RECIPES = {
    "main": Recipe("main", f"{SWEEPS}, closed loop", None, max_iter=40),
    "literal": Recipe(
        "literal",
        "the text taken literally: the training sweep, true residual, PID-torque input",
        None,
        paper_literal=True,
        max_iter=200,
    ),
    "drawn": Recipe("drawn", f"Fig. 13 as drawn: {SWEEPS} fed open loop", None, rollout="open_loop", max_iter=40),
    "example1": Recipe(
        "example1", "Example 1: 11@1, 8@2, 5@3, 2@4 deg@Hz (on y = -3x + 14)", tuple(example1_training_points())
    ),
    "example2": Recipe("example2", "Example 2: 2 and 3 deg @ 5 Hz", EXAMPLE2_POINTS),
}
QUICK_MAX_ITER = 10


def settings(quick: bool) -> dict[str, Any]:
    """Training settings: ``decimate`` (keep every n-th control step), ``duration_scale`` (of the
    references), ``max_seconds`` (a wall-time guard per training, s)."""
    if quick:
        return {"decimate": 50, "duration_scale": 0.5, "max_seconds": 20.0}
    return {"decimate": 10, "duration_scale": 1.0, "max_seconds": 200.0}


def key(recipe: str, member: str, seed: int, init: int) -> str:
    """The name of a network: ``recipe:member:seed:init``."""
    return f"{recipe}:{member}:{seed}:{init}"


def parse_key(k: str) -> tuple[str, str, int, int]:
    """``(recipe, member, seed, init)`` of a network's key."""
    recipe, member, seed, init = k.split(":")
    return recipe, member, int(seed), int(init)


@dataclass(frozen=True)
class Trained:
    """A trained network, the input mode it runs with (``nn_input``), the PID it was trained with
    (a partial configuration) and its training's report."""

    mlp: gg.nn.MLP
    nn_input: str
    pid: Mapping[str, Any]
    report: dict[str, Any]

    def config(self) -> dict[str, Any]:
        """The ``pid_mlp`` controller's configuration for it, on the PID it was trained with."""
        import json

        return {"mlp": json.loads(self.mlp.to_json()), "nn_input": self.nn_input, "pid": dict(self.pid)}


def member_named(name: str) -> Member:
    """The member of the admissible set called ``name``."""
    for m in members():
        if m.name == name:
            return m
    raise KeyError(f"no member {name!r} in the shipped calibration")


def train(ctx: Context, k: str) -> Trained:
    """Train the network of key ``k`` on the run's plant."""
    from gimbal_agents.train_compensator import train as train_compensator

    recipe_name, member_name, seed, init = parse_key(k)
    recipe = RECIPES[recipe_name]
    member = member_named(member_name)
    s = settings(ctx.quick)
    references = None if recipe.points is None else [ctx.sine_ref(a, f) for a, f in recipe.points]
    mlp, rep = train_compensator(
        randomization=ctx.spec,  # type: ignore[arg-type]  # a spec is what its data set takes
        seed=seed,
        init_seed=init,
        decimate=s["decimate"],
        progress=False,
        regime="paper",
        controller=member.pid,
        references=references,
        reference_duration=recipe.duration * s["duration_scale"],
        paper_literal=recipe.paper_literal,
        rollout=recipe.rollout,
        max_seconds=s["max_seconds"],
        options={"max_iter": QUICK_MAX_ITER if ctx.quick else recipe.max_iter},
    )
    report = {
        "recipe": recipe.name,
        "description": recipe.description,
        "member": member_name,
        "seed": seed,
        "init": init,
        **{
            k2: rep[k2]
            for k2 in (
                "samples",
                "iterations",
                "best_val_loss",
                "stop_reason",
                "dataset_s",
                "train_s",
                "nn_input",
                "residual",
                "rollout",
            )
        },
    }
    return Trained(mlp, str(rep["nn_input"]), member.pid, report)


def trained(ctx: Context, k: str) -> Trained:
    """The network of key ``k``, trained on first use (``TRAIN_STEPS`` progress steps) unless
    :func:`pretrain` has put it in the run's cache. Its report joins the run's ``"trainings"``."""

    def make() -> Trained:
        out = train(ctx, k)
        ctx.step(TRAIN_STEPS)
        return out

    net: Trained = ctx.shared(f"nn:{k}", make)
    ctx.cache.setdefault("trainings", {}).setdefault(k, net.report)
    return net


def _train_alone(
    spec_json: str, seed: int, quick: bool, elevation: str, k: str
) -> tuple[str, str, dict[str, Any], dict[str, Any]]:
    """Train the network ``k`` in a worker: the network as JSON, its input mode, its PID and its
    training's report (everything by value)."""
    ctx = Context(
        spec=gg.RandomizationSpec.from_json(spec_json),
        seed=seed,
        quick=quick,
        staging="",
        plant_description={},
        elevation=elevation,
    )
    net = train(ctx, k)
    return net.mlp.to_json(), net.nn_input, dict(net.pid), net.report


def pretrain(ctx: Context, keys: Sequence[str], workers: int, ray_address: str | None = None) -> None:
    """Train the networks ``keys`` (those not cached yet) in parallel
    (:func:`gimbal_gym.bench.parallel.map_ordered`) and put them in the run's cache, where
    :func:`trained` finds them; ``TRAIN_STEPS`` progress steps each. Each training depends only on
    the run's spec, its key and ``quick``, so the networks are the ones a serial run trains."""
    from gimbal_gym.bench import parallel

    todo = [k for k in dict.fromkeys(keys) if f"nn:{k}" not in ctx.cache]
    fn = functools.partial(_train_alone, ctx.spec.to_json(), ctx.seed, ctx.quick, ctx.elevation)
    for k, (mlp, nn_input, pid, report) in zip(
        todo, parallel.map_ordered(fn, todo, workers, ray_address, ctx.step), strict=True
    ):
        ctx.cache[f"nn:{k}"] = Trained(gg.nn.MLP.from_json(mlp), nn_input, pid, report)


def pid_nn(ctx: Context, k: str) -> gg.controllers.Controller:
    """PID + NN (Fig. 14): the network of key ``k`` on the PID it was trained with."""
    return gg.controllers.Controller("pid_mlp", trained(ctx, k).config(), "paper")


__all__ = [
    "RECIPES",
    "TRAIN_STEPS",
    "Recipe",
    "Trained",
    "example1_line",
    "example1_training_points",
    "key",
    "parse_key",
    "pid_nn",
    "pretrain",
    "sine_ref",
    "trained",
]
