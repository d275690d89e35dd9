"""The README's results table, generated from a `gimbal-gym reproduce` run's reproduce.json.

    python scripts/results_table.py                 # print the table of docs/results/reproduce.json
    python scripts/results_table.py --write         # put it into README.md between the markers
    python scripts/results_table.py --check         # exit 1 when README.md's table is not current

The table lists the protocol's predictions (the paper's figure, the pre-registered band, ours as the
mean and range over the runs, the verdict) and every item's class; docs/results/reproduce.json is the
committed output of the full run (`gimbal-gym reproduce --out runs/reproduce`, then copy
runs/reproduce/reproduce.json there).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from gimbal_agents.experiments.protocol import CLASSES, band_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "docs", "results", "reproduce.json")
README = os.path.join(ROOT, "README.md")
START, END = "<!-- results-table:start -->", "<!-- results-table:end -->"


def _n(v: Any) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, (int, float)):
        return f"{v:.3g}"
    return str(v)


def table(doc: dict[str, Any]) -> str:
    """The markdown of the results: the counts, the predictions and the items by class."""
    items = doc["items"]
    counts = {c: [it["id"] for it in items if it["class"] == c] for c in CLASSES}
    lines = [
        f"{len(counts['reproduced'])} of {len(items)} items reproduced"
        + (" (a `--quick` run)" if doc.get("quick") else "")
        + "; "
        + "; ".join(
            f"{c}: {', '.join(counts[c])}" for c in CLASSES if c not in ("reproduced", "calibrated") and counts[c]
        )
        + f"; calibrated: the {len(doc['protocol']['targets'])} targets below"
        + f" ({sum(t['met'] for t in doc['protocol']['targets'])} met), never counted as reproductions.",
        "",
        "| prediction | the paper | band | ours: mean (range, runs) | verdict |",
        "|---|---|---|---|---|",
    ]
    for p in doc["protocol"]["predictions"]:
        o = p["ours"]
        lines.append(
            f"| {p['id']} | {_n(p['paper'])} | {band_text(p['band'])} | {_n(o['mean'])} ({_n(o['min'])} to"
            f" {_n(o['max'])}, {o['runs']}) | {p['class']} |"
        )
    lines += ["", "| target (calibrated) | the paper | ours | met |", "|---|---|---|---|"]
    for t in doc["protocol"]["targets"]:
        lines.append(
            f"| {t['id']} | {t['paper']:g} ± {t['tolerance']:g} | {_n(t['ours'])} | {'yes' if t['met'] else 'no'} |"
        )
    return "\n".join(lines)


def block(doc: dict[str, Any]) -> str:
    """The README block, markers included."""
    return f"{START}\n{table(doc)}\n{END}"


def readme_block(text: str) -> str | None:
    """The block in README.md's text (markers included), or None."""
    i, j = text.find(START), text.find(END)
    return None if i < 0 or j < i else text[i : j + len(END)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=RESULTS, help="the reproduce.json to render (default docs/results/)")
    ap.add_argument("--write", action="store_true", help="write the table into README.md")
    ap.add_argument("--check", action="store_true", help="exit 1 when README.md's table is not current")
    args = ap.parse_args(argv)
    with open(args.results, encoding="utf-8") as f:
        doc = json.load(f)
    new = block(doc)
    if not (args.write or args.check):
        print(new)
        return 0
    with open(README, encoding="utf-8") as f:
        text = f.read()
    old = readme_block(text)
    if old is None:
        print(f"README.md has no {START} ... {END} block", file=sys.stderr)
        return 1
    if args.check:
        if old != new:
            print(
                "README.md's results table is not current: run python scripts/results_table.py --write", file=sys.stderr
            )
            return 1
        return 0
    with open(README, "w", encoding="utf-8") as f:
        f.write(text.replace(old, new))
    return 0


if __name__ == "__main__":
    sys.exit(main())
