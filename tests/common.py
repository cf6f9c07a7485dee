"""Plain helpers shared by the tests: repository and bundled-mesh paths, the CLI runner.

Fixtures built on these live in ``tests/conftest.py``; import these names where a
module-level value is needed (parametrize lists, module-scoped fixtures).
"""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

import graspscan

ROOT = Path(__file__).resolve().parent.parent  # the repository: graspscan/, examples/, pyproject.toml
MESHES = Path(graspscan.__file__).resolve().parent / "meshes"  # the bundled meshes (package data)
BOX = MESHES / "box.stl"  # the 2 x 1.4 x 1 box

runner = CliRunner()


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
