"""The reproduction protocol (docs/PROTOCOL.md) on the reproduction's side: the protocol file and
the shipped calibration (``gg.controllers.protocol()``, ``gg.controllers.shipped_presets()``), the
members of the admissible set that carry the predictions, the runs, the peak metric, and the verdict
rules that turn runs into ``reproduced`` / ``inconclusive`` / ``differs``.

Verdict classes (every item's verdict starts with one): ``verified`` (a consistency or identity
check), ``calibrated`` (a target of the fit: never a reproduction), ``reproduced``, ``differs``
(with the measured reason), ``inconclusive``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gimbal_gym as gg

VERIFIED, CALIBRATED, REPRODUCED, DIFFERS, INCONCLUSIVE = (
    "verified",
    "calibrated",
    "reproduced",
    "differs",
    "inconclusive",
)
CLASSES = (VERIFIED, CALIBRATED, REPRODUCED, DIFFERS, INCONCLUSIVE)
"""The verdict classes, in the report's order."""

PROTOCOL_FILE = "src/control/presets/protocol.json"
"""Where the protocol lives in the repository (it ships inside the extension as well)."""

MAJORITY = 0.8
"""The share of runs a reproduced cell or criterion needs."""


def protocol() -> dict[str, Any]:
    """The protocol file as a dict."""
    return gg.controllers.protocol()


def calibration() -> dict[str, Any]:
    """The shipped calibration block (``presets/paper.json``'s ``pid.calibration``)."""
    return gg.controllers.shipped_presets()["pid"]["calibration"]


def verdict_class(verdict: str) -> str:
    """The class a verdict starts with (ValueError for one that starts with none)."""
    head = verdict.split(":", 1)[0].strip()
    if head not in CLASSES:
        raise ValueError(f"verdict {verdict!r} starts with none of {', '.join(CLASSES)}")
    return head


@dataclass(frozen=True)
class Member:
    """A member of the admissible set: its name and its PID (a partial configuration merged over
    the paper regime's preset: both axes' gains and the structure)."""

    name: str
    pid: dict[str, Any]
    measured: dict[str, Any]


def members(quick: bool = False) -> list[Member]:
    """The members that carry the predictions, the central one (the paper regime's PID) first.
    ``quick`` changes nothing here: every member runs, with fewer seeds and initialisations."""
    del quick
    out = []
    for m in calibration()["members"]:
        g = m["gains"]
        gains = {k: float(g[k]) for k in ("kp", "kv", "ki", "kd")}
        out.append(
            Member(
                m["name"],
                {"azimuth": gains, "elevation": dict(gains), "feedforward": bool(m["feedforward"])},
                m["measured"],
            )
        )
    return out


def runs(quick: bool) -> tuple[list[int], list[int]]:
    """The noise seeds and network initialisations of the runs."""
    r = protocol()["runs"]
    r = r["quick"] if quick else r
    return [int(s) for s in r["noise_seeds"]], [int(i) for i in r["nn_inits"]]


def peak_metric() -> str:
    """The peak metric the calibration chose (one of ``gg.metrics.PEAK_METRICS``)."""
    return str(calibration()["peak_metric"]["chosen"])


def prediction(pid: str) -> dict[str, Any]:
    """The pre-registered prediction ``pid`` (its ``cell``, ``paper``, ``band``, ...)."""
    for p in protocol()["predictions"]:
        if p["id"] == pid:
            return p
    raise KeyError(f"the protocol has no prediction {pid!r}")


def item_criterion(item_id: str) -> str:
    """The pre-registered criterion of an item (the protocol's ``item_criteria``)."""
    return str(protocol()["item_criteria"][item_id])


def _side(v: float | None, band: Sequence[float | None]) -> str:
    """``"in"``, ``"below"``, ``"above"`` or ``"none"`` (not measured) for a value and a band."""
    if v is None or not math.isfinite(v):
        return "none"
    lo, hi = band
    if lo is not None and v < lo:
        return "below"
    if hi is not None and v > hi:
        return "above"
    return "in"


def band_text(band: Sequence[float | None]) -> str:
    """A band as text: ``[34, 55]``, ``>= 85``, ``<= -100``."""
    lo, hi = band
    if lo is None:
        return f"<= {hi:g}"
    if hi is None:
        return f">= {lo:g}"
    return f"[{lo:g}, {hi:g}]" if lo != hi else f"= {lo:g}"


