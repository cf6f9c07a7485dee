"""A non-editable install works outside the repository: the wheel carries the bundled meshes.

Long (``pytest -m long``): it builds a wheel and installs it into a fresh
venv, some 20-40 s. No network: the wheel is built without build isolation by
an interpreter that already has setuptools and wheel, and the fresh venv sees
the running interpreter's site-packages for graspscan's dependencies.
"""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from graspscan.run.bench import BUNDLED_OBJECTS
from tests.common import ROOT

SOURCE_PARTS = ("pyproject.toml", "README.md", "graspscan")


def _wheel_builder() -> str | None:
    """An interpreter that can build a wheel offline (setuptools >= 70.1, or setuptools and wheel)."""
    probe = (
        "import setuptools, sys\n"
        "try:\n    import wheel\nexcept ImportError:\n"
        "    major, minor = (int(x) for x in setuptools.__version__.split('.')[:2])\n"
        "    sys.exit(0 if (major, minor) >= (70, 1) else 1)\n"
    )
    for candidate in (sys.executable, shutil.which("python3"), "/usr/bin/python3"):
        if candidate and subprocess.run([candidate, "-c", probe], capture_output=True).returncode == 0:
            return candidate
    return None


def _build_wheel(builder: str, tmp_path: Path) -> Path:
    """Build graspscan's wheel from a copy of the source (the build leaves build/ behind)."""
    source = tmp_path / "source"
    source.mkdir()
    for part in SOURCE_PARTS:
        if (ROOT / part).is_dir():
            shutil.copytree(ROOT / part, source / part, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / part, source / part)
    wheels = tmp_path / "wheels"
    build = "import setuptools.build_meta as b, sys; print(b.build_wheel(sys.argv[1]))"
    done = subprocess.run([builder, "-c", build, str(wheels)], cwd=source, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    return wheels / done.stdout.strip().splitlines()[-1]


@pytest.mark.long
@pytest.mark.subprocess
def test_wheel_installed_elsewhere_benches_the_bundled_meshes(tmp_path):
    """Regression: after `pip install .` elsewhere, `graspscan bench` said "bundled meshes not found"."""
    builder = _wheel_builder()
    if builder is None:
        pytest.skip("no interpreter here can build a wheel offline (setuptools >= 70.1, or setuptools and wheel)")
    wheel = _build_wheel(builder, tmp_path)
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {f"graspscan/meshes/{name}.stl" for name, _ in BUNDLED_OBJECTS} <= names

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    installed = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
         "--no-build-isolation", "--quiet", str(wheel)],
        capture_output=True, text=True,
    )
    assert installed.returncode == 0, installed.stderr[-2000:]
    # the dependencies come from this interpreter's site-packages; a path line in a
    # .pth file runs none of that folder's own .pth files (no editable graspscan)
    venv_site = next((venv / "lib").glob("python*/site-packages"))
    (venv_site / "zz_test_dependencies.pth").write_text("\n".join(site.getsitepackages()) + "\n")

    elsewhere = tmp_path / "elsewhere"  # no meshes/ here, no repository above
    elsewhere.mkdir()
    environment = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    where = subprocess.run(
        [str(python), "-c", "import graspscan.run.bench as b; print(b.bundled_meshes_folder())"],
        cwd=elsewhere, env=environment, capture_output=True, text=True,
    )
    assert where.returncode == 0, where.stderr[-2000:]
    assert Path(where.stdout.strip()).is_relative_to(venv), where.stdout
    bench = subprocess.run(
        [str(venv / "bin" / "graspscan"), "bench", "-n", "8", "--workers", "1", "--json", "bench.json"],
        cwd=elsewhere, env=environment, capture_output=True, text=True, timeout=300,
    )
    assert bench.returncode == 0, bench.stdout[-2000:] + bench.stderr[-2000:]
    report = (elsewhere / "bench.json").read_text()  # the table may shorten long names to fit the terminal
    for name, _ in BUNDLED_OBJECTS:
        assert f'"{name}"' in report
    assert "mismatches between the pipelines: 0" in bench.stdout
