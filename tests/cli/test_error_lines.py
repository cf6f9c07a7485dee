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
        monkeypatch.setattr("graspscan.surface.mesh_formats.open", mesh_open, raising=False)
    for command in ("sample", "enumerate"):
        one_error_line(invoke(command, mesh, "-n", 8, "-o", tmp_path / "c.parquet"), "cannot read mesh", "Permission denied")


def test_workers_0_is_refused_alike_by_bench_and_enumerate(tmp_path):
    for args in (["bench", BOX, "-n", 6, "--grasps", 10], ["enumerate", BOX, "-n", 6, "-o", tmp_path / "x.parquet"]):
        one_error_line(invoke(*args, "--workers", 0), "workers must be >= 1, got 0")


# --------------------------------------------------------------------------
# what a hostile pass over the commands found


def test_sampling_1e10_contacts_was_a_memory_error_traceback(tmp_path):
    one_error_line(invoke("sample", BOX, "-n", 10_000_000_000, "-o", tmp_path / "c.parquet"),
                   "n (number of contacts) must be at most 4,294,967,295")
    assert list(tmp_path.iterdir()) == []


def test_a_count_the_machine_cannot_hold_is_refused_before_sampling(tmp_path, monkeypatch):
    """1e9 contacts fit the uint32 ids but not 24 GiB: refused in one line, not killed by the OOM killer."""
    from graspscan.surface import sampling

    monkeypatch.setattr(sampling, "available_memory", lambda: 10**9)
    for command in ("sample", "enumerate"):
        one_error_line(invoke(command, BOX, "-n", 5_000_000, "-o", tmp_path / "c.parquet"),
                       "n = 5,000,000 contacts need about 1.25 GB to sample; this machine has 1 GB available")
    assert list(tmp_path.iterdir()) == []
    assert invoke("sample", BOX, "-n", 1_000, "-o", tmp_path / "c.parquet").exit_code == 0


def test_the_available_memory_is_known_here():
    from graspscan.machine import available_memory

    assert 0 < available_memory() < 2**50


def test_running_out_of_memory_in_any_command_is_one_line(tmp_path, monkeypatch):
    """The edge says "out of memory" for every command, not only for enumerate."""
    from graspscan.run import object_contacts

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(object_contacts, "sample_contacts_on", exhausted)
    one_error_line(invoke("sample", BOX, "-n", 8, "-o", tmp_path / "c.parquet"), "out of memory; nothing was written")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content, name", [(b"junk\n", "bad.ply"), (b"v 0 0 0\nv 1 0 0\nf 1 2 100\n", "bad.obj")])
def test_a_mesh_the_loader_cannot_parse_leaked_the_loaders_words(tmp_path, content, name):
    """``ValueError: Not a ply file!``, ``IndexError: index 99 ...``: now what is wrong, in graspscan's words."""
    path = tmp_path / name
    path.write_bytes(content)
    line = one_error_line(invoke("sample", path, "-n", 8, "-o", tmp_path / "c.parquet"), f"cannot read mesh {path}")
    assert "Error" not in line and "index 99" not in line
    assert ("not a valid .ply file" in line) if name == "bad.ply" else ("a face refers to a vertex that is not there" in line)


def test_check_best_called_any_file_that_is_no_grasps_file_the_contacts_file(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    plain = tmp_path / "plain.parquet"
    pq.write_table(pa.table({"a": [1]}), plain)
    for path, said in ((BOX, "is not a Parquet file"), (plain, "not the Parquet file (no columns i, j, k, l)")):
        line = one_error_line(invoke("check", path, "--best", 0), said, "--best needs a grasps file")
        assert "contacts file" not in line
    contacts = tmp_path / "c.parquet"
    assert invoke("sample", BOX, "-n", 8, "-o", contacts).exit_code == 0
    one_error_line(invoke("check", contacts, "--best", 0), "not the contacts file")


@pytest.mark.parametrize("args", [
    ["quality", "{d}/missing.parquet", "-o", "{d}/nowhere/q.parquet"],
    ["export", "{d}/missing.parquet", "-o", "{d}/nowhere/w.parquet"],
    ["bench", "{d}/missing.stl", "--json", "{d}/nowhere/b.json"],
    ["sample", "{d}/missing.stl", "-o", "{d}/nowhere/c.parquet"],
    ["enumerate", "{d}/missing.stl", "-o", "{d}/nowhere/g.parquet"],
])
def test_a_missing_input_was_reported_as_cannot_write_when_the_output_was_checked_first(tmp_path, args):
    line = one_error_line(invoke(*[a.replace("{d}", str(tmp_path)) for a in args]), "no such", "missing.")
    assert "cannot write" not in line


@pytest.mark.filterwarnings("always::graspscan.errors.GraspscanWarning")  # shown by the CLI, as outside the tests
def test_fingertips_that_overlap_in_every_grasp_gave_0_grasps_silently(tmp_path):
    """Eight contacts on a unit sphere whose normals point out of it: fingertips of radius 0.55 (under half the
    contacts' extent, 1.15) have their centres 0.45 from the middle, closer than 2R, so every grasp is skipped: now a
    warning says why."""
    import numpy as np

    points = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / np.sqrt(3)
    contacts = tmp_path / "c.txt"
    np.savetxt(contacts, np.hstack([points, points]))
    result = invoke("enumerate", "--contacts", contacts, "--finger-radius", 0.55, "-o", tmp_path / "f.parquet", "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    assert "warning: every one of the 70 grasps was skipped because its fingertips" in result.output
