"""The benchmark suites for any controller or policy: ``paper`` (Sec. IV, Tables II-III, Figs.
15-23), ``robustness`` (held-out plants and parameter sweeps, :mod:`gimbal_gym.robustness`) and
``throughput``.

    gimbal-gym bench --suite paper --controllers pid,adrc,inverse --out results/
    gimbal-gym bench --suite paper --controllers pid,sb3:runs/ppo/model.zip,py:my_pkg.policies:Policy --out out/
    python -m gimbal_gym.bench --controllers pid,adrc --randomization wide --seeds 5 --out out/

Controllers (``--controllers``, comma-separated; :mod:`gimbal_gym.policies`): ``pid``, ``adrc``,
``inverse``, ``pid+mlp:PATH`` (the MLP compensator's JSON weights), ``sb3:PATH`` (a saved
Stable-Baselines3 model) and ``py:MODULE:CALLABLE`` (your own policy). All of them run through
the same runner interface on the same references and sampled plants.

Cases of ``paper``: Reference Sets 1-5 (5 deg azimuth sine and 5 deg elevation cosine at
1..5 Hz), the tuning pulse (+-3 deg, 2 s, 50%), and the bandwidth chirp (1 deg, 0 -> 20 Hz in
10 s); ``--cases`` selects some. Every case runs on the plant sampled from ``--randomization``
(default ``paper``: the nominal gimbal with Eqns 18-19, as in the paper's simulations) for each
seed; ``--plant FILE`` replaces the gimbal's parameters (a ``gg.Params`` JSON). Writes
``results.json`` and PNG plots to ``--out`` and prints markdown tables like Tables II-III
(percent decrease with respect to PID; positive = better). A run whose simulation diverges is
recorded with ``"diverged": true`` and null metrics.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import gimbal_gym as gg
from gimbal_gym import metrics
from gimbal_gym._args import positive_float
from gimbal_gym import reference as refs
from gimbal_gym.policies import BUILTIN, ControllerRunner, PolicyRunner, RunDiverged, load_runner, runner_name

AXES = ("azimuth", "elevation")
CONTROLLER_HELP = "comma-separated: pid, adrc, inverse, pid+mlp:PATH (MLP weights), sb3:PATH (SB3 model.zip), py:MODULE:CALLABLE (your policy)"
Runner = ControllerRunner | PolicyRunner


@dataclass(frozen=True)
class Case:
    """One reference case of a suite."""

    name: str
    reference: dict[str, Any]
    duration: float


def paper_cases() -> list[Case]:
    """Reference Sets 1-5 (3 s each), the tuning pulse (two periods) and the chirp (10 s)."""
    cases = [Case(f"set{k}", refs.paper_set(k), 3.0) for k in range(1, 6)]
    cases.append(Case("pulse", refs.tuning_pulse(), 4.0))
    cases.append(Case("chirp", refs.paper_chirp(), 10.0))
    return cases


SUITES: dict[str, Callable[[], list[Case]]] = {"paper": paper_cases}
OTHER_SUITES = ("robustness", "throughput")


def throughput(num_envs: Sequence[int] = (1, 16, 256, 4096), threads: Sequence[int] = (1, 2), seconds: float = 1.0, sync_max_envs: int = 4096) -> list[dict[str, Any]]:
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
            rows.append({"impl": "native_vector_env", "num_envs": n, "threads": t, "env_steps_per_s": timed(lambda: v.step(a), n)})
            steps = max(3, int(200_000 / n))
            rows.append({"impl": "raw_rust", "num_envs": n, "threads": t, "env_steps_per_s": raw_throughput(cfg, n, t, steps)})
        if n <= sync_max_envs:
            sv = gym.vector.SyncVectorEnv([lambda: gym.make("gimbal_gym/Compensation-v0", randomization="paper") for _ in range(n)])
            sv.reset(seed=0)
            sa = np.zeros((n, 2), np.float32)
            rows.append({"impl": "gymnasium_sync_vector_env", "num_envs": n, "threads": 1, "env_steps_per_s": timed(lambda: sv.step(sa), n)})
            sv.close()
    return rows


def throughput_table(rows: list[dict[str, Any]]) -> str:
    out = ["| num_envs | threads | native VectorEnv | raw Rust loop | native / raw | SyncVectorEnv | native / Sync |", "|---|---|---|---|---|---|---|"]
    get = lambda impl, n, t: next((r["env_steps_per_s"] for r in rows if r["impl"] == impl and r["num_envs"] == n and r["threads"] == t), None)  # noqa: E731
    for n in sorted({r["num_envs"] for r in rows}):
        for t in sorted({r["threads"] for r in rows if r["impl"] == "native_vector_env"}):
            nat, raw, sync = get("native_vector_env", n, t), get("raw_rust", n, t), get("gymnasium_sync_vector_env", n, 1)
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
    """The randomization spec (preset name or JSON file) with the gimbal of ``plant_file``."""
    name = randomization or "paper"
    if os.path.isfile(name):
        with open(name, encoding="utf-8") as f:
            spec = gg.RandomizationSpec.from_json(f.read())
        described: dict[str, Any] = {"randomization": os.path.basename(name)}
    else:
        spec = gg.RandomizationSpec.preset(name)
        described = {"randomization": name}
    if plant_file:
        with open(plant_file, encoding="utf-8") as f:
            params = gg.Params.from_json(f.read())
        d = spec.to_dict()
        d["nominal"].update(params.to_dict())
        spec = gg.RandomizationSpec.from_dict(d)
        described["params"] = params.to_dict()
    return spec, described


def run_case(runner: Runner | gg.controllers.Controller, case: Case, spec: gg.RandomizationSpec, seed: int) -> dict[str, Any]:
    """Run one case on the plant ``spec`` samples for ``seed`` with a runner (or a bare
    ``gg.controllers.Controller``); returns the trace arrays (raises ``RunDiverged`` when the
    simulation diverges)."""
    if isinstance(runner, gg.controllers.Controller):
        c = runner
        runner = ControllerRunner("controller", lambda: c)
    return runner.run(case.reference, case.duration, spec, seed)


def diverged_metrics() -> list[dict[str, Any]]:
    """The rows of a run that diverged: no metrics (null in JSON), ``diverged`` set."""
    keys = ("mean_abs_error_deg", "peak_error_deg", "rms_error_deg", "bandwidth_hz", "phase_lag_deg", "effort_rms_nm", "saturated_fraction")
    return [{"axis": axis, **{k: None for k in keys}, "diverged": True} for axis in AXES]


def case_metrics(case: Case, trace: dict[str, Any], torque_limit: Sequence[float]) -> list[dict[str, Any]]:
    """Per-axis metrics of one run."""
    out = []
    t = trace["t"]
    for i, axis in enumerate(AXES):
        err = np.degrees(trace["reference"][:, i, 0] - trace["state"][:, 2 * i])
        m = metrics.tracking(np.ascontiguousarray(err))
        row: dict[str, Any] = {
            "axis": axis,
            "mean_abs_error_deg": m["mean_abs"],
            "peak_error_deg": m["peak"],
            "rms_error_deg": m["rms"],
            "bandwidth_hz": None,
            "phase_lag_deg": None,
            "effort_rms_nm": float(np.sqrt(np.mean(trace["torque"][:, i] ** 2))),
            "saturated_fraction": float(np.mean(np.abs(trace["torque"][:, i]) >= 0.999 * torque_limit[i])),
        }
        ref = case.reference[axis]
        if ref["kind"] in ("sine", "cosine", "chirp", "sweep"):
            y = np.ascontiguousarray(trace["state"][:, 2 * i])
            fr = metrics.frequency_response(np.ascontiguousarray(t), y, ref, cycles=2.0 if ref["kind"] != "chirp" else 1.0)
            if ref["kind"] == "chirp":
                bw = fr["bandwidth_hz"]
                row["bandwidth_hz"] = ref["f1"] if bw is None else bw
                row["bandwidth_reached"] = bw is not None
            elif len(fr["lag_deg"]):
                row["phase_lag_deg"] = float(np.mean(fr["lag_deg"][len(fr["lag_deg"]) // 2 :]))
        out.append(row)
    return out


def improvements(cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Percent decrease of the mean-over-seeds errors with respect to PID (positive = better)."""
    table: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for c in cases:
        table.setdefault((c["reference"], c["axis"], c["controller"]), []).append(c)
    out = []
    for (ref, axis, name), rows in sorted(table.items()):
        if name == "pid" or (ref, axis, "pid") not in table:
            continue
        base = table[(ref, axis, "pid")]
        if any(r.get("diverged") for r in base + rows):
            continue
        mean = lambda rs, k: float(np.mean([r[k] for r in rs]))  # noqa: E731

        def pct(k: str) -> float | None:  # None where the PID's error is exactly zero
            b = mean(base, k)  # noqa: B023
            return metrics.percent_decrease(b, mean(rows, k)) if b != 0 else None  # noqa: B023

        out.append({"reference": ref, "axis": axis, "controller": name, "mean_abs_error_pct": pct("mean_abs_error_deg"), "peak_error_pct": pct("peak_error_deg")})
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
) -> tuple[dict[str, Any], dict[tuple[str, str, int], dict[str, Any]]]:
    """Run the suite; returns the results dict (the results.json content) and the traces.

    ``controllers``: specs (see :func:`controller_factory`) or runners. ``seeds``: a count (seeds
    0..n-1) or the seeds themselves. ``cases``: the names of the cases to run (default all).
    ``spec`` replaces ``randomization`` / ``plant_file`` with a ready spec."""
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; available: {', '.join(SUITES)}")
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    if not seed_list or any(s < 0 or s >= 2**63 for s in seed_list):
        raise ValueError("--seeds must be >= 1 (and seeds in [0, 2^63))")
    if spec is None:
        spec, described = load_spec(randomization, plant_file)
    else:
        described = {"randomization": "custom"}
    runners: dict[str, Runner] = {}
    for c in controllers:
        r = controller_factory(c) if isinstance(c, str) else c
        if r.name in runners:
            raise ValueError(f"controller {r.name!r} given twice")
        runners[r.name] = r
    if not runners:
        raise ValueError("no controllers given")
    all_cases = SUITES[suite]()
    if cases is not None:
        unknown = sorted(set(cases) - {c.name for c in all_cases})
        if unknown:
            raise ValueError(f"unknown case(s) {', '.join(unknown)}; available: {', '.join(c.name for c in all_cases)}")
        all_cases = [c for c in all_cases if c.name in cases]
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
        "plant": {**described, "seeds": len(seed_list), "seed_list": seed_list, "sample": spec.sample(seed_list[0])},
        "controllers": list(runners),
        "cases": rows,
        "improvement_vs_pid": improvements(rows),
    }
    return results, traces


