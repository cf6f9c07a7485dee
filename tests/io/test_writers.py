"""Every command that writes: it takes its output's lock, never through a link, switches a
grasps/contacts pair as one, and never writes over another run's contacts file.
"""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.io.lock import lock_path_for
from tests.common import BOX, ROOT, invoke, one_error_line


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` (hidden ones too) -> its bytes."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory) -> Path:
    """A folder with two finished runs a.parquet and b.parquet (8 contacts each, other seeds) and the box."""
    folder = tmp_path_factory.mktemp("two_runs")
    shutil.copy(BOX, folder / "box.stl")
    for name, seed in (("a", 1), ("b", 2)):
        result = invoke("enumerate", folder / "box.stl", "-n", 8, "--seed", seed, "-o", folder / f"{name}.parquet",
                        "--workers", 1, "-q")
        assert result.exit_code == 0, result.output
    return folder


@pytest.fixture
def runs(two_runs, tmp_path) -> Path:
    """A private copy of ``two_runs``, for a test that may change it."""
    folder = tmp_path / "runs"
    shutil.copytree(two_runs, folder)
    return folder


# --------------------------------------------------------------------------
# the lock file is graspscan's own regular file, never a link


def _plant(kind: str, lock: Path, target: Path) -> None:
    if kind == "symlink":
        lock.symlink_to(target)
    elif kind == "hard link":
        os.link(target, lock)
    elif kind == "fifo":
        os.mkfifo(lock)
    else:
        lock.mkdir()


@pytest.mark.parametrize("kind", ["symlink", "hard link", "fifo", "folder"])
def test_the_lock_file_never_follows_a_link_nor_opens_a_fifo_or_folder(tmp_path, kind):
    """Regression: a symbolic or hard link at .g.parquet.lock got the run's pid written into its target."""
    notes = tmp_path / "notes.txt"
    notes.write_text("precious\n")
    out = tmp_path / "g.parquet"
    lock = lock_path_for(out)
    _plant(kind, lock, notes)
    word = {"symlink": "symbolic link", "hard link": "hard link", "fifo": "fifo", "folder": "folder"}[kind]
    one_error_line(invoke("enumerate", BOX, "-n", 6, "-o", out, "--workers", 1, "-q"), "cannot lock", lock.name, word)
    assert notes.read_text() == "precious\n" and not out.exists()
    assert lock.is_symlink() if kind == "symlink" else os.path.lexists(lock)  # left for the user to look at


def test_a_symlink_to_a_missing_file_at_the_lock_is_not_created_through(tmp_path):
    out = tmp_path / "g.parquet"
    lock_path_for(out).symlink_to(tmp_path / "made-by-a-link")
    one_error_line(invoke("enumerate", BOX, "-n", 6, "-o", out, "--workers", 1, "-q"), "cannot lock", "symbolic link")
    assert not (tmp_path / "made-by-a-link").exists()


# --------------------------------------------------------------------------
# every writer takes its output's lock


@contextmanager
def held_by_another_process(output: Path):
    """Another process holds ``output``'s lock while the block runs; yields its pid."""
    code = (
        "import sys; from graspscan.io.lock import OutputLock; lock = OutputLock(sys.argv[1]).acquire(); "
        "print('locked', flush=True); sys.stdin.read()"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(output)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        yield holder.pid
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
        holder.stdout.close()


@pytest.mark.subprocess
@pytest.mark.parametrize(
    "args, output",
    [
        (["quality", "{d}/a.parquet", "-o", "{d}/q.parquet", "-q", "--workers", 1], "q.parquet"),
        (["export", "{d}/a.parquet", "--format", "wide", "-o", "{d}/w.parquet"], "w.parquet"),
        (["export", "{d}/a.parquet", "--format", "npz", "-o", "{d}/w.npz"], "w.npz"),
        (["sample", "{d}/box.stl", "-n", 6, "-o", "{d}/c.parquet"], "c.parquet"),
    ],
)
def test_quality_export_and_sample_take_their_outputs_lock(runs, args, output):
    """Regression: only enumerate locked its output; quality, export and sample wrote beside a live run."""
    args = [str(a).replace("{d}", str(runs)) for a in args]
    with held_by_another_process(runs / output) as pid:
        before = snapshot(runs)
        one_error_line(invoke(*args), "being written by another graspscan run", f"pid {pid}")
        assert snapshot(runs) == before


def _lock_is_free(output: Path) -> bool:
    """Whether another process can take ``output``'s lock right now."""
    code = "import sys; from graspscan.io.lock import OutputLock; OutputLock(sys.argv[1]).acquire().release()"
    done = subprocess.run([sys.executable, "-c", code, str(output)], env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, timeout=60)
    return done.returncode == 0


@pytest.mark.subprocess
def test_enumerate_quality_holds_the_lock_through_its_quality_phase(tmp_path, monkeypatch):
    """Regression: the lock was released before the quality phase, so a second run could switch in
    its contacts while the first replaced the grasps."""
    from graspscan.analysis.quality import QualityPool

    out = tmp_path / "out.parquet"
    free = []
    start = QualityPool.__enter__

    def start_and_look(self):
        free.append(_lock_is_free(out))
        return start(self)

    monkeypatch.setattr(QualityPool, "__enter__", start_and_look)
    result = invoke("enumerate", BOX, "-n", 8, "--quality", "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    assert free == [False]
    assert _lock_is_free(out) and not lock_path_for(out).exists()


# --------------------------------------------------------------------------
# no command writes over another run's contacts file


@pytest.mark.parametrize(
    "args, words",
    [
        (["quality", "{d}/a.parquet", "-o", "{d}/b.contacts.parquet", "-q", "--workers", 1], ["contacts file"]),
        (["export", "{d}/a.parquet", "--format", "wide", "-o", "{d}/b.contacts.parquet"], ["contacts file"]),
        (["sample", "{d}/box.stl", "-n", 6, "-o", "{d}/a.contacts.parquet"], ["contacts file of", "a.parquet"]),
        (["sample", "{d}/box.stl", "-n", 6, "-o", "{d}/a.parquet"], ["grasps file"]),
    ],
)
def test_no_command_writes_over_another_runs_contacts(runs, args, words):
    """Regression: quality -o b.contacts.parquet, export -o b.contacts.parquet and sample -o
    a.contacts.parquet replaced another run's contacts and broke its pair."""
    args = [str(a).replace("{d}", str(runs)) for a in args]
    before = snapshot(runs)
    one_error_line(invoke(*args), "refusing to write", *words)
    assert snapshot(runs) == before
    for run in ("a", "b"):
        assert invoke("info", runs / f"{run}.parquet").exit_code == 0


def test_sample_may_replace_its_own_contacts_file(runs):
    """A contacts file no grasps file records is sample's to replace."""
    first = invoke("sample", runs / "box.stl", "-n", 6, "-o", runs / "c.parquet")
    again = invoke("sample", runs / "box.stl", "-n", 7, "-o", runs / "c.parquet")
    assert first.exit_code == 0 and again.exit_code == 0, again.output
    assert pq.read_table(runs / "c.parquet").num_rows == 7


# --------------------------------------------------------------------------
# quality switches its pair as enumerate does


@pytest.mark.parametrize("code", [errno.EFBIG, errno.ENOSPC])
def test_a_failed_quality_write_leaves_the_old_pair_together(runs, monkeypatch, code):
    """Regression: the contacts copy was renamed into place before the grasps were written, so a
    full disk left the old q.parquet beside b's contacts."""
    assert invoke("quality", runs / "a.parquet", "-o", runs / "q.parquet", "-q", "--workers", 1).exit_code == 0
    pair = (runs / "q.parquet", runs / "q.contacts.parquet")
    old = [p.read_bytes() for p in pair]

    def full_disk(writer, *args, **kwargs):  # writing the grasps (the contacts copy is written as bytes)
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(pq.ParquetWriter, "write_batch", full_disk)  # the rows, when there are any
    monkeypatch.setattr(pq.ParquetWriter, "add_key_value_metadata", full_disk)  # the footer's metadata, last
    one_error_line(invoke("quality", runs / "b.parquet", "-o", pair[0], "-q", "--workers", 1), os.strerror(code))
    assert [p.read_bytes() for p in pair] == old
    assert sorted(p.name for p in runs.iterdir() if p.name.startswith(".")) == []
    monkeypatch.undo()
    assert invoke("info", pair[0]).exit_code == 0


# --------------------------------------------------------------------------
# contacts files refuse what meshes refuse


@pytest.mark.parametrize("scale", [1e31, 1e154])
def test_a_contacts_file_beyond_1e30_is_one_line(tmp_path, scale):
    """Regression: contacts scaled by 1e154 ran with overflow warnings and miscounted; meshes that large are refused."""
    rows = np.array([[1, 0, 0, -1, 0, 0], [-1, 0, 0, 1, 0, 0], [0, 1, 0, 0, -1, 0], [0, -1, 0, 0, 1, 0], [0, 0, 1, 0, 0, -1]],
                    dtype=float)
    rows[:, :3] *= scale
    text = tmp_path / "huge.txt"
    np.savetxt(text, rows)
    result = invoke("enumerate", "--contacts", text, "-o", tmp_path / "g.parquet", "--workers", 1, "-q")
    one_error_line(result, "huge.txt", "1e+30")
    assert not (tmp_path / "g.parquet").exists()


# --------------------------------------------------------------------------
# a writer locks every file it replaces, and replaces only its own pair


@pytest.mark.subprocess
def test_enumerate_replaced_contacts_that_sample_wrote_and_took_another_lock_than_sample(runs):
    """sample -o d.contacts.parquet, then enumerate -o d.parquet: the 50 sampled contacts were replaced by 12 (and a
    run going took another lock file than sample). Now refused, the contacts' sha256 unchanged; and enumerate takes
    the contacts file's lock, the one sample takes."""
    from graspscan.io.files import file_sha256

    sampled = runs / "d.contacts.parquet"
    assert invoke("sample", runs / "box.stl", "-n", 50, "-o", sampled).exit_code == 0
    digest = file_sha256(sampled)
    one_error_line(invoke("enumerate", runs / "box.stl", "-n", 12, "-o", runs / "d.parquet", "--workers", 1, "-q"),
                   "refusing to replace", "d.contacts.parquet", "no grasps file d.parquet beside it records it")
    assert file_sha256(sampled) == digest and not (runs / "d.parquet").exists()
    with held_by_another_process(runs / "e.contacts.parquet") as pid:  # as sample -o e.contacts.parquet holds it
        before = snapshot(runs)
        one_error_line(invoke("enumerate", runs / "box.stl", "-n", 8, "-o", runs / "e.parquet", "--workers", 1, "-q"),
                       "e.contacts.parquet is being written by another graspscan run", f"pid {pid}")
        assert snapshot(runs) == before
    rerun = invoke("enumerate", runs / "box.stl", "-n", 8, "--seed", 1, "-o", runs / "a.parquet", "--workers", 1, "-q")
    assert rerun.exit_code == 0, rerun.output  # a run may replace its own pair


def test_export_replaced_another_runs_grasps_file(runs):
    """export --format wide -o b.parquet, b.parquet another run's grasps file: it was replaced, b's pair broken."""
    before = snapshot(runs)
    one_error_line(invoke("export", runs / "a.parquet", "--format", "wide", "-o", runs / "b.parquet"),
                   "refusing to write export over", "b.parquet: it is a run's grasps file")
    assert snapshot(runs) == before and invoke("info", runs / "b.parquet").exit_code == 0
    for _ in range(2):  # an export is no run's file: the next export replaces it
        assert invoke("export", runs / "a.parquet", "--format", "wide", "-o", runs / "w.parquet").exit_code == 0
