"""The paper's experiments, regenerated on the simulated plant by ``gimbal-gym reproduce``
(:mod:`gimbal_agents.reproduce`): one module per group of experiments, in the paper's order.

- :mod:`.model`: Fig. 7 (inverse and forward models agree) and Sec. III-B's open-loop observation.
- :mod:`.identification`: Table I and Fig. 12 (Eqn 14's identification, Figs. 10-12).
- :mod:`.compensation`: Figs. 16, 17(a), 17(b) (PID against PID + NN).
- :mod:`.comparison`: Tables II-III and Fig. 23 (PID, PID + NN, ADRC, Inverse Model on Sets 1-5).
- :mod:`.examples`: Figs. 24-28 (the hardware examples, simulated).
- :mod:`.inverse_model`: Fig. 29 (simple against proposed inverse model).
- :mod:`.training`: the NN compensators those need; :mod:`.report`: report.md and reproduce.json.

This package sits at the top of the stack, in gimbal_agents: it drives ``gimbal_gym`` (controllers,
benchmark suite) and the rest of ``gimbal_agents`` (training, identification), and nothing else
imports it. ``gimbal-gym reproduce`` reaches it through gimbal_agents' entry point
(:mod:`gimbal_agents.cli`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import comparison, compensation, examples, identification, inverse_model, model
from .context import Context
from .outcome import Outcome
from .training import TRAIN_STEPS


@dataclass(frozen=True)
class Item:
    """One reproduced item: ``id`` (fig7, table2, ...), a title, where the paper has it, the
    progress steps it takes when the items run in order, the function that runs it, and the
    networks it uses (``"recipe:regime"`` of :mod:`.training`; ``--workers`` trains them in
    parallel before the items run, a test checks the list against what the item uses)."""

    id: str
    title: str
    source: str
    steps: int
    run: Callable[[Context], Outcome]
    trainings: tuple[str, ...] = ()


def _both(*recipes: str) -> tuple[str, ...]:
    """The networks of ``recipes`` in both regimes, the paper regime first."""
    return tuple(f"{r}:{regime}" for r in recipes for regime in ("paper", "tuned"))


_LITERAL = ("literal:paper",)


ITEMS: tuple[Item, ...] = (
    Item("fig7", "M_amz from the inverse and the forward model (2° @ 4 Hz)", "Sec. II, Figs. 6-7", 2, model.fig7),
    Item("sec3b", "Open-loop ideal-inverse torques on the real plant", "Sec. III-B, Fig. 9", 2, model.sec3b),
    Item(
        "table1",
        "Disturbance coefficients k1_a, k37_a per data set",
        "Sec. III-B, Table I, Fig. 11",
        1,
        identification.table1,
    ),
    Item(
        "fig12", "Coefficients of (1) and (2) applied to data set (1)", "Sec. III-B, Fig. 12", 1, identification.fig12
    ),
    Item(
        "fig16",
        "5° @ 1 Hz azimuth: PID and PID + NN",
        "Sec. IV-A, Fig. 16",
        2 * TRAIN_STEPS + 4,
        compensation.fig16,
        _both("main"),
    ),
    Item(
        "fig17a", "1° chirp 0 → 20 Hz in 10 s, azimuth", "Sec. IV-A, Fig. 17(a)", 4, compensation.fig17a, _both("main")
    ),
    Item(
        "fig17b",
        "1° @ 5 Hz, azimuth",
        "Sec. IV-A, Fig. 17(b)",
        TRAIN_STEPS + 5,
        compensation.fig17b,
        _both("main") + _LITERAL,
    ),
    Item(
        "table2",
        "Percent decrease wrt. PID, Reference Set 1 (azimuth)",
        "Sec. IV-B, Table II",
        3,
        comparison.table2,
        _both("main") + _LITERAL,
    ),
    Item(
        "table3",
        "Percent decrease wrt. PID, Reference Set 5 (azimuth)",
        "Sec. IV-B, Table III",
        1,
        comparison.table3,
        _both("main") + _LITERAL,
    ),
    Item(
        "fig23",
        "Mean and peak azimuth errors over Reference Sets 1-5",
        "Sec. IV-B, Fig. 23",
        1,
        comparison.fig23,
        _both("main"),
    ),
    Item(
        "fig24",
        "Example 1: PID + NN's improvement over an amplitude x frequency grid",
        "Sec. IV-C, Fig. 24",
        2 * TRAIN_STEPS + 2,
        examples.fig24,
        _both("example1", "main"),
    ),
    Item(
        "fig25",
        "Example 1: the training input 5° @ 3 Hz, azimuth",
        "Sec. IV-C, Fig. 25",
        2,
        examples.fig25,
        _both("example1"),
    ),
    Item(
        "fig26",
        "Example 1: 6° @ 2 Hz, azimuth and elevation",
        "Sec. IV-C, Fig. 26",
        2,
        examples.fig26,
        _both("example1"),
    ),
    Item(
        "fig27",
        "Example 2: the 2° chirp, elevation (PID)",
        "Sec. IV-C, Fig. 27",
        2 * TRAIN_STEPS + 2,
        examples.fig27,
        _both("example2"),
    ),
    Item(
        "fig28",
        "Example 2: 2° @ 5 Hz elevation cosine",
        "Sec. IV-C, Fig. 28",
        4,
        examples.fig28,
        _both("example2", "main"),
    ),
    Item(
        "fig29",
        "Elevation errors of NNs trained with the simple and the proposed inverse model",
        "Sec. IV-D, Fig. 29",
        2 * TRAIN_STEPS + 2,
        inverse_model.fig29,
        _both("simple", "main"),
    ),
)

IDS = tuple(i.id for i in ITEMS)

__all__ = ["IDS", "ITEMS", "Context", "Item", "Outcome"]
