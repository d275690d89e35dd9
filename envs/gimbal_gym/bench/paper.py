"""The ``paper`` suite (Sec. IV, Tables II-III, Figs. 15-23): its cases in the paper's order,
the percent decrease with respect to PID, and ``run_suite``, which the other suites and the
experiments run through."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

import gimbal_gym as gg
from gimbal_gym import metrics
from gimbal_gym import reference as refs
from gimbal_gym.policies import BUILTIN

from . import aggregate as _aggregate
from .runners import AXES as AXES
from .runners import DEFINITIONS, Case, Job, Runner, SuiteRunners, load_spec

PAPER_CONTROLLER_ORDER = ("pid+mlp", "adrc", "inverse")
"""The order of the controllers in the paper's Tables II-III."""


def paper_cases() -> list[Case]:
    """The paper suite in the paper's order: Reference Sets 1-5 (3 s each), the tuning pulse
    (two periods, 4 s), the chirp of Fig. 17a (10 s) and the 1 deg @ 5 Hz input of Fig. 17b
    (3 s), which follows the chirp in the paper."""
    cases = [Case(f"set{k}", refs.paper_set(k), 3.0) for k in range(1, 6)]
    cases.append(Case("pulse", refs.tuning_pulse(), 4.0))
    cases.append(Case("chirp", refs.paper_chirp(), 10.0))
    cases.append(Case("fig17b", refs.paper_fig17b(), 3.0))
    return cases


CASE_ORDER = tuple(c.name for c in paper_cases())
"""The paper suite's case names in the paper's order (the order of the tables)."""


def in_case_order(names: Sequence[str]) -> list[str]:
    """``names`` (case names) in the paper's order; names it does not know keep their order after."""
    known = [c for c in CASE_ORDER if c in names]
    return known + [n for n in dict.fromkeys(names) if n not in CASE_ORDER]


def in_paper_controller_order(names: Sequence[str]) -> list[str]:
    """``names`` with the paper's controllers first as Tables II-III list them (PID+NN, ADRC,
    Inverse Model), then the others in the given order."""
    first = [n for n in PAPER_CONTROLLER_ORDER if n in names]
    return first + [n for n in dict.fromkeys(names) if n not in PAPER_CONTROLLER_ORDER]


SUITES: dict[str, Callable[[], list[Case]]] = {"paper": paper_cases}


