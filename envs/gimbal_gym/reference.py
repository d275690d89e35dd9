"""Reference signals (angles in rad, frequencies in Hz, times in s), as JSON-able dicts that the
Rust core evaluates with analytic velocity and acceleration.

``evaluate(ref, t)`` returns ``(pos, vel, acc)`` arrays. A two-axis reference is a dict
``{"azimuth": ref, "elevation": ref}``; ``paper_set(k)``, ``tuning_pulse()``, ``paper_chirp()``,
``paper_fig17b()`` and ``training_sweep()`` build the paper's. ``edges(ref, duration)`` lists the
jumps of a pulse or steps reference (the instants a tracking metric may need to leave out).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from ._core import evaluate

__all__ = [
    "Edge",
    "chirp",
    "cosine",
    "edges",
    "evaluate",
    "multisine",
    "paper_chirp",
    "paper_fig17b",
    "paper_set",
    "pulse",
    "sine",
    "steps",
    "sweep",
    "training_sweep",
    "tuning_pulse",
]

Ref = dict[str, Any]


def sine(amplitude: float, freq_hz: float, phase: float = 0.0, offset: float = 0.0) -> Ref:
    return {"kind": "sine", "amplitude": amplitude, "freq_hz": freq_hz, "phase": phase, "offset": offset}


def cosine(amplitude: float, freq_hz: float, phase: float = 0.0, offset: float = 0.0) -> Ref:
    return {"kind": "cosine", "amplitude": amplitude, "freq_hz": freq_hz, "phase": phase, "offset": offset}


def pulse(amplitude: float, period: float, duty: float = 0.5, rise: float = 0.0) -> Ref:
    return {"kind": "pulse", "amplitude": amplitude, "period": period, "duty": duty, "rise": rise}


def chirp(amplitude: float, f0: float, f1: float, duration: float, cosine: bool = False) -> Ref:
    return {"kind": "chirp", "amplitude": amplitude, "f0": f0, "f1": f1, "duration": duration, "cosine": cosine}


def sweep(amp_start: float, amp_end: float, f0: float, f1: float, duration: float, cosine: bool = False) -> Ref:
    return {
        "kind": "sweep",
        "amp_start": amp_start,
        "amp_end": amp_end,
        "f0": f0,
        "f1": f1,
        "duration": duration,
        "cosine": cosine,
    }


def steps(times: list[float], values: list[float], rise: float = 0.01) -> Ref:
    return {"kind": "steps", "times": list(times), "values": list(values), "rise": rise}


def multisine(rms: float, f_low: float, f_high: float, components: int = 16, seed: int = 0) -> Ref:
    return {"kind": "multisine", "rms": rms, "f_low": f_low, "f_high": f_high, "components": components, "seed": seed}


def paper_set(k: int) -> dict[str, Ref]:
    """Reference Set k (1..5): 5 deg azimuth sine and 5 deg elevation cosine at k Hz."""
    if k not in (1, 2, 3, 4, 5):
        raise ValueError(f"reference set must be 1..5, got {k}")
    a = math.radians(5.0)
    return {"azimuth": sine(a, float(k)), "elevation": cosine(a, float(k))}


def tuning_pulse() -> dict[str, Ref]:
    """The paper's tuning input on both axes: +-3 deg, 2 s period, 50% duty."""
    p = pulse(math.radians(3.0), 2.0, 0.5)
    return {"azimuth": p, "elevation": dict(p)}


def paper_chirp() -> dict[str, Ref]:
    """The bandwidth chirp of Fig. 17 on both axes: 1 deg, 0 -> 20 Hz in 10 s."""
    c = chirp(math.radians(1.0), 0.0, 20.0, 10.0)
    return {"azimuth": c, "elevation": dict(c)}


def paper_fig17b() -> dict[str, Ref]:
    """The input of Fig. 17(b) on both axes: 1 deg @ 5 Hz, an azimuth sine and an elevation
    cosine (as the Reference Sets pair them; the paper shows the azimuth only)."""
    a = math.radians(1.0)
    return {"azimuth": sine(a, 5.0), "elevation": cosine(a, 5.0)}


class Edge(NamedTuple):
    """One jump of a reference: it starts at ``start`` s, is complete at ``end`` s (``end ==
    start`` for an ideal step) and changes the reference by ``jump`` rad."""

    start: float
    end: float
    jump: float


def edges(ref: Ref, duration: float) -> list[Edge]:
    """The jumps of ``ref`` (one axis) that start in ``[0, duration]`` s: every edge of a
    ``pulse`` (the rising edges at ``k period``, from ``-amplitude`` to ``+amplitude``, and the
    falling ones at ``k period + duty period``; with ``rise = 0`` the reference starts at
    ``+amplitude`` at t = 0, so there is no edge at 0) and every level change of ``steps``
    (levels start from 0). Other kinds have none (``[]``). An edge at ``duration`` itself is
    included: a run's samples are at the ends of its control periods, the last one at
    ``duration`` s, where such a jump has already happened."""
    kind = ref.get("kind")
    out: list[Edge] = []
    if kind == "pulse":
        a, period, duty, rise = (
            float(ref["amplitude"]),
            float(ref["period"]),
            float(ref.get("duty", 0.5)),
            float(ref.get("rise", 0.0)),
        )
        k = 0
        while k * period <= duration:
            t_up, t_down = k * period, (k + duty) * period
            if rise > 0 or k > 0:
                out.append(Edge(t_up, t_up + rise, 2 * a))
            if t_down <= duration:
                out.append(Edge(t_down, t_down + rise, -2 * a))
            k += 1
    elif kind == "steps":
        prev, rise = 0.0, float(ref["rise"])
        for t0, v in zip(ref["times"], ref["values"]):
            if v != prev and t0 <= duration and t0 + rise > 0:
                out.append(Edge(float(t0), float(t0) + rise, float(v) - prev))
            prev = float(v)
    return [e for e in out if e.jump != 0]


def training_sweep(duration: float = 20.0) -> dict[str, Ref]:
    """The paper's training sweep: 30->1 deg azimuth, 15->1 deg elevation, 0.5->5 Hz."""
    return {
        "azimuth": sweep(math.radians(30.0), math.radians(1.0), 0.5, 5.0, duration),
        "elevation": sweep(math.radians(15.0), math.radians(1.0), 0.5, 5.0, duration, cosine=True),
    }
