"""Dataset runs: many objects into one Hive-partitioned folder, side by side, resumable, read by common readers."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest

from graspscan.constants import DEFAULT_MU
from graspscan.errors import OptionConflictError, OutputInUseError
from graspscan.io.dataset import contacts_path, objects_path, part_path, staging_folder
from graspscan.io.dataset_store import read_objects
from graspscan.run.dataset import run_dataset
from graspscan.record import RunRecord, common_record
from graspscan.run.driver import run_enumerate
from tests import cloud_shapes
from tests.common import BOX, MESHES, invoke

MESH_NAMES = ("box", "l_prism", "torus")


def template(output=None, **changes) -> RunRecord:
    """The options every object of the test datasets shares, written to ``output``: n = 12 (495 grasps, one chunk), seed 3."""
    return common_record(**{"output": output, "mu": DEFAULT_MU, "n": 12, "seed": 3, "workers": 1, **changes})


def metadata(path: Path) -> dict:
    return json.loads(pq.ParquetFile(path).metadata.metadata[b"graspscan"])


@pytest.fixture(scope="module")
def sources(tmp_path_factory) -> list[Path]:
    """Three bundled meshes, a sphere cloud (inward normals given) and a corrupt STL."""
    folder = tmp_path_factory.mktemp("objects")
    points, inward = cloud_shapes.sphere(800, np.random.default_rng(0))
    np.savetxt(folder / "sphere.xyz", np.hstack((points, inward)))
    (folder / "broken.stl").write_text("solid broken\nendsolid broken\n")
    return [MESHES / f"{name}.stl" for name in MESH_NAMES] + [folder / "sphere.xyz", folder / "broken.stl"]


@pytest.fixture(scope="module")
def singles(tmp_path_factory, sources) -> dict[str, Path]:
    """Each good object run alone (a single-file run of the same options)."""
    folder = tmp_path_factory.mktemp("singles")
    outputs = {}
    for source in sources[:-1]:
        out = folder / f"{source.stem}.parquet"
        run_enumerate(template(out).changed(mesh=source))
        outputs[source.stem] = out
    return outputs


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, sources):
    """One dataset run of every object on a pool of two workers."""
    root = tmp_path_factory.mktemp("dataset") / "grasps"
    seen = []
    summary = run_dataset(sources, template(root, workers=2), on_object=seen.append)
    return root, summary, seen


@pytest.mark.subprocess
def test_the_corrupt_object_fails_and_the_others_are_written(dataset):
    root, summary, seen = dataset
    assert sorted(record.name for record in seen) == sorted([*MESH_NAMES, "sphere", "broken"])
    assert [record.name for record in summary.failed] == ["broken"]
    rows = {row["name"]: row for row in read_objects(root)}
    assert rows["broken"]["status"].startswith("failed: ") and "broken.stl" in rows["broken"]["status"]
    assert not part_path(root, "broken").exists()
    for name in (*MESH_NAMES, "sphere"):
        assert rows[name]["status"] == "done" and rows[name]["grasps"] == 495 and rows[name]["n"] == 12
        assert part_path(root, name).is_file() and contacts_path(root, name).is_file()
    assert rows["sphere"]["kind"] == "cloud" and rows["box"]["kind"] == "mesh"
    assert len(rows["box"]["source_sha256"]) == 64
    assert not (root / "_staging").exists()


@pytest.mark.subprocess
def test_each_part_is_the_single_object_file_with_the_object_named(dataset, singles):
    root, _, _ = dataset
    for name, single in singles.items():
        part = part_path(root, name)
        assert pq.read_table(part).equals(pq.read_table(single))
        assert pq.ParquetFile(part).num_row_groups == pq.ParquetFile(single).num_row_groups
        assert metadata(part)["counts"] == metadata(single)["counts"] and metadata(part)["object_name"] == name
        assert pq.read_table(contacts_path(root, name)).equals(pq.read_table(single.with_name(f"{name}.contacts.parquet")))


def rows_by_object(table) -> dict[str, list[tuple]]:
    """``{object: sorted (i, j, k, l, margin) rows}`` of a table with an ``object`` column."""
    columns = [table.column(name).to_pylist() for name in ("object", "i", "j", "k", "l", "margin")]
    found: dict[str, list[tuple]] = {}
    for obj, *row in zip(*columns):
        found.setdefault(str(obj), []).append(tuple(row))
    return {name: sorted(rows) for name, rows in found.items()}


def single_rows(singles) -> dict[str, list[tuple]]:
    expected = {}
    for name, path in singles.items():
        table = pq.read_table(path)
        expected[name] = sorted(zip(*(table.column(c).to_pylist() for c in ("i", "j", "k", "l", "margin"))))
    return {name: rows for name, rows in expected.items() if rows}


@pytest.mark.subprocess
def test_pyarrow_dataset_reads_the_single_object_rows_per_object(dataset, singles):
    root, _, _ = dataset
    table = pads.dataset(root, format="parquet", partitioning="hive").to_table()
    assert rows_by_object(table) == single_rows(singles)


@pytest.mark.subprocess
def test_duckdb_reads_the_single_object_rows_per_object(dataset, singles):
    duckdb = pytest.importorskip("duckdb")
    root, _, _ = dataset
    table = duckdb.sql(f"SELECT * FROM read_parquet('{root}/*/*.parquet', hive_partitioning = true)").arrow()
    table = table.read_all() if hasattr(table, "read_all") else table  # DuckDB 1.4 on gives a batch reader
    assert rows_by_object(table) == single_rows(singles)


@pytest.mark.subprocess
def test_polars_reads_the_single_object_rows_per_object(dataset, singles):
    polars = pytest.importorskip("polars")
    root, _, _ = dataset
    table = polars.scan_parquet(f"{root}/*/*.parquet", hive_partitioning=True).collect().to_arrow()
    assert rows_by_object(table) == single_rows(singles)


def test_resume_skips_done_objects_and_redoes_changed_and_failed_ones(tmp_path, sources):
    objects = tmp_path / "objects"
    objects.mkdir()
    for source in (*sources[:2], sources[-1]):
        shutil.copy(source, objects / source.name)
    root = tmp_path / "grasps"
    first = run_dataset([objects], template(root))
    assert [r.name for r in first.objects] == ["box", "broken", "l_prism"] and [r.name for r in first.failed] == ["broken"]
    before = {name: part_path(root, name).stat().st_mtime_ns for name in ("box", "l_prism")}
    shutil.copy(MESHES / "torus.stl", objects / "l_prism.stl")  # other bytes under the same name: redone

    again = run_dataset([objects], template(root, resume=True))
    assert [r.name for r in again.skipped] == ["box"]
    assert part_path(root, "box").stat().st_mtime_ns == before["box"]
    assert part_path(root, "l_prism").stat().st_mtime_ns != before["l_prism"]
    assert [r.name for r in again.failed] == ["broken"]  # a failed object is tried again, and fails again

    changed = run_dataset([objects], template(root, resume=True, mu=0.3))  # other parameters: every object redone
    assert not changed.skipped
    assert {row["name"]: row["mu"] for row in read_objects(root)} == {"box": 0.3, "broken": 0.3, "l_prism": 0.3}


def test_resume_redoes_an_object_whose_part_is_not_the_one_its_row_describes(tmp_path):
    """A kill between a part's commit and the table's rewrite leaves another run's part under the row."""
    root, other = tmp_path / "grasps", tmp_path / "other"
    run_dataset([BOX], template(root))
    expected = pq.read_table(part_path(root, "box"))
    run_dataset([BOX], template(other, mu=0.3))
    shutil.copy(part_path(other, "box"), part_path(root, "box"))
    again = run_dataset([BOX], template(root, resume=True))
    assert not again.skipped
    assert pq.read_table(part_path(root, "box")).equals(expected)


