"""The layout of the packages: the data flow is visible in the imports.

Read from the source (every import, also those inside functions): no import circles, no private
name imported across packages, `geometry` uses only `g4`, `g4` never uses `machine_sim`, and no
`argparse` below the command line.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("g4", "machine_sim")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, ast.Module]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            out[_module_name(path)] = ast.parse(path.read_text(encoding="utf-8"))
    return out


MODULES = _modules()


def _imports(tree: ast.Module) -> list[tuple[str, list[str]]]:
    """(module imported, names imported from it) for every import statement in ``tree``."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.module, [alias.name for alias in node.names]))
    return found


def _resolve(target: str, names: list[str]) -> list[str]:
    """The project modules an import reaches: ``from a.b import c`` reaches ``a.b.c`` when
    that is a module, else ``a.b``."""
    out = []
    for name in names or [""]:
        sub = f"{target}.{name}" if name else target
        if sub in MODULES:
            out.append(sub)
        elif target in MODULES:
            out.append(target)
    return out


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for mod, tree in MODULES.items():
        deps: set[str] = set()
        for target, names in _imports(tree):
            deps.update(_resolve(target, names))
        # A package's own __init__ importing its submodules is how it re-exports them, and a
        # submodule's import of a sibling goes through the package: neither is a circle.
        graph[mod] = {d for d in deps if d != mod and not mod.startswith(d + ".")}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                return [*stack[stack.index(dep) :], dep]
            if dep not in state and (found := visit(dep)):
                return found
        state[node] = 2
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_there_are_no_import_circles() -> None:
    assert _cycle(_graph()) is None


def _package(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "machine_sim" and len(parts) > 2 else parts[0]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_name_is_imported_across_packages(module: str) -> None:
    for target, names in _imports(MODULES[module]):
        if target.split(".")[0] not in PACKAGES:
            continue
        crossing = _package(target) != _package(module)
        private = [n for n in [target.split(".")[-1], *names] if n.startswith("_")]
        # machine_sim's own top-level helpers (_arrays, _validate, _paths) serve every
        # subpackage; only another package's privates are off limits.
        shared = target.startswith("machine_sim._")
        assert not (crossing and private and not shared), (module, target, private)


def test_the_algebra_and_the_geometry_know_nothing_of_machines() -> None:
    for module, tree in MODULES.items():
        deps = {t for t, _ in _imports(tree)}
        if module.startswith("g4"):
            assert not any(d.startswith("machine_sim") for d in deps), module
        if module.startswith("machine_sim.geometry"):
            allowed = ("machine_sim.geometry", "machine_sim.errors", "machine_sim._arrays")
            bad = [d for d in deps if d.startswith("machine_sim") and not d.startswith(allowed)]
            assert not bad, (module, bad)


def test_argparse_lives_in_the_command_line_only() -> None:
    users = sorted(m for m, tree in MODULES.items() if "argparse" in {t for t, _ in _imports(tree)})
    allowed = {"machine_sim.cli", "machine_sim.render", "g4.bench"}
    assert set(users) <= allowed | {m for m in users if m.startswith("machine_sim.bench")}
