"""Fingertips that would overlap: with a finger radius R, no grasp has two fingertip centres p - R n closer than 2R.

The chunk worker skips such grasps before the filter and counts them
(``rejected_fingers``); labelled runs label them ``Reason.FINGERS``; a run
records R and resumes only under the same R.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.codes import Reason, Verdict
from graspscan.constants import DEFAULT_MU
from graspscan.contacts import Contacts
from graspscan.errors import CheckpointError, InvalidInputError
from graspscan.filter.fingers import close_pairs
from graspscan.io.metadata import counts_problem
from graspscan.run.chunk import ChunkEvaluator, ChunkInputs, evaluate_task
from graspscan.io.paths import checkpoint_path_for
from graspscan.record import RowOptions, WorkOptions, run_record
from graspscan.record.lengths import FingertipLimits
from graspscan.record.parts import fingertip_limits_of
from graspscan.run.driver import run_enumerate
from graspscan.surface.mesh import load_mesh
from graspscan.surface.sampling import sample_contacts
from tests.common import BOX, interrupt_after

RADIUS = 0.4  # on the 2 x 1.4 x 1 box: 10 of the 16 contacts' 120 pairs have fingertip centres closer than 2R
TIPS = fingertip_limits_of(finger_radius=RADIUS)  # what a run of that radius gives its chunk workers


@pytest.fixture(scope="module")
def contacts() -> Contacts:
    return sample_contacts(load_mesh(BOX), 16, rng=5)


def centres(contacts: Contacts, radius: float) -> np.ndarray:
    """(n, 3): the fingertip centres p - R n."""
    return contacts.points - radius * contacts.normals


def too_close(contacts: Contacts, radius: float) -> np.ndarray:
    """(C(n, 4),) bool in rank order: the grasps with two fingertip centres closer than 2R, by brute force."""
    c = centres(contacts, radius)
    return np.array([
        any(np.linalg.norm(c[a] - c[b]) < 2 * radius for a, b in itertools.combinations(grasp, 2))
        for grasp in itertools.combinations(range(len(c)), 4)
    ])


def counts_identity_holds(counts) -> bool:
    return counts.grasps == counts.rejected_fingers + counts.rejected_force + counts.rejected_torque + counts.exact_checks


def test_close_pairs_are_the_pairs_of_centres_closer_than_twice_the_radius(contacts):
    offsets, neighbours = close_pairs(contacts.points, contacts.normals, RADIUS)
    found = {(a, int(b)) for a in range(len(contacts)) for b in neighbours[offsets[a] : offsets[a + 1]]}
    c = centres(contacts, RADIUS)
    expected = {
        (a, b) for a, b in itertools.combinations(range(len(contacts)), 2) if np.linalg.norm(c[a] - c[b]) < 2 * RADIUS
    }
    assert found == expected and len(expected) > 0


@pytest.mark.parametrize("use_filter", [True, False])
def test_no_written_grasp_has_overlapping_fingertips(contacts, use_filter):
    total = 1820  # C(16, 4)
    close = too_close(contacts, RADIUS)
    evaluator = ChunkEvaluator(contacts, DEFAULT_MU, WorkOptions(use_filter=use_filter), fingertips=TIPS)
    result = evaluate_task(evaluator, (0, total))
    c = centres(contacts, RADIUS)
    for grasp in result.combinations:
        assert all(np.linalg.norm(c[a] - c[b]) >= 2 * RADIUS for a, b in itertools.combinations(grasp, 2))
    counts = result.counts
    assert counts.grasps == total and counts_identity_holds(counts)
    assert counts.rejected_fingers == int(close.sum()) > 0
    assert counts_problem(counts.as_dict(), len(result.combinations)) == ""
    if not use_filter:
        assert counts.exact_checks == total - counts.rejected_fingers


def test_the_radius_only_removes_grasps(contacts):
    """Without R the same run writes the grasps with R plus force-closure ones with overlapping fingertips."""
    close = too_close(contacts, RADIUS)
    with_radius = ChunkEvaluator(contacts, DEFAULT_MU, fingertips=TIPS)(0, 1820)
    without = ChunkEvaluator(contacts, DEFAULT_MU)(0, 1820)
    ranks = {tuple(map(int, row)): rank for rank, row in enumerate(itertools.combinations(range(16), 4))}
    kept = [row for row in map(tuple, without.combinations.tolist()) if not close[ranks[row]]]
    assert with_radius.combinations.tolist() == [list(row) for row in kept]
    assert with_radius.counts.force_closure < without.counts.force_closure


def test_a_rank_array_chunk_skips_them_too(contacts):
    close = too_close(contacts, RADIUS)
    ranks = np.arange(3, 1820, 7, dtype=np.int64)
    result = ChunkEvaluator(contacts, DEFAULT_MU, fingertips=TIPS).evaluate(ranks)
    assert result.counts.rejected_fingers == int(close[ranks].sum())
    assert counts_identity_holds(result.counts) and result.counts.grasps == len(ranks)


def test_a_labelled_run_labels_them_and_never_tests_them(contacts):
    close = too_close(contacts, RADIUS)
    evaluator = ChunkEvaluator(contacts, DEFAULT_MU, rows=RowOptions(labelled=1.0), fingertips=TIPS)
    result = evaluator.evaluate(np.arange(1820, dtype=np.int64))
    fingers = result.reasons == Reason.FINGERS
    assert np.array_equal(fingers, close)
    assert (result.verdicts[fingers] == Verdict.NOT_COMPUTED).all() and np.isnan(result.margins[fingers]).all()
    assert result.counts.rejected_fingers == int(close.sum()) and counts_identity_holds(result.counts)
    # the other grasps keep the filter's reasons of a run without R
    plain = ChunkEvaluator(contacts, DEFAULT_MU, rows=RowOptions(labelled=1.0)).evaluate(np.arange(1820, dtype=np.int64))
    assert np.array_equal(result.reasons[~fingers], plain.reasons[~fingers])
    assert counts_problem(result.counts.as_dict(), len(result.reasons), labelled=True, fraction=1.0) == ""


def test_a_bad_radius_is_refused(contacts):
    for radius in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(InvalidInputError, match="radius"):
            ChunkInputs(contacts, DEFAULT_MU, fingertips=FingertipLimits(radius=radius))


def test_a_run_records_the_radius_and_resumes_only_under_it(tmp_path):
    out = tmp_path / "box.parquet"
    request = run_record(output=out, mu=DEFAULT_MU, mesh=BOX, n=14, seed=2, chunk_size=100, workers=1,
                         finger_radius=RADIUS, checkpoint_interval_s=0)
    with pytest.raises(KeyboardInterrupt):
        run_enumerate(request, on_chunk=interrupt_after(3))
    manifest = json.loads((checkpoint_path_for(out) / "manifest.json").read_text())
    assert manifest["parameters"]["finger_radius"] == RADIUS
    with pytest.raises(CheckpointError, match="finger_radius"):
        run_enumerate(request.changed(resume=True, finger_radius=0.1))
    summary = run_enumerate(request.changed(resume=True))
    assert summary.resumed > 0
    metadata = json.loads(pq.ParquetFile(out).metadata.metadata[b"graspscan"])
    assert metadata["finger_radius"] == RADIUS
    counts = metadata["counts"]
    assert counts["rejected_fingers"] > 0 and counts_problem(counts, pq.ParquetFile(out).metadata.num_rows) == ""


def test_a_labelled_run_without_the_filter_sends_every_other_grasp_to_the_exact_test(contacts):
    close = too_close(contacts, RADIUS)
    evaluator = ChunkEvaluator(contacts, DEFAULT_MU, WorkOptions(use_filter=False), RowOptions(labelled=1.0),
                               TIPS)
    result = evaluator.evaluate(np.arange(1820, dtype=np.int64))
    assert np.array_equal(result.reasons == Reason.FINGERS, close)
    assert np.array_equal(result.verdicts == Verdict.NOT_COMPUTED, close)
    counts = result.counts
    assert counts.exact_checks == 1820 - counts.rejected_fingers and counts.rejected_force == counts.rejected_torque == 0
    assert counts_identity_holds(counts)