@pytest.mark.subprocess
def test_resume_redoes_an_object_whose_part_has_the_same_counts_under_other_options(tmp_path):
    """A part written with --certificates has its row's counts: the options in its footer tell it apart."""
    root, other = tmp_path / "grasps", tmp_path / "other"
    run_dataset([BOX], template(root))
    expected = pq.read_table(part_path(root, "box"))
    run_dataset([BOX], template(other, certificates=True))
    shutil.copy(part_path(other, "box"), part_path(root, "box"))
    again = run_dataset([BOX], template(root, resume=True))
    assert not again.skipped
    assert pq.read_table(part_path(root, "box")).equals(expected)


def test_an_object_without_force_closure_grasps_gets_an_empty_part(tmp_path):
    root = tmp_path / "grasps"
    run_dataset([BOX], template(root, n=4, mu=0.01))
    assert pq.read_table(part_path(root, "box")).num_rows == 0
    assert read_objects(root)[0]["force_closure"] == 0
    assert pads.dataset(root, format="parquet", partitioning="hive").to_table().num_rows == 0


def test_objects_with_one_stem_get_unique_names(tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(MESHES / "l_prism.stl", other / "box.stl")
    summary = run_dataset([BOX, other / "box.stl"], template(tmp_path / "grasps"))
    assert [record.name for record in summary.objects] == ["box", "box-2"]
    assert metadata(part_path(tmp_path / "grasps", "box-2"))["mesh"] == str((other / "box.stl").resolve())


def test_options_of_one_object_are_refused(tmp_path):
    with pytest.raises(OptionConflictError, match="--ranks"):
        run_dataset([BOX], template(tmp_path / "grasps", ranks=(0, 10)))


@pytest.mark.subprocess
def test_a_second_run_on_one_dataset_folder_is_refused(tmp_path):
    root = tmp_path / "grasps"
    root.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from graspscan.io.lock import OutputLock; "
         "lock = OutputLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(60)", str(root)],
        stdout=subprocess.PIPE, text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(OutputInUseError, match=f"pid {holder.pid}"):
            run_dataset([BOX], template(root))
        assert not objects_path(root).exists()
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()


