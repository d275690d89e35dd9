"""The result of one reproduced item: the paper's figure or number beside ours, the pre-registered
criterion, the numbers it was judged on, the verdict, the files, and the report's text."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .protocol import CLASSES, item_verdict, verdict_class


@dataclass
class Outcome:
    """What an item reports.

    ``paper`` and ``ours`` are JSON values (numbers or small dicts). ``criterion`` is one sentence:
    the protocol's pre-registered criterion of the item, or the rule of its prediction cells.
    ``measured`` holds the numbers the verdict was judged on. ``verdict`` starts with a class of
    :data:`.protocol.CLASSES` (``verified``, ``calibrated``, ``reproduced``, ``differs``,
    ``inconclusive``) and says why, measured. ``predictions`` are the item's
    ``protocol.predictions`` entries (:func:`.protocol.prediction_entry`). ``files`` are file names in
    the output directory; ``details`` is markdown for the report; ``data`` is further JSON."""

    paper: Any
    ours: Any
    verdict: str
    criterion: str
    measured: dict[str, Any]
    files: list[str] = field(default_factory=list)
    details: str = ""
    data: dict[str, Any] = field(default_factory=dict)
    predictions: list[dict[str, Any]] = field(default_factory=list)
    headline: tuple[str, str] | None = None
    """A short text of the paper's figure and of ours for the report's summary table."""

    def __post_init__(self) -> None:
        verdict_class(self.verdict)


Judgement = tuple[str, str, list[dict[str, Any]]]
"""How an item was judged: its verdict, the criterion it was judged by, and its prediction cells
(none for a pre-registered criterion); :func:`by_criterion` and :func:`by_cells` make one."""


def by_criterion(item: str, cls: str, text: str) -> Judgement:
    """An item judged by its pre-registered criterion (class ``cls``, why ``text``)."""
    from .protocol import item_criterion

    return verdict(cls, text), item_criterion(item), []


def by_cells(entries: list[dict[str, Any]], note: str = "") -> Judgement:
    """An item judged by its prediction cells ``entries`` (the protocol's ``item_rule``), its
    verdict ending with ``note`` (if any)."""
    from .protocol import protocol

    return from_cells(entries, note), protocol()["item_rule"], entries


def judged_outcome(
    judgement: Judgement,
    paper: Any,
    ours: Any,
    measured: dict[str, Any],
    files: list[str],
    details: str,
    headline: tuple[str, str],
) -> Outcome:
    """The Outcome of an item judged so (:func:`by_criterion` or :func:`by_cells`)."""
    v, criterion, predictions = judgement
    return Outcome(paper, ours, v, criterion, measured, files, details, predictions=predictions, headline=headline)


def verdict(cls: str, why: str) -> str:
    """A verdict of class ``cls`` that says ``why``."""
    if cls not in CLASSES:
        raise ValueError(f"unknown verdict class {cls!r}")
    return f"{cls}: {why}"


def from_cells(entries: list[dict[str, Any]], why: str = "") -> str:
    """The verdict of an item whose verdict is its prediction cells' (the protocol's ``item_rule``)."""
    cls = item_verdict([e["class"] for e in entries])
    text = "; ".join(f"{e['id']} {e['class']}" for e in entries)
    return verdict(cls, text + (f"; {why}" if why else ""))


def md_cell(v: Any) -> str:
    """A markdown table cell: ``|`` escaped, no line breaks."""
    return str(v).replace("|", "\\|").replace("\n", " ")


def md_table(header: list[str], rows: list[list[Any]]) -> str:
    """A markdown table."""
    out = ["| " + " | ".join(md_cell(c) for c in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(md_cell(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def predictions_table(entries: list[dict[str, Any]]) -> str:
    """The item's prediction cells as a markdown table."""
    from .protocol import band_text

    rows = [
        [
            e["id"],
            e["cell"],
            e["paper"],
            band_text(e["band"]),
            _n(e["ours"]["mean"]),
            f"{_n(e['ours']['min'])} .. {_n(e['ours']['max'])}",
            e["ours"]["runs"],
            e["class"],
        ]
        for e in entries
    ]
    return md_table(["id", "cell", "paper", "band", "ours (mean)", "range", "runs", "verdict"], rows)


def _n(v: Any) -> str:
    return "n/a" if v is None else f"{v:.4g}"
