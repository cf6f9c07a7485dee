"""The package's shape: imports flow one way, from the command line down to the core.

cli -> run -> analysis, viz, hand -> surface, filter, exact -> io -> core. A module
may import its own layer and the layers below it, never one above: so each
stage can be read, tested and replaced without the ones that use it.
"""

from __future__ import annotations

import ast

import pytest

from tests.common import ROOT, import_graph

#: Each top-level part of the package, and its layer (higher imports lower).
LAYERS = {
    "graspscan.errors": 0,
    "graspscan.constants": 0,
    "graspscan.codes": 0,
    "graspscan.validation": 0,
    "graspscan.contacts": 0,
    "graspscan.ranks": 0,
    "graspscan._version": 0,
    "graspscan.io": 1,
    "graspscan.surface": 2,
    "graspscan.filter": 2,
    "graspscan.exact": 2,
    "graspscan.analysis": 3,
    "graspscan.viz": 3,
    "graspscan.hand": 3,  # reaching grasps with a hand (MuJoCo, the sim extra); may import physics
    "graspscan.run": 4,
    "graspscan.cli": 5,
}


def layer_of(module: str) -> int | None:
    """The layer of a graspscan module; None for the package itself and ``__main__`` (entry points)."""
    parts = module.split(".")
    return LAYERS.get(".".join(parts[:2])) if len(parts) > 1 else None


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import from a module to one of a higher layer, as 'a -> b'."""
    found = []
    for source, targets in sorted(graph.items()):
        here = layer_of(source)
        for target in sorted(targets):
            there = layer_of(target)
            if here is not None and there is not None and there > here:
                found.append(f"{source} -> {target}")
    return found


def test_every_module_belongs_to_a_layer():
    unplaced = [m for m in import_graph() if layer_of(m) is None and m not in ("graspscan", "graspscan.__main__")]
    assert not unplaced, unplaced


def test_no_import_runs_upward():
    assert upward_imports(import_graph()) == []


def test_an_upward_import_is_found():
    graph = {"graspscan.io.writer": {"graspscan.run.chunk", "graspscan.errors"}, "graspscan.run.chunk": {"graspscan.io.writer"}}
    assert upward_imports(graph) == ["graspscan.io.writer -> graspscan.run.chunk"]


#: The only parts of the package that may import MuJoCo (the optional ``sim`` extra).
MUJOCO_PARTS = ("physics", "sim", "hand")


def imported_roots(path) -> set[str]:
    """The top-level names a module imports anywhere (also inside functions), absolute imports only."""
    imported = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level:
            imported.add(node.module.split(".")[0])
    return imported


def test_only_the_mujoco_parts_import_mujoco():
    """The core and the other stages never import mujoco: it is an optional extra."""
    package = ROOT / "graspscan"
    importing = sorted(
        str(path.relative_to(package)) for path in package.rglob("*.py")
        if "mujoco" in imported_roots(path) and path.relative_to(package).parts[0] not in MUJOCO_PARTS
    )
    assert importing == []


@pytest.mark.parametrize("path", sorted((ROOT / "graspscan" / "cli").glob("*.py")), ids=lambda p: p.name)
def test_the_command_line_does_no_numerics(path):
    """cli/ parses options and prints; numpy, scipy, the solver and MuJoCo are the library's."""
    assert not imported_roots(path) & {"numpy", "scipy", "clarabel", "numba", "trimesh", "mujoco"}
