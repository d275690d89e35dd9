"""What every suite runs on: the cases (a reference and a duration), the randomization spec and
nominal plant (``load_spec``), the runners of the controllers and policies (``make_runners``, on
:mod:`gimbal_gym.policies`), one run (``run_case``) and its per-axis metrics (``case_metrics``,
``DEFINITIONS``), and the runs of a suite, serial or in parallel (``Job``, ``run_jobs``, on
:mod:`gimbal_gym.bench.parallel`; ``SuiteRunners``: the controllers' runners, their configurations
and the rows of their runs, for ``run_suite`` and ``run_robustness``)."""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys
import uuid
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import gimbal_gym as gg
from gimbal_gym import metrics
from gimbal_gym import reference as refs
from gimbal_gym.plantfile import apply_plant_file, load_plant_file
from gimbal_gym.policies import (
    PID_MLP,
    ControllerRunner,
    PolicyRunner,
    RunDiverged,
    load_runner,
    runner_name,
    runner_names,
)

from . import parallel

AXES = ("azimuth", "elevation")
Runner = ControllerRunner | PolicyRunner

DEFINITIONS = {
    "error": "reference - response per axis, deg, over every sample of the run (t = dt, 2 dt, ..., duration)",
    "peak_error_deg": (
        "max |error|; for a reference with jumps (pulse, steps) the samples from each jump until the error "
        "first crosses zero after it (the response reaching the new level), at most "
        f"{metrics.EDGE_WINDOW_MAX_S} s, are left out"
    ),
    "reached_amplitude_deg": (
        "sine and cosine cases: max |response| over t >= 1/f s (after the first reference period), deg"
    ),
    "bandwidth_hz": (
        "chirp: the lowest frequency at which the response / reference gain (one-cycle windows) is below 1/sqrt(2), "
        "interpolated; null when it is not reached within the chirp"
    ),
    "phase_lag_deg": (
        "sine and cosine cases: mean phase lag of the response over the later half of the run's two-cycle windows, deg"
    ),
    "effort_rms_nm": "RMS of the applied torque, N m",
    "saturated_fraction": (
        "fraction of the samples at the drive's limits: the applied torque within 0.1% of the torque limit, "
        "or the drive limiting the command by its voltage or current limit (the step info `saturated`)"
    ),
}


@dataclass(frozen=True)
class Case:
    """One reference case of a suite: ``reference`` per axis, ``duration`` in s."""

    name: str
    reference: dict[str, Any]
    duration: float


HELDOUT_SEED = 900_000
"""The first seed of the held-out plants, the same everywhere (the robustness suite, the
compensator study): plant ``k`` of ``n`` is the one sampled for ``(HELDOUT_SEED + k, 0, 0)``. No
training front end uses these seeds by default."""


def heldout_seeds(n: int) -> list[int]:
    """The seeds of ``n`` held-out plants: ``HELDOUT_SEED, HELDOUT_SEED + 1, ...``."""
    return [HELDOUT_SEED + k for k in range(n)]


# The runner of a controller spec (one of gimbal_gym.policies.KINDS) and its short name in
# tables: see gimbal_gym.policies.
controller_factory = load_runner
controller_name = runner_name


def _progress(total: int, enabled: bool):
    """A bar on stderr counting runs: off when not ``enabled`` (``--no-progress``) and when
    stderr is not a terminal (tqdm's ``disable=None``)."""
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc="bench", unit="run", disable=None if enabled else True, file=sys.stderr)
    except ImportError:  # pragma: no cover - tqdm is a dependency

        class _Null:
            def update(self, n: int = 1) -> None: ...
            def close(self) -> None: ...

        return _Null()


def load_spec(randomization: str | None, plant_file: str | None) -> tuple[gg.RandomizationSpec, dict[str, Any]]:
    """The randomization spec (preset name or spec JSON file) with the nominal plant of
    ``plant_file`` (:func:`gimbal_gym.plantfile.apply_plant_file`), and its JSON-able
    description (``"randomization"``, and for a plant file ``"plant_file"``, ``"plant_file_kind"``,
    ``"params"``, ``"spec_replaces"``).

    The default randomization is ``paper``, except for a full plant file (one with any of
    ``disturbance``, ``base_motion``, ``sensors``, ``actuator``, ``options``): then it is ``none``,
    so that the runs see the file's plant exactly. A randomization given with a full plant file
    acts on top of it; ``"spec_replaces"`` lists the file's fields its groups replace. Raises
    ``ValueError`` naming a bad preset or file."""
    kind = load_plant_file(plant_file)[1] if plant_file else None
    name = randomization or ("none" if kind == "plant" else "paper")
    if os.path.isfile(name):
        try:
            with open(name, encoding="utf-8") as f:
                spec = gg.RandomizationSpec.from_json(f.read())
        except UnicodeDecodeError as e:
            raise ValueError(f"randomization file {name!r}: cannot be read ({e})") from None
        described: dict[str, Any] = {"randomization": os.path.basename(name)}
    else:
        spec = gg.RandomizationSpec.preset(name)
        described = {"randomization": name}
    if plant_file:
        spec, about = apply_plant_file(spec, plant_file)
        described.update(about)
    return spec, described


