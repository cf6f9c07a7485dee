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


@pytest.fixture(scope="module")
def critical(tmp_path_factory) -> Path:
    """A --critical-friction run at 20 degrees with more rows (2,988) than the old fixed sample of 2,000."""
    import math

    from graspscan.record import run_record
    from graspscan.run.driver import run_enumerate

    out = tmp_path_factory.mktemp("critical") / "high.parquet"
    run_enumerate(run_record(output=out, mu=math.tan(math.radians(20)), critical_friction=True, mesh=BOX,
                             n=24, seed=2, workers=1, checkpoint=False))
    return out


def lowered(path: Path, folder: Path, row: int) -> Path:
    """A copy of ``path`` (and its contacts) whose row ``row`` has half its mu_min."""
    table = pq.read_table(path)
    mu_min = table.column("mu_min").to_numpy().copy()
    mu_min[row] *= np.float32(0.5)
    table = table.set_column(table.column_names.index("mu_min"), "mu_min", pa.array(mu_min, pa.float32()))
    out = folder / path.name
    pq.write_table(table.replace_schema_metadata({b"graspscan": pq.ParquetFile(path).metadata.metadata[b"graspscan"]}), out)
    contacts = path.with_name(path.name.replace(".parquet", ".contacts.parquet"))
    (folder / contacts.name).write_bytes(contacts.read_bytes())
    return out


def test_verify_re_proved_the_same_2000_mu_min_rows_so_a_forged_one_elsewhere_passed(critical, tmp_path):
    """Every row's bracket is re-proved when that takes seconds: a row the old seed-0 sample of 2,000 left out fails."""
    table = pq.read_table(critical)
    total = table.num_rows
    assert total > 2_000
    old_sample = set(np.random.default_rng(0).choice(total, 2_000, replace=False).tolist())
    mu_min = table.column("mu_min").to_numpy()
    row = next(int(r) for r in np.argsort(-mu_min) if int(r) not in old_sample)  # a grasp that needs friction
    report = verify_file(lowered(critical, tmp_path, row))
    assert report.critical_rows == total and report.critical_seed is None
    assert [failure.row for failure in report.failures] == [row] and "not proved force closure" in report.failures[0].reason


def test_past_the_limit_a_sample_of_mu_min_rows_is_drawn_afresh_and_its_seed_said(critical, monkeypatch):
    monkeypatch.setattr(verify, "VERIFY_CRITICAL_ALL_ROWS", 100)
    monkeypatch.setattr(verify, "VERIFY_CRITICAL_SAMPLE", 30)
    total = pq.read_metadata(critical).num_rows
    first, second = verify_file(critical), verify_file(critical)
    assert first.ok and first.critical_rows == 30 and first.critical_of == total
    assert first.critical_seed != second.critical_seed  # another sample each time
    again, seed = verify.critical_rows_to_check(total, False, first.critical_seed)
    assert seed == first.critical_seed and np.array_equal(again, verify.critical_rows_to_check(total, False, seed)[0])
    result = invoke("verify", critical, "--seed", 7)
    assert result.exit_code == 0, result.output
    assert f"mu_min of 30 of {total:,} rows ({100 * 30 / total:.2g}%, drawn with --seed 7;" in result.output
