"""Aggregates of the paper suite over its runs, as Agarwal et al. (NeurIPS 2021) report RL results:
the interquartile mean (IQM), mean and median with stratified-bootstrap 95% confidence intervals,
the probability of improvement of each controller over each other one, and performance profiles,
computed with ``rliable`` (the ``benchmark`` extra: ``pip install 'gimbal-gym[benchmark]'``).

**The score.** A run is one controller on one reference case (a *task*: reference and axis) and
one plant (a *seed* of ``--seeds``). Its score is its ``mean_abs_error_deg`` divided by the
baseline's (``pid`` when it runs, else the first controller) on the same reference, axis and
plant: 1 is the baseline, lower is better, 0.56 is the paper's "44% decrease". A run that
diverged scores +inf (an infinite error); an estimate that is then infinite or undefined is
written as null. A task whose baseline diverged (or tracked exactly) on some plant has no
normalisation and is left out, and named in ``left_out``.

**The estimators** (``rliable.metrics``, over the ``(seeds, tasks)`` score matrix of a
controller): IQM, the mean of the middle 50% of all scores; mean and median, of the per-task
mean scores; the probability of improvement ``P(x < y)``, the Mann-Whitney probability that a
run of ``x`` has the lower score than a run of ``y`` on the same task, averaged over the tasks
(``rliable.metrics.probability_of_improvement`` on the negated scores; :func:`probability_of_improvement`
is the same estimator, vectorized); the performance profile, the fraction of all runs whose score
is below ``tau``. The confidence intervals are ``rliable``'s stratified bootstrap (the seeds
resampled within each task, percentile intervals) with :data:`REPS` replications, and with a fixed
seed (:data:`BOOTSTRAP_SEED`, the same for every controller and pair: common random numbers), so
that results.json is the same bytes on every run, serial or parallel.

**How many seeds a claim needs.** The intervals resample the seeds, so they say nothing with one
seed (the block is left out) and are too narrow with few: the percentile bootstrap of n runs
spreads like a standard deviation scaled by ``sqrt((n - 1) / n)`` (71% of it at n = 2, 89% at
n = 5, 95% at n = 10) and has just ``C(2n - 1, n)`` distinct resamples per task (3 at n = 2, 126
at n = 5). Use ``--seeds 5`` (:data:`LEAST_SEEDS_FOR_A_CLAIM`) or more before reading the
intervals, 10 for a claim in a paper; claim that ``x`` improves on ``y`` only where the interval
of ``P(x < y)`` lies above 0.5, and that it differs from the baseline only where its IQM's
interval excludes 1. The seeds sample plants only as far as ``--randomization`` varies them: the
``paper`` preset's plant is fixed, so its seeds repeat one run and the intervals have zero width
(a claim about the paper's plant, not about plants); a claim about plants needs ``wide`` (or a
spec of your own).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

METRIC_KEY = "mean_abs_error_deg"
"""The per-run metric that the score normalises (see the module docstring)."""

BASELINE = "pid"
"""The controller that the scores are relative to, where it runs (else the first controller)."""

REPS = 2000
"""Bootstrap replications per interval."""

CONFIDENCE = 0.95
"""The coverage of the intervals (``ci95``)."""

BOOTSTRAP_SEED = 0
"""The seed of numpy's global generator, which rliable's bootstrap draws from, for every interval
(the generator's state before is restored after)."""

PROFILE_POINTS = 61
"""Thresholds ``tau`` of the performance profile (geometric, spanning the finite scores and 1)."""

LEAST_SEEDS_FOR_A_CLAIM = 5
"""Below this many seeds the report says that the intervals are too narrow to support a claim."""


def unavailable_reason() -> str | None:
    """Why the aggregates cannot be computed here (``None`` when they can): rliable missing or
    broken (its dependency ``arch`` < 8 needs pandas < 3, which the ``benchmark`` extra pins)."""
    try:
        import rliable.library  # type: ignore[import-untyped, unused-ignore]  # noqa: F401
    except Exception as e:  # noqa: BLE001 - an import that fails for any reason is the reason
        return f"rliable is not usable ({type(e).__name__}: {e}); pip install 'gimbal-gym[benchmark]'"
    return None


def baseline_of(controllers: Sequence[str]) -> str:
    """The controller the scores are relative to: :data:`BASELINE` if it runs, else the first."""
    if not controllers:
        raise ValueError("no controllers to aggregate")
    return BASELINE if BASELINE in controllers else controllers[0]


def metric_definition(baseline: str, metric: str = METRIC_KEY) -> str:
    """The ``metric`` line of the block: the score's name and definition."""
    return (
        f"normalised {metric}: a run's {metric} divided by {baseline}'s on the same reference, axis and plant "
        f"(seed); 1 = {baseline}, lower is better; a diverged run scores +inf"
    )


def score_matrices(
    rows: Sequence[Mapping[str, Any]],
    controllers: Sequence[str],
    baseline: str,
    metric: str = METRIC_KEY,
) -> tuple[list[str], list[int], dict[str, np.ndarray], list[str]]:
    """The scores of every controller as a ``(seeds, tasks)`` float64 matrix (the runs of
    results.json's ``cases``), with the tasks (``"reference/axis"``, in the order of ``rows``),
    the seeds (sorted) and the tasks left out (with why). Raises ``ValueError`` where a
    (controller, seed, task) run is missing or given twice."""
    seeds = sorted({int(r["seed"]) for r in rows})
    refs = list(dict.fromkeys(r["reference"] for r in rows))
    axes = list(dict.fromkeys(r["axis"] for r in rows))
    cell: dict[tuple[str, str, str, int], float] = {}
    for r in rows:
        key = (r["controller"], r["reference"], r["axis"], int(r["seed"]))
        if key in cell:
            raise ValueError(f"run {key} is given twice")
        v = r.get(metric)
        cell[key] = math.inf if (r.get("diverged") or v is None) else float(v)
    tasks, left_out, cols = [], [], []
    for ref in refs:
        for axis in axes:
            keys = [(n, ref, axis, s) for n in controllers for s in seeds]
            missing = [k for k in keys if k not in cell]
            if missing and len(missing) == len(keys):
                continue  # this reference was not run on this axis
            if missing:
                raise ValueError(f"the runs {missing[:3]} are missing (a run per controller, seed and task is needed)")
            base = np.array([cell[(baseline, ref, axis, s)] for s in seeds])
            if not np.all(np.isfinite(base) & (base > 0)):
                left_out.append(f"{ref}/{axis}: {baseline} diverged or tracked exactly on a plant (no normalisation)")
                continue
            tasks.append(f"{ref}/{axis}")
            cols.append((ref, axis, base))
    scores = {
        n: np.array(
            [[cell[(n, ref, axis, s)] / base[i] for ref, axis, base in cols] for i, s in enumerate(seeds)]
        ).reshape(len(seeds), len(cols))
        for n in controllers
    }
    return tasks, seeds, scores, left_out


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """``P(X > Y)`` averaged over the tasks, for ``(runs, tasks)`` matrices (runs may differ):
    per task the Mann-Whitney U of ``x`` over ``y`` divided by ``runs_x * runs_y`` (ties count
    one half; 0.5 where the two columns are equal). The estimator of
    ``rliable.metrics.probability_of_improvement``, vectorized over runs and tasks."""
    x = np.asarray(scores_x, dtype=np.float64)
    y = np.asarray(scores_y, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 2 or x.shape[1] != y.shape[1] or x.shape[1] == 0:
        raise ValueError(f"scores must be (runs, tasks) with the same tasks, got {x.shape} and {y.shape}")
    gt = (x[:, None, :] > y[None, :, :]).sum(axis=(0, 1))
    eq = (x[:, None, :] == y[None, :, :]).sum(axis=(0, 1))
    p = (gt + 0.5 * eq) / (x.shape[0] * y.shape[0])
    same = np.array([np.array_equal(x[:, t], y[:, t]) for t in range(x.shape[1])])
    p[same] = 0.5
    return float(np.mean(p))


def bootstrap(
    data: np.ndarray | list[np.ndarray], func: Callable[..., Any], reps: int = REPS, seed: int = BOOTSTRAP_SEED
) -> tuple[np.ndarray, np.ndarray]:
    """rliable's stratified bootstrap (``rliable.library.get_interval_estimates``, percentile
    intervals of :data:`CONFIDENCE`) of ``func`` over ``data``, a ``(runs, tasks)`` matrix or a
    list of them (resampled independently): the point estimate and the ``(2, ...)`` interval.
    numpy's global generator, which rliable draws from, is seeded with ``seed`` and restored
    after. Infinite scores (diverged runs) make some bootstrap estimates NaN (inf - inf); those
    are written as null, so numpy's warning is muted."""
    from rliable import library as rly  # type: ignore[import-untyped, unused-ignore]

    state = np.random.get_state()
    try:
        np.random.seed(seed)
        with np.errstate(invalid="ignore"):
            point, ci = rly.get_interval_estimates({"k": data}, func, reps=reps, confidence_interval_size=CONFIDENCE)
    finally:
        np.random.set_state(state)
    return np.asarray(point["k"], dtype=np.float64), np.asarray(ci["k"], dtype=np.float64).reshape(2, -1)


def _num(v: Any) -> float | None:
    """A finite float, or ``None`` (JSON has no infinity or NaN)."""
    f = float(v)
    return f if math.isfinite(f) else None


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean of every score: the mean of the middle half after
    ``floor(n / 4)`` are cut from each end (``rliable.metrics.aggregate_iqm``, i.e.
    ``scipy.stats.trim_mean(scores, 0.25, axis=None)``, without scipy's per-call overhead)."""
    flat = np.sort(np.asarray(scores, dtype=np.float64), axis=None)
    cut = int(0.25 * flat.size)
    return float(np.mean(flat[cut : flat.size - cut]))


def estimates(scores: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The estimates of one controller's ``(runs, tasks)`` scores, as one vector (one bootstrap
    draws them all): IQM, mean and median (rliable's: of the per-task means), then the
    performance profile at each ``tau``, the fraction of all scores below it (rliable's score
    distribution of the negated scores at ``-tau``)."""
    task_means = np.mean(scores, axis=0)
    head = [iqm(scores), float(np.mean(task_means)), float(np.median(task_means))]
    profile = np.mean(scores.reshape(-1, 1) < np.asarray(tau).reshape(1, -1), axis=0)
    return np.concatenate([head, profile])


def _interval(ci: np.ndarray, k: int = 0) -> list[float | None]:
    """``[lo, hi]`` of estimate ``k`` from a ``(2, ...)`` interval array."""
    return [_num(ci[0, k]), _num(ci[1, k])]


def tau_grid(scores: Mapping[str, np.ndarray], points: int = PROFILE_POINTS) -> np.ndarray:
    """The thresholds of the performance profile: ``points`` geometric steps from below the
    least positive finite score (and 1) to above the largest finite one (and 1)."""
    finite = np.concatenate([s[np.isfinite(s)].ravel() for s in scores.values()] + [np.array([1.0])])
    positive = finite[finite > 0]
    lo = min(float(positive.min()), 1.0) / 1.25
    hi = max(float(finite.max()), 1.0) * 1.25
    return np.geomspace(lo, hi, points)


def left_out_tasks(results: Mapping[str, Any], metric: str = METRIC_KEY) -> list[str]:
    """The tasks (with why) that an aggregate of ``results`` leaves out: where the baseline
    diverged, or tracked exactly, on some plant (``aggregate`` gives ``None`` when that is
    every task)."""
    controllers = list(results["controllers"])
    return score_matrices(results["cases"], controllers, baseline_of(controllers), metric)[3]


def aggregate(
    results: Mapping[str, Any],
    reps: int = REPS,
    seed: int = BOOTSTRAP_SEED,
    metric: str = METRIC_KEY,
    profile_points: int = PROFILE_POINTS,
) -> dict[str, Any] | None:
    """The ``aggregate`` block of a paper-suite results dict (its ``cases`` and ``controllers``),
    or ``None`` with one seed or no task left to aggregate. Needs rliable
    (:func:`unavailable_reason`). The schema: ``metric`` (the score's definition), ``baseline``,
    ``lower_is_better``, ``tasks``, ``seeds``, ``left_out``, ``bootstrap`` (how the intervals
    were drawn), ``controllers: {NAME: {iqm, mean, median, ci95, mean_ci95, median_ci95, runs,
    diverged}}`` (``ci95`` is the IQM's), ``probability_of_improvement: [{x, y, p, ci95}]`` (every
    pair once: ``x`` each controller, the baseline first, ``y`` each one before it; ``p`` is
    ``P(x < y)``, x's score the lower) and ``performance_profile: {tau, fraction_below: {NAME:
    [...]}, ci95: {NAME: [[lo...], [hi...]]}}``."""
    if reps < 1:
        raise ValueError(f"reps must be >= 1, got {reps}")
    controllers = list(results["controllers"])
    baseline = baseline_of(controllers)
    tasks, seeds, scores, left_out = score_matrices(results["cases"], controllers, baseline, metric)
    if len(seeds) < 2 or not tasks:
        return None
    order = [baseline, *[n for n in controllers if n != baseline]]
    tau = tau_grid(scores, profile_points)
    out: dict[str, Any] = {
        "metric": metric_definition(baseline, metric),
        "baseline": baseline,
        "lower_is_better": True,
        "tasks": tasks,
        "seeds": seeds,
        "left_out": left_out,
        "bootstrap": {
            "method": "stratified: the seeds resampled within each task; percentile intervals",
            "reps": reps,
            "seed": seed,
            "confidence": CONFIDENCE,
            "library": f"rliable {_version('rliable')}",
        },
        "controllers": {},
        "probability_of_improvement": [],
    }
    profile: dict[str, Any] = {"tau": [float(t) for t in tau], "fraction_below": {}, "ci95": {}}
    for n in order:
        s = scores[n]
        p, c = bootstrap(s, functools.partial(estimates, tau=tau), reps, seed)
        out["controllers"][n] = {
            "iqm": _num(p[0]),
            "mean": _num(p[1]),
            "median": _num(p[2]),
            "ci95": _interval(c, 0),
            "mean_ci95": _interval(c, 1),
            "median_ci95": _interval(c, 2),
            "runs": int(s.size),
            "diverged": int(np.sum(~np.isfinite(s))),
        }
        profile["fraction_below"][n] = [float(v) for v in p[3:]]
        profile["ci95"][n] = [[float(v) for v in row[3:]] for row in c]
    for i, x in enumerate(order):
        for y in order[:i]:
            pair = [-scores[x], -scores[y]]  # P(-x > -y): x's score the lower
            p, c = bootstrap(pair, probability_of_improvement, reps, seed)
            out["probability_of_improvement"].append({"x": x, "y": y, "p": _num(p.item()), "ci95": _interval(c)})
    out["performance_profile"] = profile
    return out


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"


def _fmt_ci(ci: Sequence[float | None]) -> str:
    return f"[{_fmt(ci[0])}, {_fmt(ci[1])}]"


def markdown(agg: Mapping[str, Any]) -> str:
    """The block as markdown: the estimates per controller, the probabilities of improvement,
    and what the number of seeds supports."""
    n, b = len(agg["seeds"]), agg["baseline"]
    lines = [
        f"\n**Aggregate over {n} seeds x {len(agg['tasks'])} tasks (rliable; IQM, mean, median with "
        f"{round(100 * agg['bootstrap']['confidence'])}% stratified-bootstrap intervals)**\n",
        f"score: {agg['metric']}\n",
        "| controller | IQM [95% CI] | mean [95% CI] | median [95% CI] | diverged runs |",
        "|---|---|---|---|---|",
    ]
    for name, c in agg["controllers"].items():
        lines.append(
            f"| {name} | {_fmt(c['iqm'])} {_fmt_ci(c['ci95'])} | {_fmt(c['mean'])} {_fmt_ci(c['mean_ci95'])} "
            f"| {_fmt(c['median'])} {_fmt_ci(c['median_ci95'])} | {c['diverged']} of {c['runs']} |"
        )
    if agg["probability_of_improvement"]:
        lines += [
            "\n**Probability of improvement: P(x < y), a run of x with the lower score than one of y**\n",
            "| x | y | P(x < y) [95% CI] |",
            "|---|---|---|",
        ]
        lines += [
            f"| {r['x']} | {r['y']} | {_fmt(r['p'])} {_fmt_ci(r['ci95'])} |" for r in agg["probability_of_improvement"]
        ]
    for why in agg["left_out"]:
        lines.append(f"left out: {why}")
    if n < LEAST_SEEDS_FOR_A_CLAIM:
        lines.append(
            f"note: {n} seeds: bootstrap intervals over so few runs are too narrow to support a claim; "
            f"use --seeds {LEAST_SEEDS_FOR_A_CLAIM} or more (10 for a claim in a paper)"
        )
    # (the baseline's scores are 1 by definition: its interval has zero width on any plants)
    widths = [
        c["ci95"][1] - c["ci95"][0]
        for name, c in agg["controllers"].items()
        if name != agg["baseline"] and None not in c["ci95"]
    ]
    if widths and max(widths) == 0 and n > 1:
        lines.append(
            "note: every interval has zero width: the seeds repeat one plant (a fixed randomization such as "
            "'paper'); a claim about plants needs --randomization wide or a spec of your own"
        )
    lines.append(
        f"claims: x improves on y where the interval of P(x < y) lies above 0.5; x differs from {b} "
        "where its IQM's interval excludes 1"
    )
    return "\n".join(lines)


def write_plots(results: Mapping[str, Any], out: str) -> list[str]:
    """``performance_profile.png`` in ``out`` (written atomically): per controller the fraction
    of runs whose score is below ``tau``, with its 95% band, against ``tau`` (log scale); none
    without an aggregate block. Returns the paths written."""
    agg = results.get("aggregate")
    if not agg:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gimbal_gym import atomic

    prof = agg["performance_profile"]
    tau = np.asarray(prof["tau"])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, frac in prof["fraction_below"].items():
        lo, hi = prof["ci95"][name]
        (line,) = ax.plot(tau, frac, lw=1.5, label=name)
        ax.fill_between(tau, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
    ax.axvline(1.0, color="gray", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(f"tau: {agg['metric'].split(':')[0]} ({agg['baseline']} = 1)")
    ax.set_ylabel("fraction of runs with score < tau")
    ax.set_title(
        f"Performance profile over {len(agg['seeds'])} seeds x {len(agg['tasks'])} tasks (95% stratified-bootstrap bands)"
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path = os.path.join(out, "performance_profile.png")
    atomic.save_figure(fig, path)
    return [path]
