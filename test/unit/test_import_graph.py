"""The import graph of ``stage_cell`` has no circle, and only ``stage_cell.cli`` imports ``stage_cell.cli``.

Every module of src/stage_cell/stage_cell is parsed with :mod:`ast` (nothing is imported) and every
import of a ``stage_cell`` module is an edge: at module level, inside functions and under
``if TYPE_CHECKING:`` alike (a deferred or type-only import still ties the two modules together).
``from a.b import c`` is an edge to module ``a.b.c`` when that is a module, else to ``a.b``; relative
imports are resolved against the importing module's package. A package is its ``__init__`` module;
importing ``a.b.c`` is not counted as importing ``a`` or ``a.b`` (which Python runs first), or every
package that re-exports its modules would be a circle. Imports by name at run time
(``importlib.import_module``) are not followed.

The strongly connected components of the graph (Tarjan) with more than one module are the circles.
"""

from __future__ import annotations

import ast
from collections import deque
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "stage_cell" / "stage_cell"
CLI = "stage_cell.cli"

#: (importing module, imported module) -> where: "path:line" of every import making the edge
Edges = dict[tuple[str, str], list[str]]


def modules_of(root: Path) -> dict[str, Path]:
    """Dotted name -> file of every module under the package directory ``root`` (``__init__`` is the package)."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        parts = (root.name, *path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


def _known(name: str, modules: dict[str, Path]) -> str | None:
    """``name`` if it is a module, else its longest prefix that is one (None: not one of ours)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def imports_of(name: str, modules: dict[str, Path]) -> list[tuple[str, int]]:
    """``(imported module, line)`` of every import of one of ``modules`` anywhere in module ``name``."""
    path = modules[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                targets.append(submodule if submodule in modules else base)
        for target in targets:
            known = _known(target, modules)
            if known is not None and known != name:
                found.append((known, node.lineno))
    return found


def import_graph(root: Path = PACKAGE) -> tuple[dict[str, set[str]], Edges]:
    """The graph (module -> the modules it imports) of the package at ``root`` and where each edge comes from."""
    modules = modules_of(root)
    graph: dict[str, set[str]] = {name: set() for name in modules}
    where: Edges = {}
    for name in modules:
        for target, line in sorted(set(imports_of(name, modules)), key=lambda found: found[1]):
            graph[name].add(target)
            where.setdefault((name, target), []).append(f"{modules[name].relative_to(root.parent)}:{line}")
    return graph, where


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of ``graph``, each sorted, in sorted order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in sorted(graph.get(node, ())):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(components)


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The components of more than one module: the circles of the graph."""
    return [c for c in strongly_connected(graph) if len(c) > 1]


def _one_circle(component: list[str], graph: dict[str, set[str]]) -> list[str]:
    """A shortest circle through the component's first module, inside the component (first module repeated)."""
    start, inside = component[0], set(component)
    came_from: dict[str, str] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for succ in sorted(graph[node] & inside):
            if succ == start:
                path = [node]
                while path[-1] != start:
                    path.append(came_from[path[-1]])
                return [start, *reversed(path[:-1]), start]
            if succ not in came_from:
                came_from[succ] = node
                queue.append(succ)
    return component  # unreachable for a strongly connected component


def describe(component: list[str], graph: dict[str, set[str]], where: Edges) -> str:
    circle = _one_circle(component, graph)
    lines = [f"circle of {len(component)} modules: {', '.join(component)}",
             "  e.g. " + " -> ".join(circle)]
    inside = set(component)
    for source in component:
        for target in sorted(graph[source] & inside):
            lines.append(f"  {source} -> {target}  ({', '.join(where[(source, target)])})")
    return "\n".join(lines)


# ---- the checks ---------------------------------------------------------------------------------


def test_the_import_graph_has_no_circle() -> None:
    graph, where = import_graph()
    assert len(graph) > 50 and graph[CLI], "the modules of stage_cell were not found or not parsed"
    found = cycles(graph)
    assert not found, "import circles in stage_cell:\n" + "\n".join(describe(c, graph, where) for c in found)


def test_only_the_cli_imports_the_cli() -> None:
    graph, where = import_graph()

    def in_cli(name: str) -> bool:
        return name == CLI or name.startswith(CLI + ".")

    offenders = [f"{source} -> {target}  ({', '.join(where[(source, target)])})"
                 for source, targets in sorted(graph.items()) if not in_cli(source)
                 for target in sorted(targets) if in_cli(target)]
    assert not offenders, "modules outside stage_cell.cli import it:\n" + "\n".join(offenders)


# ---- the graph itself, on a package made for the purpose ----------------------------------------


@pytest.fixture
def toy(tmp_path: Path) -> Path:
    root = tmp_path / "toy"
    files = {
        "__init__.py": "from toy.a import thing\n",
        "a.py": "import os\n\n\ndef thing():\n    from toy.sub import b\n    return b\n",
        "sub/__init__.py": "",
        "sub/b.py": ("from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from toy.c import Name\n"),
        "c.py": "from . import d\nfrom .sub import b\n",
        "d.py": "import toy.sub.b\nfrom toy.sub import missing\nimport toy.sub.nothing.here\nimport numpy\n",
    }
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


def test_the_graph_follows_every_kind_of_import(toy: Path) -> None:
    graph, where = import_graph(toy)
    assert graph == {
        "toy": {"toy.a"},  # a name of toy.a: the edge goes to the module
        "toy.a": {"toy.sub.b"},  # inside a function
        "toy.sub": set(),
        "toy.sub.b": {"toy.c"},  # under TYPE_CHECKING
        "toy.c": {"toy.d", "toy.sub.b"},  # relative
        "toy.d": {"toy.sub.b", "toy.sub"},  # a name of toy.sub and the longest known prefix; numpy is not ours
    }
    assert where[("toy.a", "toy.sub.b")] == ["toy/a.py:5"]
    (component,) = cycles(graph)
    assert component == ["toy.c", "toy.d", "toy.sub.b"]
    text = describe(component, graph, where)
    assert "e.g. toy.c -> toy.sub.b -> toy.c" in text and "toy.d -> toy.sub.b  (toy/d.py:1)" in text
    assert "toy.sub.b -> toy.c  (toy/sub/b.py:4)" in text