def make_runners(
    controllers: Sequence[str | Runner],
    regime: str = "tuned",
    controller_configs: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, Runner]:
    """The runners of ``controllers`` (specs or ready runners) by name, built-in controllers from
    ``regime``'s preset with ``controller_configs[name]`` (a partial configuration) merged over
    it; for ``pid+mlp`` that configuration is its PID's (``{"pid": config}`` is what is merged),
    for a policy the PID inside its environment. Raises ``ValueError`` for a configuration of a
    controller not in ``controllers`` or of a ready runner, a name given twice, and a bad
    configuration (naming the controller and the key)."""
    configs = dict(controller_configs or {})
    names = table_names(controllers)
    for n in configs:
        if n not in names:
            raise ValueError(f"controller config for {n!r}: not one of the controllers ({', '.join(names) or 'none'})")
    runners: dict[str, Runner] = {}
    specs = [c.strip() if isinstance(c, str) else None for c in controllers]
    for k, (c, name) in enumerate(zip(controllers, names)):
        if name in runners:
            other = specs[names.index(name)]
            files = isinstance(c, str) and ":" in name and other is not None and other != specs[k]
            raise ValueError(
                f"controller {name!r} given twice" + (" (two files of one name: rename one)" if files else "")
            )
        cfg = configs.get(name)
        if cfg is not None and not isinstance(cfg, Mapping):
            raise ValueError(f"controller config for {name!r}: must be a JSON object, got {type(cfg).__name__}")
        if not isinstance(c, str):
            if cfg is not None:
                raise ValueError(f"controller config for {name!r}: a ready runner takes no configuration")
            runners[name] = c
            continue
        runners[name] = _load_named(c, name, regime, cfg)
    if not runners:
        raise ValueError("no controllers given")
    return runners


def _load_named(spec: str, name: str, regime: str, cfg: Mapping[str, Any] | None) -> Runner:
    """The runner of ``spec`` named ``name``, with ``cfg`` (its partial configuration; for
    ``pid+mlp`` its PID's) merged over ``regime``'s preset."""
    user = None if cfg is None else ({"pid": dict(cfg)} if spec.strip().startswith(PID_MLP.prefix) else dict(cfg))
    try:
        return load_runner(spec, regime=regime, config=user, name=name)
    except gg.InvalidConfigError as e:
        if cfg is None:
            raise
        raise ValueError(f"controller config for {name!r}: {e}") from e


def table_names(controllers: Sequence[str | Runner]) -> list[str]:
    """The names of ``controllers`` (specs or ready runners) in tables and results.json: a ready
    runner's own, a spec's :func:`gimbal_gym.policies.runner_names` (``pid+mlp``, or
    ``pid+mlp:wide`` and ``pid+mlp:one`` for two compensator files run together)."""
    named = runner_names([c if isinstance(c, str) else None for c in controllers])
    return [n if n is not None else c.name for n, c in zip(named, controllers)]  # type: ignore[union-attr]


def controller_sources(controllers: Sequence[str | Runner]) -> dict[str, dict[str, Any]]:
    """What each controller given as a spec was made from, by name (results.json's
    ``controller_sources``): ``{"spec": the spec as given}``, and for a spec naming a file (a
    compensator, an SB3 model, a ``py:`` module) its ``"sha256"``, so that runs of two
    checkpoints can be told apart; ready runners have none."""
    out: dict[str, dict[str, Any]] = {}
    for name, c in zip(table_names(controllers), controllers):
        if not isinstance(c, str):
            continue
        entry: dict[str, Any] = {"spec": c.strip()}
        path = _spec_file(c)
        if path is not None and os.path.isfile(path):
            with open(path, "rb") as f:
                entry["sha256"] = hashlib.sha256(f.read()).hexdigest()
        out[name] = entry
    return out


