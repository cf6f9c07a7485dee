"""One dataset store over a local folder and an fsspec URL: the objects table, committing an object, removing it."""

from __future__ import annotations

import io
import json
import os

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from graspscan.errors import InvalidInputError
from graspscan.io.dataset import OBJECTS_NAME, OBJECTS_SCHEMA, contacts_key, part_key, staging_folder
from graspscan.io.dataset_store import open_dataset


@pytest.fixture(params=["local", "memory"])
def store(request, tmp_path):
    """The store of a new dataset in a local folder, or at a ``memory://`` URL (fsspec's stand-in for an object store)."""
    if request.param == "local":
        (tmp_path / "grasps").mkdir()  # as check_dataset_folder leaves it
        yield open_dataset(tmp_path / "grasps")
        return
    fsspec = pytest.importorskip("fsspec")
    url = f"memory://graspscan-store-{os.getpid()}/grasps"
    yield open_dataset(url)
    memory = fsspec.filesystem("memory")
    if memory.exists(f"/graspscan-store-{os.getpid()}"):
        memory.rm(f"/graspscan-store-{os.getpid()}", recursive=True)


def put(store, key: str, data: bytes) -> None:
    """A file of the dataset written as it is (its folder made where a local folder needs one)."""
    if not store.url.startswith("memory://"):
        (store.files.root / key).parent.mkdir(parents=True, exist_ok=True)
    store.files.write(key, lambda handle: handle.write(data))


def parquet_bytes(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def staged(store, tmp_path, name: str, table: pa.Table, file: str) -> str:
    """A finished file where a worker leaves it: the local staging folder, or uploaded under the URL's ``_staging/``."""
    if store.url.startswith("memory://"):
        key = f"_staging/object={name}/{file}"
        put(store, key, parquet_bytes(table))
        return store.files._path(key)
    path = staging_folder(store.url, name) / file
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)
    return str(path)


def read(store, key: str) -> pa.Table:
    with store.files.open_input(key) as handle:
        return pq.read_table(handle)


def test_objects_table_round_trips_and_a_foreign_table_is_refused(store, tmp_path):
    assert store.read_objects() == []  # no table yet
    rows = [{"name": "box", "status": "done", "n": 12, "mu": 0.2}, {"name": "bad", "status": "failed: no triangles"}]
    store.write_objects(rows)
    assert read(store, OBJECTS_NAME).schema.equals(OBJECTS_SCHEMA)
    back = store.read_objects()
    assert [row["name"] for row in back] == ["box", "bad"] and back[0]["n"] == 12 and back[1]["n"] is None
    assert not list(tmp_path.rglob(".*.tmp"))  # written atomically: no temporary left
    put(store, OBJECTS_NAME, parquet_bytes(pa.table({"x": [1]})))
    with pytest.raises(InvalidInputError, match=r"_objects.parquet is not a graspscan objects table \(columns x\)"):
        store.read_objects()
    put(store, OBJECTS_NAME, b"not parquet")
    with pytest.raises(InvalidInputError, match="cannot read .*_objects.parquet: "):
        store.read_objects()


def test_commit_moves_contacts_then_the_part_and_drops_parts_an_earlier_run_left(store, tmp_path):
    part = staged(store, tmp_path, "box", pa.table({"i": [1]}), "part-00000.parquet")
    contacts = staged(store, tmp_path, "box", pa.table({"x": [0.5]}), "contacts.parquet")
    old = part_key("box").replace("part-00000", "part-00001")
    put(store, old, b"old")
    store.commit("box", part, contacts)
    assert store.files.names("object=box") == ["part-00000.parquet"]
    assert read(store, contacts_key("box")).column("x").to_pylist() == [0.5]
    assert read(store, part_key("box")).column("i").to_pylist() == [1]
    store.remove_staging()
    assert store.files.names("_staging") == []
    store.remove("box")
    assert not store.files.is_file(part_key("box")) and not store.files.is_file(contacts_key("box"))


def test_an_object_is_done_only_when_its_part_is_the_one_its_row_describes(store, tmp_path):
    """A part without run metadata, or missing contacts, is not done: a resumed run redoes that object."""
    row = {"name": "box", "source_sha256": "ab", "mu": 0.5, "n": 8, "parameters": "{}", "grasps": 70}
    assert not store.done_files("box", row)
    metadata = {"object_name": "box", "mesh_sha256": "ab", "mu": 0.5, "n": 8, "counts": {"grasps": 70}}
    table = pa.table({"i": [1]}).replace_schema_metadata({"graspscan": json.dumps(metadata)})
    store.commit("box", staged(store, tmp_path, "box", table, "part-00000.parquet"),
                 staged(store, tmp_path, "box", pa.table({"x": [0.5]}), "contacts.parquet"))
    assert store.done_files("box", row)
    assert not store.done_files("box", {**row, "grasps": 71})
    store.files.delete(contacts_key("box"))
    assert not store.done_files("box", row)
