"""How the experiments read a response, the way a reader reads the paper's figures.

- ``reached_amplitude_deg``: ``max |y|`` for ``t >= from_s`` (deg): the peak a reader sees in
  Figs. 16, 17(b), 28 (the offset a disturbance's bias causes included), as the paper regime's
  calibration (``gg.controllers.calibration``) measures it.
- ``sine_fit``: amplitude, phase and offset of a least-squares sine at a known frequency; the phase
  lag of a response is its phase behind the reference's (deg, positive = behind).
- ``chirp_gain_at`` / ``bandwidth_hz``: the gain of a chirp response (one-cycle sine fits along the
  chirp, ``gg.metrics.frequency_response``) at a frequency, and its lowest -3 dB (70.7%) crossing.
- ``open_loop_shape``: Sec. III-B's three observations of an open-loop response: amplitude over
  the reference's, mean offset, and how far the shape is from a sine.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from gimbal_gym import metrics

SQRT_HALF = math.sqrt(0.5)
"""The -3 dB gain (70.7%)."""


def reached_amplitude_deg(t: np.ndarray, y: np.ndarray, from_s: float = 1.0) -> float:
    """``max |y|`` (deg) over ``t >= from_s`` s; ``y`` in rad."""
    sel = np.asarray(t) >= from_s
    if not sel.any():
        raise ValueError(f"no samples at t >= {from_s} s")
    return float(np.degrees(np.max(np.abs(np.asarray(y)[sel]))))


def sine_fit(t: np.ndarray, y: np.ndarray, freq_hz: float) -> tuple[float, float, float]:
    """Least-squares ``y ~ A sin(w t + phi) + c`` at ``freq_hz``: returns ``(A, phi, c)`` (units of
    ``y``, rad, units of ``y``)."""
    w = 2.0 * math.pi * freq_hz
    t = np.asarray(t, dtype=np.float64)
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    (a, b, c), *_ = np.linalg.lstsq(basis, np.asarray(y, dtype=np.float64), rcond=None)
    return float(math.hypot(a, b)), float(math.atan2(b, a)), float(c)


def phase_lag_deg(t: np.ndarray, y: np.ndarray, r: np.ndarray, freq_hz: float, from_s: float = 1.0) -> float:
    """The phase lag (deg, positive = the response ``y`` is behind the reference ``r``) of sine fits
    at ``freq_hz`` over ``t >= from_s``, wrapped to (-180, 180]."""
    sel = np.asarray(t) >= from_s
    _, py, _ = sine_fit(t[sel], y[sel], freq_hz)
    _, pr, _ = sine_fit(t[sel], r[sel], freq_hz)
    lag = math.degrees(pr - py)
    return float((lag + 180.0) % 360.0 - 180.0) if lag != 180.0 else 180.0


def chirp_response(t: np.ndarray, y: np.ndarray, reference: Mapping[str, Any]) -> dict[str, Any]:
    """``gg.metrics.frequency_response`` of a chirp response (one-cycle windows)."""
    return metrics.frequency_response(np.ascontiguousarray(t), np.ascontiguousarray(y), dict(reference), cycles=1.0)


def chirp_gain_at(fr: Mapping[str, Any], freq_hz: float) -> float | None:
    """The gain of a chirp response ``fr`` at ``freq_hz``, interpolated linearly between its points
    (None outside them)."""
    f, g = np.asarray(fr["freq_hz"]), np.asarray(fr["gain"])
    order = np.argsort(f)
    f, g = f[order], g[order]
    if len(f) == 0 or freq_hz < f[0] or freq_hz > f[-1]:
        return None
    return float(np.interp(freq_hz, f, g))


def bandwidth_hz(fr: Mapping[str, Any]) -> float | None:
    """The lowest -3 dB crossing of a chirp response (Hz; None when the gain stays above 70.7%):
    ``gg.metrics.frequency_response``'s ``bandwidth_hz``."""
    bw = fr.get("bandwidth_hz")
    return None if bw is None else float(bw)


def open_loop_shape(t: np.ndarray, y: np.ndarray, amplitude: float, freq_hz: float, from_s: float) -> dict[str, float]:
    """Sec. III-B's observations of an open-loop response ``y`` (rad) to a sine of ``amplitude``
    (rad) at ``freq_hz``, over ``t >= from_s``: ``amplitude_ratio`` (half the peak-to-peak over the
    reference amplitude), ``mean_offset_deg`` (the mean of ``y``), ``fundamental_ratio`` (the
    amplitude of the sine fit at ``freq_hz`` over the reference's) and ``distortion`` (the RMS of
    what the fit leaves, over the RMS of the fitted sine: 0 for a pure sine)."""
    sel = np.asarray(t) >= from_s
    ts, ys = np.asarray(t)[sel], np.asarray(y)[sel]
    a, phi, c = sine_fit(ts, ys, freq_hz)
    fitted = a * np.sin(2 * math.pi * freq_hz * ts + phi) + c
    rest = float(np.sqrt(np.mean((ys - fitted) ** 2)))
    return {
        "amplitude_ratio": float(0.5 * (ys.max() - ys.min()) / amplitude),
        "mean_offset_deg": float(np.degrees(ys.mean())),
        "fundamental_ratio": a / amplitude,
        "distortion": rest / (a / math.sqrt(2.0)) if a > 0 else math.inf,
    }


def tracking_deg(trace: Mapping[str, Any], axis: int, from_s: float = 0.0) -> dict[str, float]:
    """Mean absolute and peak tracking error (deg) of ``axis`` (0 azimuth, 1 elevation) of a
    closed-loop trace over ``t >= from_s`` (``gg.metrics.tracking``, as the benchmark suite)."""
    sel = np.asarray(trace["t"]) >= from_s
    e = np.degrees(trace["reference"][sel, axis, 0] - trace["state"][sel, 2 * axis])
    m = metrics.tracking(np.ascontiguousarray(e))
    return {"mean_abs_deg": float(m["mean_abs"]), "peak_deg": float(m["peak"])}
