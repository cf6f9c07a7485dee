"""The readable form: the filter's Python source, run by the interpreter, gives the compiled module's codes.

The compiled module (``graspscan.compiled``) is built from these very
functions; here each filter entry point runs both ways on the same input and
must agree exactly: every family of tests/grasp_families.py in all 24 contact
orders, chunks of every bundled mesh's grasps (with and without the finger
check and the filter), the unranker and ``graspscan check``'s outcomes.
The source is slow (~10^4 grasps/s): small samples here, more with ``-m long``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import graspscan
from graspscan.codes import Reason
from graspscan.compiled.loader import compiled_kernels
from graspscan.constants import MAX_MESH_COORDINATE
from graspscan.filter import chunks, filter_reasons, filter_reasons_reference, grasp
from graspscan.filter.fingers import close_pairs
from graspscan.ranks import combinations_from_ranks, grasp_count
from graspscan.validation import unit_scaled

from tests.common import MESHES
from tests.filter.common import FAMILIES, MU, THETA, TOLERANCES, assert_same, family_grasps

NO_PAIRS = np.empty(0, dtype=np.int64)


def in_all_orders(points, normals):
    """Each grasp in all 24 orders of its contacts: (24 K, 4, 3) each."""
    orders = [list(order) for order in itertools.permutations(range(4))]
    return (np.ascontiguousarray(np.concatenate([points[:, order] for order in orders])),
            np.ascontiguousarray(np.concatenate([normals[:, order] for order in orders])))


def both_gathered(points, normals, theta=THETA):
    """filter_grasps compiled and run from source: (status, index, magnitude, reasons) each."""
    arguments = (points, normals, MAX_MESH_COORDINATE, theta, *TOLERANCES)
    with np.errstate(all="ignore"):
        return compiled_kernels().filter_grasps(*arguments), chunks.filter_grasps(*arguments)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_source_gives_the_compiled_reasons_on_every_family_in_all_24_orders(name):
    """5 grasps of each family (regular, degenerate, ill-conditioned) in all 24 orders: the same reason, grasp by grasp."""
    points, normals = in_all_orders(*family_grasps(name, 5, salt=5))
    compiled, python = both_gathered(points, normals)
    assert compiled[:3] == python[:3] == (0, 0, 0.0)
    assert_same(name, compiled[3], np.asarray(python[3]), "its Python source")


def test_the_families_hold_passing_and_rejected_grasps_of_each_kind():
    """The check above can fail: across the families both verdicts and every test's rejections occur."""
    parts = [family_grasps(name, 5, salt=5) for name in sorted(FAMILIES)]
    reasons = filter_reasons(np.concatenate([p for p, _ in parts]), np.concatenate([n for _, n in parts]), MU)
    assert set(np.unique(reasons)) >= {Reason.PASSED, Reason.FORCE, Reason.TORQUE_ABOUT_1}


def test_filter_reasons_reference_is_the_python_source_and_agrees():
    points, normals = family_grasps("plane_torque_sets", 200, salt=6)
    np.testing.assert_array_equal(filter_reasons_reference(points, normals, MU), filter_reasons(points, normals, MU))
    with pytest.raises(ValueError, match="finite"):
        filter_reasons_reference(np.full((1, 4, 3), np.nan), normals[:1], MU)


def mesh_contacts(path, n=20, seed=3):
    contacts = graspscan.sample_contacts(graspscan.load_mesh(path), n, rng=seed)
    return np.ascontiguousarray(unit_scaled(contacts.points)), np.ascontiguousarray(contacts.normals), contacts


def both_chunks(points, normals, ranks, start, count, pairs=(NO_PAIRS, NO_PAIRS), test=True):
    arguments = (points, normals, ranks, start, count, *pairs, THETA, *TOLERANCES, test)
    with np.errstate(all="ignore"):
        return compiled_kernels().filter_chunk(*arguments), chunks.filter_chunk(*arguments)


def assert_same_chunk(compiled, python, where):
    for name, a, b in zip(("reasons", "combinations", "ranks", "rejected"), compiled, python):
        np.testing.assert_array_equal(a, b, err_msg=f"{where}: {name}")


