"""The Python packages' import graph (docs/ARCHITECTURE.md §2): no import cycles among the modules
of gimbal_gym and gimbal_agents, and gimbal_gym never imports gimbal_agents (the layer above it).

Every import statement counts, those inside functions too (a lazy import is still a dependency).
An import of a module's own parent package is left out: Python has initialized it (or is
initializing it) before the module runs, and ``import gimbal_gym as gg`` inside gimbal_gym is the
package's namespace, not a dependency on a room."""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGES = {"gimbal_gym": ROOT / "envs" / "gimbal_gym", "gimbal_agents": ROOT / "agents" / "gimbal_agents"}


def modules() -> dict[str, pathlib.Path]:
    out = {}
    for pkg, path in PACKAGES.items():
        for f in sorted(path.rglob("*.py")):
            parts = [pkg, *f.relative_to(path).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = f
    return out


def import_graph() -> dict[str, set[str]]:
    mods = modules()

    def resolve(name: str) -> str | None:
        while name and name not in mods:  # a name inside a module: the module
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        package = mod if is_pkg else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[: len(base) - (node.level - 1)]
                    origin = ".".join(base + ([node.module] if node.module else []))
                else:
                    origin = node.module or ""
                targets = [f"{origin}.{a.name}" for a in node.names]
            for t in targets:
                dep = resolve(t)
                if dep is None or dep == mod or mod.startswith(dep + "."):
                    continue  # outside the packages, itself, or its own parent package
                graph[mod].add(dep)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return stack[stack.index(d) :] + [d]
            if d not in state and (c := visit(d)):
                return c
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (c := visit(m)):
            return c
    return None


def test_the_graph_sees_the_packages():
    g = import_graph()
    assert "gimbal_gym.bench.paper" in g and "gimbal_agents.train_compensator" in g
    assert "gimbal_gym.bench.runners" in g["gimbal_gym.bench.paper"]
    assert "gimbal_gym.policies" in g["gimbal_gym.bench.runners"]


def test_no_import_cycles():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_gimbal_gym_never_imports_gimbal_agents():
    up = sorted(
        f"{m} -> {d}"
        for m, deps in import_graph().items()
        if m.split(".")[0] == "gimbal_gym"
        for d in deps
        if d.split(".")[0] == "gimbal_agents"
    )
    assert not up, "gimbal_gym imports the layer above it: " + ", ".join(up)
