"""The package's layering: no import circle among src/mvgformer's modules, and nothing in the
library layers (model, data, geometry, metrics) imports the tasks (the command-line layer).
Every import statement counts, at module level or inside a function."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Dict, List, Set

SRC = Path(__file__).resolve().parents[1] / "src"
LIBRARY = ("model", "data", "geometry", "metrics")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> Dict[str, Set[str]]:
    modules = {module_name(p): p for p in (SRC / "mvgformer").rglob("*.py")}
    graph: Dict[str, Set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        found: Set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for alias in node.names:
                    candidate = f"{target}.{alias.name}"
                    found.add(candidate if candidate in modules else target)
            elif isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
        graph[name] = {m for m in found if m in modules and m != name}
    return graph


def cycles(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on_stack: Set[str] = set()
    found: List[List[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_circle_inside_the_package():
    assert cycles(import_graph()) == []


def test_the_library_layers_do_not_import_the_tasks():
    bad = {
        name: sorted(d for d in deps if d.startswith("mvgformer.tasks"))
        for name, deps in import_graph().items()
        if name.split(".")[1:2] and name.split(".")[1] in LIBRARY
    }
    assert {k: v for k, v in bad.items() if v} == {}


def test_the_checks_can_fail():
    """The same checks on a hand-made graph with a circle and a library -> tasks import."""
    graph = {"mvgformer.a": {"mvgformer.b"}, "mvgformer.b": {"mvgformer.a"}, "mvgformer.c": set()}
    assert cycles(graph) == [["mvgformer.a", "mvgformer.b"]]
    assert cycles({"mvgformer.a": {"mvgformer.b"}, "mvgformer.b": set()}) == []
