"""The benchmark suites for any controller or policy: ``paper`` (Sec. IV, Tables II-III, Figs.
15-23), ``robustness`` (held-out plants and parameter sweeps, :mod:`gimbal_gym.robustness`) and
``throughput``.

    gimbal-gym bench --suite paper --controllers pid,adrc,inverse --out results/
    gimbal-gym bench --suite paper --regime paper --controller-config pid=my_pid.json --out results/
    gimbal-gym bench --suite paper --controllers pid,sb3:runs/ppo/model.zip,py:my_pkg.policies:Policy --out out/
    python -m gimbal_gym.bench --controllers pid,adrc --randomization wide --seeds 5 --out out/

Controllers (``--controllers``, comma-separated; :mod:`gimbal_gym.policies`): ``pid``, ``adrc``,
``inverse``, ``pid+mlp:PATH`` (the MLP compensator's JSON weights), ``sb3:PATH`` (a saved
Stable-Baselines3 model) and ``py:MODULE:CALLABLE`` (your own policy). All of them run through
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
simulation diverges is recorded with ``"diverged": true`` and null metrics.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import gimbal_gym as gg
from gimbal_gym import atomic, metrics
from gimbal_gym import reference as refs
from gimbal_gym._args import positive_float
from gimbal_gym.plantfile import apply_plant_file, load_plant_file
from gimbal_gym.policies import BUILTIN, ControllerRunner, PolicyRunner, RunDiverged, load_runner, runner_name

AXES = ("azimuth", "elevation")
CONTROLLER_HELP = "comma-separated: pid, adrc, inverse, pid+mlp:PATH (MLP weights), sb3:PATH (SB3 model.zip), py:MODULE:CALLABLE (your policy)"
PAPER_CONTROLLER_ORDER = ("pid+mlp", "adrc", "inverse")
"""The order of the controllers in the paper's Tables II-III."""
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
    "saturated_fraction": "fraction of the samples at the torque limit (within 0.1%)",
}


@dataclass(frozen=True)
class Case:
    """One reference case of a suite: ``reference`` per axis, ``duration`` in s."""

    name: str
    reference: dict[str, Any]
    duration: float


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
OTHER_SUITES = ("robustness", "throughput")


def throughput(
    num_envs: Sequence[int] = (1, 16, 256, 4096),
    threads: Sequence[int] = (1, 2),
    seconds: float = 1.0,
    sync_max_envs: int = 4096,
) -> list[dict[str, Any]]:
    """Env-steps/s of Compensation-v0 with ``randomization="paper"``: the native vector env, the
    raw Rust loop (no Python) and gymnasium's ``SyncVectorEnv`` over single envs, all measured
    in this process, one after the other."""
    import time

    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be finite and > 0, got {seconds!r}")

    import gymnasium as gym

    from gimbal_gym._core import raw_throughput
    from gimbal_gym._task import task_config
    from gimbal_gym.vector import CompensationVectorEnv

    cfg = task_config("compensation", "paper")
    rows: list[dict[str, Any]] = []

    def timed(step: Callable[[], Any], n: int) -> float:
        step()  # warm up
        steps, t0 = 0, time.perf_counter()
        while True:
            step()
            steps += 1
            el = time.perf_counter() - t0
            if el >= seconds and steps >= 3:
                return steps * n / el

    for n in num_envs:
        for t in threads:
            v = CompensationVectorEnv(num_envs=n, num_threads=t, copy=False, randomization="paper")
            v.reset(seed=0)
            a = np.zeros((n, 2))
            rows.append(
                {
                    "impl": "native_vector_env",
                    "num_envs": n,
                    "threads": t,
                    "env_steps_per_s": timed(lambda v=v, a=a: v.step(a), n),
                }
            )
            steps = max(3, int(200_000 / n))
            rows.append(
                {"impl": "raw_rust", "num_envs": n, "threads": t, "env_steps_per_s": raw_throughput(cfg, n, t, steps)}
            )
        if n <= sync_max_envs:
            sv = gym.vector.SyncVectorEnv(
                [lambda: gym.make("gimbal_gym/Compensation-v0", randomization="paper") for _ in range(n)]
            )
            sv.reset(seed=0)
            sa = np.zeros((n, 2), np.float32)
            rows.append(
                {
                    "impl": "gymnasium_sync_vector_env",
                    "num_envs": n,
                    "threads": 1,
                    "env_steps_per_s": timed(lambda sv=sv, sa=sa: sv.step(sa), n),
                }
            )
            sv.close()
    return rows


