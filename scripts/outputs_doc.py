"""The docs' tables of the envs' outputs, generated from the field table (src/batch/fields.rs,
exported as ``gimbal_gym._core.FIELDS`` and the tables derived from it) and the plant parameters
(src/randomize/plant_params.rs): the step infos, ``info["episode"]``, the reset infos and the
plant parameters in docs/OUTPUTS.md, the server's observations in docs/SERVER.md. Each table sits
between ``<!-- generated: NAME -->`` and ``<!-- end generated -->``.

    python scripts/outputs_doc.py          # rewrite the tables
    python scripts/outputs_doc.py --check  # exit 1 if a table is not current

``tests/python/test_outputs.py`` checks that the docs are current.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from gimbal_gym import _core

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = ROOT / "docs" / "OUTPUTS.md"
SERVER = ROOT / "docs" / "SERVER.md"
_BLOCK = re.compile(r"(<!-- generated: (\S+) -->\n)(.*?)(<!-- end generated -->)", re.S)
_WIRE_TYPES = {"float32": "FLOAT", "float64": "DOUBLE", "bool": "BOOL", "int64": "INT64", "uint64": "UINT64"}


def _fields() -> dict[tuple[str, bool], dict]:
    return {(f["name"], f["query"]): f for f in _core.FIELDS}


def _shape(f: dict, column: int | None = None, wire: bool = False) -> str:
    """The shape as Python (``(num_envs, 2)``) or the server (``[n, 2]``) writes it."""
    w = f["width"]
    if wire:
        rows = "n" if f["rows"] == "all" else "-1"
        if w == 1 or column is not None:
            return f"[{rows}]"
        return f"[{rows}, {'obs_dim' if w is None else w}]"
    if w == 1 or column is not None:
        return "`(num_envs,)`"
    return f"`(num_envs, {'obs_dim' if w is None else w})`"


def _row(*cells: str) -> str:
    return "| " + " | ".join(cells) + " |"


def _table(header: tuple[str, ...], rows) -> str:
    """A markdown table: the header, its rule, a line per row (a tuple of cells)."""
    return "\n".join([_row(*header), _row(*["---"] * len(header)), *(_row(*r) for r in rows)])


def step_infos() -> str:
    fields = _fields()

    def row(key, name, column):
        f = fields[(name, False)]
        doc = f["doc"] if column is None else f"Column {column} of `{name}`: {f['doc']}"
        return f"`{key}`", f["dtype"], _shape(f, column), doc

    return _table(("key", "dtype", "shape", "meaning"), (row(*s) for s in _core.INFO_SOURCES))


def episode() -> str:
    fields = _fields()
    rows = []
    for key, name in _core.EPISODE_SOURCES:
        f = fields[(name, False)]
        rows.append((f"`{key}`", f["dtype"], _shape(f), f["doc"]))
    return _table(("key", "dtype", "shape", "meaning"), rows)


def reset_infos() -> str:
    fields = _fields()
    rows = []
    for key, name in _core.RESET_SOURCES:
        f = fields[(name, True)]
        rows.append((f"`{key}`", f["dtype"], _shape(f), "yes" if f["settable"] else "", f["doc"]))
    return _table(("key", "dtype", "shape", "a reset option", "meaning"), rows)


def results() -> str:
    fields = _fields()
    rows = []
    for role, name in _core.RESULT_FIELDS:
        f = fields[(name, False)]
        rows.append((role, f"`{name}`", f["dtype"], _shape(f), f["doc"]))
    return _table(("role", "`Batch` attribute", "dtype", "shape", "meaning"), rows)


def plant_params() -> str:
    rows = ((str(k), f"`{name}`", unit, doc) for k, (name, unit, doc) in enumerate(_core.PLANT_PARAMS))
    return _table(("column", "name", "unit", "meaning"), rows)


def server_observations() -> str:
    fields = _fields()

    def row(uid, name, dtype, field, query, column, rows):
        f = fields[(field, query)]
        what = ("the reset info" if query else "the output") + f" `{field}`"
        if column is not None:
            what = f"column {column} of `{field}`"
        if dtype != f["dtype"]:
            what += f" ({f['dtype']} there: the {_WIRE_TYPES[dtype]}s' bits)"
        if rows == "reset":
            what += ", the rows of the envs the last call reset, in env order"
        elif rows == "ended":
            what += ", the rows of the envs whose episode the last call ended, in env order"
        return str(uid), f"`{name}`", _WIRE_TYPES[dtype], f"`{_shape(f, column, wire=True)}`", what

    return _table(("uid", "observation", "dtype", "shape", "carries"), (row(*o) for o in _core.WIRE_OBSERVATIONS))


TABLES = {
    OUTPUTS: {
        "results": results,
        "step-infos": step_infos,
        "episode": episode,
        "reset-infos": reset_infos,
        "plant-params": plant_params,
    },
    SERVER: {"server-observations": server_observations},
}


def render(path: Path, text: str) -> str:
    """``text`` (the file at ``path``) with each generated table current."""
    tables = TABLES[path]
    seen = set()

    def fill(m: re.Match) -> str:
        name = m[2]
        if name not in tables:
            raise SystemExit(f"{path}: unknown generated table {name!r}")
        seen.add(name)
        return m[1] + tables[name]() + "\n" + m[4]

    out = _BLOCK.sub(fill, text)
    missing = set(tables) - seen
    if missing:
        raise SystemExit(f"{path}: no block for the tables {sorted(missing)}")
    return out


def stale() -> list[Path]:
    """The files whose tables are not current."""
    return [p for p in TABLES if render(p, p.read_text()) != p.read_text()]


def main(argv: list[str]) -> int:
    if "--check" in argv:
        bad = stale()
        for p in bad:
            print(f"{p.relative_to(ROOT)} is not current: run python scripts/outputs_doc.py", file=sys.stderr)
        return 1 if bad else 0
    for p in TABLES:
        p.write_text(render(p, p.read_text()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