def test_cli_prints_a_line_per_object_and_exits_1_when_one_failed(tmp_path, sources):
    root = tmp_path / "grasps"
    result = invoke("enumerate", BOX, sources[-1], "-n", 12, "--seed", 3, "--workers", 1, "-o", f"{root}/")
    assert result.exit_code == 1, result.output
    assert "box: " in result.output and " force-closure grasps of 495 in " in result.output
    assert "broken: failed: " in result.output
    assert "2 objects: 1 done, 1 failed (broken)" in result.output
    ok = invoke("enumerate", BOX, "-n", 12, "--workers", 1, "-o", f"{tmp_path / 'one'}/", "--quiet")
    assert ok.exit_code == 0 and part_path(tmp_path / "one", "box").is_file()


def test_cli_refuses_one_grasps_file_for_several_objects(tmp_path):
    result = invoke("enumerate", BOX, MESHES / "torus.stl", "-o", tmp_path / "x.parquet")
    assert result.exit_code == 2 and "a dataset of several objects is a folder" in result.output


#: Two objects of 92 chunks each (n = 40, 1,000 grasps a chunk): large objects, checkpointed, a few seconds each.
LARGE = ["-n", "40", "--seed", "3", "--chunk-size", "1000"]


def assert_same_dataset(root: Path, reference: Path) -> None:
    """Same parts (rows, row groups, counts), same contacts, same objects table but for the times."""
    ours, theirs = read_objects(root), read_objects(reference)
    assert [{**row, "elapsed_s": 0} for row in ours] == [{**row, "elapsed_s": 0} for row in theirs]
    for row in ours:
        part, other = part_path(root, row["name"]), part_path(reference, row["name"])
        assert pq.read_table(part).equals(pq.read_table(other))
        assert pq.ParquetFile(part).num_row_groups == pq.ParquetFile(other).num_row_groups
        assert metadata(part)["counts"] == metadata(other)["counts"]
        assert pq.read_table(contacts_path(root, row["name"])).equals(pq.read_table(contacts_path(reference, row["name"])))