def throughput_table(rows: list[dict[str, Any]]) -> str:
    out = [
        "| num_envs | threads | native VectorEnv | raw Rust loop | native / raw | SyncVectorEnv | native / Sync |",
        "|---|---|---|---|---|---|---|",
    ]

    def get(impl: str, n: int, t: int) -> float | None:
        return next(
            (r["env_steps_per_s"] for r in rows if r["impl"] == impl and r["num_envs"] == n and r["threads"] == t),
            None,
        )

    for n in sorted({r["num_envs"] for r in rows}):
        for t in sorted({r["threads"] for r in rows if r["impl"] == "native_vector_env"}):
            nat, raw, sync = (
                get("native_vector_env", n, t),
                get("raw_rust", n, t),
                get("gymnasium_sync_vector_env", n, 1),
            )
            if nat is None or raw is None:
                continue
            sync_s = f"{sync:,.0f}" if sync else "-"
            ratio = f"{nat / sync:.0f}x" if sync else "-"
            out.append(f"| {n} | {t} | {nat:,.0f} | {raw:,.0f} | {nat / raw:.2f} | {sync_s} | {ratio} |")
    return "\n".join(out)


# The runner of a controller spec ("pid", "adrc", "inverse", "pid+mlp:PATH", "sb3:PATH",
# "py:MODULE:CALLABLE") and its short name in tables: see gimbal_gym.policies.
controller_factory = load_runner
controller_name = runner_name


def _progress(total: int, enabled: bool):
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc="bench", unit="run", disable=not enabled, file=sys.stderr)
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
    names = [runner_name(c) if isinstance(c, str) else c.name for c in controllers]
    for n in configs:
        if n not in names:
            raise ValueError(f"controller config for {n!r}: not one of the controllers ({', '.join(names) or 'none'})")
    runners: dict[str, Runner] = {}
    for c, name in zip(controllers, names):
        if name in runners:
            raise ValueError(f"controller {name!r} given twice")
        cfg = configs.get(name)
        if cfg is not None and not isinstance(cfg, Mapping):
            raise ValueError(f"controller config for {name!r}: must be a JSON object, got {type(cfg).__name__}")
        if not isinstance(c, str):
            if cfg is not None:
                raise ValueError(f"controller config for {name!r}: a ready runner takes no configuration")
            runners[name] = c
            continue
        user = None if cfg is None else ({"pid": dict(cfg)} if c.strip().startswith("pid+mlp:") else dict(cfg))
        try:
            runners[name] = load_runner(c, regime=regime, config=user)
        except gg.InvalidConfigError as e:
            if cfg is None:
                raise
            raise ValueError(f"controller config for {name!r}: {e}") from e
    if not runners:
        raise ValueError("no controllers given")
    return runners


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
            "saturated_fraction": float(np.mean(np.abs(trace["torque"][:, i]) >= 0.999 * torque_limit[i])),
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


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.2f}"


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
) -> tuple[dict[str, Any], dict[tuple[str, str, int], dict[str, Any]]]:
    """Run the suite; returns the results dict (the results.json content) and the traces.

    ``controllers``: specs (see :func:`controller_factory`) or runners. ``seeds``: a count (seeds
    0..n-1) or the seeds themselves. ``cases``: the names of the cases to run (default all; they
    run and are reported in the paper's order). ``spec`` replaces ``randomization`` /
    ``plant_file`` with a ready spec. ``regime`` ("tuned" or "paper") and
    ``controller_configs`` (``{name: partial configuration}``) build the controllers, see
    :func:`make_runners`; results.json records both (``"regime"``, ``"controller_configs"``: the
    effective configuration of each built-in controller)."""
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
    runners = make_runners(controllers, regime, controller_configs)
    bar = _progress(len(all_cases) * len(runners) * len(seed_list), progress)
    rows: list[dict[str, Any]] = []
    traces: dict[tuple[str, str, int], dict[str, Any]] = {}
    try:
        for name, runner in runners.items():
            for seed in seed_list:
                for case in all_cases:
                    try:
                        trace = run_case(runner, case, spec, seed)
                        ms = case_metrics(case, trace, runner.torque_limit)
                    except RunDiverged:
                        trace, ms = None, diverged_metrics()
                    for m in ms:
                        rows.append({"reference": case.name, "controller": name, "seed": seed, **m})
                    if keep_traces and trace is not None:
                        traces[(case.name, name, seed)] = trace
                    bar.update(1)
    finally:
        bar.close()
    results = {
        "suite": suite,
        "regime": regime,
        "plant": {**described, "seeds": len(seed_list), "seed_list": seed_list, "sample": spec.sample(seed_list[0])},
        "controllers": list(runners),
        "controller_configs": effective_configs(runners),
        "definitions": DEFINITIONS,
        "cases": rows,
        "improvement_vs_pid": improvements(rows, list(runners)),
    }
    return results, traces


