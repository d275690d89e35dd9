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


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def cross_package_private_imports() -> list[str]:
    """``module -> name`` for every import in one package of a private module or name of the
    other (a part of the dotted name with a leading underscore; dunders such as ``__version__``
    aside)."""
    out = []
    for mod, path in modules().items():
        pkg = mod.split(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                names = [f"{node.module}.{a.name}" for a in node.names]
            for name in names:
                parts = name.split(".")
                if parts[0] in PACKAGES and parts[0] != pkg and any(_is_private(p) for p in parts[1:]):
                    out.append(f"{mod} -> {name}")
    return sorted(out)


def test_no_package_imports_a_private_module_of_the_other():
    bad = cross_package_private_imports()
    assert not bad, "private modules or names imported across packages: " + ", ".join(bad)


def test_each_package_lives_in_its_own_root_without_symlinks():
    for pkg, path in PACKAGES.items():
        root = path.parent
        assert sorted(p.name for p in root.iterdir() if not p.name.startswith((".", "__"))) == [pkg], root
        links = [str(p) for p in root.rglob("*") if p.is_symlink()]
        assert not links and not root.is_symlink(), f"symlinks in {root}: {links}"


def test_the_public_modules_are_exported_and_load_on_first_use():
    import subprocess
    import sys

    code = (
        "import sys, gimbal_gym as gg\n"
        "lazy = ('envs', 'vector', 'remote', 'policies', 'bench')\n"
        "assert not [m for m in lazy if f'gimbal_gym.{m}' in sys.modules], 'imported eagerly'\n"
        "assert set(lazy) <= set(gg.__all__) and set(lazy) <= set(dir(gg))\n"
        "assert gg.bench.run_suite and gg.envs.CompensationEnv and gg.vector and gg.remote and gg.policies\n"
        "from gimbal_gym import vector\n"
        "try:\n    gg.no_such_module\nexcept AttributeError:\n    pass\nelse:\n    raise AssertionError\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
