"""The front door and the docs pages point at things that exist: every relative link in README.md and
docs/*.md resolves, every repository path they name in backticks exists, and every Python module
(or attribute of one) they name imports."""

from __future__ import annotations

import importlib
import importlib.util
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
CODE = re.compile(r"`([^`\n]+)`")
TOP = ("src", "tests", "benches", "scripts", "docs", "envs", "agents", "examples", "proto", ".ci")
PATH = re.compile(r"^(?:" + "|".join(re.escape(t) for t in TOP) + r")/[\w./-]+$")
MODULE = re.compile(r"^(?:gimbal_gym|gimbal_agents)(?:\.[A-Za-z_]\w*)+$")


def _ids(pages: list[pathlib.Path]) -> list[str]:
    return [str(p.relative_to(ROOT)) for p in pages]


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_relative_links_resolve(page: pathlib.Path) -> None:
    text = page.read_text(encoding="utf-8")
    broken = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        path = target.split("#", 1)[0]
        if not (page.parent / path).exists():
            broken.append(target)
    assert not broken, f"{page.name}: links that do not resolve: {broken}"


def _named_paths(text: str) -> list[str]:
    out = []
    for token in CODE.findall(text):
        for word in token.split():
            word = word.strip(",;:()")
            if PATH.match(word) and not any(c in word for c in "*{}<>"):
                out.append(word.rstrip("."))
    return out


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_named_repository_paths_exist(page: pathlib.Path) -> None:
    missing = [p for p in _named_paths(page.read_text(encoding="utf-8")) if not (ROOT / p).exists()]
    assert not missing, f"{page.name}: paths that do not exist: {sorted(set(missing))}"


def _entry_point_groups() -> set[str]:
    """The entry-point groups pyproject.toml declares (names that look like modules but are not)."""
    import tomllib

    with open(ROOT / "pyproject.toml", "rb") as f:
        return set(tomllib.load(f).get("project", {}).get("entry-points", {}))


def _resolves(dotted: str) -> bool:
    if dotted in _entry_point_groups():
        return True
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        name = ".".join(parts[:k])
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            spec = None
        if spec is None:
            continue
        try:
            obj = importlib.import_module(name)
        except ImportError:
            # the module exists but needs an extra that is not installed (gimbal_gym.sb3 without
            # stable-baselines3): the name resolves, its attributes cannot be checked here
            return k == len(parts)
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


@pytest.mark.parametrize("page", PAGES, ids=_ids(PAGES))
def test_named_python_modules_import(page: pathlib.Path) -> None:
    names = {t for t in CODE.findall(page.read_text(encoding="utf-8")) if MODULE.match(t)}
    missing = sorted(n for n in names if not _resolves(n))
    assert not missing, f"{page.name}: Python names that do not resolve: {missing}"


def test_the_checks_can_fail(tmp_path: pathlib.Path) -> None:
    """The three checks find what they look for (a page naming things that do not exist)."""
    page = tmp_path / "page.md"
    page.write_text("[x](nope.md) `src/nope.rs` `gimbal_gym.nope`", encoding="utf-8")
    assert LINK.findall(page.read_text()) == ["nope.md"]
    assert _named_paths(page.read_text()) == ["src/nope.rs"]
    assert not _resolves("gimbal_gym.nope") and _resolves("gimbal_gym.controllers.protocol")