@pytest.mark.parametrize("mesh", sorted(path.stem for path in MESHES.glob("*.stl")))
def test_source_gives_the_compiled_chunk_on_every_bundled_mesh(mesh):
    """A range and a rank array of 20 contacts on each bundled mesh, with and without fingertips and the filter."""
    points, normals, contacts = mesh_contacts(MESHES / f"{mesh}.stl")
    total = grasp_count(len(points))
    start = total // 3
    compiled, python = both_chunks(points, normals, NO_PAIRS, start, 600)
    assert_same_chunk(compiled, python, f"{mesh} range")
    assert 0 < len(compiled[1]) < 600 and compiled[3][1] > 0 and compiled[3][2] > 0  # survivors, both rejections
    np.testing.assert_array_equal(compiled[1], combinations_from_ranks(compiled[2], len(points)))
    ranks = np.sort(np.random.default_rng(4).choice(total, 300, replace=False))
    radius = 0.15 * float(np.ptp(contacts.points, axis=0).max())
    pairs = close_pairs(contacts.points, contacts.normals, radius)
    compiled, python = both_chunks(points, normals, ranks, 0, len(ranks), pairs)
    assert_same_chunk(compiled, python, f"{mesh} ranks, fingertips")
    assert compiled[3][0] > 0  # fingertips overlap in some grasps
    compiled, python = both_chunks(points, normals, ranks, 0, len(ranks), pairs, test=False)
    assert_same_chunk(compiled, python, f"{mesh} ranks, no filter")
    assert (compiled[0] != Reason.FINGERS).sum() == len(compiled[1])


def test_source_gives_the_compiled_combinations_and_outcomes(box40):
    points, normals = box40
    ranks = np.sort(np.random.default_rng(2).choice(grasp_count(40), 400, replace=False))
    expected = combinations_from_ranks(ranks, 40)
    np.testing.assert_array_equal(compiled_kernels().combinations_of_ranks(ranks, 40), expected)
    np.testing.assert_array_equal(chunks.combinations_of_ranks(ranks, 40), expected)
    grasps, grasp_normals = in_all_orders(points[expected[:4]], normals[expected[:4]])
    for p, n in zip(grasps, grasp_normals):
        compiled = compiled_kernels().outcomes_of_grasp(p, n, THETA, *TOLERANCES)
        np.testing.assert_array_equal(compiled, grasp.outcomes_of_grasp(p, n, THETA, *TOLERANCES))


def test_source_and_compiled_report_the_same_bad_grasp(box40):
    points, normals = box40
    p, n = np.ascontiguousarray(points[:8].reshape(2, 4, 3)), np.ascontiguousarray(normals[:8].reshape(2, 4, 3))
    far, zero, nan = p.copy(), n.copy(), p.copy()
    far[1, 2, 1] = 2 * MAX_MESH_COORDINATE
    zero[0, 3] = 0.0
    nan[1, 0, 0] = np.nan
    for bad_points, bad_normals, status in ((far, zero, 2), (p, zero, 3), (nan, zero, 1)):
        compiled, python = both_gathered(bad_points, bad_normals)
        assert compiled[:3] == python[:3] and compiled[0] == status


@pytest.mark.long
@pytest.mark.parametrize("mesh", sorted(path.stem for path in MESHES.glob("*.stl")))
def test_long_source_gives_the_compiled_reasons_on_every_grasp_of_a_mesh(mesh):
    """Soak: every grasp of 24 contacts on each bundled mesh, and 40 grasps of each family in all 24 orders."""
    points, normals, _ = mesh_contacts(MESHES / f"{mesh}.stl", n=24)
    compiled, python = both_chunks(points, normals, NO_PAIRS, 0, grasp_count(24))
    assert_same_chunk(compiled, python, mesh)
    for name in sorted(FAMILIES):
        compiled, python = both_gathered(*in_all_orders(*family_grasps(name, 40, salt=9)))
        assert_same(name, compiled[3], np.asarray(python[3]), "its Python source")