def _fmt(values: list[float | None], digits: int = 3, kind: str = "g") -> str:
    """One table cell: the value of one run, or mean ± (population) standard deviation over the
    runs, ``digits`` significant (``kind="g"``) or decimal (``kind="f"``) digits; runs that
    diverged (``None``) are counted."""
    ok = [v for v in values if v is not None]
    failed = len(values) - len(ok)
    if not ok:
        return "diverged" if failed else "-"
    text = f"{ok[0]:.{digits}{kind}}" if len(ok) == 1 else f"{np.mean(ok):.{digits}{kind}} ± {np.std(ok):.2g}"
    return text + (f" ({failed} diverged)" if failed else "")


def _fmt_bandwidth(rows: list[dict[str, Any]]) -> str:
    """The chirp's bandwidth over the seeds: "not reached" where the gain never fell below
    70.7% (``bandwidth_hz`` null in a run that did not diverge)."""
    diverged = sum(1 for r in rows if r.get("diverged"))
    reached = [r["bandwidth_hz"] for r in rows if not r.get("diverged") and r["bandwidth_hz"] is not None]
    missing = len(rows) - diverged - len(reached)
    if not reached:
        text = "not reached" if missing else ("diverged" if diverged else "-")
    else:
        text = f"{_fmt(list(reached))} Hz" + (f" ({missing} not reached)" if missing else "")
    return text + (f" ({diverged} diverged)" if diverged and (reached or missing) else "")


# The paper's Tables II-III (azimuth, percent decrease wrt. PID: mean tracking / peak error).
PAPER_TABLES = {
    ("set1", "pid+mlp"): (44.3, 97.65),
    ("set1", "adrc"): (44.2, 88.13),
    ("set1", "inverse"): (31.54, 60.57),
    ("set5", "pid+mlp"): (14.25, 54.5),
    ("set5", "adrc"): (-246.48, 15.8),
    ("set5", "inverse"): (31.54, 60.57),
}


