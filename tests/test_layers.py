"""The import graph of rubexp is acyclic, and each layer imports only those below it.

Every ``import`` and ``from ... import`` in the package counts, also those inside functions
(lazy imports are still dependencies). Units are the subpackages (``rubexp.io``, ...) and the
top-level modules (``rubexp.rig``, ``rubexp.results``, ...); the root package only holds the
version and the lazy public API, and is not a unit.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "rubexp"

#: The layering of the README (lowest first); a unit may import only units before it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("data", "_validate", "_source", "_messages", "_toml", "vocabulary"), ("atomic",),
    ("sensors",), ("rig",), ("record",), ("theory",), ("signal",), ("io",), ("analysis",),
    ("results",), ("sim",), ("report",), ("pipeline",), ("bench",), ("cli",),
)


def _unit(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "rubexp" or len(parts) == 1:
        return None
    return parts[1]


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """``{unit: units it imports}`` over every module of the package."""
    graph: dict[str, set[str]] = {}
    for path in ROOT.rglob("*.py"):
        mod = _module_name(path)
        src = _unit(mod)
        if src is None:
            continue
        graph.setdefault(src, set())
        pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            for t in targets:
                u = _unit(t)
                if u is not None and u != src and ((ROOT / u).is_dir()
                                                   or (ROOT / f"{u}.py").is_file()):
                    graph[src].add(u)
    return graph


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if state.get(m) is None:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if state.get(n) is None:
            found = visit(n)
            if found:
                return found
    return None


def test_import_graph_is_acyclic() -> None:
    cycle = _find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle or [])


def test_each_unit_imports_only_lower_layers() -> None:
    rank = {u: i for i, layer in enumerate(LAYERS) for u in layer}
    graph = import_graph()
    unknown = set(graph) - set(rank)
    assert not unknown, f"units missing from LAYERS: {sorted(unknown)}"
    bad = [(a, b) for a, deps in graph.items() for b in deps if rank[b] >= rank[a]]
    assert not bad, bad


@pytest.mark.parametrize("cycle", [{"a": {"b"}, "b": {"a"}}, {"a": {"b"}, "b": {"c"},
                                                              "c": {"a"}}])
def test_the_cycle_finder_finds_cycles(cycle: dict[str, set[str]]) -> None:
    assert _find_cycle(cycle) is not None