def _fmt(values: list[float | None], digits: int = 3) -> str:
    ok = [v for v in values if v is not None]
    failed = len(values) - len(ok)
    if not ok:
        return "diverged" if failed else "-"
    text = f"{ok[0]:.{digits}g}" if len(ok) == 1 else f"{np.mean(ok):.{digits}g} ± {np.std(ok):.2g}"
    return text + (f" ({failed} diverged)" if failed else "")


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
            rows.append(f"| {ref} | {name} | {pm:.2f} / {pp:.2f} | {_pct(r['mean_abs_error_pct'])} / {_pct(r['peak_error_pct'])} |")
    return "\n".join(rows) if len(rows) > 2 else ""


def markdown_tables(results: dict[str, Any]) -> str:
    """Tables like the paper's: errors per reference and controller, and the percent decrease."""
    rows = results["cases"]
    names = results["controllers"]
    refs_order = [c for c in ("set1", "set2", "set3", "set4", "set5", "pulse", "chirp") if any(r["reference"] == c for r in rows)]
    out = []
    for axis in AXES:
        out.append(f"\n**{axis.capitalize()}: mean absolute / peak tracking error (deg)**\n")
        out.append("| reference | " + " | ".join(names) + " |")
        out.append("|---|" + "---|" * len(names))
        for ref in refs_order:
            cells = []
            for n in names:
                sel = [r for r in rows if r["reference"] == ref and r["axis"] == axis and r["controller"] == n]
                cell = f"{_fmt([r['mean_abs_error_deg'] for r in sel])} / {_fmt([r['peak_error_deg'] for r in sel])}"
                if ref == "chirp":
                    cell += f" (bw {_fmt([r['bandwidth_hz'] for r in sel])} Hz)"
                cells.append(cell)
            out.append(f"| {ref} | " + " | ".join(cells) + " |")
    imp = results["improvement_vs_pid"]
    if imp:
        out.append("\n**Percent decrease wrt. PID (positive = better; Tables II-III)**\n")
        out.append("| reference | axis | controller | mean track error (%) | peak error (%) |")
        out.append("|---|---|---|---|---|")
        for r in imp:
            out.append(f"| {r['reference']} | {r['axis']} | {r['controller']} | {_pct(r['mean_abs_error_pct'])} | {_pct(r['peak_error_pct'])} |")
    return "\n".join(out)


