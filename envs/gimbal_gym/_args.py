"""argparse value types shared by the command-line tools."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def positive_float(upper: float, unit: str = "") -> Callable[[str], float]:
    """An argparse ``type``: a finite float in ``(0, upper]`` (an argparse error otherwise)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(v) and 0 < v <= upper):
            raise argparse.ArgumentTypeError(f"must be finite, > 0 and <= {upper:g}{unit}, got {text!r}")
        return v

    return parse


def int_in(low: int, high: int | None = None, what: str = "an integer") -> Callable[[str], int]:
    """An argparse ``type``: an integer in ``[low, high)`` (no upper bound when ``high`` is None)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {what}: {text!r}") from None
        if v < low or (high is not None and v >= high):
            bound = f"[{low}, {high})" if high is not None else f">= {low}"
            raise argparse.ArgumentTypeError(f"must be {what} {bound}, got {text!r}")
        return v

    return parse


def float_in(low: float, high: float, unit: str = "") -> Callable[[str], float]:
    """An argparse ``type``: a finite float in ``[low, high]``."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(v) and low <= v <= high):
            raise argparse.ArgumentTypeError(f"must be in [{low:g}, {high:g}]{unit}, got {text!r}")
        return v

    return parse


#: A seed: an integer in [0, 2^63) (the JSON-safe range of the counter-based streams' keys).
seed = int_in(0, 2**63)
#: A count: an integer >= 1.
positive_int = int_in(1)


def any_positive_float(text: str) -> float:
    """An argparse ``type``: a finite float > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be finite and > 0, got {text!r}")
    return v
