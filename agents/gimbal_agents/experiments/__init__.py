"""The paper's experiments, regenerated on the simulated plant by ``gimbal-gym reproduce``
(:mod:`gimbal_agents.reproduce`) under the reproduction protocol (docs/PROTOCOL.md,
:mod:`.protocol`): one module per group of experiments, in the paper's order.

- :mod:`.model`: Fig. 7 (inverse and forward models agree; energy) and Sec. III-B's open-loop observation.
- :mod:`.identification`: Table I and Fig. 12 (Eqn 14's identification, Figs. 10-12).
- :mod:`.responses`: Figs. 15 and 20 (the pulse responses), Figs. 21-22 (every controller on Sets 1 and 5).
- :mod:`.compensation`: Figs. 16, 17(a), 17(b) and Fig. 17's motor current.
- :mod:`.comparison`: Tables II-III and Fig. 23.
- :mod:`.adrc_study`: the ADRC retuned per reference set.
- :mod:`.examples`: Figs. 24-28 (the hardware examples, simulated).
- :mod:`.inverse_model`: Fig. 29 (the simple against the detailed inverse model).
- :mod:`.sensitivity`: the elevation reference's sensitivity (the protocol's fixed choice).
- :mod:`.runs`: the protocol's runs every item reads; :mod:`.training`: the NN compensators;
  :mod:`.report`: report.md and reproduce.json.

This package sits at the top of the stack, in gimbal_agents: it drives ``gimbal_gym`` (controllers,
metrics) and the rest of ``gimbal_agents`` (training, identification), and nothing else imports it.
``gimbal-gym reproduce`` reaches it through gimbal_agents' entry point (:mod:`gimbal_agents.cli`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import adrc_study, comparison, compensation, examples, identification, inverse_model, model, responses
from .context import Context
from .outcome import Outcome
from .runs import main_network_keys
from .training import TRAIN_STEPS, key


@dataclass(frozen=True)
class Item:
    """One reproduced item: ``id`` (fig7, table2, ...), a title, where the paper has it, the
    progress steps it takes when the items run in order, the function that runs it, and the
    networks it uses (a function of the run's context giving :func:`.training.key`'s; ``--workers``
    trains them in parallel before the items run)."""

    id: str
    title: str
    source: str
    steps: int
    run: Callable[[Context], Outcome]
    trainings: Callable[[Context], list[str]] = lambda ctx: []


def _main(ctx: Context) -> list[str]:
    return main_network_keys(ctx)


def _example(recipe: str, inits: bool = True) -> Callable[[Context], list[str]]:
    def keys(ctx: Context) -> list[str]:
        return [key(recipe, m, s, i) for m, s, i in examples.example_runs(ctx, inits)]

    return keys


def _variants(ctx: Context) -> list[str]:
    from .runs import nn_runs

    m, s, i = nn_runs(ctx)[0]
    return [*_main(ctx), key("literal", m, s, i), key("drawn", m, s, i)]


ITEMS: tuple[Item, ...] = (
    Item(
        "fig7", "M_amz from the inverse and the forward model (2° @ 4 Hz); energy", "Sec. II, Figs. 6-7", 2, model.fig7
    ),
    Item("sec3b", "Open-loop ideal-inverse torques on the real plant", "Sec. III-B, Figs. 9, 11", 2, model.sec3b),
    Item(
        "table1",
        "Disturbance coefficients per data set, and the conclusion",
        "Sec. III-B, Table I",
        1,
        identification.table1,
    ),
    Item(
        "fig12", "Coefficients of (1) and (2) applied to data set (1)", "Sec. III-B, Fig. 12", 1, identification.fig12
    ),
    Item("fig15", "The PID's response to the tuning pulse", "Sec. IV-A, Fig. 15", 1, responses.fig15),
    Item(
        "fig16", "5° @ 1 Hz azimuth: PID and PID + NN", "Sec. IV-A, Fig. 16", TRAIN_STEPS + 4, compensation.fig16, _main
    ),
    Item("fig17a", "1° chirp 0 → 20 Hz in 10 s, azimuth", "Sec. IV-A, Fig. 17(a)", 2, compensation.fig17a, _main),
    Item("fig17b", "1° @ 5 Hz, azimuth", "Sec. IV-A, Fig. 17(b)", 1, compensation.fig17b, _main),
    Item(
        "fig17_current",
        "Motor current against the drive's limit",
        "Sec. IV-A, Fig. 17",
        1,
        compensation.fig17_current,
        _main,
    ),
    Item("fig20", "The ADRC's response to the tuning pulse", "Sec. IV-B, Fig. 20", 1, responses.fig20),
    Item("fig21", "Every controller on Reference Set 1", "Sec. IV-B, Fig. 21", 1, responses.fig21, _main),
    Item("fig22", "Every controller on Reference Set 5", "Sec. IV-B, Fig. 22", 1, responses.fig22, _main),
    Item(
        "table2",
        "Percent decrease wrt. PID, Reference Set 1 (azimuth)",
        "Sec. IV-B, Table II",
        3,
        comparison.table2,
        _variants,
    ),
    Item(
        "table3",
        "Percent decrease wrt. PID, Reference Set 5 (azimuth)",
        "Sec. IV-B, Table III",
        1,
        comparison.table3,
        _variants,
    ),
    Item("fig23", "Mean and peak errors over Reference Sets 1-5", "Sec. IV-B, Fig. 23", 1, comparison.fig23, _main),
    Item(
        "adrc_retuning",
        "The ADRC retuned for each reference set",
        "Sec. IV-B, Fig. 23's remark",
        5,
        adrc_study.adrc_retuning,
    ),
    Item(
        "fig24",
        "Example 1: PID + NN over an amplitude x frequency grid",
        "Sec. IV-C, Fig. 24",
        TRAIN_STEPS + 2,
        examples.fig24,
        _example("example1"),
    ),
    Item(
        "fig25",
        "Example 1: the training input 5° @ 3 Hz, azimuth",
        "Sec. IV-C, Fig. 25",
        1,
        examples.fig25,
        _example("example1"),
    ),
    Item(
        "fig26",
        "Example 1: 6° @ 2 Hz, azimuth and elevation",
        "Sec. IV-C, Fig. 26",
        1,
        examples.fig26,
        _example("example1"),
    ),
    Item("fig27", "Example 2: the 2° chirp, elevation (PID)", "Sec. IV-C, Fig. 27", 1, examples.fig27),
    Item(
        "fig28",
        "Example 2: 2° @ 5 Hz elevation cosine",
        "Sec. IV-C, Fig. 28",
        TRAIN_STEPS + 1,
        examples.fig28,
        _example("example2", False),
    ),
    Item(
        "fig29",
        "Elevation errors of NNs of the simple and the detailed inverse model",
        "Sec. IV-D, Fig. 29",
        2 * TRAIN_STEPS + 1,
        inverse_model.fig29,
    ),
)

IDS = tuple(i.id for i in ITEMS)

__all__ = ["IDS", "ITEMS", "Context", "Item", "Outcome"]
