"""The protocol's runs (docs/PROTOCOL.md), measured once and shared by the items: every member of the
admissible set × noise seed for the controllers that do not train (PID, Inverse Model, ADRC), and
× network initialisation for PID + NN (the ``main`` network trained for that run).

What a run measures, per controller: on Reference Sets 1-5 (3 s) each axis's mean |error|, every
candidate peak error (``gg.metrics.PEAK_METRICS``; the protocol's chosen one is the peak metric)
and the reached amplitude; on the protocol chirp (10 s, to 20 Hz) the azimuth -3 dB frequency and
gain at 5 Hz; on 1 deg @ 5 Hz the reached amplitude; on Set 1 the azimuth phase lag; and the motor
currents (``|torque| / Kt``) and the drive's saturation on the chirp and on 1 deg @ 5 Hz. Units:
deg, Hz, A. The traces of the central member's first run are kept for the plots.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gimbal_gym as gg
import numpy as np
from gimbal_gym import controllers as ctl

from .context import Context
from .measures import bandwidth_hz, chirp_gain_at, chirp_response, phase_lag_deg, reached_amplitude_deg, tracking_deg
from .protocol import Member, members, runs
from .training import key, pid_nn

SETS = (1, 2, 3, 4, 5)
SET_S = 3.0
"""Duration of a Reference Set run, s."""
CHIRP_S = 10.0
"""Duration of a chirp run (the whole sweep to 20 Hz), s."""
F1_HZ = 20.0
"""The chirp's end frequency: an unreached -3 dB crossing counts as this (the protocol)."""
PULSE_S = 4.0
CURRENT_LIMIT_A = 15.0
"""The drive's current limit (Table B.II's motors on a 15 A drive)."""


def controllers_of(member: Member) -> dict[str, gg.controllers.Controller]:
    """The member's PID and Inverse Model, and the paper regime's ADRC."""
    return {
        "pid": ctl.make("pid", member.pid, "paper"),
        "inverse": ctl.make("inverse", {"pid": member.pid}, "paper"),
        "adrc": ctl.make("adrc", None, "paper"),
    }


def axis_errors(tr: Mapping[str, Any], amp_deg: float, freq_hz: float) -> list[dict[str, Any]]:
    """Per axis: ``mean_deg``, ``peak_deg`` (every candidate metric) and ``reached_deg``."""
    out = []
    a = math.radians(amp_deg)
    for axis in (0, 1):
        t = np.ascontiguousarray(tr["t"])
        r = np.ascontiguousarray(tr["reference"][:, axis, 0])
        y = np.ascontiguousarray(tr["state"][:, 2 * axis])
        peaks = {}
        for m in gg.metrics.PEAK_METRICS:
            v = gg.metrics.peak_error(m, t, r, y, a, freq_hz, 1.0)
            peaks[m] = None if v is None else math.degrees(v)
        out.append(
            {
                "mean_deg": tracking_deg(tr, axis)["mean_abs_deg"],
                "peak_deg": peaks,
                "reached_deg": reached_amplitude_deg(t, y),
            }
        )
    return out


CURRENT_SPAN_S = 5.0
"""The span of a chirp run whose currents are judged: the first 5 s, the part Fig. 17(a) shows."""


def _currents(tr: Mapping[str, Any], kt: tuple[float, float], until_s: float | None = None) -> dict[str, Any]:
    """The largest motor current per axis (``|torque| / Kt``, A) over ``t <= until_s`` (the whole
    run when None), the fraction of those steps the drive limited, and the fraction in which the
    controller's command sat at its own torque limit (the drive's 15 A times Kt)."""
    t = np.asarray(tr["t"])
    sel = np.ones(len(t), bool) if until_s is None else t <= until_s
    torque = np.asarray(tr["torque"])[sel]
    command = np.asarray(tr["command"])[sel]
    sat = np.asarray(tr["saturated"], dtype=bool)[sel]
    limit = [CURRENT_LIMIT_A * k for k in kt]
    return {
        "max_current_a": [float(np.max(np.abs(torque[:, i])) / kt[i]) for i in (0, 1)],
        "saturated_fraction": [float(np.mean(sat[:, i])) for i in (0, 1)],
        "at_limit_fraction": [float(np.mean(np.abs(command[:, i]) >= limit[i] * (1 - 1e-12))) for i in (0, 1)],
    }


