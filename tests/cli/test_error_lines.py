"""Errors reach the user as one ``error:`` line and exit 1: tracebacks become one line, messages in the user's terms."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest
import trimesh

from tests.common import BOX, invoke, one_error_line


# --------------------------------------------------------------------------
# tracebacks become one line


def test_sample_to_a_read_only_folder_is_one_line(tmp_path, monkeypatch):
    """On a read-only file system both creating the temporary file and removing it fail with EROFS."""
    real_open = os.open

    def read_only_open(path, flags, *args, **kwargs):
        if Path(path).parent == tmp_path and flags & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, flags, *args, **kwargs)

    real_unlink = Path.unlink

    def read_only_unlink(self, missing_ok=False):
        if self.parent == tmp_path:
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return real_unlink(self, missing_ok=missing_ok)

    monkeypatch.setattr(os, "open", read_only_open)
    monkeypatch.setattr(Path, "unlink", read_only_unlink)
    one_error_line(invoke("sample", BOX, "-n", 8, "-o", tmp_path / "c.parquet"), "Read-only file system")


@pytest.mark.parametrize("output", [".", "./"])
def test_output_a_working_folder_is_one_line(tmp_path, monkeypatch, output):
    """A folder is a dataset's output: one that holds other files is refused, and stays as it was."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("mine")
    one_error_line(invoke("enumerate", BOX, "-n", 6, "-o", output, "--workers", 1), "no part of a graspscan dataset")
    assert list(tmp_path.iterdir()) == [tmp_path / "notes.txt"]


def test_an_http_scheduler_address_is_refused_before_any_client_exists(tmp_path, monkeypatch):
    """No Client is made for an address Dask cannot dial, so none is left to complain in __del__ later."""
    distributed = pytest.importorskip("distributed")

    def no_client(*args, **kwargs):
        raise AssertionError("a Client was made")

    monkeypatch.setattr(distributed, "Client", no_client)
    result = invoke("enumerate", BOX, "-n", 6, "-o", tmp_path / "x.parquet", "--scheduler", "http://127.0.0.1:8786")
    one_error_line(result, "http://127.0.0.1:8786", "not a Dask protocol")


def test_out_of_memory_is_one_line(tmp_path, monkeypatch):
    """A run whose chunk worker runs out of memory: one line naming the run's size, exit 1, nothing written, no traceback."""
    from graspscan.run.chunk import ChunkEvaluator

    def exhausted(self, start, stop):
        raise MemoryError

    monkeypatch.setattr(ChunkEvaluator, "__call__", exhausted)
    result = invoke("enumerate", BOX, "-n", "30", "-q", "--workers", "1", "-o", tmp_path / "big.parquet")
    one_error_line(result, "out of memory", "n = 30 contacts", "nothing was written")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------
# messages in the user's terms


@pytest.mark.parametrize("mu", ["1e16", "1e15"])
def test_a_huge_mu_is_refused_alike_by_enumerate_and_check_naming_the_largest_mu(tmp_path, mu):
    contacts = tmp_path / "c.parquet"
    assert invoke("sample", BOX, "-n", 8, "-o", contacts).exit_code == 0
    for args in (["enumerate", BOX, "-n", 8, "-o", tmp_path / "x.parquet"], ["check", contacts, 0, 1, 2, 3]):
        line = one_error_line(invoke(*args, "--mu", mu), "mu (friction coefficient) must be at most 1e+06")
        assert "theta" not in line and "89.99994 degrees" in line


def test_a_1e300_scale_mesh_is_one_clear_line_without_numpy_warnings(tmp_path):
    mesh = trimesh.load_mesh(str(BOX))
    for scale in (1e300, 1e150):
        path = tmp_path / f"huge{scale:g}.obj"
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in (mesh.vertices * scale).tolist()]
        path.write_text("\n".join(lines + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces.tolist()]) + "\n")
        one_error_line(invoke("enumerate", path, "-n", 8, "-o", tmp_path / "x.parquet"), "rescale the mesh")


@pytest.mark.parametrize("content", [BOX.read_bytes()[:300], bytes(range(256)) * 4, b"\x00" * 10])
def test_a_garbage_or_truncated_stl_is_a_clear_line(tmp_path, content):
    path = tmp_path / "bad.stl"
    path.write_bytes(content)
    line = one_error_line(invoke("enumerate", path, "-n", 8, "-o", tmp_path / "x.parquet"), "not a valid STL file")
    assert "charset" not in line


def test_an_unreadable_mesh_exits_1_with_one_line(tmp_path, monkeypatch):
    """As the README says for bad input (typer's own readable check exited 2)."""
    mesh = tmp_path / "locked.stl"
    shutil.copy(BOX, mesh)
    mesh.chmod(0o000)
    if os.geteuid() == 0:  # root reads anything: make the permission check and the open fail as for a user
        real_access, real_open = os.access, open

        def denied(path, *args, **kwargs):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))

        def access(path, mode, **kw):
            return False if Path(path) == mesh else real_access(path, mode, **kw)

        def mesh_open(path, *args, **kw):
            return denied(path) if Path(path) == mesh else real_open(path, *args, **kw)

        monkeypatch.setattr(os, "access", access)
        monkeypatch.setattr("graspscan.surface.mesh.open", mesh_open, raising=False)
    for command in ("sample", "enumerate"):
        one_error_line(invoke(command, mesh, "-n", 8, "-o", tmp_path / "c.parquet"), "cannot read mesh", "Permission denied")


def test_workers_0_is_refused_alike_by_bench_and_enumerate(tmp_path):
    for args in (["bench", BOX, "-n", 6, "--grasps", 10], ["enumerate", BOX, "-n", 6, "-o", tmp_path / "x.parquet"]):
        one_error_line(invoke(*args, "--workers", 0), "workers must be >= 1, got 0")
