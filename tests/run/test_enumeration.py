"""The enumeration pipeline as a library call."""

import itertools
import math

import numpy as np
import pyarrow as pa
import pytest

import graspscan
from graspscan.constants import tol_exact
from graspscan.contacts import Contacts
from graspscan.run.enumeration import enumerate_grasps
from graspscan.run.chunk import ChunkEvaluator
from tests.common import BOX, MESHES

MU = math.tan(math.radians(10.0))


@pytest.fixture(scope="module")
def box_contacts():
    return graspscan.sample_contacts(graspscan.load_mesh(MESHES / "box.stl"), 14, rng=3)


def test_rows_are_every_force_closure_grasp_in_rank_order(box_contacts):
    """Against a brute-force loop over itertools.combinations with the exact test alone."""
    table = enumerate_grasps(box_contacts, MU, workers=1, chunk_size=97).table()
    combos = np.array(list(itertools.combinations(range(len(box_contacts)), 4)))
    margins = graspscan.force_closure_margin(box_contacts.points[combos], box_contacts.normals[combos], MU)
    closure = margins > tol_exact.margin
    expected = combos[closure]
    got = np.stack([table.column(c).to_numpy() for c in "ijkl"], axis=1)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_allclose(table.column("margin").to_numpy(), margins[closure].astype(np.float32))
    assert table.schema.field("i").type == pa.uint16() and table.schema.field("margin").type == pa.float32()


def test_counts_add_up_and_filter_changes_nothing_but_the_work(box_contacts):
    filtered = enumerate_grasps(box_contacts, MU, workers=1, chunk_size=200)
    unfiltered = enumerate_grasps(box_contacts, MU, workers=1, chunk_size=200, use_filter=False)
    assert filtered.table().equals(unfiltered.table())
    c = filtered.counts
    assert c.grasps == math.comb(14, 4) == c.rejected_fingers + c.rejected_force + c.rejected_torque + c.exact_checks
    assert c.exact_checks >= c.force_closure > 0 and c.rejected_force + c.rejected_torque > 0
    assert unfiltered.counts.exact_checks == unfiltered.counts.grasps


@pytest.mark.subprocess
def test_two_workers_give_the_rows_of_one(box_contacts):
    one = enumerate_grasps(box_contacts, MU, workers=1, chunk_size=50).table()
    two = enumerate_grasps(box_contacts, MU, workers=2, chunk_size=50).table()
    assert one.equals(two)


def test_chunk_evaluator_on_a_single_chunk_matches_the_whole(box_contacts):
    evaluator = ChunkEvaluator(box_contacts, MU)
    whole = evaluator(0, math.comb(14, 4))
    parts = [evaluator(a, min(a + 123, math.comb(14, 4))) for a in range(0, math.comb(14, 4), 123)]
    np.testing.assert_array_equal(whole.combinations, np.concatenate([p.combinations for p in parts]))


def test_fewer_than_four_contacts_is_an_error():
    contacts = Contacts(points=np.zeros((3, 3)), normals=np.tile([0, 0, 1.0], (3, 1)), faces=np.full(3, -1))
    with pytest.raises(graspscan.errors.InvalidInputError, match="at least 4"):
        enumerate_grasps(contacts, MU)


@pytest.mark.parametrize("scale", [1e-200, 1e25])
def test_contacts_at_1e_200_gave_no_force_closure_grasps(box_contacts, scale):
    """Positions scaled by 1e-200 lost every force-closure grasp to underflow in the filter: any scale gives the same rows."""
    scaled = Contacts(box_contacts.points * scale, box_contacts.normals, box_contacts.faces)
    expected = enumerate_grasps(box_contacts, MU, workers=1).table()
    table = enumerate_grasps(scaled, MU, workers=1).table()
    assert expected.num_rows > 0
    assert table.select(list("ijkl")).equals(expected.select(list("ijkl")))
    np.testing.assert_allclose(table.column("margin").to_numpy(), expected.column("margin").to_numpy(), rtol=0, atol=1e-6)


def test_a_run_of_a_fraction_of_a_second_starts_no_pool(monkeypatch):
    """Regression: a 2-worker run of 91,390 grasps (0.1 s of work) started a pool of two processes for it."""
    from graspscan.run import enumeration, executors

    started = []
    monkeypatch.setattr(executors, "ProcessPoolExecutor", lambda *args, **kwargs: started.append(args) or pytest.fail("a pool"))
    contacts = graspscan.sample_contacts(graspscan.load_mesh(BOX), 14, rng=0)
    run = enumerate_grasps(contacts, 0.5, workers=2, chunk_size=200)
    assert run.chunk_count > 1 and run.estimate().workers == 1
    rows = run.table().num_rows
    assert rows > 0 and started == []
    monkeypatch.setattr(enumeration, "ONE_PROCESS_SECONDS", 0.0)  # the same run, were it long: a pool
    monkeypatch.setattr(executors, "ProcessPoolExecutor", lambda *args, **kwargs: started.append(args) or executors.InProcessExecutor(
        executors.ChunkEvaluator(contacts, 0.5)))
    longer = enumerate_grasps(contacts, 0.5, workers=2, chunk_size=200)
    assert longer.estimate().workers == 2 and longer.table().num_rows == rows and len(started) == 1
