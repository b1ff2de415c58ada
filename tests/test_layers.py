"""The package's shape: no import cycle among flythrough's modules (imports inside functions count) and no
top-level modules but the ground ones. The layers themselves are the import-linter contract in pyproject.toml
(``lint-imports``, run by ``make test``)."""

from __future__ import annotations

import itertools
from collections import deque
from pathlib import Path

import grimp
import pytest

import flythrough

PACKAGE = Path(flythrough.__file__).resolve().parent
#: The only modules at the package's top level: the ground layer, the package itself and ``python -m``.
TOP_LEVEL = {"__init__", "__main__", "errors", "limits", "safeio", "pattern", "stops"}


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return grimp.build_graph("flythrough", cache_dir=None)  # every import, inside functions too


def strongly_connected(modules: set[str], imports) -> list[list[str]]:
    """Tarjan's strongly connected components of the graph ``module -> imports(module)``, iteratively; each
    component sorted, the components in the order found."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for root in sorted(modules):
        if root in index:
            continue
        work = [(root, iter(sorted(imports(root))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            for child in edges:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(imports(child)))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    components.append(sorted(component))
    return components


def shortest_cycle(start: str, members: set[str], imports) -> list[str]:
    """The shortest import cycle from ``start`` back to itself within ``members`` (breadth first)."""
    previous: dict[str, str] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for child in sorted(imports(node) & members):
            if child == start:
                path = [node]
                while path[-1] != start:
                    path.append(previous[path[-1]])
                return [*reversed(path), start]
            if child not in previous:
                previous[child] = node
                queue.append(child)
    return [start]


def source_lines(module: str) -> list[str]:
    """The lines of a flythrough module's file."""
    path = PACKAGE.parent.joinpath(*module.split("."))
    path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
    return path.read_text().splitlines()


def describe(cycle: list[str], graph: grimp.ImportGraph) -> str:
    """``a -> b (l.12) -> a (l.40 nested)``: each import with the lines it is made on (nested: inside a function
    or a block, such as ``if TYPE_CHECKING:``)."""
    parts = [cycle[0]]
    for importer, imported in itertools.pairwise(cycle):
        lines = source_lines(importer)
        where = [
            f"l.{n}" + (" nested" if lines[n - 1][:1].isspace() else "")
            for n in sorted({d["line_number"] for d in graph.get_import_details(importer=importer, imported=imported)})
        ]
        parts.append(f"{imported} ({', '.join(where)})" if where else imported)
    return " -> ".join(parts)


def test_the_strongly_connected_components_are_found():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    components = strongly_connected(set(edges), edges.__getitem__)
    assert sorted(components) == [["a", "b", "c"], ["d"], ["e"]]
    assert shortest_cycle("a", {"a", "b", "c"}, edges.__getitem__) == ["a", "b", "c", "a"]


def test_flythrough_has_no_import_cycle(graph):
    """No set of modules imports each other in a circle, however the imports are made; a failure prints one
    shortest cycle per circle (``indented``: the import is inside a function or a block)."""
    modules = {m for m in graph.modules if m == "flythrough" or m.startswith("flythrough.")}

    def imports(module: str) -> set[str]:
        return graph.find_modules_directly_imported_by(module) & modules

    circles = [c for c in strongly_connected(modules, imports) if len(c) > 1 or c[0] in imports(c[0])]
    report = []
    for members in circles:
        cycle = shortest_cycle(members[0], set(members), imports)
        report.append(f"{len(members)} modules in a circle: {', '.join(members)}\n    e.g. {describe(cycle, graph)}")
    assert not circles, "import cycles in flythrough:\n  " + "\n  ".join(report)


def test_the_top_level_holds_only_the_ground_modules():
    modules = {path.stem for path in PACKAGE.glob("*.py")}
    assert modules - TOP_LEVEL == set(), f"top-level modules beyond the ground ones: {sorted(modules - TOP_LEVEL)}"
    assert {"errors", "limits", "safeio", "pattern"} <= modules