def _kt(ctx: Context) -> tuple[float, float]:
    p = ctx.plant
    return float(p["motor_yaw"]["Kt"]), float(p["motor_pitch"]["Kt"])


def _response(
    ctx: Context, c: gg.controllers.Controller, seed: int, keep: bool
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One controller's measurements on one noise seed (see the module docs), and its traces when
    ``keep``."""
    out: dict[str, Any] = {"sets": {}}
    traces: dict[str, Any] = {}
    for k in SETS:
        tr = ctx.run(c, ctx.set_ref(k), SET_S, seed)
        out["sets"][k] = axis_errors(tr, 5.0, float(k))
        if k == 1:
            out["set1_lag_deg"] = phase_lag_deg(tr["t"], tr["state"][:, 0], tr["reference"][:, 0, 0], 1.0)
        if keep and k in (1, 5):
            traces[f"set{k}"] = tr
    chirp = ctx.chirp_ref(1.0)
    tr = ctx.run(c, chirp, CHIRP_S, seed)
    fr = chirp_response(tr["t"], tr["state"][:, 0], chirp["azimuth"])
    bw = bandwidth_hz(fr)
    out["chirp"] = {
        "gain_at_5hz": chirp_gain_at(fr, 5.0),
        "bandwidth_hz": bw,
        "bandwidth_or_f1_hz": F1_HZ if bw is None else bw,
        "currents": _currents(tr, _kt(ctx), CURRENT_SPAN_S),
    }
    if keep:
        traces["chirp"] = tr
        traces["chirp_fr"] = fr
    tr = ctx.run(c, ctx.sine_ref(1.0, 5.0), SET_S, seed)
    out["fig17b"] = {
        "reached_deg": reached_amplitude_deg(tr["t"], tr["state"][:, 0]),
        "currents": _currents(tr, _kt(ctx)),
    }
    if keep:
        traces["fig17b"] = tr
    ctx.step()
    return out, traces


def controller_results(ctx: Context, member: str, seed: int) -> dict[str, Any]:
    """The PID, Inverse Model and ADRC of ``member`` on noise seed ``seed`` (computed once)."""

    def make() -> dict[str, Any]:
        m = next(x for x in members() if x.name == member)
        keep = member == members()[0].name and seed == run_seeds(ctx)[0]
        out: dict[str, Any] = {}
        for name, c in controllers_of(m).items():
            out[name], traces = _response(ctx, c, seed, keep)
            if name in ("pid", "adrc"):
                tr = ctx.run(c, gg.reference.tuning_pulse(), PULSE_S, seed)
                out[name]["pulse"] = _pulse(tr)
                if keep:
                    traces["pulse"] = tr
            if keep:
                ctx.cache.setdefault("traces", {})[name] = traces
        chirp2 = ctx.chirp_ref(2.0)
        tr = ctx.run(controllers_of(m)["pid"], chirp2, 6.0, seed)
        fr = chirp_response(tr["t"], tr["state"][:, 2], chirp2["elevation"])
        out["pid"]["chirp2_elevation"] = {"gain_at_3hz": chirp_gain_at(fr, 3.0), "gain_at_5hz": chirp_gain_at(fr, 5.0)}
        if keep:
            ctx.cache.setdefault("traces", {})["pid"]["chirp2"] = tr
            ctx.cache["traces"]["pid"]["chirp2_fr"] = fr
        return out

    return ctx.shared(f"controllers:{member}:{seed}", make)


def nn_results(ctx: Context, member: str, seed: int, init: int) -> dict[str, Any]:
    """PID + NN (the ``main`` network of the run) of ``member``, noise seed ``seed``, network
    initialisation ``init`` (computed once)."""

    def make() -> dict[str, Any]:
        keep = member == members()[0].name and (seed, init) == (run_seeds(ctx)[0], runs(ctx.quick)[1][0])
        out, traces = _response(ctx, pid_nn(ctx, key("main", member, seed, init)), seed, keep)
        if keep:
            ctx.cache.setdefault("traces", {})["pid+mlp"] = traces
        return out

    return ctx.shared(f"nn:{member}:{seed}:{init}", make)


def ceiling_results(ctx: Context, member: str, seed: int) -> dict[str, Any]:
    """The member's PID on the run's plant without its disturbance torques, noise seed ``seed``: the
    bound of any disturbance compensator (what PID + NN could reach if it cancelled the whole
    disturbance), measured as :func:`controller_results` measures (computed once)."""

    def make() -> dict[str, Any]:
        m = next(x for x in members() if x.name == member)
        pid = controllers_of(m)["pid"]
        plant = ctx.undisturbed_plant()
        out: dict[str, Any] = {}
        tr = ctx.run_on(plant, pid, ctx.set_ref(1), SET_S, seed)
        out["set1"] = axis_errors(tr, 5.0, 1.0)
        out["set1_lag_deg"] = phase_lag_deg(tr["t"], tr["state"][:, 0], tr["reference"][:, 0, 0], 1.0)
        chirp = ctx.chirp_ref(1.0)
        tr = ctx.run_on(plant, pid, chirp, CHIRP_S, seed)
        bw = bandwidth_hz(chirp_response(tr["t"], tr["state"][:, 0], chirp["azimuth"]))
        out["chirp_bandwidth_or_f1_hz"] = F1_HZ if bw is None else bw
        tr = ctx.run_on(plant, pid, ctx.sine_ref(1.0, 5.0), SET_S, seed)
        out["fig17b_reached_deg"] = reached_amplitude_deg(tr["t"], tr["state"][:, 0])
        return out

    return ctx.shared(f"ceiling:{member}:{seed}", make)


def run_seeds(ctx: Context) -> list[int]:
    """The protocol's noise seeds that give distinct runs on the run's plant: all of them when the
    plant's sensors are noisy or its spec samples a different plant per seed; otherwise the first
    alone (the protocol's amendment 1: on the noise-free `paper` plant every seed gives the same
    run, so counting them would count one run three times)."""

    def make() -> list[int]:
        seeds, _ = runs(ctx.quick)
        noisy = float(ctx.plant["sensors"]["gyro_noise"]) > 0.0
        varies = any(ctx.spec.sample(ctx.seed + s) != ctx.spec.sample(ctx.seed + seeds[0]) for s in seeds[1:])
        return seeds if noisy or varies else seeds[:1]

    return ctx.shared("run_seeds", make)


def controller_runs(ctx: Context) -> list[tuple[str, int]]:
    """``(member, seed)`` of every controller run."""
    return [(m.name, s) for m in members() for s in run_seeds(ctx)]


def nn_runs(ctx: Context) -> list[tuple[str, int, int]]:
    """``(member, seed, init)`` of every PID + NN run."""
    _, inits = runs(ctx.quick)
    return [(m.name, s, i) for m in members() for s in run_seeds(ctx) for i in inits]


def main_network_keys(ctx: Context) -> list[str]:
    """The keys of the ``main`` networks the runs train."""
    return [key("main", m, s, i) for m, s, i in nn_runs(ctx)]


def decrease(base: float | None, value: float | None) -> float | None:
    """The percent decrease of ``value`` wrt. ``base`` (None when either is missing or the base is
    zero)."""
    if base is None or value is None or base == 0 or not (math.isfinite(base) and math.isfinite(value)):
        return None
    return float(gg.metrics.percent_decrease(base, value))


def _pulse(tr: Mapping[str, Any]) -> dict[str, Any]:
    """The azimuth pulse response: the largest |error| in the last 10% of each half-period before an
    edge (the settling the protocol's Figs. 15/20 criterion reads, deg), per half-period after the
    first, and the overshoot (deg)."""
    t = np.asarray(tr["t"])
    e = np.degrees(np.asarray(tr["reference"][:, 0, 0]) - np.asarray(tr["state"][:, 0]))
    half = 1.0  # the pulse's half-period, s
    before = []
    k = 2
    while k * half <= t[-1] + 1e-9:
        sel = (t > (k - 0.1) * half) & (t <= k * half - 1e-9)
        if sel.any():
            before.append(float(np.max(np.abs(e[sel]))))
        k += 1
    y = np.degrees(np.asarray(tr["state"][:, 0]))
    return {"error_before_edges_deg": before, "overshoot_deg": float(np.max(np.abs(y)) - 3.0)}