def _spec_file(spec: str) -> str | None:
    """The file a spec names (``pid+mlp:PATH``, ``sb3:PATH``, ``py:FILE.py:NAME``; an RLlib
    run is a directory), or None."""
    parts = _spec_path(spec)
    return None if parts is None or parts[0] == "rllib:" else parts[1]


def _spec_path(spec: str) -> tuple[str, str, str] | None:
    """``spec`` split about the path it names, ``(head, path, tail)`` with ``head + path + tail``
    the stripped spec (``sb3:PATH``, ``rllib:PATH``, ``pid+mlp:PATH``, ``py:FILE.py:NAME``), or
    None for a spec that names no path."""
    s = spec.strip()
    for prefix in ("sb3:", "rllib:", "pid+mlp:"):
        if s.startswith(prefix):
            return prefix, s[len(prefix) :], ""
    module, sep, attr = s[3:].rpartition(":")
    return ("py:", module, f":{attr}") if s.startswith("py:") and sep and module.endswith(".py") else None


def effective_configs(runners: Mapping[str, Runner]) -> dict[str, Any]:
    """The configuration each built-in controller runs with (``runner.controller.config``: the
    regime's preset with any given configuration merged), by name; ``pid+mlp`` without its
    ``"mlp"`` weights (they are the file its spec names). Policies have none here."""
    out: dict[str, Any] = {}
    for name, r in runners.items():
        if isinstance(r, ControllerRunner):
            out[name] = {k: v for k, v in dict(r.controller.config).items() if k != "mlp"}
    return out


def run_case(
    runner: Runner | gg.controllers.Controller, case: Case, spec: gg.RandomizationSpec, seed: int
) -> dict[str, Any]:
    """Run one case on the plant ``spec`` samples for ``seed`` with a runner (or a bare
    ``gg.controllers.Controller``); returns the trace arrays (raises ``RunDiverged`` when the
    simulation diverges)."""
    if isinstance(runner, gg.controllers.Controller):
        c = runner
        runner = ControllerRunner("controller", lambda: c)
    return runner.run(case.reference, case.duration, spec, seed)


METRIC_KEYS = (
    "mean_abs_error_deg",
    "peak_error_deg",
    "rms_error_deg",
    "reached_amplitude_deg",
    "bandwidth_hz",
    "phase_lag_deg",
    "effort_rms_nm",
    "saturated_fraction",
)


def diverged_metrics() -> list[dict[str, Any]]:
    """The rows of a run that diverged: no metrics (null in JSON), ``diverged`` set."""
    return [{"axis": axis, **{k: None for k in METRIC_KEYS}, "diverged": True} for axis in AXES]


def _limited(trace: dict[str, Any], i: int, torque_limit: float) -> np.ndarray:
    """Axis ``i``'s samples at the drive's limits: the applied torque at ``torque_limit`` (within
    0.1%; a controller that clamps its own command there), or the drive's flag (``saturated``:
    its voltage or current limit cut the command, where the torque can stay below the limit)."""
    at_limit = np.abs(trace["torque"][:, i]) >= 0.999 * torque_limit
    drive = trace.get("saturated")
    return at_limit if drive is None else at_limit | np.asarray(drive, dtype=bool)[:, i]


