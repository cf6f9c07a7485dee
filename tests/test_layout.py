"""The package's shape: imports flow one way, from the command line down to the core.

cli -> run, sim -> analysis, viz, physics, hand -> surface, filter, exact ->
io -> core. A module may import its own layer and the layers below it, never one
above: so each stage can be read, tested and replaced without the ones that
use it. MuJoCo and CoACD (the ``sim`` extra) are imported only by the
simulation's own subpackages.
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
    "graspscan.grasp_arrays": 0,
    "graspscan.compiled": 0,
    "graspscan.io": 1,
    "graspscan.surface": 2,
    "graspscan.filter": 2,
    "graspscan.exact": 2,
    "graspscan.analysis": 3,
    "graspscan.viz": 3,
    "graspscan.physics": 3,
    "graspscan.hand": 3,  # a hand reaching a run's grasps: MuJoCo (the sim extra), the object from physics
    "graspscan.run": 4,
    "graspscan.sim": 4,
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


def imported_packages(path) -> set[str]:
    """The top-level names of the packages a module imports anywhere (absolute imports, also inside functions)."""
    imported = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level:
            imported.add(node.module.split(".")[0])
    return imported


@pytest.mark.parametrize("path", sorted((ROOT / "graspscan" / "cli").glob("*.py")), ids=lambda p: p.name)
def test_the_command_line_does_no_numerics(path):
    """cli/ parses options and prints; numpy, scipy, the solver and MuJoCo are the library's."""
    assert not imported_packages(path) & {"numpy", "scipy", "clarabel", "numba", "trimesh", "mujoco"}


#: The subpackages that may import the ``sim`` extra (MuJoCo, CoACD).
SIMULATION_PACKAGES = ("physics", "sim", "hand")


def test_only_the_simulation_imports_mujoco_or_coacd():
    """The core never needs the sim extra: mujoco and coacd are imported only in physics/, sim/ and hand/."""
    package = ROOT / "graspscan"
    outside = [
        str(path.relative_to(package)) for path in sorted(package.rglob("*.py"))
        if path.relative_to(package).parts[0] not in SIMULATION_PACKAGES and imported_packages(path) & {"mujoco", "coacd"}
    ]
    assert outside == []


def test_a_mujoco_import_is_found(tmp_path):
    module = tmp_path / "module.py"
    module.write_text("def f():\n    import mujoco.viewer\n    from coacd import run_coacd\n")
    assert imported_packages(module) >= {"mujoco", "coacd"}
