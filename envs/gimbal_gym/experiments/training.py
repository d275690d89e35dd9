"""The NN compensators the experiments need (Sec. IV), trained once per run and regime.

Recipes (the paper's network: 2 hidden layers of 20 tanh neurons, Levenberg-Marquardt; the target
is the measured inverse-forward-inverse residual of Fig. 13; the data come from Compensation-v0
rollouts on the run's plant with the regime's PID inside):

- ``main``: the paper's training sweep (30 -> 1 deg azimuth, 15 -> 1 deg elevation, 0.5 -> 5 Hz)
  plus constant-amplitude sweeps at 2, 5, 8 deg (``train_compensator``'s default recipe), the
  proposed inverse model (Sec. II). Figs. 16-17, 23, Tables II-III, Fig. 29's "proposed".
- ``simple``: the same with the simple inverse model (decoupled rotating inertias; Fig. 29).
- ``example1``: Example 1 (Sec. IV-C, Fig. 24): sines (azimuth) and cosines (elevation) on the line
  ``y = -3x + 14`` (x the frequency in Hz, y the amplitude in deg) at 1, 2, 3 and 4 Hz: 11 deg @ 1 Hz,
  8 deg @ 2 Hz, 5 deg @ 3 Hz (the text's "training input") and 2 deg @ 4 Hz.
- ``example2``: Example 2 (Sec. IV-C): 2 and 3 deg @ 5 Hz, azimuth sines, elevation cosines.

``--quick`` trains on fewer samples (every 50th control step instead of every 10th, shorter
references) for at most 10 LM iterations.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

import gimbal_gym as gg

from .context import Context, sine_ref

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
    references, or None for the paper's training sweep plus coverage sweeps; ``duration`` (s) of
    each reference; ``inverse_model`` ``"proposed"`` or ``"simple"``."""

    name: str
    description: str
    points: tuple[tuple[float, float], ...] | None
    duration: float
    inverse_model: str = "proposed"


RECIPES = {
    "main": Recipe("main", "the paper's training sweep plus 2, 5, 8 deg sweeps, proposed inverse model", None, 20.0),
    "simple": Recipe(
        "simple", "the paper's training sweep plus 2, 5, 8 deg sweeps, simple inverse model", None, 20.0, "simple"
    ),
    "example1": Recipe(
        "example1", "Example 1: 11@1, 8@2, 5@3, 2@4 deg@Hz (on y = -3x + 14)", tuple(example1_training_points()), 10.0
    ),
    "example2": Recipe("example2", "Example 2: 2 and 3 deg @ 5 Hz", EXAMPLE2_POINTS, 10.0),
}


def settings(quick: bool) -> dict[str, Any]:
    """Training settings: ``decimate`` (keep every n-th control step), ``duration_scale`` (of the
    references), ``max_iter`` (LM iterations; None: the default 100 with early stopping)."""
    if quick:
        return {"decimate": 50, "duration_scale": 0.5, "max_iter": 10}
    return {"decimate": 10, "duration_scale": 1.0, "max_iter": None}


def train(ctx: Context, recipe: Recipe, regime: str) -> tuple[gg.nn.MLP, dict[str, Any]]:
    """Train ``recipe``'s network for ``regime`` on the run's plant; returns it and a small report."""
    s = settings(ctx.quick)
    duration = recipe.duration * s["duration_scale"]
    t0 = time.perf_counter()
    if recipe.points is None:
        x, y = gg.nn.dataset(
            randomization=ctx.spec,
            seed=ctx.seed,
            duration=duration,
            residual="measured",
            inverse_model=recipe.inverse_model,
            decimate=s["decimate"],
            coverage_deg=[2.0, 5.0, 8.0],
        )
    else:
        parts = [
            gg.nn.dataset(
                randomization=ctx.spec,
                seed=ctx.seed,
                duration=duration,
                residual="measured",
                inverse_model=recipe.inverse_model,
                decimate=s["decimate"],
                coverage_deg=[],
                reference=sine_ref(a, f),
            )
            for a, f in recipe.points
        ]
        x, y = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    t_data = time.perf_counter() - t0
    options = {} if s["max_iter"] is None else {"max_iter": s["max_iter"]}
    mlp, rep = gg.nn.train(
        gg.nn.MLP([6, 20, 20, 2], seed=ctx.seed),
        np.ascontiguousarray(x),
        np.ascontiguousarray(y),
        method="lm",
        options=options,
    )
    return mlp, {
        "recipe": recipe.name,
        "regime": regime,
        "samples": int(x.shape[0]),
        "iterations": len(rep["history"]),
        "best_val_loss": float(rep["best_val_loss"]),
        "stop_reason": rep["stop_reason"],
        "dataset_s": t_data,
        "train_s": time.perf_counter() - t0 - t_data,
    }


def network(ctx: Context, recipe: str, regime: str) -> gg.nn.MLP:
    """The network of ``recipe`` for ``regime``, trained on first use (``TRAIN_STEPS`` progress steps)."""

    def make() -> tuple[gg.nn.MLP, dict[str, Any]]:
        out = train(ctx, RECIPES[recipe], regime)
        ctx.step(TRAIN_STEPS)
        return out

    mlp, report = ctx.shared(f"nn:{recipe}:{regime}", make)
    ctx.cache.setdefault("trainings", {})[f"{recipe}:{regime}"] = report
    return mlp


def pid_nn(ctx: Context, recipe: str, regime: str) -> gg.controllers.Controller:
    """PID + NN (Fig. 14): the regime's PID with ``recipe``'s network for that regime."""
    return ctx.controller("pid_mlp", regime, network(ctx, recipe, regime))
