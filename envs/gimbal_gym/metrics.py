"""Tracking metrics (Tables II-III, Figs. 17, 23), computed in Rust: ``tracking(e)`` ->
``{"mean_abs", "peak", "rms"}``; ``frequency_response(t, y, reference)`` -> gain and phase lag
against frequency with ``"bandwidth_hz"`` (where the gain falls to 70.7%); ``percent_decrease``
(positive = better than the base, as in the paper)."""

from ._core import frequency_response, percent_decrease, tracking

__all__ = ["frequency_response", "percent_decrease", "tracking"]