def improvements(cases: list[dict[str, Any]], controllers: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Percent decrease of the mean-over-seeds errors with respect to PID (positive = better),
    by reference in the paper's order, then axis, then controller as Tables II-III list them
    (PID+NN, ADRC, Inverse Model) followed by the others in the order of ``controllers``
    (default: as they appear in ``cases``)."""
    table: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for c in cases:
        table.setdefault((c["reference"], c["axis"], c["controller"]), []).append(c)
    names = in_paper_controller_order(
        list(controllers) if controllers is not None else [c["controller"] for c in cases]
    )
    out = []
    for ref in in_case_order([c["reference"] for c in cases]):
        for axis in AXES:
            for name in names:
                if name == "pid" or (ref, axis, "pid") not in table or (ref, axis, name) not in table:
                    continue
                base, rows = table[(ref, axis, "pid")], table[(ref, axis, name)]
                if any(r.get("diverged") for r in base + rows):
                    continue

                def pct(k: str) -> float | None:  # None where the PID's error is exactly zero or undefined
                    b = [r[k] for r in base]  # noqa: B023
                    v = [r[k] for r in rows]  # noqa: B023
                    if any(x is None for x in b + v) or float(np.mean(b)) == 0:
                        return None
                    return metrics.percent_decrease(float(np.mean(b)), float(np.mean(v)))

                out.append(
                    {
                        "reference": ref,
                        "axis": axis,
                        "controller": name,
                        "mean_abs_error_pct": pct("mean_abs_error_deg"),
                        "peak_error_pct": pct("peak_error_deg"),
                    }
                )
    return out


def run_suite(
    suite: str = "paper",
    controllers: Sequence[str | Runner] = BUILTIN,
    randomization: str | None = None,
    plant_file: str | None = None,
    seeds: int | Sequence[int] = 1,
    progress: bool = True,
    keep_traces: bool = False,
    cases: Sequence[str] | None = None,
    spec: gg.RandomizationSpec | None = None,
    regime: str = "tuned",
    controller_configs: Mapping[str, Mapping[str, Any]] | None = None,
    workers: int = 1,
    ray_address: str | None = None,
    aggregate: bool = True,
) -> tuple[dict[str, Any], dict[tuple[str, str, int], dict[str, Any]]]:
    """Run the suite; returns the results dict (the results.json content) and the traces.

    ``controllers``: specs (see :func:`controller_factory`) or runners. ``seeds``: a count (seeds
    0..n-1) or the seeds themselves. ``cases``: the names of the cases to run (default all; they
    run and are reported in the paper's order). ``spec`` replaces ``randomization`` /
    ``plant_file`` with a ready spec. ``regime`` ("tuned" or "paper") and
    ``controller_configs`` (``{name: partial configuration}``) build the controllers, see
    :func:`make_runners`; results.json records both (``"regime"``, ``"controller_configs"``: the
    effective configuration of each built-in controller). ``workers`` > 1 or ``ray_address``
    runs the (controller, seed, case) runs in parallel (:func:`gimbal_gym.bench.runners.run_jobs`:
    Ray when installed, else local processes); the results are the serial run's exactly. With
    ``aggregate`` and two seeds or more, results.json gains ``"aggregate"``: IQM, mean, median,
    probabilities of improvement and performance profiles with stratified-bootstrap intervals
    (:mod:`gimbal_gym.bench.aggregate`; needs rliable, the ``benchmark`` extra, and is left out
    without it)."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; available: {', '.join(SUITES)}")
    if regime not in gg.controllers.REGIMES:
        raise ValueError(f"unknown regime {regime!r}; expected {' or '.join(gg.controllers.REGIMES)}")
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not seed_list or any(s < 0 or s >= 2**63 for s in seed_list):
        raise ValueError("--seeds must be >= 1 (and seeds in [0, 2^63))")
    all_cases = SUITES[suite]()
    if cases is not None:
        unknown = sorted(set(cases) - {c.name for c in all_cases})
        if unknown:
            raise ValueError(f"unknown case(s) {', '.join(unknown)}; available: {', '.join(c.name for c in all_cases)}")
        all_cases = [c for c in all_cases if c.name in cases]
    if spec is None:
        spec, described = load_spec(randomization, plant_file)
    else:
        described = {"randomization": "custom"}
    suite_runners = SuiteRunners(controllers, regime, controller_configs)
    runners = suite_runners.runners
    jobs = [Job(name, case, seed) for name in runners for seed in seed_list for case in all_cases]
    rows: list[dict[str, Any]] = []
    traces: dict[tuple[str, str, int], dict[str, Any]] = {}
    for job, job_rows, trace in suite_runners.rows({"main": spec}, jobs, keep_traces, workers, ray_address, progress):
        rows.extend(job_rows)
        if trace is not None:
            traces[(job.case.name, job.controller, job.seed)] = trace
    results = {
        "suite": suite,
        "regime": regime,
        # (the first seed's plant: any seed's is spec.sample(seed), of the spec recorded here)
        "plant": {
            **described,
            "spec": json.loads(spec.to_json()),
            "seeds": len(seed_list),
            "seed_list": seed_list,
            "sample_seed": seed_list[0],
            "sample": spec.sample(seed_list[0]),
        },
        "controllers": list(runners),
        "controller_configs": suite_runners.configs(),
        "controller_sources": suite_runners.sources(),
        "definitions": DEFINITIONS,
        "cases": rows,
        "improvement_vs_pid": improvements(rows, list(runners)),
    }
    if aggregate and len(seed_list) > 1 and _aggregate.unavailable_reason() is None:
        block = _aggregate.aggregate(results)
        if block is not None:
            results["aggregate"] = block
    return results, traces
