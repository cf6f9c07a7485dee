"""A wheel built from the source and installed in a fresh venv works elsewhere, with its kernels and without numba.

Long (``pytest -m long``): it builds graspscan's wheel in a fresh venv
(``pip wheel``: the build requirements, numba among them, come from the
package registry into pip's isolated build environment, and the kernels are
compiled there), installs it into another fresh venv with its runtime
dependencies, and runs ``graspscan bench`` from a folder outside the
repository: some minutes, most of them the dependencies and the compilation.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from graspscan.run.paper_table import BUNDLED_OBJECTS
from tests.common import ROOT

SOURCE_PARTS = ("pyproject.toml", "setup.py", "README.md", "graspscan")


def _source_copy(tmp_path: Path) -> Path:
    """The files a build reads, without this checkout's built module or caches."""
    source = tmp_path / "source"
    source.mkdir()
    for part in SOURCE_PARTS:
        if (ROOT / part).is_dir():
            shutil.copytree(ROOT / part, source / part, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
        else:
            shutil.copy2(ROOT / part, source / part)
    return source


def _fresh_venv(path: Path) -> Path:
    subprocess.run([sys.executable, "-m", "venv", str(path)], check=True)
    return path / "bin" / "python"


@pytest.mark.long
@pytest.mark.subprocess
def test_a_wheel_built_in_a_fresh_venv_installs_and_runs_elsewhere_without_numba(tmp_path):
    """Regression: after `pip install .` elsewhere, `graspscan bench` said "bundled meshes not found"; and the
    kernels were compiled on first use (numba a runtime dependency)."""
    source = _source_copy(tmp_path)
    builder = _fresh_venv(tmp_path / "build-venv")
    wheels = tmp_path / "wheels"
    started = time.perf_counter()
    built = subprocess.run([str(builder), "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(wheels), str(source)],
                           capture_output=True, text=True)
    build_seconds = time.perf_counter() - started
    assert built.returncode == 0, built.stderr[-3000:]
    (wheel,) = wheels.glob("graspscan-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {f"graspscan/meshes/{name}.stl" for name, _ in BUNDLED_OBJECTS} <= names
    assert any(name.startswith("graspscan/compiled/_kernels") and name.endswith(".so") for name in names)

    python = _fresh_venv(tmp_path / "venv")
    installed = subprocess.run([str(python), "-m", "pip", "install", "--quiet", str(wheel)], capture_output=True, text=True)
    assert installed.returncode == 0, installed.stderr[-3000:]
    elsewhere = tmp_path / "elsewhere"  # no meshes/ here, no repository above
    elsewhere.mkdir()
    environment = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    probe = "import importlib.util, graspscan.run.paper_table as b; print(importlib.util.find_spec('numba') is None, b.bundled_meshes_folder())"
    where = subprocess.run([str(python), "-c", probe], cwd=elsewhere, env=environment, capture_output=True, text=True)
    assert where.returncode == 0, where.stderr[-2000:]
    no_numba, folder = where.stdout.split()
    assert no_numba == "True" and Path(folder).is_relative_to(tmp_path / "venv"), where.stdout
    bench = subprocess.run(
        [str(tmp_path / "venv" / "bin" / "graspscan"), "bench", "-n", "8", "--workers", "1", "--json", "bench.json"],
        cwd=elsewhere, env=environment, capture_output=True, text=True, timeout=300,
    )
    assert bench.returncode == 0, bench.stdout[-2000:] + bench.stderr[-2000:]
    report = (elsewhere / "bench.json").read_text()  # the table may shorten long names to fit the terminal
    for name, _ in BUNDLED_OBJECTS:
        assert f'"{name}"' in report
    assert "mismatches between the pipelines: 0" in bench.stdout
    print(f"wheel built in {build_seconds:.0f} s; {wheel.name}, {wheel.stat().st_size / 1e6:.1f} MB")
