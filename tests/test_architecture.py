"""The package's architecture: imports point down, utilities import no concept module.

The import graph is read from the source (``ast``), so the test sees every ``from .x import y``
including the ones inside functions. Layers, bottom to top:

* utilities (no concept module below them): exceptions, validation, spatial, inertia, files,
  progress, descriptions, subspaces, qp, conic;
* concepts, in the paper's order: hand, shapes, rigid_object, contacts, contact_detection,
  closing, grasp, inverse_kinematics, closure, dynamics, friction, internal_forces, trajectory,
  controller, simulation, holding, plots, visualization;
* applications: scenario, problems, experiment, cli.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import hybrid_grasp

PACKAGE = Path(hybrid_grasp.__file__).parent
UTILITIES = {"exceptions", "validation", "spatial", "inertia", "files", "progress",
             "descriptions", "urdf_checks", "subspaces", "qp", "conic"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """The package modules a source file imports (top-level names of hybrid_grasp)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    here = _module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
            target = [*base, *(node.module.split(".") if node.module else [])]
            if node.module is None:  # from . import x
                found.update(".".join([*target, alias.name]) for alias in node.names)
            else:
                found.add(".".join(target))
        elif isinstance(node, ast.ImportFrom) and node.module and \
                node.module.startswith("hybrid_grasp."):
            found.add(node.module.removeprefix("hybrid_grasp."))
    return {name for name in found if name}


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        deps = set()
        for target in _imports(path):
            # a module or a package; "simulation.results" counts as itself
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name:
                deps.add(target)
        graph[name] = deps
    return graph


def test_import_graph_has_no_cycle():
    graph = _graph()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for dep in graph.get(node, ()):
            if dep == "" or dep.startswith(node + ".") or node.startswith(dep + "."):
                continue  # a package and its own submodules
            if state.get(dep) == 1:
                cycle = path[path.index(dep):] + [dep]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if state.get(dep) is None:
                visit(dep)
        path.pop()
        state[node] = 2

    for node in graph:
        if node and state.get(node) is None:
            visit(node)


@pytest.mark.parametrize("utility", sorted(UTILITIES))
def test_utilities_import_no_concept_module(utility):
    deps = {d.split(".")[0] for d in _graph()[utility]}
    assert deps <= UTILITIES, f"{utility} imports concept modules {sorted(deps - UTILITIES)}"


def test_the_graph_sees_the_imports():
    """A check of the test itself: known edges are found."""
    graph = _graph()
    assert "grasp" in graph["controller"]
    assert "simulation.bilateral" in graph["simulation.simulator"]
    assert "validation" in graph["contacts"]
