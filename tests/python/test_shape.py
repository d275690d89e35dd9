"""The Python packages' import graph has no cycle (issue 26 item 7; tests/shape.rs checks the Rust
modules and every file's size).

An edge is a module-level import of another module of ``gimbal_gym`` or ``gimbal_agents``
(imports inside functions are deferred and cannot form an import-time cycle); as in the Rust check,
a module's edges to its own ancestors and descendants are left out, since a package and its
submodules import each other by design (the package initialises first)."""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGES = ((ROOT / "envs", "gimbal_gym"), (ROOT / "agents", "gimbal_agents"))


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for base, package in PACKAGES:
        for f in sorted((base / package).rglob("*.py")):
            parts = list(f.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = f
    return out


def _related(a: str, b: str) -> bool:
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def imports_of(name: str, source: str, modules: set[str], is_package: bool) -> set[str]:
    """The project modules that ``source`` (the module ``name``) imports at module level."""
    found: set[str] = set()
    for top in ast.parse(source).body:
        nodes = list(ast.walk(top)) if isinstance(top, (ast.If, ast.Try, ast.With)) else [top]
        for node in nodes:
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    here = name.split(".") if is_package else name.split(".")[:-1]
                    here = here[: len(here) - (node.level - 1)]
                    base = ".".join(here + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    found.add(sub if sub in modules else base)
    return {m for m in found if m in modules and not _related(m, name)}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` as its modules (the first repeated at the end), or None."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(u: str) -> list[str] | None:
        state[u] = 1
        path.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return path[path.index(v) :] + [v]
            if v not in state and (c := visit(v)):
                return c
        path.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state and (c := visit(u)):
            return c
    return None


def test_the_python_import_graph_has_no_cycle():
    modules = _modules()
    assert len(modules) > 50 and "gimbal_gym.vector" in modules and "gimbal_agents.identify" in modules
    names = set(modules)
    graph = {
        m: imports_of(m, f.read_text(encoding="utf-8"), names, f.name == "__init__.py") for m, f in modules.items()
    }
    assert sum(map(len, graph.values())) > 50  # the reader sees the imports
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_the_import_reader_and_the_cycle_finder_can_fail():
    names = {"p", "p.a", "p.b", "p.c"}
    assert imports_of("p.a", "from . import b\nimport p.c\nfrom p import a\n", names, False) == {"p.b", "p.c"}
    assert imports_of("p.a", "def f():\n    from p import b\n", names, False) == set()
    assert imports_of("p.a", "try:\n    from .b import x\nexcept ImportError:\n    pass\n", names, False) == {"p.b"}
    assert find_cycle({"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": {"p.a"}}) == ["p.a", "p.b", "p.c", "p.a"]
    assert find_cycle({"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": set()}) is None
