"""hrlkit's modules import each other without cycles.

The graph is built from the source with ``ast``: an edge A → B for every import of B that runs
when A is imported (module level, ``if``/``try`` blocks included), and for the packages above B
that A's own import has not already started. Left out, deliberately: imports under ``if
TYPE_CHECKING:`` (never run) and imports inside functions, which are hrlkit's lazy imports (the
CLI's commands, the public API in ``hrlkit/__init__``) and run only once every module is loaded.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

SRC = Path(__file__).resolve().parents[1] / "src"


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_time_nodes(body: list[ast.stmt]) -> list[ast.Import | ast.ImportFrom]:
    """The import statements of ``body`` that run when the module runs."""
    found: list[ast.Import | ast.ImportFrom] = []
    for node in body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            found.append(node)
        elif isinstance(node, ast.If):
            if not _is_type_checking(node.test):
                found += _import_time_nodes(node.body)
            found += _import_time_nodes(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, *(h.body for h in node.handlers), node.orelse):
                found += _import_time_nodes(block)
        elif isinstance(node, ast.With):
            found += _import_time_nodes(node.body)
    return found


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def import_graph() -> nx.DiGraph:
    files = {module_name(p): p for p in (SRC / "hrlkit").rglob("*.py")}
    graph = nx.DiGraph()
    graph.add_nodes_from(files)
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets: list[str] = []
        for node in _import_time_nodes(ast.parse(path.read_text(), str(path)).body):
            if isinstance(node, ast.Import):
                targets += [alias.name for alias in node.names]
                continue
            base = node.module or ""
            if node.level:
                base = ".".join([*package.split(".")[: len(package.split(".")) - node.level + 1]])
                base = f"{base}.{node.module}" if node.module else base
            targets.append(base)
            targets += [f"{base}.{alias.name}" for alias in node.names]  # submodules
        started = {name, *_ancestors(name)}
        for target in targets:
            for module in [*_ancestors(target), target]:
                if module in files and module not in started:
                    graph.add_edge(name, module)
    return graph


def test_the_graph_sees_imports_of_each_kind() -> None:
    graph = import_graph()
    assert graph.has_edge("hrlkit.agents.smdp", "hrlkit.agents.options.option")  # from-import
    assert graph.has_edge("hrlkit.agents.smdp", "hrlkit.agents.options")  # its package runs
    assert graph.has_edge("hrlkit", "hrlkit.envs.registration")
    # the CLI's commands import lazily, inside functions: no edge
    assert not graph.has_edge("hrlkit.cli", "hrlkit.runner.run")


def test_hrlkit_has_no_import_cycles() -> None:
    cycles = list(nx.simple_cycles(import_graph()))
    assert cycles == [], "import cycles: " + "; ".join(" -> ".join(c + c[:1]) for c in cycles)
