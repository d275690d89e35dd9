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
