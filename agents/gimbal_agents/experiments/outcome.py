"""The result of one reproduced item: the paper's figure or number beside ours, the verdict, the
files, and the report's text."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

REPRODUCED = "reproduced"
BY_CONSTRUCTION = "reproduced by construction (calibration point)"


@dataclass
class Outcome:
    """What an item reports.

    ``paper`` and ``ours`` are JSON values (numbers or small dicts); where the item depends on the
    controller regime, ``ours`` is ``{"paper": ..., "tuned": ...}``. ``verdict`` starts with
    ``"reproduced"`` or ``"differs: "`` and says why, measured. ``files`` are file names in the
    output directory; ``details`` is markdown for the report (tables, the reading of the paper,
    the variant runs); ``data`` is further JSON for reproduce.json."""

    paper: Any
    ours: Any
    verdict: str
    files: list[str] = field(default_factory=list)
    details: str = ""
    data: dict[str, Any] = field(default_factory=dict)
    headline: tuple[str, Any] | None = None
    """A short text of the paper's figure and of ours (a str, or ``{"paper": str, "tuned": str}``) for
    the report's summary table."""


def differs(why: str) -> str:
    """A "differs" verdict."""
    return f"differs: {why}"


def md_cell(v: Any) -> str:
    """A markdown table cell: ``|`` escaped, no line breaks."""
    return str(v).replace("|", "\\|").replace("\n", " ")


def md_table(header: list[str], rows: list[list[Any]]) -> str:
    """A markdown table."""
    out = ["| " + " | ".join(md_cell(c) for c in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(md_cell(c) for c in r) + " |" for r in rows]
    return "\n".join(out)