def cell_verdict(
    values: Sequence[float | None], band: Sequence[float | None], also: Sequence[bool] | None = None
) -> tuple[str, dict[str, Any]]:
    """The verdict class of one prediction cell from its runs, and the numbers behind it.

    A run is inside when its value lies in ``band`` (ends included; ``None`` = unbounded) and, if
    ``also`` is given, its extra condition holds. ``reproduced``: the mean and at least 80% of the
    runs inside (with ``also``, the mean counts as inside only if every run's condition holds for
    at least 80% of the runs, as the runs do); ``differs``: every run outside on one common side
    (below, above, or inside the band but failing ``also``); ``inconclusive`` otherwise.
    """
    if not values:
        raise ValueError("a cell needs at least one run")
    sides = [_side(v, band) for v in values]
    if also is not None:
        if len(also) != len(values):
            raise ValueError("`also` needs one condition per run")
        sides = ["also" if s == "in" and not a else s for s, a in zip(sides, also)]
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    mean = sum(finite) / len(finite) if finite else None
    inside = sum(s == "in" for s in sides)
    frac = inside / len(values)
    mean_in = _side(mean, band) == "in" and (also is None or sum(also) >= MAJORITY * len(also))
    if mean_in and frac >= MAJORITY:
        cls = REPRODUCED
    elif inside == 0 and len(set(sides)) == 1 and sides[0] != "none":
        cls = DIFFERS
    else:
        cls = INCONCLUSIVE
    stats = {
        "mean": mean,
        "min": min(finite) if finite else None,
        "max": max(finite) if finite else None,
        "runs": len(values),
        "inside": inside,
        "sides": {s: sides.count(s) for s in sorted(set(sides))},
    }
    return cls, stats


def criterion_verdict(holds: Sequence[bool], every_run: bool = False) -> str:
    """The verdict class of an item criterion over its runs: ``reproduced`` when it holds in at
    least 80% of them (in all of them when ``every_run``), ``differs`` when it holds in none,
    ``inconclusive`` otherwise."""
    if not holds:
        raise ValueError("a criterion needs at least one run")
    n = sum(bool(h) for h in holds)
    if (n == len(holds)) if every_run else (n >= MAJORITY * len(holds)):
        return REPRODUCED
    return DIFFERS if n == 0 else INCONCLUSIVE


def item_verdict(cells: Sequence[str]) -> str:
    """The class of an item from its cells' classes (the protocol's ``item_rule``): ``differs`` if
    any cell differs, ``reproduced`` if every cell is, ``inconclusive`` otherwise."""
    if not cells:
        raise ValueError("an item needs at least one cell")
    if DIFFERS in cells:
        return DIFFERS
    return REPRODUCED if all(c == REPRODUCED for c in cells) else INCONCLUSIVE


def prediction_entry(
    pid: str, values: Sequence[float | None], also: Sequence[bool] | None = None, why: str = ""
) -> dict[str, Any]:
    """The ``protocol.predictions`` entry of reproduce.json for prediction ``pid``: its cell, the
    paper's figure, the band, ``ours: {mean, min, max, runs}`` and the verdict (with ``why``, the
    measured reason, where it does not reproduce)."""
    p = prediction(pid)
    band = [p["band"][0], p["band"][1]]
    cls, stats = cell_verdict(values, band, also)
    inside = f"{stats['inside']} of {stats['runs']} in the band {band_text(band)}"
    if also is not None:
        alone = stats["inside"] + stats["sides"].get("also", 0)
        inside = f"{stats['inside']} of {stats['runs']} in the band {band_text(band)} and {p['also']} ({alone} in the band alone)"
    text = f"{cls}: mean {_num(stats['mean'])} (runs {_num(stats['min'])} to {_num(stats['max'])}, {inside})"
    if why and cls != REPRODUCED:
        text += f"; {why}"
    return {
        "id": pid,
        "cell": p["cell"],
        "paper": p["paper"],
        "band": band,
        "ours": {k: stats[k] for k in ("mean", "min", "max", "runs")},
        "values": [None if v is None or not math.isfinite(v) else float(v) for v in values],
        "verdict": text,
        "class": cls,
    }


def target_entries(measured_by_member: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The ``protocol.targets`` entries of reproduce.json: every target with the central member's
    value as ``ours`` (the paper regime's PID), the range over the members, and whether it is met."""
    out = []
    central = next(iter(measured_by_member.values()))
    for t in protocol()["targets"]:
        ours = central.get(t["id"])
        vals = [float(v) for m in measured_by_member.values() if (v := m.get(t["id"])) is not None]
        out.append(
            {
                "id": t["id"],
                "source": t["source"],
                "what": t["what"],
                "paper": t["paper"],
                "ours": ours,
                "members": {name: m.get(t["id"]) for name, m in measured_by_member.items()},
                "range": [min(vals), max(vals)] if vals else None,
                "tolerance": t["tolerance"],
                "unit": t["unit"],
                "role": t["role"],
                "met": ours is not None and abs(ours - t["paper"]) <= t["tolerance"],
            }
        )
    return out


def _num(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4g}"
