"""The package's layers, kept: imports go only downward and no modules import each other in a
circle. docs/DESIGN.md draws the same list.

Imports are read from the source with ``ast`` (tests/source_imports.py), at any depth, so a
function's lazy import of a higher layer fails as much as one at the top of a file."""

from __future__ import annotations

import pytest
from source_imports import Import, module_files, project_imports

# Lowest first: a module may import its own layer and the layers before it.
LAYERS = (
    "zeroplay.util",  # errors, settings, durable files, threads, intervals
    "zeroplay.games",  # rules, notation, rendering, solvers: everything about a game
    "zeroplay.checkpoints",  # the shipped networks (data)
    "zeroplay.data",  # shipped position sets (data)
    "zeroplay.search",  # the tree search and its evaluators
    "zeroplay.net",  # the network and its checkpoint files
    "zeroplay.play",  # agents, matches, analysis
    "zeroplay.evaluate",  # mistake rates, reports, recorded results
    "zeroplay.learn",  # self-play, training, the run folder, actors
    "zeroplay.pg",  # the policy-gradient family
    "zeroplay.web",  # the browser board's server
    "zeroplay.cli",  # the command line
    "zeroplay.api",  # the Python face
    "zeroplay.__main__",
)
# The root package holds ``__version__`` and loads ``zeroplay.api`` on first use: any layer
# may name it, and its own lazy import is the face, not a dependency.
ROOT_PACKAGE = "zeroplay"


def layer_of(module: str) -> int:
    matches = [i for i, layer in enumerate(LAYERS)
               if module == layer or module.startswith(layer + ".")]
    if not matches:
        raise AssertionError(f"{module} is in no layer: add its package to LAYERS")
    return matches[-1]


def edges() -> list[Import]:
    modules = module_files()
    return [imp for imp in project_imports(modules, set(modules))
            if imp.source != ROOT_PACKAGE and imp.target != ROOT_PACKAGE]


def upward(imports: list[Import]) -> list[str]:
    return [f"{imp.source}:{imp.line} imports {imp.target} ({LAYERS[layer_of(imp.target)]} "
            f"is above {LAYERS[layer_of(imp.source)]})"
            for imp in imports if layer_of(imp.target) > layer_of(imp.source)]


def cycles(imports: list[Import]) -> list[list[str]]:
    """Strongly connected groups of two or more modules (Tarjan's algorithm)."""
    graph: dict[str, set[str]] = {}
    for imp in imports:
        graph.setdefault(imp.source, set()).add(imp.target)
        graph.setdefault(imp.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return groups


def test_every_module_is_in_a_layer():
    for module in module_files():
        if module != ROOT_PACKAGE:
            layer_of(module)


def test_imports_only_go_downward():
    assert upward(edges()) == []


def test_no_modules_import_each_other_in_a_circle():
    assert cycles(edges()) == []


@pytest.mark.parametrize("source, target, is_upward", [
    ("zeroplay.search.tree", "zeroplay.learn.run", True),
    ("zeroplay.learn.run", "zeroplay.search.tree", False),
    ("zeroplay.games.base", "zeroplay.util.errors", False),
    ("zeroplay.util.errors", "zeroplay.games.base", True),
    ("zeroplay.cli.main", "zeroplay.api", True),
])
def test_the_check_tells_up_from_down(source, target, is_upward):
    assert bool(upward([Import(source, 1, target, None)])) == is_upward


def test_the_check_finds_a_circle():
    found = cycles([Import("a", 1, "b", None), Import("b", 1, "c", None),
                    Import("c", 1, "a", None), Import("c", 2, "d", None)])
    assert found == [["a", "b", "c"]]
