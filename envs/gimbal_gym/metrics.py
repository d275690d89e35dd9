"""Tracking metrics (Tables II-III, Figs. 17, 23), computed in Rust: ``tracking(e)`` ->
``{"mean_abs", "peak", "rms"}``; ``frequency_response(t, y, reference)`` -> gain and phase lag
against frequency with ``"bandwidth_hz"`` (the lowest frequency at which the gain is below
1/sqrt(2), i.e. 70.7%, interpolated; ``None`` when no point is below it: not reached);
``percent_decrease`` (positive = better than the base, as in the paper); ``peak_error(metric,
t, r, y, amplitude, freq_hz)``, the candidate definitions of the paper's undefined "peak error"
(``PEAK_METRICS``; docs/PROTOCOL.md, "The peak metric").

In Python: ``peak_outside_edges(t, e, edges)``, the peak error of a reference with jumps (the
pulse, steps) outside the instants right after each jump, and ``reached_amplitude(t, y,
freq_hz)``, the peak ``max |y|`` of a sinusoidal response after its first period.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ._core import PEAK_METRICS, frequency_response, peak_error, percent_decrease, tracking
from .reference import Edge

__all__ = [
    "EDGE_WINDOW_MAX_S",
    "PEAK_METRICS",
    "edge_mask",
    "frequency_response",
    "peak_error",
    "peak_outside_edges",
    "percent_decrease",
    "reached_amplitude",
    "tracking",
]

EDGE_WINDOW_MAX_S = 0.25
"""The longest stretch after a jump that :func:`peak_outside_edges` leaves out, s."""


def _series(t: ArrayLike, v: ArrayLike, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``t`` and ``v`` as float64 1-D arrays of one length, every value finite (as the Rust
    metrics refuse a NaN: ``NonFiniteError`` naming the element), or the error saying what is
    wrong."""
    from ._core import NonFiniteError

    given = {"t": np.asarray(t), name: np.asarray(v)}
    for what, a in given.items():  # (numbers: a bool is no sample, and a complex one loses its part)
        if a.dtype.kind not in "iuf":
            raise TypeError(f"`{what}` must hold real numbers, got an array of dtype {a.dtype}")
    ts, vs = (a.astype(np.float64, copy=False) for a in given.values())
    if ts.shape != vs.shape or ts.ndim != 1:
        raise ValueError(f"t and {name} must be 1-D arrays of one length, got shapes {ts.shape} and {vs.shape}")
    for what, a in (("t", ts), (name, vs)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            err = NonFiniteError(f"non-finite value (NaN or inf) in `{what}[{bad[0]}]`")
            # (its field, as the Rust metrics name it)
            err.field = f"{what}[{bad[0]}]"  # type: ignore[attr-defined]
            raise err
    return ts, vs


def edge_mask(t: ArrayLike, e: ArrayLike, edges: Sequence[Edge], max_window: float = EDGE_WINDOW_MAX_S) -> np.ndarray:
    """``True`` for the samples :func:`peak_outside_edges` keeps (see there); ``t`` in s, ``e``
    the tracking error ``reference - response`` (any unit), ``edges`` the reference's jumps."""
    ts, es = _series(t, e, "e")
    if not (np.isfinite(max_window) and max_window >= 0):
        raise ValueError(f"max_window must be finite and >= 0 s, got {max_window!r}")
    keep = np.ones(ts.shape, dtype=bool)
    for edge in edges:
        # the reference has completed the jump from edge.end on; the response has caught up when
        # the error no longer has the jump's sign (it crosses zero)
        search = np.nonzero((ts >= edge.end) & (ts < edge.start + max_window))[0]
        crossed = search[np.sign(es[search]) != np.sign(edge.jump)]
        stop = ts[crossed[0]] if crossed.size else edge.start + max_window
        keep &= ~((ts >= edge.start) & (ts < stop))
    return keep


def peak_outside_edges(
    t: ArrayLike, e: ArrayLike, edges: Sequence[Edge], max_window: float = EDGE_WINDOW_MAX_S
) -> float | None:
    """The peak ``max |e|`` of the tracking error of a reference with jumps, leaving out the
    samples from each jump's start until the error first crosses zero after the jump is complete
    (the response reaching the new level), and at most ``max_window`` s (default 0.25 s) after
    the jump's start. ``None`` if no sample is left.

    Why this window: at a jump the error equals the jump (6 deg for the +-3 deg pulse) whatever
    the controller does, so a plain peak says nothing. Ending the window at the first zero
    crossing keeps everything from there on, so an overshoot (the error's opposite sign right
    after the crossing) is always measured, however fast the controller is; a fixed window (say
    100 ms) would hide the overshoot of a controller that rises within it and would still count
    the rise of a slower one. The cap bounds the window for a response that never crosses
    (overdamped, or held off the level by a disturbance): from 0.25 s after the jump (an eighth
    of the paper's 2 s pulse period) its remaining error counts."""
    _, es = _series(t, e, "e")
    keep = edge_mask(t, es, edges, max_window)
    if not keep.any():
        return None
    return float(np.max(np.abs(es[keep])))


def reached_amplitude(t: ArrayLike, y: ArrayLike, freq_hz: float) -> float | None:
    """The peak ``max |y|`` of a response to a sinusoid of ``freq_hz`` Hz over ``t >= 1 /
    freq_hz`` s (after the first reference period, so the start-up transient is left out; the
    window the paper regime's calibration uses, t >= 1 s at 1 Hz), in the units of ``y``.
    ``None`` if no sample lies in the window."""
    ts, ys = _series(t, y, "y")
    if not (np.isfinite(freq_hz) and freq_hz > 0):
        raise ValueError(f"freq_hz must be finite and > 0, got {freq_hz!r}")
    sel = ts >= 1.0 / freq_hz
    return float(np.max(np.abs(ys[sel]))) if sel.any() else None
