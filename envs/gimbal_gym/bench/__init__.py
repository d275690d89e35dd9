"""The benchmark suites for any controller or policy: ``paper`` (Sec. IV, Tables II-III, Figs.
15-23), ``robustness`` (held-out plants and parameter sweeps, :mod:`gimbal_gym.bench.robustness`) and
``throughput``, and the measurement tools beside them (``gimbal-gym bench server-load``, ``soak``,
``parallel``, ``rollout-hash``, ``step-loop``; :data:`gimbal_gym.bench.cli.TOOLS`): the one home of
the project's Python-level benchmarks.

    gimbal-gym bench --suite paper --controllers pid,adrc,inverse --out results/
    gimbal-gym bench --suite paper --regime paper --controller-config pid=my_pid.json --out results/
    gimbal-gym bench --suite paper --controllers pid,sb3:runs/ppo/model.zip,py:my_pkg.policies:Policy --out out/
    python -m gimbal_gym.bench --controllers pid,adrc --randomization wide --seeds 5 --out out/

Controllers (``--controllers``, comma-separated; :mod:`gimbal_gym.policies`): ``pid``, ``adrc``,
``inverse``, ``pid+mlp:PATH`` (the MLP compensator's JSON weights), ``sb3:PATH`` (a saved
Stable-Baselines3 model), ``rllib:PATH`` (an RLlib checkpoint, e.g. the run directory of
``gimbal_agents.rllib_train``) and ``py:MODULE:CALLABLE`` (your own policy). All of them run through
the same runner interface on the same references and sampled plants. ``--regime tuned|paper``
(default ``tuned``) picks the presets of the built-in controllers and the PID inside a policy's
Compensation-v0 (:mod:`gimbal_gym.controllers`); ``--controller-config NAME=FILE.json``
(repeatable) merges a partial configuration over the preset of the controller NAME (for
``pid+mlp``, and for a policy's environment, the PID's configuration).

Cases of ``paper``, in the paper's order: Reference Sets 1-5 (5 deg azimuth sine and 5 deg
elevation cosine at 1..5 Hz, 3 s), the tuning pulse (+-3 deg, 2 s, 50%; two periods), the
bandwidth chirp (1 deg, 0 -> 20 Hz in 10 s; Fig. 17a) and ``fig17b`` (1 deg @ 5 Hz, azimuth sine
and elevation cosine, 3 s; Fig. 17b); ``--cases`` selects some. Every case runs on the plant
sampled from ``--randomization`` (default ``paper``: the nominal gimbal with Eqns 18-19, as in
the paper's simulations) for each seed. ``--plant FILE`` sets the nominal plant
(:mod:`gimbal_gym.plantfile`): a ``gg.Params`` JSON replaces the gimbal's parameters only; a full
plant JSON (as ``gg.randomize.sample`` returns it) replaces the whole nominal plant, and then the
default randomization is ``none`` (the file's plant exactly; a randomization given with it acts
on top of the file, and the run notes the fields of the file it replaces).

Metrics per case, controller, seed and axis (``results.json``'s ``"definitions"`` repeats them):
errors are ``reference - response`` in degrees over the whole run; ``peak_error_deg`` of a
reference with jumps (pulse, steps) leaves out a short window after each jump
(:func:`gimbal_gym.metrics.peak_outside_edges`); sine cases carry ``reached_amplitude_deg``
(``max |response|`` for ``t >= 1/f``); the chirp carries ``bandwidth_hz`` (the lowest -3 dB
crossing, null when the gain never falls below 70.7%). Writes ``results.json`` and PNG plots to
``--out`` (each file atomically: a failed run leaves earlier files intact) and prints markdown
tables like Tables II-III (percent decrease with respect to PID; positive = better). A run whose
simulation diverges is recorded with ``"diverged": true`` and null metrics. ``--workers N``
(``--ray-address ADDRESS`` for a Ray cluster) runs the independent runs in parallel
(:mod:`~gimbal_gym.bench.parallel`), with the serial run's outputs byte for byte.

The package: :mod:`~gimbal_gym.bench.runners` (cases, specs, runners, one run and its metrics,
the runs of a study), the backend of ``--workers`` (:mod:`~gimbal_gym.bench.parallel`), one
module per suite (:mod:`~gimbal_gym.bench.paper`, :mod:`~gimbal_gym.bench.robustness`,
:mod:`~gimbal_gym.bench.throughput`), :mod:`~gimbal_gym.bench.report` (the paper suite's tables
and plots), :mod:`~gimbal_gym.bench.markdown` (the benchmarks' markdown tables),
:mod:`~gimbal_gym.bench.aggregate` (rliable's aggregates over the seeds, with how many seeds a claim
needs), one module per tool (:mod:`~gimbal_gym.bench.server_load`, :mod:`~gimbal_gym.bench.soak`,
:mod:`~gimbal_gym.bench.parallel_speedup`, :mod:`~gimbal_gym.bench.rollout_hash`,
:mod:`~gimbal_gym.bench.step_loop`) and :mod:`~gimbal_gym.bench.cli` (``gimbal-gym bench``). The names below are the
package's public interface; they are re-exported from those modules.
"""

from __future__ import annotations

from . import aggregate, paper, report, robustness, runners, throughput
from .cli import CONTROLLER_HELP, OTHER_SUITES, main, parse_controller_configs
from .paper import (
    CASE_ORDER,
    PAPER_CONTROLLER_ORDER,
    SUITES,
    improvements,
    in_case_order,
    in_paper_controller_order,
    paper_cases,
    run_suite,
)
from .report import (
    PAPER_TABLES,
    RESPONSE_PLOTS,
    cells_note,
    header,
    markdown_tables,
    paper_comparison,
    save_figure,
    write_plots,
)
from .report import _fmt_bandwidth as _fmt_bandwidth
from .runners import (
    AXES,
    DEFINITIONS,
    HELDOUT_SEED,
    METRIC_KEYS,
    Case,
    Runner,
    case_metrics,
    controller_factory,
    controller_name,
    diverged_metrics,
    effective_configs,
    heldout_seeds,
    load_spec,
    make_runners,
    run_case,
)
from .throughput import run_throughput, throughput_table

__all__ = [
    "AXES",
    "CASE_ORDER",
    "CONTROLLER_HELP",
    "DEFINITIONS",
    "HELDOUT_SEED",
    "METRIC_KEYS",
    "OTHER_SUITES",
    "PAPER_CONTROLLER_ORDER",
    "PAPER_TABLES",
    "RESPONSE_PLOTS",
    "SUITES",
    "Case",
    "Runner",
    "aggregate",
    "case_metrics",
    "cells_note",
    "controller_factory",
    "controller_name",
    "diverged_metrics",
    "effective_configs",
    "header",
    "heldout_seeds",
    "improvements",
    "in_case_order",
    "in_paper_controller_order",
    "load_spec",
    "main",
    "make_runners",
    "markdown_tables",
    "paper",
    "paper_cases",
    "paper_comparison",
    "parse_controller_configs",
    "report",
    "robustness",
    "run_case",
    "run_suite",
    "run_throughput",
    "runners",
    "save_figure",
    "throughput",
    "throughput_table",
    "write_plots",
]
