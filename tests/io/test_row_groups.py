"""Grasps files whose footer grows with the rows, not with the chunks: row groups that span chunks."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from graspscan.constants import ROW_GROUP_BYTES, ROW_GROUP_ROWS
from graspscan.contacts import Contacts
from graspscan.io.schema import grasp_schema
from graspscan.io.writer import GraspFileWriter, row_group_rows
from tests.common import BOX, invoke


def group_sizes(path) -> list[int]:
    metadata = pq.ParquetFile(path).metadata
    return [metadata.row_group(g).num_rows for g in range(metadata.num_row_groups)]


@pytest.fixture(scope="module")
def small_chunks_run(tmp_path_factory):
    """A box run of 549 chunks of 50 grasps."""
    out = tmp_path_factory.mktemp("chunks") / "box.parquet"
    result = invoke("enumerate", BOX, "-n", 30, "--seed", 1, "--chunk-size", 50, "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    return out


def test_a_run_of_many_small_chunks_writes_one_row_group_and_a_small_footer(small_chunks_run):
    """Regression: every non-empty chunk was a row group, ~340 bytes of footer each (549 chunks here: ~190 kB)."""
    out = small_chunks_run
    rows = pq.ParquetFile(out).metadata.num_rows
    assert rows > 1000  # many chunks held rows
    assert group_sizes(out) == [rows]
    assert pq.ParquetFile(out).metadata.serialized_size < 8_000


def batches(schema: pa.Schema, cuts: list[int], rows: int) -> list[pa.RecordBatch]:
    """``rows`` grasp rows in rank order, cut into batches at ``cuts`` (an empty batch among them)."""
    ids = np.arange(rows, dtype=np.uint16)
    columns = [pa.array(ids + c) for c in range(4)] + [pa.array(np.linspace(0, 1, rows, dtype=np.float32))]
    batch = pa.record_batch(columns, schema=schema)
    edges = [0, *cuts, rows]
    return [batch.slice(0, 0)] + [batch.slice(a, b - a) for a, b in zip(edges, edges[1:])]


def contacts() -> Contacts:
    points = np.random.default_rng(0).normal(size=(8, 3))
    return Contacts(points, points / np.linalg.norm(points, axis=1)[:, None])


@pytest.mark.parametrize("cuts", [[], [1, 2, 3, 250, 251], [100, 200, 300], [37, 537, 538, 900]])
def test_row_groups_start_at_multiples_of_the_group_rows_whatever_the_batches(tmp_path, cuts):
    """The same rows make the same row groups however they arrive (a resumed run's are cut elsewhere)."""
    schema = grasp_schema(8)
    out = tmp_path / "g.parquet"
    with GraspFileWriter(out, schema, group_rows=100) as writer:
        for batch in batches(schema, cuts, 1234):
            writer.write(batch)
        writer.finish({"mu": 0.2, "n": 8}, contacts())
    assert group_sizes(out) == [100] * 12 + [34]
    assert pq.read_table(out).replace_schema_metadata(None).equals(pa.Table.from_batches(batches(schema, [], 1234)))


def test_a_group_of_wide_rows_stays_near_the_byte_size():
    narrow, wide = grasp_schema(100), grasp_schema(100, certificates=True, labelled=True)
    assert row_group_rows(narrow) == ROW_GROUP_ROWS  # 12 bytes a row
    assert row_group_rows(wide) == ROW_GROUP_BYTES // (4 * 2 + 4 + 12 * 8 + 2) < ROW_GROUP_ROWS


def test_a_wide_export_read_in_small_batches_writes_one_row_group(small_chunks_run, tmp_path):
    """Regression: export wrote a row group per batch it read (65,536 rows; 10 here), each ~3 kB of footer."""
    from graspscan.analysis.export import export_grasps

    out = tmp_path / "wide.parquet"
    rows = export_grasps(small_chunks_run, "wide", out, batch_rows=10)
    assert group_sizes(out) == [rows] and rows == pq.ParquetFile(small_chunks_run).metadata.num_rows
    assert pq.read_table(out).schema.metadata[b"graspscan"]
