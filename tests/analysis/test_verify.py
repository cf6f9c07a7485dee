"""``verify_file``: the rows it names, and the friction it checks under."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from graspscan.analysis import verify
from graspscan.analysis.verify import verify_file
from graspscan.constants import DEFAULT_MU
from graspscan.errors import OptionConflictError
from tests.common import BOX, invoke

MU = DEFAULT_MU


@pytest.fixture(scope="module")
def labelled(tmp_path_factory) -> Path:
    """Every grasp of 16 box contacts, labelled, with certificates (1,820 rows, force closure far between)."""
    out = tmp_path_factory.mktemp("labelled") / "all.parquet"
    result = invoke("enumerate", BOX, "-n", 16, "--all-grasps", "--certificates", "-o", out, "-q", "--workers", 1)
    assert result.exit_code == 0, result.output
    return out


def spoiled(path: Path, folder: Path, rows: list[int]) -> Path:
    """A copy of ``path`` (and its contacts) whose forces at ``rows`` leave their cones."""
    table = pq.read_table(path)
    forces = np.array(table.column("forces").to_pylist(), dtype=np.float64)
    forces[rows, 1] += 10.0 * np.abs(forces[rows, 0]) + 1.0  # contact 0's tangential force, far outside its cone
    column = pa.FixedSizeListArray.from_arrays(pa.array(forces.ravel()), 12)
    table = table.set_column(table.column_names.index("forces"), "forces", column)
    out = folder / path.name
    pq.write_table(table.replace_schema_metadata({b"graspscan": pq.ParquetFile(path).metadata.metadata[b"graspscan"]}), out)
    contacts = path.with_name(path.name.replace(".parquet", ".contacts.parquet"))
    (folder / contacts.name).write_bytes(contacts.read_bytes())
    return out


def test_verify_named_a_labelled_files_row_by_the_rows_checked_so_far_past_the_first_batch(labelled, tmp_path, monkeypatch):
    """Past the first record batch a failure was numbered rows-that-claim-force-closure-so-far + place in the batch."""
    monkeypatch.setattr(verify, "VERIFY_BATCH_ROWS", 500)
    verdicts = pq.read_table(labelled, columns=["verdict"]).column("verdict").to_numpy()
    closure = np.flatnonzero(verdicts == 1)
    later = [int(closure[closure > 1000][0]), int(closure[-1])]  # rows in the third and last batches
    report = verify_file(spoiled(labelled, tmp_path, later))
    assert [failure.row for failure in report.failures] == later
    ids = pq.read_table(labelled).slice(later[0], 1).to_pylist()[0]
    assert report.failures[0].ids == tuple(ids[c] for c in "ijkl")
    assert report.failed == 2 and report.rows == len(closure)


def test_verify_file_checks_under_a_stated_friction(labelled):
    run = verify_file(labelled)
    assert run.ok and run.mu == run.run_mu == MU and run.runs_mu
    stricter = verify_file(labelled, mu=MU / 2)
    assert not stricter.ok and stricter.mu == MU / 2 and not stricter.runs_mu
    assert verify_file(labelled, friction_angle=10).runs_mu
    with pytest.raises(OptionConflictError):
        verify_file(labelled, mu=MU, friction_angle=10)
    assert json.loads(pq.ParquetFile(labelled).metadata.metadata[b"graspscan"])["labelled"] == 1.0
