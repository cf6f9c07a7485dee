"""``graspscan quality``'s options: each bad one is one line naming it, and an interrupt is the shell's code."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.common import BOX, ROOT, invoke, one_error_line


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("quality") / "a.parquet"
    assert invoke("enumerate", BOX, "-n", 10, "-o", out, "--workers", 1, "-q").exit_code == 0
    return out


def test_quality_refuses_an_output_name_that_is_not_parquet(run, tmp_path):
    """Regression: quality -o q.txt wrote Parquet to q.txt (and q.txt.contacts.parquet beside it)."""
    one_error_line(invoke("quality", run, "-o", tmp_path / "q.txt", "-q", "--workers", 1), "-o", ".txt", ".parquet")
    assert list(tmp_path.iterdir()) == []


def test_quality_with_a_point_cloud_as_mesh_says_it_needs_a_mesh(run, tmp_path):
    """Regression: quality --mesh cloud.xyz said "unsupported file type '.xyz'"."""
    cloud = tmp_path / "cloud.xyz"
    np.savetxt(cloud, np.random.default_rng(1).normal(size=(300, 3)))
    line = one_error_line(invoke("quality", run, "--mesh", cloud, "-o", tmp_path / "q.parquet", "-q", "--workers", 1),
                          "--mesh", "point cloud", "--torque-origin")
    assert "unsupported" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.xyz"]


@pytest.mark.parametrize("origin", [["1e200", "0", "0"], ["0", "-1e31", "0"]])
def test_a_torque_origin_beyond_1e30_is_one_line_naming_the_option(run, tmp_path, origin):
    """Regression: --torque-origin 1e200 0 0 warned of an overflow, then said "all its points coincide"."""
    result = invoke("quality", run, "--torque-origin", *origin, "-o", tmp_path / "q.parquet", "-q", "--workers", 1)
    line = one_error_line(result, "--torque-origin", "1e+30")
    assert "coincide" not in line


def test_quality_refuses_workers_0(run, tmp_path):
    one_error_line(invoke("quality", run, "--workers", 0, "-o", tmp_path / "q.parquet"), "workers must be >= 1, got 0")


@pytest.mark.subprocess
def test_sigterm_during_quality_exits_143(run, tmp_path):
    """SIGTERM stops quality's workers with the shell's 128 + 15, like enumerate (it was 130)."""
    big = tmp_path / "big.parquet"
    assert invoke("enumerate", BOX, "-n", 30, "-o", big, "--workers", 1, "-q").exit_code == 0  # rated in far longer than the wait below
    process = subprocess.Popen(
        [sys.executable, "-m", "graspscan", "quality", str(big), "-o", str(tmp_path / "q.parquet"), "--workers", "2"],
        env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    time.sleep(2.5)  # past start-up: the command's signal handlers are in place
    assert process.poll() is None, process.communicate()
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 143, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert not (tmp_path / "q.parquet").exists() and not (tmp_path / "q.contacts.parquet").exists()


@pytest.mark.filterwarnings("always::graspscan.errors.MeshWarning")  # shown by the CLI, as outside the tests
def test_quality_used_a_changed_or_other_mesh_without_a_word(tmp_path):
    """The run's box replaced by the torus (or --mesh torus): epsilon came out about the torus; now refused in one line
    naming --allow-changed-mesh, and with it a warning and the torus's sha256 in the output's metadata."""
    import json
    import shutil

    import pyarrow.parquet as pq

    from graspscan.io.files import file_sha256
    from tests.common import MESHES

    mesh = tmp_path / "mc2.stl"
    shutil.copy(BOX, mesh)
    out = tmp_path / "mc2.parquet"
    assert invoke("enumerate", mesh, "-n", 10, "-o", out, "--workers", 1, "-q").exit_code == 0
    shutil.copy(MESHES / "torus.stl", mesh)
    rated = tmp_path / "q.parquet"
    for extra in ([], ["--mesh", MESHES / "torus.stl"]):
        one_error_line(invoke("quality", out, "--top", 2, "-o", rated, "-q", *extra), "is not the mesh the run used",
                       "--allow-changed-mesh")
        one_error_line(invoke("quality", out, "--top", 1, "--robust", 4, "-o", rated, "-q", *extra), "--allow-changed-mesh")
    assert not rated.exists()
    result = invoke("quality", out, "--top", 2, "-o", rated, "-q", "--allow-changed-mesh")
    assert result.exit_code == 0 and "warning:" in result.output and "going on with it" in result.output, result.output
    recorded = json.loads(pq.read_metadata(rated).metadata[b"graspscan"])
    assert recorded["quality"]["mesh_sha256"] == file_sha256(mesh) != recorded["mesh_sha256"]


def test_quality_robust_says_its_copies_and_their_time_before_it_starts(run, tmp_path):
    """Like enumerate's estimate line: 2 grasps x 50 copies, and how long they take here (it said nothing)."""
    result = invoke("quality", run, "--top", 2, "--robust", 50, "-o", tmp_path / "r.parquet", "--workers", 1)
    assert result.exit_code == 0, result.output
    estimate = [line for line in result.output.splitlines() if "perturbed copies, about" in line]
    assert estimate and estimate[0].startswith("100 perturbed copies, about ") and "on 1 worker" in estimate[0]


@pytest.mark.parametrize(("given", "shown"), [("0.003", "position noise 0.003, "), ("1%", "position noise 0.02638 (1% of the object's size 2.638), ")])
def test_robust_says_the_position_noise_once_and_what_a_share_is_of(run, tmp_path, given, shown):
    """Regression: it said "position noise 0.003 = 0.003", the value given and the value resolved even when equal."""
    result = invoke("quality", run, "--robust", 2, "--position-noise", given, "-o", tmp_path / "r.parquet", "--workers", 1)
    assert result.exit_code == 0, result.output
    assert shown in result.output and " = " not in result.output