def paper_comparison(results: dict[str, Any]) -> str:
    """Our azimuth percent decreases beside the paper's Tables II-III."""
    imp = {(r["reference"], r["controller"]): r for r in results["improvement_vs_pid"] if r["axis"] == "azimuth"}
    rows = ["| reference | controller | paper: mean / peak (%) | ours: mean / peak (%) |", "|---|---|---|---|"]
    for (ref, name), (pm, pp) in PAPER_TABLES.items():
        if (ref, name) in imp:
            r = imp[(ref, name)]
            rows.append(
                f"| {ref} | {name} | {pm:.2f} / {pp:.2f} | {_pct(r['mean_abs_error_pct'])} / {_pct(r['peak_error_pct'])} |"
            )
    return "\n".join(rows) if len(rows) > 2 else ""


def header(results: Mapping[str, Any]) -> str:
    """The line above the printed tables: the suite, the regime, the randomization, the
    ``--plant`` file (with its kind) and the seeds."""
    p = results["plant"]
    parts = [f"regime '{results.get('regime', 'tuned')}'", f"randomization '{p['randomization']}'"]
    if p.get("plant_file"):
        parts.append(f"plant file '{p['plant_file']}' ({p.get('plant_file_kind', 'params')} file)")
    n = p["seeds"]
    return f"Benchmark suite '{results['suite']}': " + ", ".join(parts) + f", {n} seed{'' if n == 1 else 's'}:"


def cells_note(results: Mapping[str, Any]) -> str:
    """What a table cell is: one run, or the mean ± standard deviation over the seeds."""
    seeds = results["plant"].get("seed_list", [])
    if len(seeds) == 1:
        return f"cells: one run per controller (seed {seeds[0]})"
    return f"cells: mean ± std (population) over {len(seeds)} seeds (one sampled plant each)"


def markdown_tables(results: dict[str, Any]) -> str:
    """Tables like the paper's, references in the paper's order (set1..set5, pulse, chirp,
    fig17b) and controllers in the given order: errors per reference and controller, the
    reached amplitudes of the sine cases, and the percent decrease (Tables II-III)."""
    rows = results["cases"]
    names = results["controllers"]
    refs_order = in_case_order([r["reference"] for r in rows])
    out = [f"\n{cells_note(results)}"]
    if "pulse" in refs_order:
        out.append(
            "pulse: the peak leaves out each jump until the error first crosses zero "
            f"(at most {metrics.EDGE_WINDOW_MAX_S} s); "
            "the mean covers every sample, the jumps included"
        )

    def sel(ref: str, axis: str, n: str) -> list[dict[str, Any]]:
        return [r for r in rows if r["reference"] == ref and r["axis"] == axis and r["controller"] == n]

    for axis in AXES:
        out.append(f"\n**{axis.capitalize()}: mean absolute / peak tracking error (deg)**\n")
        out.append("| reference | " + " | ".join(names) + " |")
        out.append("|---|" + "---|" * len(names))
        for ref in refs_order:
            cells = []
            for n in names:
                s = sel(ref, axis, n)
                cell = f"{_fmt([r['mean_abs_error_deg'] for r in s])} / {_fmt([r['peak_error_deg'] for r in s])}"
                if ref == "chirp":
                    cell += f" (bw {_fmt_bandwidth(s)})"
                cells.append(cell)
            out.append(f"| {ref} | " + " | ".join(cells) + " |")
    sine_refs = [
        ref
        for ref in refs_order
        if any(r["reference"] == ref and r.get("reached_amplitude_deg") is not None for r in rows)
    ]
    if sine_refs:
        out.append(
            "\n**Reached amplitude: max |response| for t >= 1/f "
            "(deg; reference 5 deg for set1..set5, 1 deg for fig17b)**\n"
        )
        out.append("| reference | axis | " + " | ".join(names) + " |")
        out.append("|---|---|" + "---|" * len(names))
        for ref in sine_refs:
            for axis in AXES:
                out.append(
                    f"| {ref} | {axis} | "
                    + " | ".join(_fmt([r["reached_amplitude_deg"] for r in sel(ref, axis, n)], 3, "f") for n in names)
                    + " |"
                )
    imp = results["improvement_vs_pid"]
    if imp:
        out.append("\n**Percent decrease wrt. PID (positive = better; Tables II-III)**\n")
        out.append("| reference | axis | controller | mean track error (%) | peak error (%) |")
        out.append("|---|---|---|---|---|")
        for r in imp:
            out.append(
                f"| {r['reference']} | {r['axis']} | {r['controller']} | {_pct(r['mean_abs_error_pct'])} | {_pct(r['peak_error_pct'])} |"
            )
    return "\n".join(out)


