"""The package's layout: no import cycles, every figure written through one atomic helper.

Import cycles: the graph is built from the source with ``ast``: an edge A → B for every
``import`` statement in A that names B, wherever it stands (module level, under ``if
TYPE_CHECKING:``, inside a function), and for the packages above B that importing A has not
already started (importing ``a.b.c`` runs ``a/b/__init__.py``). A type-only or function-local
import still makes the two modules depend on each other, so it counts: two modules that need
each other belong in one, or share a third. Only ``importlib`` calls are left out
(``hrlkit/__init__``'s lazy public API, which imports the library on demand).
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

SRC = Path(__file__).resolve().parents[1] / "src"


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _imported(node: ast.Import | ast.ImportFrom, package: str) -> list[str]:
    """The dotted names an import statement in ``package`` may import (a from-import's names
    may be submodules)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = node.module or ""
    if node.level:
        parts = package.split(".")
        base = ".".join([*parts[: len(parts) - node.level + 1], *([base] if base else [])])
    return [base, *(f"{base}.{alias.name}" for alias in node.names)]


def import_graph() -> nx.DiGraph:
    files = {module_name(p): p for p in (SRC / "hrlkit").rglob("*.py")}
    graph = nx.DiGraph()
    graph.add_nodes_from(files)
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        started = {name, *_ancestors(name)}
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            for target in _imported(node, package):
                for module in [*_ancestors(target), target]:
                    if module in files and module not in started:
                        graph.add_edge(name, module)
    return graph


def test_the_graph_sees_imports_of_each_kind() -> None:
    graph = import_graph()
    assert graph.has_edge("hrlkit.agents.smdp", "hrlkit.agents.options.option")  # from-import
    assert graph.has_edge("hrlkit.agents.smdp", "hrlkit.agents.options")  # its package runs
    assert graph.has_edge("hrlkit", "hrlkit.envs.registration")
    assert graph.has_edge("hrlkit.cli", "hrlkit.runner.run")  # inside a command
    assert not graph.has_edge("hrlkit", "hrlkit.agents.flat")  # importlib: the lazy API


def test_hrlkit_has_no_import_cycles() -> None:
    cycles = list(nx.simple_cycles(import_graph()))
    assert cycles == [], "import cycles: " + "; ".join(" -> ".join(c + c[:1]) for c in cycles)


def test_every_figure_is_written_through_the_atomic_save_figure() -> None:
    """``Figure.savefig`` only inside :func:`hrlkit.runner.safeio.save_figure` (temporary file,
    then rename): a run killed while drawing leaves no half-written figure."""
    callers = sorted(
        module_name(path)
        for path in (SRC / "hrlkit").rglob("*.py")
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.Attribute) and node.attr == "savefig"
    )
    assert callers == ["hrlkit.runner.safeio"]
