"""The identification experiments of Sec. III-B: two-axis references (azimuth sine, elevation
cosine), the paper's three, the held-out one, and experiments read from a JSON list."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gimbal_gym as gg
import numpy as np

from .errors import IdentificationError

__all__ = [
    "HELD_OUT",
    "PAPER_EXPERIMENTS",
    "Experiment",
    "check_excitation",
    "commanded",
    "experiment",
    "load_experiments",
]


@dataclass(frozen=True)
class Experiment:
    """One identification experiment: a two-axis reference (``gg.reference`` dicts, rad, Hz)."""

    name: str
    reference: dict[str, Any]
    label: str = ""


def experiment(
    name: str, az_deg: float, az_hz: float, el_deg: float, el_hz: float, elevation: str = "cosine"
) -> Experiment:
    """An azimuth sine of ``az_deg`` deg at ``az_hz`` Hz with an elevation ``elevation`` ("cosine"
    or "sine") of ``el_deg`` deg at ``el_hz`` Hz."""
    if elevation not in ("sine", "cosine"):
        raise ValueError(f"elevation must be 'sine' or 'cosine', got {elevation!r}")
    el = gg.reference.cosine if elevation == "cosine" else gg.reference.sine
    ref = {"azimuth": gg.reference.sine(math.radians(az_deg), az_hz), "elevation": el(math.radians(el_deg), el_hz)}
    label = f"{az_deg:g} deg @ {az_hz:g} Hz azimuth sine, {el_deg:g} deg @ {el_hz:g} Hz elevation {elevation}"
    return Experiment(name, ref, label)


PAPER_EXPERIMENTS: tuple[Experiment, ...] = (
    experiment("(1)", 10.0, 2.0, 7.0, 2.0),
    experiment("(2)", 3.0, 5.0, 3.0, 5.0),
    experiment("(3)", 5.0, 4.0, 5.0, 4.0),
)
"""The paper's three identification data sets (Sec. III-B), elevation cosines."""

HELD_OUT = experiment("held-out", 6.0, 3.0, 6.0, 3.0)
"""The held-out experiment: 6 deg @ 3 Hz on both axes (no coefficient set is fitted on it)."""


def load_experiments(path: str) -> list[Experiment]:
    """Experiments from a JSON file: a list of ``{"name": str, "reference": {"azimuth": ref,
    "elevation": ref}, "label": str (optional)}`` with ``gg.reference`` dicts (rad, Hz), e.g. the
    ``experiments`` entries of an identification.json. Raises ``ValueError`` naming the file."""
    try:
        with open(path, encoding="utf-8") as f:
            raw = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"experiments file {path!r}: cannot be read as JSON ({e})") from None
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"experiments file {path!r}: must hold a non-empty JSON list of experiments")
    out = []
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict) or not isinstance(entry.get("reference"), dict):
            raise ValueError(f"experiments file {path!r}: entry {i} needs a 'reference' object")
        ref = entry["reference"]
        if set(ref) != {"azimuth", "elevation"}:
            raise ValueError(
                f"experiments file {path!r}: entry {i}: the reference needs exactly 'azimuth' and 'elevation'"
            )
        for axis in ("azimuth", "elevation"):
            try:
                gg.reference.evaluate(ref[axis], np.zeros(1))
            except (ValueError, TypeError) as err:
                raise ValueError(f"experiments file {path!r}: entry {i}, {axis}: {err}") from None
        out.append(Experiment(str(entry.get("name", f"({i + 1})")), ref, str(entry.get("label", ""))))
    return out


def commanded(exp: Experiment, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The commanded state (K, 4) ``[psi, psi_dot, theta, theta_dot]`` and acceleration (K, 2) of
    ``exp`` at the times ``t`` (K,)."""
    pa, va, aa = gg.reference.evaluate(exp.reference["azimuth"], t)
    pe, ve, ae = gg.reference.evaluate(exp.reference["elevation"], t)
    return np.ascontiguousarray(np.stack([pa, va, pe, ve], axis=1)), np.ascontiguousarray(np.stack([aa, ae], axis=1))


def check_excitation(experiments: Sequence[Experiment], duration: float, dt: float) -> None:
    """Raise ``IdentificationError`` when every experiment commands a motionless reference."""
    t = np.arange(max(int(round(duration / dt)), 1)) * dt
    for exp in experiments:
        x, a = commanded(exp, t)
        if np.ptp(x, axis=0).any() or np.abs(a).any():
            return
    raise IdentificationError("no excitation: every experiment commands a motionless reference on both axes")
