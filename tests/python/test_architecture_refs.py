"""Every place the code cites docs/ARCHITECTURE.md (``ARCHITECTURE.md §6, "Kernels"``) names a
section that exists, and a subsection of that section where it names one: the code documents
itself by those references, so a renamed or missing heading fails here."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CITE = re.compile(r'ARCHITECTURE\.md §(\d+)(?:, "([^"]+)")?')
SOURCES = ("src", "envs", "agents", "tests", "scripts", "benches", "examples")


def _sections() -> dict[int, set[str]]:
    """Section number -> the titles of the headings below it (### and deeper)."""
    out: dict[int, set[str]] = {}
    current = None
    for line in (ROOT / "docs" / "ARCHITECTURE.md").read_text(encoding="utf-8").splitlines():
        if m := re.match(r"## (\d+)\. ", line):
            current = int(m.group(1))
            out[current] = set()
        elif (m := re.match(r"#{3,} (.+)", line)) and current is not None:
            out[current].add(m.group(1).strip())
    return out


def _citations() -> list[tuple[str, int, str | None]]:
    found = []
    for top in SOURCES:
        for path in sorted((ROOT / top).rglob("*")):
            if path.suffix not in (".rs", ".py", ".pyi", ".sh") or not path.is_file():
                continue
            text = path.read_text(encoding="utf-8", errors="replace")
            for m in CITE.finditer(text):
                found.append((str(path.relative_to(ROOT)), int(m.group(1)), m.group(2)))
    return found


def test_the_code_cites_architecture_sections():
    # the references are how the code points at its design; there are dozens
    assert len(_citations()) >= 20


def test_every_cited_section_and_subsection_exists():
    sections = _sections()
    missing = [
        f"{path}: §{n}" + (f', "{title}"' if title else "")
        for path, n, title in _citations()
        if n not in sections or (title is not None and title not in sections[n])
    ]
    assert not missing, "citations of headings docs/ARCHITECTURE.md lacks:\n" + "\n".join(sorted(set(missing)))
