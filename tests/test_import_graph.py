"""The perturbation layer's import graph (issue 21): no cycle, no private names taken from
another module. Read from the source (every ``import`` statement, function-level ones
included), so a cycle hidden inside a function is found too."""

from __future__ import annotations

import ast
from pathlib import Path

import srs_drake

PACKAGE = Path(srs_drake.__file__).parent
LAYER = "srs_drake.perturbation"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    """(module imported, names taken from it) for every import statement in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.extend((alias.name, []) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.module, [alias.name for alias in node.names]))
    return out


def _graph(prefix: str) -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        if not name.startswith(prefix):
            continue
        targets = set()
        for module, names in _imports(path):
            for candidate in [module] + [f"{module}.{n}" for n in names]:
                if candidate in modules and candidate.startswith(prefix) and candidate != name:
                    targets.add(candidate)
        graph[name] = targets
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a path of modules, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_the_perturbation_layer_has_no_import_cycle():
    graph = _graph(LAYER)
    assert f"{LAYER}.runner" in graph and f"{LAYER}.integrate" in graph[f"{LAYER}.runner"]
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_perturbation_layer_takes_no_private_names():
    taken = []
    for path in (PACKAGE / "perturbation").glob("*.py"):
        for module, names in _imports(path):
            if module.startswith("srs_drake"):
                taken += [f"{path.name}: {module}.{n}" for n in names
                          if n.startswith("_") and n != "__version__"]
    assert not taken, taken


def test_the_perturbation_layer_reads_tables_from_below_fit():
    """OpenSim table reading is in a module that both ``fit`` and ``perturbation`` import
    from below: the perturbation layer imports nothing of ``fit``."""
    for path in (PACKAGE / "perturbation").glob("*.py"):
        for module, _ in _imports(path):
            assert not module.startswith("srs_drake.fit"), (path.name, module)
