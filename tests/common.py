"""Plain helpers shared by the tests: repository and bundled-mesh paths, the CLI runner.

Fixtures built on these live in ``tests/conftest.py``; import these names where a
module-level value is needed (parametrize lists, module-scoped fixtures).
"""

from __future__ import annotations

import ast
import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

import graspscan

ROOT = Path(__file__).resolve().parent.parent  # the repository: graspscan/, examples/, pyproject.toml
MESHES = Path(graspscan.__file__).resolve().parent / "meshes"  # the bundled meshes (package data)
BOX = MESHES / "box.stl"  # the 2 x 1.4 x 1 box
L_PRISM = MESHES / "l_prism.stl"  # an L of legs 0.8 wide in a 2 x 2 square, 1 deep: a concave corner at (-0.2, -0.2)

runner = CliRunner()

#: Whether the ``sim`` extra (MuJoCo and CoACD) is installed.
SIM_INSTALLED = all(importlib.util.find_spec(name) is not None for name in ("mujoco", "coacd"))

#: Tests that need the ``sim`` extra: skipped without it, except in CI (``CI=true``), which installs it and must run them.
needs_sim = pytest.mark.skipif(
    not SIM_INSTALLED and os.environ.get("CI") != "true", reason="needs the sim extra: pip install graspscan[sim]"
)

#: Whether the ``viz`` extra (matplotlib) is installed, or CI (which installs it) runs the tests.
VIZ_INSTALLED = importlib.util.find_spec("matplotlib") is not None or os.environ.get("CI") == "true"

#: Tests that draw pictures (matplotlib, the ``viz`` extra): skipped without it, except in CI, which installs it.
needs_viz = pytest.mark.skipif(
    not VIZ_INSTALLED,
    reason="pictures need the viz extra: pip install 'graspscan[viz]'",
)


def invoke(*args, **kwargs):
    """Run ``graspscan *args`` in-process (arguments turned to text); exceptions other than exits propagate."""
    from graspscan.cli import app

    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False, **kwargs)


def slotted_block(width: float):
    """A block 4 wide (x), 2 high (y), 2 deep (z) with a slot of width w cut from its top (y = 2) down to y = 1.

    The slot is centred on x = 2 and runs through the whole depth: its U
    cross-section (x, y) extruded along z, a trimesh.Trimesh. A wide slot
    leaves two thin walls (2 - w / 2 thick) and two concave corners at its floor.
    """
    import numpy as np
    import trimesh

    a, b = 2 - width / 2, 2 + width / 2
    outline = np.array(
        [(0, 0), (a, 0), (b, 0), (4, 0), (4, 2), (b, 2), (b, 1), (a, 1), (a, 2), (0, 2)], dtype=float
    )
    triangles = [(0, 1, 7), (0, 7, 8), (0, 8, 9), (1, 2, 6), (1, 6, 7), (2, 3, 4), (2, 4, 5), (2, 5, 6)]
    return trimesh.creation.extrude_triangulation(outline, np.array(triangles), height=2.0)


def interrupt_after(calls: int):
    """A progress hook (``on_chunk``, ``on_progress``) that raises KeyboardInterrupt, as Ctrl-C would, on its ``calls``-th call."""
    seen = 0

    def hook(*progress) -> None:
        nonlocal seen
        seen += 1
        if seen == calls:
            raise KeyboardInterrupt

    return hook


def start_when_ready(command: list[str], ready: Path, timeout: float = 120.0, **popen) -> subprocess.Popen:
    """Start ``command`` (text pipes) and return once its work loop runs: it created ``ready`` (``GRASPSCAN_READY_FILE``).

    The command's signal handlers are then in place and its workers at work, however slowly the
    machine started it; it is asserted still running (else its output is shown).
    """
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "GRASPSCAN_READY_FILE": str(ready)}
    process = subprocess.Popen(command, env=environment, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)
    deadline = time.monotonic() + timeout
    while not ready.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert ready.exists() and process.poll() is None, process.communicate(timeout=timeout) if process.poll() is not None else "not ready"
    return process


def one_error_line(result, *words: str) -> str:
    """The result is exit 1 with exactly one line, an ``error:`` line holding ``words``; return it."""
    assert result.exit_code == 1, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def import_graph(package: Path | None = None) -> dict[str, set[str]]:
    """graspscan module -> the graspscan modules it imports anywhere (also inside functions).

    ``package``: the package's folder (default the repository's ``graspscan/``).
    """
    package = ROOT / "graspscan" if package is None else package
    modules = {}
    for path in package.rglob("*.py"):
        parts = path.relative_to(package.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = (path, path.name == "__init__.py")
    graph = {}
    for name, (path, is_package) in modules.items():
        here = name if is_package else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = here.rsplit(".", node.level - 1)[0] if node.level > 1 else here
                    base = f"{anchor}.{base}" if base else anchor
                # ``from . import x`` imports the submodule x if there is one, else a name of the package
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            else:
                continue
            edges |= {t for t in targets if t in modules and t != name}
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1 on the path, 2 done
    path: list[str] = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for target in sorted(graph[node]):
            if state.get(target) == 1:
                return path[path.index(target):] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        state[node] = 2
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def reachable(graph, start):
    seen, todo = set(), [start]
    while todo:
        for target in graph[todo.pop()] - seen:
            seen.add(target)
            todo.append(target)
    return seen


def exported_columns(path: Path, fmt: str) -> dict:
    """An ``export`` file of format ``wide`` or ``jsonl`` read back: column name -> (K,) array, in the file's order."""
    import json

    import numpy as np

    if fmt == "wide":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        return {name: table.column(name).to_numpy() for name in table.column_names}
    records = [json.loads(line) for line in Path(path).read_text().splitlines()]
    return {name: np.array([r[name] for r in records]) for name in records[0]}


def interrupted_command_leaves_nothing(arguments: list, out: Path) -> None:
    """Run ``python -m graspscan ARGUMENTS`` (writing ``out``, alone in its folder) in a process group of its own,
    Ctrl-C it once its first batch is back (``start_when_ready``), and check it stops with exit 130, says so
    without a traceback, and leaves its folder empty."""
    import signal

    command = [sys.executable, "-m", "graspscan", *map(str, arguments)]
    process = start_when_ready(command, out.parent.parent / f"{out.name}.ready", start_new_session=True)
    os.killpg(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert list(out.parent.iterdir()) == []