RESPONSE_PLOTS = (
    ("set1", "Reference Set 1 (5° @ 1 Hz)", "Figs. 16, 21"),
    ("set5", "Reference Set 5 (5° @ 5 Hz)", "Fig. 22"),
    ("pulse", "Tuning pulse (±3°, 2 s, 50%)", "Figs. 15, 20"),
    ("fig17b", "1° @ 5 Hz", "Fig. 17b"),
)


def save_figure(fig: Any, path: str) -> None:
    """Lay out a matplotlib figure and save it as PNG atomically (:mod:`gimbal_gym.atomic`)."""
    fig.tight_layout()
    atomic.save_figure(fig, path)


def _error_limits(ax: Any, results: Mapping[str, Any], ref: str, axis: str, names: Sequence[str], seed: int) -> None:
    """For a reference with jumps: an error axis scaled to the errors outside the jumps' windows
    (the jumps themselves, as large as the jump, are clipped)."""
    peaks = [
        r["peak_error_deg"]
        for r in results["cases"]
        if r["reference"] == ref
        and r["axis"] == axis
        and r["controller"] in names
        and r["seed"] == seed
        and r["peak_error_deg"] is not None
    ]
    if peaks and max(peaks) > 0:
        lim = 1.3 * max(peaks)
        ax.set_ylim(-lim, lim)
        ax.text(0.01, 0.97, "jumps clipped (peak window)", transform=ax.transAxes, va="top", fontsize=7, color="gray")


