"""The markdown of the benchmarks' tables (the throughput suite, ``async_overlap``, ``remote_rate``):
:func:`table` writes one table from its column names and the rows' cells, :func:`section` puts a
caption paragraph above one."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["section", "table"]


def _line(cells: Iterable[object]) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def table(header: str, rows: Iterable[Any], align: str | None = None, fmt: str | None = None) -> str:
    """A markdown table: the ``header`` (the column names, separated by ``" | "``), its rule and
    one line per row of ``rows``: each row a sequence of cells, already formatted, or with
    ``fmt`` a mapping that ``fmt.format(**row)`` formats (the cells separated by ``" | "``, e.g.
    ``"{num_envs} | {ratio:.2f}x"``). ``align`` has one letter per column, ``l`` (``---``) or
    ``r`` (``---:``); default: every column ``l``."""
    columns = header.split(" | ")
    align = "l" * len(columns) if align is None else align
    if len(align) != len(columns) or set(align) - {"l", "r"}:
        raise ValueError(f"align must be one of l/r per column ({len(columns)}), got {align!r}")
    rule = "|" + "|".join("---:" if a == "r" else "---" for a in align) + "|"
    lines = (_line([fmt.format(**r)]) if fmt is not None else _line(r) for r in rows)
    return "\n".join([_line(columns), rule, *lines])


def section(caption: str, body: str) -> list[str]:
    """The lines of a caption paragraph and the ``body`` (a table) under it, each after a blank
    line: what a report adds to its list of lines."""
    return ["", caption, "", body]
