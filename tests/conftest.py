"""Shared test set-up: stable rich output, hypothesis profiles, and fixtures for the CLI and the bundled meshes.

Plain values (paths, ``invoke``) are in ``tests/common.py``; these fixtures hand them to tests.
"""

import os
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
    """Stop at once, with its one line, if the compiled kernels are missing or older than their sources."""
    from graspscan.compiled.loader import compiled_kernels
    from graspscan.errors import KernelsUnavailableError

    try:
        compiled_kernels()
    except KernelsUnavailableError as error:
        pytest.exit(str(error), returncode=1)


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