def write_plots(results: dict[str, Any], traces: dict[tuple[str, str, int], dict[str, Any]], out: str) -> list[str]:
    """PNG plots in the manner of Figs. 15-17 and 20-23 (seed ``seed_list[0]``): the responses of
    set1, set5, the pulse and fig17b and the chirp, each axis with its tracking error (reference
    - response, deg) against time below it, and the errors against frequency (Fig. 23)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = results["controllers"]
    s0 = results["plant"].get("seed_list", [0])[0]
    files = []

    def save(fig: Any, name: str) -> None:
        path = os.path.join(out, name)
        save_figure(fig, path)
        files.append(path)

    for ref, title, figs in RESPONSE_PLOTS:
        if any((ref, n, s0) not in traces for n in names):
            continue
        fig, axs = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True)
        tr0 = traces[(ref, names[0], s0)]
        for i, axis in enumerate(AXES):
            axs[0, i].plot(tr0["t"], np.degrees(tr0["reference"][:, i, 0]), "k--", lw=1.5, label="reference")
            for n in names:
                tr = traces[(ref, n, s0)]
                axs[0, i].plot(tr["t"], np.degrees(tr["state"][:, 2 * i]), lw=1.1, label=n)
                axs[1, i].plot(tr["t"], np.degrees(tr["reference"][:, i, 0] - tr["state"][:, 2 * i]), lw=1.0, label=n)
            if ref == "pulse":
                _error_limits(axs[1, i], results, ref, axis, names, s0)
            axs[0, i].set_title(f"{axis}")
            axs[0, i].set_ylabel(f"{axis} (deg)")
            axs[1, i].set_ylabel("error: reference - response (deg)")
            axs[1, i].set_xlabel("time (s)")
            axs[1, i].axhline(0.0, color="gray", lw=0.6)
            for a in axs[:, i]:
                a.grid(alpha=0.3)
        axs[0, 0].legend(loc="upper right", fontsize=8)
        fig.suptitle(f"{title}: response and tracking error ({figs})")
        save(fig, f"response_{ref}.png")

    rows = [r for r in results["cases"] if r["reference"].startswith("set")]
    if rows:
        fig, axs = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
        for j, axis in enumerate(AXES):
            for n in names:

                def pick(k: int, key: str, axis: str = axis, n: str = n) -> list[float]:
                    return [
                        r[key]
                        for r in rows
                        if r["reference"] == f"set{k}"
                        and r["axis"] == axis
                        and r["controller"] == n
                        and r[key] is not None
                    ]

                f = [k for k in range(1, 6) if pick(k, "mean_abs_error_deg")]
                axs[0, j].plot(f, [np.mean(pick(k, "mean_abs_error_deg")) for k in f], "o-", label=n)
                axs[1, j].plot(f, [np.mean(pick(k, "peak_error_deg")) for k in f], "o-", label=n)
            axs[0, j].set_title(f"{axis}")
            axs[0, j].set_ylabel("mean tracking error (deg)")
            axs[1, j].set_ylabel("peak error (deg)")
            axs[1, j].set_xlabel("reference frequency (Hz)")
            for a in axs[:, j]:
                a.grid(alpha=0.3)
        axs[0, 0].legend(fontsize=8)
        fig.suptitle("Errors against frequency, Reference Sets 1-5 (Fig. 23)")
        save(fig, "errors_vs_frequency.png")

    if all(("chirp", n, s0) in traces for n in names):
        fig, axs = plt.subplots(3, 2, figsize=(12, 8.5))
        tr0 = traces[("chirp", names[0], s0)]
        sel = tr0["t"] <= 5.0
        chirp = refs.paper_chirp()
        for i, axis in enumerate(AXES):
            axs[0, i].plot(tr0["t"][sel], np.degrees(tr0["reference"][sel, i, 0]), "k--", lw=1, label="reference")
            for n in names:
                tr = traces[("chirp", n, s0)]
                s = tr["t"] <= 5.0
                axs[0, i].plot(tr["t"][s], np.degrees(tr["state"][s, 2 * i]), lw=0.9, label=n)
                axs[1, i].plot(
                    tr["t"][s], np.degrees(tr["reference"][s, i, 0] - tr["state"][s, 2 * i]), lw=0.9, label=n
                )
                fr = metrics.frequency_response(
                    np.ascontiguousarray(tr["t"]), np.ascontiguousarray(tr["state"][:, 2 * i]), chirp[axis], cycles=1.0
                )
                axs[2, i].plot(fr["freq_hz"], fr["gain"], label=n)
            axs[2, i].axhline(math.sqrt(0.5), color="gray", ls=":", label="70.7%")
            axs[0, i].set_title(f"{axis}: chirp 1° 0→20 Hz in 10 s, first 5 s")
            axs[0, i].set_ylabel(f"{axis} (deg)")
            axs[1, i].set_ylabel("error: reference - response (deg)")
            axs[1, i].set_xlabel("time (s)")
            axs[2, i].set_xlabel("chirp frequency (Hz)")
            axs[2, i].set_ylabel("response / reference")
            for a in axs[:, i]:
                a.grid(alpha=0.3)
        axs[0, 0].legend(fontsize=8)
        axs[2, 0].legend(fontsize=8)
        fig.suptitle("Chirp response, tracking error and gain (Fig. 17a)")
        save(fig, "chirp.png")
    return files


def parse_controller_configs(items: Sequence[str] | None, controllers: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``--controller-config NAME=FILE.json`` values: ``{NAME: the file's JSON object}``. NAME
    must be the table name of one of ``controllers`` (e.g. ``pid``, ``pid+mlp``, ``sb3:model``)
    and appear once; raises ``ValueError`` naming what is wrong (the keys themselves are checked
    when the controllers are built, before any run)."""
    names = [runner_name(c) for c in controllers]
    out: dict[str, dict[str, Any]] = {}
    for item in items or []:
        name, sep, path = item.partition("=")
        name, path = name.strip(), path.strip()
        if not sep or not name or not path:
            raise ValueError(f"--controller-config {item!r}: expected NAME=FILE.json")
        if name not in names:
            raise ValueError(f"--controller-config {item!r}: {name!r} is not one of --controllers ({', '.join(names)})")
        if name in out:
            raise ValueError(f"--controller-config: {name!r} given twice")
        try:
            with open(path, encoding="utf-8") as f:
                cfg = json.load(f)
        except FileNotFoundError:
            raise ValueError(f"--controller-config {item!r}: no file {path!r}") from None
        except (OSError, UnicodeDecodeError) as e:
            raise ValueError(f"--controller-config {item!r}: cannot read {path!r} ({e})") from None
        except json.JSONDecodeError as e:
            raise ValueError(f"--controller-config {item!r}: {path!r} is not JSON ({e})") from None
        if not isinstance(cfg, dict):
            raise ValueError(
                f"--controller-config {item!r}: {path!r} must hold a JSON object, got {type(cfg).__name__}"
            )
        out[name] = cfg
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="gimbal-gym bench", description="Run the paper's benchmark suite.")
    ap.add_argument("--suite", default="paper", choices=sorted(SUITES) + list(OTHER_SUITES))
    ap.add_argument("--controllers", default="pid,adrc,inverse", help=CONTROLLER_HELP)
    ap.add_argument(
        "--regime",
        default="tuned",
        choices=list(gg.controllers.REGIMES),
        help="the controllers' presets: tuned (default) or paper (fitted to the paper's responses)",
    )
    ap.add_argument(
        "--controller-config",
        action="append",
        default=None,
        metavar="NAME=FILE.json",
        help="a partial configuration merged over the regime's preset of controller NAME "
        "(pid+mlp and policies: the PID's); repeatable",
    )
    ap.add_argument(
        "--plant",
        default=None,
        help="a plant file: a gg.Params JSON (the gimbal's parameters) or a full plant JSON "
        "(then the default randomization is none)",
    )
    ap.add_argument(
        "--randomization",
        default=None,
        help="preset (none, paper, wide) or a spec JSON file (default paper, none with a full plant file; "
        "robustness: the held-out plants, default wide)",
    )
    ap.add_argument("--seeds", type=int, default=1, help="plants sampled per case (default 1)")
    ap.add_argument(
        "--cases",
        default=None,
        help="comma-separated case names (paper: set1..set5, pulse, chirp, fig17b; robustness default set1,set3,set5)",
    )
    ap.add_argument("--plants", type=int, default=5, help="robustness: held-out plants (default 5; 0 skips them)")
    ap.add_argument(
        "--heldout-seed",
        type=int,
        default=900_000,
        help="robustness: seed of the first held-out plant (default 900000)",
    )
    ap.add_argument(
        "--sweep",
        action="append",
        default=None,
        metavar="NAME[=V1,V2,...]",
        help="robustness: a parameter sweep (repeatable; default all: cog_offset_mm, friction_scale, base_rate_rms, disturbance_scale)",
    )
    ap.add_argument("--sweep-base", default="paper", help="robustness: the plant the sweeps start from (default paper)")
    ap.add_argument("--out", required=True, help="output directory (results.json and plots)")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument(
        "--seconds",
        type=positive_float(3600, " s"),
        default=1.0,
        help="throughput suite: seconds per measurement (at most 3600)",
    )
    args = ap.parse_args(argv)

    def fail(msg: str) -> int:
        print(f"gimbal-gym bench: error: {msg}", file=sys.stderr)
        return 2

    why = atomic.check_out_dir(args.out)
    if why:  # before the runs: a bad --out fails at once, and nothing is written on bad input
        return fail(f"--out {args.out!r}: {why}")
    if args.suite == "throughput":
        rows = throughput(seconds=args.seconds)
        os.makedirs(args.out, exist_ok=True)
        atomic.write_json(
            os.path.join(args.out, "throughput.json"),
            {
                "suite": "throughput",
                "task": "gimbal_gym/Compensation-v0",
                "randomization": "paper",
                "cpus": os.cpu_count(),
                "results": rows,
            },
        )
        print("Throughput of Compensation-v0 (randomization='paper'), env-steps/s:\n")
        print(throughput_table(rows))
        print(f"\nwrote {os.path.join(args.out, 'throughput.json')}")
        return 0
    cases = [c.strip() for c in args.cases.split(",") if c.strip()] if args.cases is not None else None
    if cases is not None and not cases:
        ap.error(f"--cases names no case: {args.cases!r}")
    if cases is not None:
        unknown = [c for c in dict.fromkeys(cases) if c not in CASE_ORDER]
        if unknown:
            return fail(f"unknown case(s) {', '.join(unknown)}; available: {', '.join(CASE_ORDER)}")
    controllers = [c for c in args.controllers.split(",") if c.strip()]
    try:
        configs = parse_controller_configs(args.controller_config, controllers)
    except ValueError as e:
        return fail(str(e))
    if args.suite == "robustness" and (args.plant is not None or args.seeds != 1):
        return fail(
            "the robustness suite takes --plants, --heldout-seed, --sweep and --sweep-base, not --plant or --seeds"
        )
    start = time.perf_counter()
    if args.suite == "robustness":
        from . import robustness

        try:
            sweeps = None if args.sweep is None else [robustness.parse_sweep(s) for s in args.sweep]
            rob = robustness.run_robustness(
                controllers,
                args.randomization or "wide",
                args.plants,
                args.heldout_seed,
                sweeps,
                args.sweep_base,
                cases or robustness.DEFAULT_CASES,
                progress=not args.no_progress,
                regime=args.regime,
                controller_configs=configs,
            )
        except (ValueError, TypeError, OSError) as e:
            return fail(str(e))
        try:
            path = robustness.save(rob, args.out)
            files = [] if args.no_plots else robustness.write_plots(rob, args.out)
        except OSError as e:
            print(f"gimbal-gym bench: error: writing to --out {args.out!r}: {e}", file=sys.stderr)
            return 1
        print(f"Robustness suite, regime '{rob['regime']}': {', '.join(rob['controllers'])}")
        print(robustness.markdown(rob))
        print(
            f"\nwrote {path}"
            + (f" and {len(files)} plots" if files else "")
            + f" ({time.perf_counter() - start:.1f} s)"
        )
        return 0
    try:
        results, traces = run_suite(
            args.suite,
            controllers,
            args.randomization,
            args.plant,
            args.seeds,
            progress=not args.no_progress,
            keep_traces=not args.no_plots,
            cases=cases,
            regime=args.regime,
            controller_configs=configs,
        )
    except (ValueError, TypeError, OSError) as e:
        return fail(str(e))
    replaced = results["plant"].get("spec_replaces")
    if replaced:
        print(
            f"gimbal-gym bench: note: randomization '{results['plant']['randomization']}' replaces the plant "
            f"file's {', '.join(replaced)} (--randomization none keeps the file's plant)",
            file=sys.stderr,
        )
    try:
        os.makedirs(args.out, exist_ok=True)
        atomic.write_json(os.path.join(args.out, "results.json"), results)
        files = [] if args.no_plots else write_plots(results, traces, args.out)
    except OSError as e:
        print(f"gimbal-gym bench: error: writing to --out {args.out!r}: {e}", file=sys.stderr)
        return 1
    print(header(results))
    print(markdown_tables(results))
    cmp = paper_comparison(results)
    if cmp:
        print("\n**Azimuth, Tables II (Set 1) and III (Set 5): the paper's figures beside ours**\n")
        print(cmp)
    print(
        f"\nwrote {os.path.join(args.out, 'results.json')}"
        + (f" and {len(files)} plots" if files else "")
        + f" ({time.perf_counter() - start:.1f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