def write_plots(results: dict[str, Any], traces: dict[tuple[str, str, int], dict[str, Any]], out: str) -> list[str]:
    """PNG plots in the manner of Figs. 17, 21-23 (seed 0)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = results["controllers"]
    s0 = results["plant"].get("seed_list", [0])[0]
    files = []

    def save(fig, name):
        path = os.path.join(out, name)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)

    for ref, title in (("set1", "Reference Set 1 (5° @ 1 Hz)"), ("set5", "Reference Set 5 (5° @ 5 Hz)"), ("pulse", "Tuning pulse (±3°, 2 s)")):
        if any((ref, n, s0) not in traces for n in names):
            continue
        fig, axs = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for i, axis in enumerate(AXES):
            tr0 = traces[(ref, names[0], s0)]
            axs[i].plot(tr0["t"], np.degrees(tr0["reference"][:, i, 0]), "k--", lw=1.5, label="reference")
            for n in names:
                tr = traces[(ref, n, s0)]
                axs[i].plot(tr["t"], np.degrees(tr["state"][:, 2 * i]), lw=1.1, label=n)
            axs[i].set_ylabel(f"{axis} (deg)")
            axs[i].grid(alpha=0.3)
        axs[0].set_title(f"{title}: response (Figs. 21-22)")
        axs[0].legend(loc="upper right", fontsize=8)
        axs[1].set_xlabel("time (s)")
        save(fig, f"response_{ref}.png")

    rows = [r for r in results["cases"] if r["reference"].startswith("set")]
    if rows:
        fig, axs = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
        for j, axis in enumerate(AXES):
            for n in names:
                sel = lambda k, key: [r[key] for r in rows if r["reference"] == f"set{k}" and r["axis"] == axis and r["controller"] == n and r[key] is not None]  # noqa: E731
                f = [k for k in range(1, 6) if sel(k, "mean_abs_error_deg")]
                mean = [np.mean(sel(k, "mean_abs_error_deg")) for k in f]
                peak = [np.mean(sel(k, "peak_error_deg")) for k in f]
                axs[0, j].plot(f, mean, "o-", label=n)
                axs[1, j].plot(f, peak, "o-", label=n)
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
        fig, axs = plt.subplots(2, 1, figsize=(9, 6))
        tr0 = traces[("chirp", names[0], s0)]
        sel = tr0["t"] <= 5.0
        axs[0].plot(tr0["t"][sel], np.degrees(tr0["reference"][sel, 0, 0]), "k--", lw=1, label="reference")
        for n in names:
            tr = traces[("chirp", n, s0)]
            axs[0].plot(tr["t"][sel], np.degrees(tr["state"][sel, 0]), lw=0.9, label=n)
            chirp_ref = refs.paper_chirp()["azimuth"]
            fr = metrics.frequency_response(np.ascontiguousarray(tr["t"]), np.ascontiguousarray(tr["state"][:, 0]), chirp_ref, cycles=1.0)
            axs[1].plot(fr["freq_hz"], fr["gain"], label=n)
        axs[1].axhline(math.sqrt(0.5), color="gray", ls=":", label="70.7%")
        axs[0].set_title("Azimuth chirp response, 1° 0→20 Hz in 10 s (Fig. 17), first 5 s")
        axs[0].set_xlabel("time (s)")
        axs[0].set_ylabel("azimuth (deg)")
        axs[1].set_xlabel("chirp frequency (Hz)")
        axs[1].set_ylabel("response / reference")
        for a in axs:
            a.grid(alpha=0.3)
            a.legend(fontsize=8)
        save(fig, "chirp.png")
    return files


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="gimbal-gym bench", description="Run the paper's benchmark suite.")
    ap.add_argument("--suite", default="paper", choices=sorted(SUITES) + list(OTHER_SUITES))
    ap.add_argument("--controllers", default="pid,adrc,inverse", help=CONTROLLER_HELP)
    ap.add_argument("--plant", default=None, help="a gg.Params JSON file (the gimbal's parameters)")
    ap.add_argument("--randomization", default=None, help="preset (none, paper, wide) or a spec JSON file (default paper; robustness: the held-out plants, default wide)")
    ap.add_argument("--seeds", type=int, default=1, help="plants sampled per case (default 1)")
    ap.add_argument("--cases", default=None, help="comma-separated case names (paper: set1..set5, pulse, chirp; robustness default set1,set3,set5)")
    ap.add_argument("--plants", type=int, default=5, help="robustness: held-out plants (default 5; 0 skips them)")
    ap.add_argument("--heldout-seed", type=int, default=900_000, help="robustness: seed of the first held-out plant (default 900000)")
    ap.add_argument("--sweep", action="append", default=None, metavar="NAME[=V1,V2,...]", help="robustness: a parameter sweep (repeatable; default all: cog_offset_mm, friction_scale, base_rate_rms, disturbance_scale)")
    ap.add_argument("--sweep-base", default="paper", help="robustness: the plant the sweeps start from (default paper)")
    ap.add_argument("--out", required=True, help="output directory (results.json and plots)")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--seconds", type=positive_float(3600, " s"), default=1.0, help="throughput suite: seconds per measurement (at most 3600)")
    args = ap.parse_args(argv)
    if args.suite == "throughput":
        rows = throughput(seconds=args.seconds)
        os.makedirs(args.out, exist_ok=True)
        with open(os.path.join(args.out, "throughput.json"), "w", encoding="utf-8") as f:
            json.dump({"suite": "throughput", "task": "gimbal_gym/Compensation-v0", "randomization": "paper", "cpus": os.cpu_count(), "results": rows}, f, indent=1)
        print("Throughput of Compensation-v0 (randomization='paper'), env-steps/s:\n")
        print(throughput_table(rows))
        print(f"\nwrote {os.path.join(args.out, 'throughput.json')}")
        return 0
    cases = [c.strip() for c in args.cases.split(",") if c.strip()] if args.cases is not None else None
    if cases is not None and not cases:
        ap.error(f"--cases names no case: {args.cases!r}")
    controllers = [c for c in args.controllers.split(",") if c.strip()]
    try:
        os.makedirs(args.out, exist_ok=True)  # before the runs: a bad --out fails at once
    except OSError as e:
        print(f"gimbal-gym bench: error: --out {args.out!r}: {e}", file=sys.stderr)
        return 2
    if args.suite == "robustness" and (args.plant is not None or args.seeds != 1):
        print("gimbal-gym bench: error: the robustness suite takes --plants, --heldout-seed, --sweep and --sweep-base, not --plant or --seeds", file=sys.stderr)
        return 2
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
            )
        except (ValueError, TypeError, OSError) as e:
            print(f"gimbal-gym bench: error: {e}", file=sys.stderr)
            return 2
        path = robustness.save(rob, args.out)
        files = [] if args.no_plots else robustness.write_plots(rob, args.out)
        print(f"Robustness suite: {', '.join(rob['controllers'])}")
        print(robustness.markdown(rob))
        print(f"\nwrote {path}" + (f" and {len(files)} plots" if files else ""))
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
        )
    except (ValueError, TypeError, OSError) as e:
        print(f"gimbal-gym bench: error: {e}", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "results.json"), "w", encoding="utf-8") as f:
        json.dump(results, f, indent=1, sort_keys=True)
    files = [] if args.no_plots else write_plots(results, traces, args.out)
    print(f"Benchmark suite '{args.suite}' on the '{results['plant']['randomization']}' plant, {args.seeds} seed(s):")
    print(markdown_tables(results))
    cmp = paper_comparison(results)
    if cmp:
        print("\n**Azimuth, Tables II (Set 1) and III (Set 5): the paper's figures beside ours**\n")
        print(cmp)
    print(f"\nwrote {os.path.join(args.out, 'results.json')}" + (f" and {len(files)} plots" if files else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
