"""Reference signals (angles in rad, frequencies in Hz, times in s), as JSON-able dicts that the
Rust core evaluates with analytic velocity and acceleration.

``evaluate(ref, t)`` returns ``(pos, vel, acc)`` arrays. A two-axis reference is a dict
``{"azimuth": ref, "elevation": ref}``; ``paper_set(k)``, ``tuning_pulse()``, ``paper_chirp()``,
``paper_fig17b()`` and ``training_sweep()`` build the paper's. ``edges(ref, duration)`` lists the
jumps of a pulse or steps reference (the instants a tracking metric may need to leave out).
``PAPER_TABLES`` is what the paper's Tables II-III report on Reference Sets 1 and 5.

Everything here is the core's (``src/reference/``): the builders (``sine``, ``pulse``, ...) give
the dict the core reads, with its defaults filled in and its field types checked (ranges are
checked where a reference is used); the paper's references, the edges and the tables come from
the core as they are.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from . import _core
from ._core import evaluate

__all__ = [
    "PAPER_TABLES",
    "Edge",
    "chirp",
    "constant",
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


def _paper_tables() -> dict[int, dict[str, tuple[float, float]]]:
    out: dict[int, dict[str, tuple[float, float]]] = {}
    for _table, k, name, mean_pct, peak_pct in _core.PAPER_TABLES:
        out.setdefault(k, {})[name] = (mean_pct, peak_pct)
    return out


PAPER_TABLES = _paper_tables()
"""The paper's Tables II (Reference Set 1) and III (Reference Set 5): per set, per controller
(its name in the benchmark's tables: ``pid+mlp``, ``adrc``, ``inverse``), the percent decrease of
the azimuth's (mean tracking error, peak error) with respect to the PID (positive = better)."""


def _make(kind: str, **fields: Any) -> Ref:
    return _core.reference(kind, fields)


def sine(amplitude: float, freq_hz: float, phase: float = 0.0, offset: float = 0.0) -> Ref:
    """``offset + amplitude sin(2 pi freq_hz t + phase)``."""
    return _make("sine", amplitude=amplitude, freq_hz=freq_hz, phase=phase, offset=offset)


def cosine(amplitude: float, freq_hz: float, phase: float = 0.0, offset: float = 0.0) -> Ref:
    """``offset + amplitude cos(2 pi freq_hz t + phase)``."""
    return _make("cosine", amplitude=amplitude, freq_hz=freq_hz, phase=phase, offset=offset)


def pulse(amplitude: float, period: float, duty: float = 0.5, rise: float = 0.0) -> Ref:
    """A square pulse train between ``+amplitude`` (the first ``duty`` of each period) and
    ``-amplitude``; ``rise > 0`` smooths each edge into a raised-cosine ramp of ``rise`` s."""
    return _make("pulse", amplitude=amplitude, period=period, duty=duty, rise=rise)


def chirp(amplitude: float, f0: float, f1: float, duration: float, cosine: bool = False) -> Ref:
    """A linear chirp from ``f0`` to ``f1`` Hz over ``duration`` s (continuing at ``f1``)."""
    return _make("chirp", amplitude=amplitude, f0=f0, f1=f1, duration=duration, cosine=cosine)


def sweep(amp_start: float, amp_end: float, f0: float, f1: float, duration: float, cosine: bool = False) -> Ref:
    """A chirp whose amplitude falls linearly from ``amp_start`` to ``amp_end`` (the paper's
    training sweep, Sec. IV-A)."""
    return _make("sweep", amp_start=amp_start, amp_end=amp_end, f0=f0, f1=f1, duration=duration, cosine=cosine)


def steps(times: list[float], values: list[float], rise: float = 0.01) -> Ref:
    """Levels ``values[i]`` from ``times[i]`` on (zero before), raised-cosine edges of ``rise`` s."""
    return _make("steps", times=list(times), values=list(values), rise=rise)


def multisine(rms: float, f_low: float, f_high: float, components: int = 16, seed: int = 0) -> Ref:
    """``components`` sinusoids evenly spaced over ``[f_low, f_high]`` Hz, random phases from
    ``seed``, of total RMS ``rms``."""
    return _make("multisine", rms=rms, f_low=f_low, f_high=f_high, components=components, seed=seed)


def constant(value: float) -> Ref:
    """The level ``value``."""
    return _make("constant", value=value)


def paper_set(k: int) -> dict[str, Ref]:
    """Reference Set k (1..5): 5 deg azimuth sine and 5 deg elevation cosine at k Hz."""
    return _core.paper_reference("set", k)


def tuning_pulse() -> dict[str, Ref]:
    """The paper's tuning input on both axes: +-3 deg, 2 s period, 50% duty."""
    return _core.paper_reference("tuning_pulse")


def paper_chirp() -> dict[str, Ref]:
    """The bandwidth chirp of Fig. 17 on both axes: 1 deg, 0 -> 20 Hz in 10 s."""
    return _core.paper_reference("chirp")


def paper_fig17b() -> dict[str, Ref]:
    """The input of Fig. 17(b) on both axes: 1 deg @ 5 Hz, an azimuth sine and an elevation
    cosine (as the Reference Sets pair them; the paper shows the azimuth only)."""
    return _core.paper_reference("fig17b")


def training_sweep(duration: float | None = None) -> dict[str, Ref]:
    """The paper's training sweep: 30->1 deg azimuth, 15->1 deg elevation, 0.5->5 Hz over
    ``duration`` s (default: the paper's 20 s)."""
    return _core.paper_reference("training_sweep", duration)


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
    return [Edge(*e) for e in _core.reference_edges(ref, duration)]