def case_metrics(case: Case, trace: dict[str, Any], torque_limit: Sequence[float]) -> list[dict[str, Any]]:
    """Per-axis metrics of one run (see ``DEFINITIONS``): errors in deg, effort in N m,
    ``reached_amplitude_deg`` for sines and cosines, ``bandwidth_hz`` for chirps (``None``: not
    reached), the peak of a reference with jumps outside the windows after the jumps."""
    out = []
    t = np.ascontiguousarray(trace["t"])
    for i, axis in enumerate(AXES):
        ref = case.reference[axis]
        y = np.ascontiguousarray(trace["state"][:, 2 * i])
        err = np.degrees(trace["reference"][:, i, 0] - y)
        m = metrics.tracking(np.ascontiguousarray(err))
        jumps = refs.edges(ref, case.duration)
        row: dict[str, Any] = {
            "axis": axis,
            "mean_abs_error_deg": m["mean_abs"],
            "peak_error_deg": metrics.peak_outside_edges(t, err, jumps) if jumps else m["peak"],
            "rms_error_deg": m["rms"],
            "reached_amplitude_deg": None,
            "bandwidth_hz": None,
            "phase_lag_deg": None,
            "effort_rms_nm": float(np.sqrt(np.mean(trace["torque"][:, i] ** 2))),
            "saturated_fraction": float(np.mean(_limited(trace, i, torque_limit[i]))),
        }
        if ref["kind"] in ("sine", "cosine"):
            row["reached_amplitude_deg"] = metrics.reached_amplitude(t, np.degrees(y), float(ref["freq_hz"]))
        if ref["kind"] in ("sine", "cosine", "chirp", "sweep"):
            fr = metrics.frequency_response(t, y, ref, cycles=2.0 if ref["kind"] != "chirp" else 1.0)
            if ref["kind"] == "chirp":
                row["bandwidth_hz"] = fr["bandwidth_hz"]
            elif len(fr["lag_deg"]):
                row["phase_lag_deg"] = float(np.mean(fr["lag_deg"][len(fr["lag_deg"]) // 2 :]))
        out.append(row)
    return out


@dataclass(frozen=True)
class Job:
    """One run of a suite: the runner named ``controller`` on ``case``, on the plant that the spec
    named ``spec`` samples for ``seed``."""

    controller: str
    case: Case
    seed: int
    spec: str = "main"


Outcome = tuple[list[dict[str, Any]], dict[str, Any] | None]
"""What a run gives the suite: its per-axis metrics (``diverged_metrics()`` for a run that
diverged) and its trace (None: not kept, or diverged)."""


def run_one(runner: Runner, case: Case, spec: gg.RandomizationSpec, seed: int, keep_trace: bool) -> Outcome:
    """One run and its metrics (a diverged run gives ``diverged_metrics()`` and no trace)."""
    try:
        trace = run_case(runner, case, spec, seed)
        ms = case_metrics(case, trace, runner.torque_limit)
    except RunDiverged:
        return diverged_metrics(), None
    return ms, trace if keep_trace else None


def _run_here(
    runners: Mapping[str, Runner], specs: Mapping[str, gg.RandomizationSpec], keep: bool, job: Job
) -> Outcome:
    return run_one(runners[job.controller], job.case, specs[job.spec], job.seed, keep)


def runner_sources(
    controllers: Sequence[str | Runner],
    regime: str = "tuned",
    controller_configs: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, tuple[str, str, dict[str, Any] | None]]:
    """How a worker rebuilds each runner given as a spec: ``{name: (spec, regime, its
    configuration or None)}`` (ready runners have none). File paths in the specs are made
    absolute: a worker's working directory need not be this one."""
    configs = dict(controller_configs or {})
    out: dict[str, tuple[str, str, dict[str, Any] | None]] = {}
    for c, name in zip(controllers, table_names(controllers)):
        if isinstance(c, str):
            cfg = configs.get(name)
            out[name] = (_absolute(c), regime, None if cfg is None else dict(cfg))
    return out


def _absolute(spec: str) -> str:
    """``spec`` with its file path absolute (:func:`_spec_path`)."""
    parts = _spec_path(spec)
    return spec.strip() if parts is None else parts[0] + os.path.abspath(parts[1]) + parts[2]


@dataclass(frozen=True)
class _Shipped:
    """What the workers of a study need, by value: each runner (pickled, or its spec to rebuild
    it from: a policy's model is loaded in the worker), the specs as JSON, whether traces come
    back. ``token`` names the study, so that a worker decodes it once."""

    token: str
    runners: dict[str, tuple[str, Any]]
    specs: dict[str, str]
    keep: bool


_DECODED: dict[str, tuple[dict[str, Runner], dict[str, gg.RandomizationSpec]]] = {}


def _decode(shipped: _Shipped) -> tuple[dict[str, Runner], dict[str, gg.RandomizationSpec]]:
    got = _DECODED.get(shipped.token)
    if got is None:
        runners: dict[str, Runner] = {}
        for name, (how, what) in shipped.runners.items():
            if how == "pickle":
                runners[name] = pickle.loads(what)
            else:
                spec, regime, cfg = what
                runners[name] = _load_named(spec, name, regime, cfg)
        specs = {k: gg.RandomizationSpec.from_json(v) for k, v in shipped.specs.items()}
        _DECODED.clear()  # one study at a time per worker
        got = _DECODED[shipped.token] = (runners, specs)
    return got


def _run_shipped(shipped: _Shipped, job: Job) -> Outcome:
    runners, specs = _decode(shipped)
    return run_one(runners[job.controller], job.case, specs[job.spec], job.seed, shipped.keep)


def _ship(
    runners: Mapping[str, Runner],
    specs: Mapping[str, gg.RandomizationSpec],
    keep: bool,
    sources: Mapping[str, tuple[str, str, dict[str, Any] | None]],
) -> _Shipped:
    """The study by value. A Rust controller's runner is pickled (a ``pid+mlp`` carries its
    weights: no file is needed on the worker); a policy given as a spec is rebuilt from it in the
    worker (``sb3:PATH`` and ``py:FILE.py`` paths must exist there), a ready one pickled. Raises
    ``ValueError`` naming a runner that cannot be sent."""
    out: dict[str, tuple[str, Any]] = {}
    for name, r in runners.items():
        if not isinstance(r, ControllerRunner) and name in sources:
            out[name] = ("spec", sources[name])
            continue
        try:
            out[name] = ("pickle", pickle.dumps(r))
        except Exception as e:  # noqa: BLE001 - whatever pickle raises for a user's object
            if name not in sources:
                raise ValueError(
                    f"controller {name!r} cannot be sent to a worker ({type(e).__name__}: {e}); give it as a spec or run with --workers 1"
                ) from None
            out[name] = ("spec", sources[name])
    return _Shipped(uuid.uuid4().hex, out, {k: v.to_json() for k, v in specs.items()}, keep)


def run_jobs(
    runners: Mapping[str, Runner],
    specs: Mapping[str, gg.RandomizationSpec],
    jobs: Sequence[Job],
    keep_traces: bool = False,
    workers: int = 1,
    ray_address: str | None = None,
    progress: bool = True,
    sources: Mapping[str, tuple[str, str, dict[str, Any] | None]] | None = None,
) -> Iterator[Outcome]:
    """The outcome of each job, in the order of ``jobs`` (see :func:`run_one`): in this process
    (``workers == 1``, no ``ray_address``) or on ``workers`` Ray workers or local processes
    (:func:`gimbal_gym.bench.parallel.map_ordered`; ``sources`` from :func:`runner_sources`).
    A progress bar on stderr counts the runs as they finish. The outcomes do not depend on the
    backend: each run is a function of its runner, case, spec and seed."""
    kind = parallel.backend(workers, ray_address)
    if kind == "serial":
        fn: Any = functools.partial(_run_here, runners, specs, keep_traces)
    else:
        fn = functools.partial(_run_shipped, _ship(runners, specs, keep_traces, sources or {}))
    bar = _progress(len(jobs), progress)
    try:
        yield from parallel.map_ordered(fn, jobs, workers, ray_address, bar.update)
    finally:
        bar.close()


class SuiteRunners:
    """The runners of a suite's ``controllers`` by name (:func:`make_runners`), the configuration
    each built-in one runs with (:func:`effective_configs`) and the rows of their runs
    (:func:`run_jobs`, with the :func:`runner_sources` a worker rebuilds them from)."""

    def __init__(
        self,
        controllers: Sequence[str | Runner],
        regime: str = "tuned",
        controller_configs: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> None:
        self.runners = make_runners(controllers, regime, controller_configs)
        self._made_from = (controllers, regime, controller_configs)

    def configs(self) -> dict[str, Any]:
        """:func:`effective_configs` of the runners."""
        return effective_configs(self.runners)

    def sources(self) -> dict[str, dict[str, Any]]:
        """:func:`controller_sources` of the controllers."""
        return controller_sources(self._made_from[0])

    def rows(
        self,
        specs: Mapping[str, gg.RandomizationSpec],
        jobs: Sequence[Job],
        keep_traces: bool,
        workers: int,
        ray_address: str | None,
        progress: bool,
    ) -> Iterator[tuple[Job, list[dict[str, Any]], dict[str, Any] | None]]:
        """Each of ``jobs`` run (:func:`run_jobs`), in their order, with its rows (``reference``,
        ``controller``, ``seed`` and one axis's metrics each) and its trace (``None`` unless
        ``keep_traces``)."""
        outcomes = run_jobs(
            self.runners, specs, jobs, keep_traces, workers, ray_address, progress, runner_sources(*self._made_from)
        )
        for job, (ms, trace) in zip(jobs, outcomes, strict=True):
            yield (
                job,
                [{"reference": job.case.name, "controller": job.controller, "seed": job.seed, **m} for m in ms],
                trace,
            )
