"""The package's shape: imports flow one way, from the command line down to the core.

cli -> run, sim -> analysis, viz, physics, hand -> surface, filter, exact ->
io -> core. A module may import its own layer and the layers below it, never one
above: so each stage can be read, tested and replaced without the ones that
use it. MuJoCo and CoACD (the ``sim`` extra) are imported only by the
simulation's own subpackages.
"""

from __future__ import annotations

import ast
from pathlib import Path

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
    "graspscan.workers": 0,
    "graspscan.machine": 0,
    "graspscan.grasp_arrays": 0,
    "graspscan.fingertips": 0,
    "graspscan.compiled": 0,
    "graspscan.record": 0,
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


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    """The package's import graph, read once for the tests below."""
    return import_graph()


def test_every_module_belongs_to_a_layer(graph):
    unplaced = [m for m in graph if layer_of(m) is None and m not in ("graspscan", "graspscan.__main__")]
    assert not unplaced, unplaced


def test_no_import_runs_upward(graph):
    assert upward_imports(graph) == []


def test_an_upward_import_is_found():
    graph = {"graspscan.io.writer": {"graspscan.run.chunk", "graspscan.errors"}, "graspscan.run.chunk": {"graspscan.io.writer"}}
    assert upward_imports(graph) == ["graspscan.io.writer -> graspscan.run.chunk"]


def root_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import of the package root from a module inside it, as 'a -> graspscan'."""
    return [f"{source} -> graspscan" for source, targets in sorted(graph.items()) if "graspscan" in targets]


def test_no_module_imports_the_package_root(graph):
    """The root imports every stage's public names (``__init__.py``): a module that imports it runs back up.

    ``__version__`` comes from ``graspscan._version``, the one place it is written.
    """
    assert root_imports(graph) == []


def test_an_import_of_the_package_root_is_found(tmp_path):
    """At module level or inside a function, relative or absolute; a submodule imported from the root is not one."""
    package = tmp_path / "graspscan"
    (package / "run").mkdir(parents=True)
    (package / "__init__.py").write_text("from ._version import __version__\n")
    (package / "_version.py").write_text('__version__ = "0"\n')
    (package / "run" / "__init__.py").write_text("")
    (package / "run" / "bench.py").write_text("from .. import _version\n\n\ndef f():\n    from .. import __version__\n")
    (package / "run" / "dask.py").write_text("import graspscan\n")
    (package / "run" / "dataset.py").write_text("from .._version import __version__\nfrom .. import _version\n")
    assert root_imports(import_graph(package)) == ["graspscan.run.bench -> graspscan", "graspscan.run.dask -> graspscan"]


def test_analysis_imports_no_drawing(graph):
    """``analysis`` computes, ``viz`` draws what it computed: a run's rows are picked in ``io`` for both."""
    assert [f"{a} -> {b}" for a in sorted(graph) if a.startswith("graspscan.analysis") for b in sorted(graph[a])
            if b.startswith("graspscan.viz")] == []


#: The standard library's ways of starting worker processes (``concurrent.futures``): only
#: ``graspscan/workers.py`` imports them.
PROCESS_PACKAGES = {"multiprocessing", "concurrent"}


def pool_set_ups(package: Path) -> list[str]:
    """The modules of ``package`` other than ``workers.py`` that import a way of starting worker processes."""
    return [
        path.relative_to(package.parent).as_posix() for path in sorted(package.rglob("*.py"))
        if path != package / "workers.py" and any(name in path.read_text() for name in PROCESS_PACKAGES)
        and imported_packages(path) & PROCESS_PACKAGES
    ]


def test_every_worker_pool_is_the_one_set_up():
    """Every pool is ``workers.worker_pool``: its workers ignore Ctrl-C and end with their driver."""
    assert pool_set_ups(ROOT / "graspscan") == []


def test_a_pool_set_up_by_hand_is_found(tmp_path):
    package = tmp_path / "graspscan"
    (package / "analysis").mkdir(parents=True)
    (package / "workers.py").write_text("import multiprocessing\n")
    (package / "analysis" / "pool.py").write_text("def start():\n    import multiprocessing.pool\n")
    (package / "analysis" / "threads.py").write_text("from concurrent.futures import ProcessPoolExecutor\n")
    (package / "analysis" / "quality.py").write_text("from ..workers import worker_pool\n")
    assert pool_set_ups(package) == ["graspscan/analysis/pool.py", "graspscan/analysis/threads.py"]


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
