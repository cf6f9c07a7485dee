"""enumerate --critical-friction: one run at a high mu answers every friction below it (WHERE mu_min <= x)."""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from graspscan.analysis import verify
from graspscan.constants import CRITICAL_FRICTION_WIDTH
from graspscan.errors import CheckpointError, OptionConflictError
from graspscan.io.schema import METADATA_KEY
from graspscan.io.paths import checkpoint_path_for
from graspscan.record import run_record
from graspscan.run.driver import run_enumerate
from tests.common import BOX, invoke

N = 22
HIGH, ANGLES = 20.0, (10.0, 15.0)


def tan_deg(angle: float) -> float:
    return math.tan(math.radians(angle))


def ids_of(table) -> set[tuple[int, ...]]:
    return set(zip(*(table.column(c).to_pylist() for c in "ijkl")))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The critical-friction run at 20 degrees and direct runs at 10 and 15 degrees, same contacts."""
    folder = tmp_path_factory.mktemp("critical")
    common = dict(mesh=BOX, n=N, seed=2, workers=1, checkpoint=False)
    high = folder / "high.parquet"
    run_enumerate(run_record(output=high, mu=tan_deg(HIGH), critical_friction=True, **common))
    direct = {}
    for angle in ANGLES:
        direct[angle] = folder / f"direct{angle:g}.parquet"
        run_enumerate(run_record(output=direct[angle], mu=tan_deg(angle), **common))
    return high, direct


@pytest.mark.parametrize("angle", ANGLES)
def test_rows_with_mu_min_at_most_x_are_the_direct_run_at_x_up_to_brackets_holding_x(runs, angle):
    high, direct = runs
    table, x = pq.read_table(high), tan_deg(angle)
    chosen = table.filter(pc.less_equal(table.column("mu_min"), pa.scalar(x, pa.float64())))  # compared in float64
    chosen_ids, direct_ids = ids_of(chosen), ids_of(pq.read_table(direct[angle]))
    assert chosen_ids <= direct_ids  # every chosen row is proved force closure at x
    missing = direct_ids - chosen_ids
    # A grasp force closure at x but not chosen has x inside its bracket [mu_min (1 - w), mu_min).
    by_ids = dict(zip(ids_of_list(table), table.column("mu_min").to_numpy().astype(np.float64)))
    for ids in missing:
        assert by_ids[ids] * (1.0 - CRITICAL_FRICTION_WIDTH) < x < by_ids[ids], ids
    assert len(direct_ids) > 500 and len(missing) <= 3, len(missing)


def ids_of_list(table) -> list[tuple[int, ...]]:
    return list(zip(*(table.column(c).to_pylist() for c in "ijkl")))


def test_rows_are_the_force_closure_grasps_at_the_runs_mu_with_mu_min_at_most_it(runs):
    high, _ = runs
    table = pq.read_table(high)
    assert table.schema.field("mu_min").type == pa.float32() and table.schema.field("mu_min_bracketed").type == pa.bool_()
    assert (table.column("mu_min").to_numpy() <= np.float32(tan_deg(HIGH)) * (1 + 1e-7)).all()
    assert np.mean(table.column("mu_min_bracketed").to_numpy()) > 0.95
    metadata = __import__("json").loads(pq.read_metadata(high).metadata[METADATA_KEY.encode()])
    assert metadata["critical_friction"] is True and metadata["critical_friction_width"] == CRITICAL_FRICTION_WIDTH
    assert metadata["counts"]["force_closure"] == table.num_rows


def test_verify_re_proves_a_seeded_sample_of_brackets_and_catches_a_lowered_mu_min(runs, tmp_path, monkeypatch):
    high, _ = runs
    monkeypatch.setattr(verify, "VERIFY_CRITICAL_ALL_ROWS", 40)
    monkeypatch.setattr(verify, "VERIFY_CRITICAL_SAMPLE", 40)
    report = verify.verify_file(high)
    assert report.ok and report.critical_rows == 40 and report.critical_of == pq.read_metadata(high).num_rows
    table = pq.read_table(high)
    lowered = table.set_column(
        table.schema.get_field_index("mu_min"), "mu_min", pc.multiply(table.column("mu_min"), pa.scalar(0.99, pa.float32()))
    )
    forged = tmp_path / "high.parquet"
    pq.write_table(lowered.replace_schema_metadata(pq.read_metadata(high).metadata), forged)
    (tmp_path / "high.contacts.parquet").write_bytes(high.with_name("high.contacts.parquet").read_bytes())
    report = verify.verify_file(forged)
    # all but the grasps that need no friction (still force closure 1% lower)
    assert report.failed >= 30 and all("not proved force closure" in failure.reason for failure in report.failures)


def test_cli_writes_mu_min_and_verify_says_so(tmp_path):
    out = tmp_path / "box.parquet"
    result = invoke("enumerate", BOX, "-n", 10, "--friction-angle", 20, "--critical-friction", "-o", out, "--quiet")
    assert result.exit_code == 0, result.output
    assert "mu_min" in pq.read_schema(out).names
    result = invoke("verify", out)
    assert result.exit_code == 0, result.output
    assert "mu_min of" in result.output and "re-proved" in result.output


def test_critical_friction_with_labelled_rows_is_refused(tmp_path):
    with pytest.raises(OptionConflictError, match="critical-friction"):
        run_record(output=tmp_path / "a.parquet", mu=0.2, mesh=BOX, labelled=1.0, critical_friction=True)
    result = invoke("enumerate", BOX, "-n", 8, "--all-grasps", "--critical-friction", "-o", tmp_path / "b.parquet")
    assert result.exit_code == 2, result.output


def test_resume_refuses_a_changed_critical_friction(tmp_path):
    out = tmp_path / "box.parquet"
    request = dict(output=out, mu=tan_deg(HIGH), mesh=BOX, n=16, seed=1, workers=1, chunk_size=200,
                   checkpoint_interval_s=0.0)
    seen = []

    def stop_after_two(counts):
        seen.append(counts.grasps)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_enumerate(run_record(**request), on_chunk=stop_after_two)
    assert any(checkpoint_path_for(out).glob("chunks-*"))
    with pytest.raises(CheckpointError, match="critical_friction"):
        run_enumerate(run_record(**request, critical_friction=True, resume=True))


@pytest.mark.long
def test_verify_all_rows_re_proves_every_bracket_and_catches_a_row_outside_the_sample(runs, tmp_path, monkeypatch):
    """A lowered mu_min on one row the seeded sample leaves out passes the sample, not --all-rows."""
    high, _ = runs
    monkeypatch.setattr(verify, "VERIFY_CRITICAL_ALL_ROWS", 40)
    monkeypatch.setattr(verify, "VERIFY_CRITICAL_SAMPLE", 40)
    total = pq.read_metadata(high).num_rows
    sampled = set(np.random.default_rng(0).choice(total, 40, replace=False).tolist())
    table = pq.read_table(high)
    mu_min = table.column("mu_min").to_numpy().copy()
    row = next(r for r in np.argsort(-mu_min) if int(r) not in sampled)  # a grasp that needs friction
    mu_min[row] *= np.float32(0.5)
    forged = tmp_path / "high.parquet"
    lowered = table.set_column(table.schema.get_field_index("mu_min"), "mu_min", pa.array(mu_min, pa.float32()))
    pq.write_table(lowered.replace_schema_metadata(pq.read_metadata(high).metadata), forged)
    (tmp_path / "high.contacts.parquet").write_bytes(high.with_name("high.contacts.parquet").read_bytes())
    assert verify.verify_file(forged, seed=0).ok
    result = invoke("verify", forged, "--all-rows")
    assert result.exit_code == 1 and f"row {row} " in result.output and "not proved force closure" in result.output
    assert f"1 of {total:,} checks failed" in result.output