@pytest.mark.subprocess
def test_sigkill_in_the_middle_of_an_object_then_resume_gives_the_uninterrupted_dataset(tmp_path):
    reference = tmp_path / "reference"
    objects = [BOX, MESHES / "l_prism.stl"]
    result = invoke("enumerate", *objects, *LARGE, "--workers", 2, "-o", f"{reference}/", "--quiet")
    assert result.exit_code == 0, result.output

    root = tmp_path / "grasps"
    checkpoint = staging_folder(root, "l_prism") / ".part-00000.parquet.checkpoint"
    command = [sys.executable, "-m", "graspscan.cli", "enumerate", *map(str, objects), *LARGE, "--workers", "2",
               "--checkpoint-interval", "0", "-o", f"{root}/", "--quiet"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 120
    while len(list(checkpoint.glob("chunks-*"))) < 3 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert process.poll() is None, process.communicate()  # killed in the middle of the second object
    os.killpg(process.pid, signal.SIGKILL)
    process.communicate(timeout=30)
    assert [row["name"] for row in read_objects(root) if row["status"] == "done"] == ["box"]
    assert not part_path(root, "l_prism").exists()  # nothing half-written in view

    resumed = invoke("enumerate", *objects, *LARGE, "--workers", 2, "-o", f"{root}/", "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert "box: " in resumed.output and "skipped" in resumed.output
    assert 0 < metadata(part_path(root, "l_prism"))["resumed_grasps"]
    assert_same_dataset(root, reference)
    assert sorted(p.name for p in root.iterdir()) == ["_contacts", "_objects.parquet", "object=box", "object=l_prism"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no fifos")
def test_a_fifo_among_the_objects_fails_alone_instead_of_hanging_the_run(tmp_path):
    """The source's sha256 opened the fifo and waited for a writer for ever; now the fifo is refused unread."""
    import threading

    fifo = tmp_path / "pipe.stl"
    os.mkfifo(fifo)
    done, released = threading.Event(), []

    def release():  # a reader blocked on the fifo gets an end of file, so the run ends (and the test fails)
        while not done.wait(0.5):
            try:
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))  # succeeds only while a reader has it open
                released.append(1)
            except OSError:
                pass

    threading.Thread(target=release, daemon=True).start()
    try:
        summary = run_dataset([BOX, fifo], template(tmp_path / "grasps"))
    finally:
        done.set()
    assert not released, "the run opened the fifo and waited for a writer"
    rows = {row["name"]: row for row in read_objects(tmp_path / "grasps")}
    assert rows["box"]["status"] == "done" and [record.name for record in summary.failed] == ["pipe"]
    assert rows["pipe"]["status"] == f"failed: {fifo} is not a regular file: it is a fifo, not a mesh file"


def test_a_dataset_at_an_fsspec_url_holds_the_files_of_a_local_one(tmp_path, sources):
    """``memory://`` stands for an object store: parts uploaded under _staging, moved into place, the same bytes."""
    fsspec = pytest.importorskip("fsspec")
    local = tmp_path / "grasps"
    run_dataset([sources[0], sources[-1]], template(local))
    url = f"memory://graspscan-test-{os.getpid()}/grasps/"
    summary = run_dataset([sources[0], sources[-1]], template(url))
    assert [r.name for r in summary.failed] == ["broken"]
    fs = fsspec.filesystem("memory")
    root = url[len("memory://"):].rstrip("/")
    for relative in ("object=box/part-00000.parquet", "_contacts/object=box/contacts.parquet"):
        with fs.open(f"{root}/{relative}", "rb") as handle:
            assert pq.read_table(handle).equals(pq.read_table(local / relative))  # the metadata differs in elapsed_s
    assert not fs.exists(f"{root}/_staging") and not fs.exists(f"{root}/object=broken")
    rows = {row["name"]: row for row in read_objects(local)}
    again = run_dataset([sources[0], sources[-1]], template(url, resume=True))
    assert [r.name for r in again.skipped] == ["box"]
    assert rows["box"]["force_closure"] == again.objects[0].force_closure
    fs.rm(f"/graspscan-test-{os.getpid()}", recursive=True)


def test_cli_hands_the_reach_options_to_every_object(tmp_path):
    """--edge-clearance and --finger-radius apply to each object of a dataset and are part of what resume compares."""
    root = tmp_path / "grasps"
    args = ("enumerate", BOX, MESHES / "torus.stl", "-n", 12, "--seed", 3, "--workers", 1, "-o", f"{root}/", "--quiet")
    result = invoke(*args, "--edge-clearance", "1%", "--finger-radius", "2%")
    assert result.exit_code == 0, result.output
    for name in ("box", "torus"):
        recorded = metadata(part_path(root, name))
        assert recorded["finger_radius"] > 0 and recorded["edge_clearance"] > 0
        assert json.loads(read_objects(root)[0]["parameters"])["finger_radius_given"] == "2%"
    assert all(row["rejected_fingers"] is not None for row in read_objects(root))
    before = metadata(part_path(root, "box"))["finger_radius"]
    again = invoke(*args, "--edge-clearance", "1%", "--finger-radius", "3%", "--resume")
    assert again.exit_code == 0, again.output
    assert metadata(part_path(root, "box"))["finger_radius"] == pytest.approx(1.5 * before)  # redone, not skipped


def test_commands_on_a_part_find_its_contacts_under_contacts(tmp_path):
    """``verify`` and ``check`` on ``grasps/object=box/part-00000.parquet`` read ``grasps/_contacts/object=box/``."""
    root = tmp_path / "grasps"
    assert invoke("enumerate", BOX, "-n", 12, "--workers", 1, "--certificates", "-o", f"{root}/", "--quiet").exit_code == 0
    part = part_path(root, "box")
    verified = invoke("verify", part)
    assert verified.exit_code == 0 and "all 56 certificates prove force closure" in verified.output, verified.output
    checked = invoke("check", part, 0, 1, 2, 3)
    assert checked.exit_code == 0, checked.output


def test_the_objects_table_is_rewritten_once_for_objects_done_within_the_interval(tmp_path, monkeypatch):
    """Not after every object (a cost growing as the square of the count): the rows still come in the order given."""
    import graspscan.run.dataset as dataset_module
    from graspscan.io.dataset_store import DatasetStore

    writes = []
    original = DatasetStore.write_objects
    monkeypatch.setattr(dataset_module, "OBJECTS_TABLE_INTERVAL_S", 3600.0, raising=False)
    monkeypatch.setattr(DatasetStore, "write_objects", lambda self, rows: writes.append(1) or original(self, rows))
    sources = [MESHES / f"{name}.stl" for name in ("torus", "box", "l_prism")]
    run_dataset(sources, template(tmp_path / "grasps"))
    assert len(writes) == 1
    assert [row["name"] for row in read_objects(tmp_path / "grasps")] == ["torus", "box", "l_prism"]


def test_an_interrupted_run_leaves_rows_only_for_what_is_on_disk(tmp_path):
    """No rows without a status for objects not yet run; a replaced part's row is the new one, written at once."""
    root = tmp_path / "grasps"
    sources = [MESHES / f"{name}.stl" for name in MESH_NAMES]

    def interrupt(record):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_dataset(sources, template(root), on_object=interrupt)
    rows = read_objects(root)
    assert [(row["name"], row["status"]) for row in rows] == [("box", "done")] and part_path(root, "box").is_file()
    run_dataset(sources, template(root))
    with pytest.raises(KeyboardInterrupt):
        run_dataset(sources, template(root, seed=4), on_object=interrupt)
    rows = {row["name"]: row for row in read_objects(root)}
    assert json.loads(rows["box"]["parameters"])["seed"] == 4 and metadata(part_path(root, "box"))["seed"] == 4
    assert json.loads(rows["torus"]["parameters"])["seed"] == 3 and metadata(part_path(root, "torus"))["seed"] == 3


def test_a_file_given_twice_is_one_object(tmp_path):
    from graspscan.run.dataset import dataset_sources

    others = sorted(p for p in MESHES.iterdir() if p.suffix == ".stl" and p.name not in ("box.stl", "torus.stl"))
    given = [BOX, MESHES / "torus.stl", MESHES / ".." / "meshes" / "box.stl", MESHES]
    assert dataset_sources(given) == [BOX, MESHES / "torus.stl", *others]


def test_a_new_file_with_an_earlier_objects_stem_is_a_new_object_and_a_moved_one_is_the_same(tmp_path):
    """Growing a dataset by a run over other files never replaces an earlier object of the same stem."""
    root, other, moved = tmp_path / "grasps", tmp_path / "other", tmp_path / "moved"
    other.mkdir()
    moved.mkdir()
    shutil.copy(MESHES / "torus.stl", other / "box.stl")
    shutil.copy(BOX, moved / "box.stl")
    run_dataset([BOX], template(root))
    kept = pq.read_table(part_path(root, "box"))
    run_dataset([other / "box.stl"], template(root))
    rows = {row["name"]: row for row in read_objects(root)}
    assert sorted(rows) == ["box", "box-2"] and rows["box-2"]["source"] == str((other / "box.stl").resolve())
    assert pq.read_table(part_path(root, "box")).equals(kept)
    summary = run_dataset([moved / "box.stl"], template(root, resume=True))
    assert [(record.name, record.skipped) for record in summary.objects] == [("box", True)]
    summary = run_dataset([other / "box.stl"], template(root, resume=True))
    assert [(record.name, record.skipped) for record in summary.objects] == [("box-2", True)]


def test_a_dataset_reports_its_progress_over_every_objects_grasps(tmp_path):
    """Regression: a dataset printed a line per object but no progress of the whole run.

    In chunks of 100 each object (n = 12, 495 grasps: 5 chunks) is large,
    run over every worker, and counts after each of its chunks; a failed or
    skipped object counts as done. (Small objects, run whole on a worker,
    count as they end: the command's test below.)
    """
    broken = tmp_path / "broken.stl"
    broken.write_text("solid broken\nendsolid broken\n")
    starts, progress = [], []
    run_dataset([BOX, MESHES / "torus.stl", broken], template(tmp_path / "grasps", chunk_size=100),
                on_start=lambda grasps, objects: starts.append((grasps, objects)),
                on_progress=lambda done, ended: progress.append((done, ended)))
    assert starts == [(3 * 495, 3)]
    assert progress[0] == (0, 0) and progress[-1] == (3 * 495, 3)
    assert progress == sorted(progress)  # never backwards
    assert (100, 0) in progress and (400, 0) in progress  # the first (large) object, chunk by chunk
    skipped = []
    run_dataset([BOX], template(tmp_path / "grasps", chunk_size=100, resume=True),
                on_progress=lambda done, ended: skipped.append((done, ended)))
    assert skipped == [(495, 1)]  # done before: counted at once


def test_the_dataset_command_prints_its_progress_as_plain_lines_off_a_terminal(tmp_path):
    result = invoke("enumerate", BOX, MESHES / "torus.stl", "-n", 12, "-o", f"{tmp_path / 'grasps'}/", "--workers", 1)
    assert result.exit_code == 0, result.output
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("grasps 990/990 (100.0%), objects 2/2; ") and last.endswith(", done"), result.stderr
