"""Labelled grasps (enumerate --all-grasps / --sample-rejected): every row, its reason, verdict and margin."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
import pyarrow.parquet as pq
import pytest

import graspscan
from graspscan.io.paths import checkpoint_path_for
from graspscan.constants import DEFAULT_MU
from graspscan.errors import CheckpointError
from graspscan.run.label_sample import in_label_sample
from graspscan.record import run_record
from graspscan.run.driver import run_enumerate
from tests.common import BOX, invoke
from graspscan.codes import Verdict

N = 14


def ids_of(table) -> np.ndarray:
    return np.stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1)


def same_rows(a, b) -> bool:
    """Equal tables, NaN margins equal to NaN (pyarrow's equals says NaN != NaN)."""
    return a.column_names == b.column_names and all(
        np.array_equal(a.column(c).to_numpy(), b.column(c).to_numpy(), equal_nan=c == "margin") for c in a.column_names
    )


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The normal run and the --all-grasps run of the same small box contact set."""
    folder = tmp_path_factory.mktemp("labelled")
    common = ["-n", N, "--seed", 1, "--workers", 2, "--chunk-size", 97, "--quiet"]
    for name, extra in (("normal", []), ("all", ["--all-grasps"])):
        result = invoke("enumerate", BOX, *common, "-o", folder / f"{name}.parquet", *extra)
        assert result.exit_code == 0, result.output
    return folder


@pytest.mark.subprocess
def test_all_grasps_has_every_grasp_with_the_filters_reasons(runs):
    """C(n, 4) rows in rank order; reasons equal filter_reasons; margins only where the exact test ran."""
    table = pq.read_table(runs / "all.parquet")
    assert table.column_names == ["i", "j", "k", "l", "margin", "reason", "verdict"]
    ids = ids_of(table)
    assert ids.tolist() == [list(c) for c in combinations(range(N), 4)]
    contacts = graspscan.read_contacts(runs / "all.contacts.parquet")
    reasons = graspscan.filter_reasons(contacts.points[ids], contacts.normals[ids], DEFAULT_MU)
    assert np.array_equal(table.column("reason").to_numpy(), reasons)
    verdict = table.column("verdict").to_numpy()
    margin = table.column("margin").to_numpy()
    assert np.array_equal(verdict == Verdict.NOT_COMPUTED, reasons != 0)
    assert np.isnan(margin[reasons != 0]).all() and not np.isnan(margin[reasons == 0]).any()
    assert 0 < (verdict == Verdict.FORCE_CLOSURE).sum() < (reasons == 0).sum() + 1


@pytest.mark.subprocess
def test_force_closure_rows_equal_the_normal_run(runs):
    """The verdict-1 rows of --all-grasps are the normal run's rows, margins included."""
    labelled = pq.read_table(runs / "all.parquet")
    normal = pq.read_table(runs / "normal.parquet")
    closure = labelled.filter(labelled.column("verdict").to_numpy() == Verdict.FORCE_CLOSURE)
    assert closure.select(normal.column_names).equals(normal)


@pytest.mark.subprocess
def test_sample_rejected_keeps_the_exact_tests_grasps_and_a_seeded_share(runs, tmp_path):
    """--sample-rejected 0.25: every exact-checked grasp, and the same sampled rejections whatever the workers."""
    everything = pq.read_table(runs / "all.parquet")
    rows = []
    for workers, chunk in ((1, 1000), (2, 37)):
        out = tmp_path / f"s{workers}.parquet"
        result = invoke("enumerate", BOX, "-n", N, "--seed", 1, "--workers", workers, "--chunk-size", chunk,
                        "--sample-rejected", 0.25, "-o", out, "--quiet")
        assert result.exit_code == 0, result.output
        rows.append(pq.read_table(out))
    assert same_rows(rows[0], rows[1])
    ranks = np.arange(math.comb(N, 4))
    verdict = everything.column("verdict").to_numpy()
    keep = (verdict != Verdict.NOT_COMPUTED) | in_label_sample(ranks, 0.25, 1)
    assert same_rows(rows[0], everything.filter(keep))
    share = in_label_sample(np.arange(200_000), 0.25, 1).mean()
    assert abs(share - 0.25) < 0.005


def test_labelled_run_resumes_and_refuses_a_checkpoint_of_another_option(tmp_path):
    """Interrupted --all-grasps resumes to the uninterrupted file; a plain run may not resume it."""
    out = tmp_path / "box.parquet"
    request = dict(output=out, mu=DEFAULT_MU, mesh=BOX, n=N, seed=1, workers=1, chunk_size=50,
                   checkpoint_interval_s=0.0)
    reference = tmp_path / "reference.parquet"
    run_enumerate(run_record(**{**request, "output": reference}, labelled=1.0))
    seen = []

    def stop_after_three(counts):
        seen.append(counts.grasps)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_enumerate(run_record(**request, labelled=1.0), on_chunk=stop_after_three)
    assert not out.exists() and any(checkpoint_path_for(out).glob("chunks-*"))
    with pytest.raises(CheckpointError, match="labelled"):
        run_enumerate(run_record(**request, resume=True))
    summary = run_enumerate(run_record(**request, labelled=1.0, resume=True))
    assert summary.resumed > 0
    assert same_rows(pq.read_table(out), pq.read_table(reference))
