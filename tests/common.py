"""Plain helpers shared by the tests: repository and bundled-mesh paths, the CLI runner.

Fixtures built on these live in ``tests/conftest.py``; import these names where a
module-level value is needed (parametrize lists, module-scoped fixtures).
"""

from __future__ import annotations

import ast
import importlib.util
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

import graspscan

ROOT = Path(__file__).resolve().parent.parent  # the repository: graspscan/, examples/, pyproject.toml
MESHES = Path(graspscan.__file__).resolve().parent / "meshes"  # the bundled meshes (package data)
BOX = MESHES / "box.stl"  # the 2 x 1.4 x 1 box

runner = CliRunner()

#: Whether the ``sim`` extra (MuJoCo and CoACD) is installed.
SIM_INSTALLED = all(importlib.util.find_spec(name) is not None for name in ("mujoco", "coacd"))

#: Tests that need the ``sim`` extra: skipped without it, except in CI (``CI=true``), which installs it and must run them.
needs_sim = pytest.mark.skipif(
    not SIM_INSTALLED and os.environ.get("CI") != "true", reason="needs the sim extra: pip install graspscan[sim]"
)


def invoke(*args, **kwargs):
    """Run ``graspscan *args`` in-process (arguments turned to text); exceptions other than exits propagate."""
    from graspscan.cli import app

    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False, **kwargs)


def one_error_line(result, *words: str) -> str:
    """The result is exit 1 with exactly one line, an ``error:`` line holding ``words``; return it."""
    assert result.exit_code == 1, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def import_graph() -> dict[str, set[str]]:
    """graspscan module -> the graspscan modules it imports anywhere (also inside functions)."""
    package = ROOT / "graspscan"
    modules = {}
    for path in package.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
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
