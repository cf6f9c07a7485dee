"""A whole run rated (``quality RUN`` with no --top): the --top path's rows, any number of workers, streamed, all or nothing."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.analysis import quality_run
from graspscan.analysis.quality import QUALITY_COLUMNS
from graspscan.analysis.quality_files import run_quality
from tests.common import BOX, interrupt_after, invoke, one_error_line


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """The box at n = 11: some tens of force-closure grasps."""
    out = tmp_path_factory.mktemp("run") / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 11, "-o", out, "--workers", 1, "-q").exit_code == 0
    return out


def columns_of(path) -> dict:
    table = pq.read_table(path)
    return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}


def same_rows(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)


def quality_entry(path) -> dict:
    return json.loads(pq.ParquetFile(path).metadata.metadata[b"graspscan"])["quality"]


def test_every_row_rated_equals_the_top_path_on_the_same_rows(run_file, tmp_path, monkeypatch):
    """No --top: every row, in file order, with the very columns --top K (K = all rows) writes; streamed in blocks."""
    rows = pq.read_metadata(run_file).num_rows
    monkeypatch.setattr(quality_run, "QUALITY_BATCH", 4)  # several tasks per block, several blocks
    whole = run_quality(run_file, tmp_path / "all.parquet", workers=1)
    top = run_quality(run_file, tmp_path / "top.parquet", top=rows, workers=1)
    assert whole.rows == top.rows == rows > 8
    assert same_rows(columns_of(whole.output), columns_of(top.output))
    assert list(columns_of(whole.output))[-len(QUALITY_COLUMNS):] == list(QUALITY_COLUMNS)
    entry = quality_entry(whole.output)
    assert entry["selection"] == {"top": None, "min_margin": None, "rows": rows, "of": rows}
    assert entry["statuses"] == top.statuses and entry["widest_epsilon_width"] == top.widest


def test_blocks_smaller_than_the_file_give_the_same_file(run_file, tmp_path, monkeypatch):
    """Rows read 5 at a time, in tasks of 3 grasps: the same rows as one block."""
    one = run_quality(run_file, tmp_path / "one.parquet", workers=1)
    monkeypatch.setattr(quality_run, "QUALITY_BATCH", 3)
    rate = quality_run.rate_every_row
    monkeypatch.setattr(quality_run, "rate_every_row", lambda *a, **k: rate(*a, **{**k, "rows_per_block": 5}))
    blocks = run_quality(run_file, tmp_path / "blocks.parquet", workers=1)
    assert pq.ParquetFile(blocks.output).metadata.num_row_groups > 1
    assert same_rows(columns_of(one.output), columns_of(blocks.output))


@pytest.mark.subprocess
def test_one_and_two_workers_write_the_same_rows(run_file, tmp_path, monkeypatch):
    """The worker pool gives the rows one process gives."""
    monkeypatch.setattr(quality_run, "QUALITY_BATCH", 4)
    one = run_quality(run_file, tmp_path / "one.parquet", workers=1)
    two = run_quality(run_file, tmp_path / "two.parquet", workers=2)
    assert same_rows(columns_of(one.output), columns_of(two.output))


def test_an_interrupt_midway_leaves_nothing_written(run_file, tmp_path, monkeypatch):
    """Ctrl-C after some blocks are written: no output, no contacts copy, no temporary file."""
    monkeypatch.setattr(quality_run, "QUALITY_BATCH", 2)
    before = set(tmp_path.iterdir())
    with pytest.raises(KeyboardInterrupt):
        run_quality(run_file, tmp_path / "q.parquet", workers=1, on_progress=interrupt_after(3))
    assert set(tmp_path.iterdir()) == before


@pytest.mark.long
def test_volume_on_request(run_file, tmp_path):
    """--volume: finite volume brackets, recorded in the metadata; without it NaN volumes."""
    plain = columns_of(run_quality(run_file, tmp_path / "plain.parquet", workers=1).output)
    full = run_quality(run_file, tmp_path / "full.parquet", workers=1, volume=True)
    columns = columns_of(full.output)
    assert np.isnan(plain["volume_hi"]).all()
    assert (0 < columns["volume_lo"]).all() and (columns["volume_lo"] <= columns["volume_hi"]).all()
    assert quality_entry(full.output)["volume"] is True
    assert np.array_equal(plain["epsilon_lo"], columns["epsilon_lo"])


def test_top_on_a_no_margin_run_points_to_by(tmp_path):
    """--top K --by COLUMN works on a --no-margin run: the refusal of --top alone says so."""
    run = tmp_path / "nm.parquet"
    result = invoke("enumerate", BOX, "-n", 8, "--friction-angle", 30, "--critical-friction", "--no-margin", "-o", run, "-q")
    assert result.exit_code == 0, result.output
    one_error_line(invoke("quality", run, "--top", 3), "no margins", "--top K --by COLUMN")
    assert invoke("quality", run, "--top", 3, "--by", "mu_min", "-q").exit_code == 0
