"""A dataset run on a Dask cluster (a LocalCluster on 127.0.0.1) writes the files of the local pool."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

from graspscan.io.dataset import contacts_path, part_path
from graspscan.io.dataset_store import read_objects
from graspscan.run import dataset_dask
from graspscan.run.dataset import run_dataset
from tests.common import MESHES
from tests.run.test_dataset import template

pytestmark = pytest.mark.subprocess  # a Dask cluster of two worker processes

OBJECTS = [MESHES / f"{name}.stl" for name in ("box", "l_prism", "torus", "star_prism")]


@pytest.fixture(scope="module")
def scheduler():
    distributed = pytest.importorskip("distributed", reason="the dask extra is not installed: pip install 'graspscan[dask]'")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0"
    ) as cluster:
        yield cluster.scheduler_address


def assert_same_parts(root, reference) -> None:
    """Per object: the same rows and row groups, the same counts and contacts, the same status."""
    ours, theirs = read_objects(root), read_objects(reference)
    assert [(r["name"], r["status"], r["force_closure"]) for r in ours] == [(r["name"], r["status"], r["force_closure"]) for r in theirs]
    for row in ours:
        part, other = part_path(root, row["name"]), part_path(reference, row["name"])
        assert pq.read_table(part).equals(pq.read_table(other))
        assert pq.ParquetFile(part).num_row_groups == pq.ParquetFile(other).num_row_groups
        counts = [json.loads(pq.ParquetFile(p).metadata.metadata[b"graspscan"])["counts"] for p in (part, other)]
        assert counts[0] == counts[1]
        assert pq.read_table(contacts_path(root, row["name"])).equals(pq.read_table(contacts_path(reference, row["name"])))


@pytest.mark.parametrize("shared", [True, pytest.param(False, marks=pytest.mark.long)], ids=["workers-write-parts", "rows-through-the-driver"])
def test_small_objects_on_the_cluster_give_the_pool_files(tmp_path, scheduler, shared, monkeypatch):
    reference = tmp_path / "pool"
    run_dataset(OBJECTS, template(reference, workers=2))
    probed = []
    real_probe = dataset_dask.shared_folder

    def probe(client, root):
        probed.append(real_probe(client, root))  # a LocalCluster shares this machine's disk
        return shared

    monkeypatch.setattr(dataset_dask, "shared_folder", probe)
    root = tmp_path / "cluster"
    run_dataset(OBJECTS, template(root, workers=None, scheduler=scheduler))
    assert probed == [True]
    assert_same_parts(root, reference)


@pytest.mark.long
def test_large_objects_run_their_chunks_on_the_cluster_with_the_pool_files(tmp_path, scheduler):
    reference = tmp_path / "pool"
    run_dataset(OBJECTS[:2], template(reference, workers=2, chunk_size=100))  # 5 chunks an object: split, not whole
    root = tmp_path / "cluster"
    run_dataset(OBJECTS[:2], template(root, workers=None, scheduler=scheduler, chunk_size=100))
    assert_same_parts(root, reference)
