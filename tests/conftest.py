"""Shared test set-up: stable rich output, hypothesis profiles, and fixtures for the CLI and the bundled meshes.

Plain values (paths, ``invoke``) are in ``tests/common.py``; these fixtures hand them to tests.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

from tests import common

# rich wraps to the terminal width: pin it so CLI output is the same everywhere.
os.environ["COLUMNS"] = "160"
os.environ.setdefault("TERM", "dumb")

settings.register_profile("default", deadline=None)
settings.register_profile("soak", deadline=None, max_examples=2_000)  # HYPOTHESIS_PROFILE=soak for local soak runs
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

def pytest_sessionstart(session):
    """Compile (or load) the filter's and the exact stage's kernels in two processes at once.

    A fresh checkout has no kernel cache; compiled one after the other by the
    first test that needs them they take about 45 s on one core, in parallel
    about 28 s. On a warm cache this costs the two processes' start (~2 s).
    The tests then load the cache (``tests/run/test_compiled.py`` checks that
    a warm cache compiles nothing).
    """
    if os.environ.get("NUMBA_DISABLE_JIT") == "1":
        return
    compile_stage = "import sys; from graspscan.run.compiled import compile_stage; compile_stage(sys.argv[1])"
    warming = [subprocess.Popen([sys.executable, "-c", compile_stage, stage]) for stage in ("filter", "exact")]
    for process in warming:
        process.wait()


@pytest.fixture(scope="session", autouse=True)
def collision_cache(tmp_path_factory) -> Path:
    """Collision decompositions cached in the session's own folder (``GRASPSCAN_CACHE``), never the user's."""
    folder = tmp_path_factory.mktemp("graspscan-cache")
    previous = os.environ.get("GRASPSCAN_CACHE")
    os.environ["GRASPSCAN_CACHE"] = str(folder)
    yield folder
    if previous is None:
        os.environ.pop("GRASPSCAN_CACHE", None)
    else:
        os.environ["GRASPSCAN_CACHE"] = previous


@pytest.fixture
def cli_runner():
    """The typer CliRunner the CLI tests share."""
    return common.runner


@pytest.fixture
def cli():
    """``cli(*args)`` runs ``graspscan *args`` in-process and returns the click Result (see common.invoke)."""
    return common.invoke


@pytest.fixture(scope="session")
def meshes() -> Path:
    """The folder of the bundled meshes."""
    return common.MESHES


@pytest.fixture(scope="session")
def box_mesh() -> Path:
    """The bundled 2 x 1.4 x 1 box."""
    return common.BOX


@pytest.fixture
def out_dir(tmp_path) -> Path:
    """An empty folder for a test's output files."""
    folder = tmp_path / "out"
    folder.mkdir()
    return folder
