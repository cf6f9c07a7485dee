"""The chunk entry points of the compiled filter (graspscan/filter/chunks.py).

Ranks in, reason codes out: ``reasons_of_ranks`` equals the per-grasp code on
the contacts gathered by ``ranks.combinations_from_ranks`` (an independent,
numpy unranking) on every grasp of 40 contacts sampled on the bundled box;
rank ranges, rank arrays and the survivors agree; the kernels' unranking is
``combinations_from_ranks``, up to the top ranks of n = 100,000.
"""

from __future__ import annotations

import math
from math import comb

import numpy as np
import pytest

from graspscan.codes import Reason
from graspscan.constants import tol_filter
from graspscan.filter import (
    chunks,
    reasons_of_grasps,
    reasons_of_rank_array,
    reasons_of_ranks,
    survivors_of_rank_array,
    survivors_of_ranks,
)
from graspscan.filter.grasp import filter_constants
from graspscan.ranks import MAX_CONTACTS, combinations_from_ranks, grasp_count

from tests.filter.common import THETA, TOLERANCES, assert_same


# --------------------------------------------------------------------------
# ranks in, reasons out, on the bundled box


def gathered_reasons_of_ranks(points, normals, ranks):
    """The per-grasp code on contacts gathered by the numpy unranking."""
    combos = combinations_from_ranks(ranks, len(points))
    return reasons_of_grasps(points[combos], normals[combos], THETA, *TOLERANCES)


def test_reasons_of_ranks_equals_the_gathered_grasps_on_every_grasp_of_40_box_contacts(box40):
    points, normals = box40
    total = grasp_count(40)
    kernel = reasons_of_ranks(points, normals, 0, total, THETA, *TOLERANCES)
    expected = gathered_reasons_of_ranks(points, normals, np.arange(total))
    assert_same("box n = 40", kernel, expected, "reasons_of_grasps")
    counts = np.bincount(kernel, minlength=6)
    assert counts[Reason.PASSED] > 0 and counts[Reason.FORCE] > 0 and counts[Reason.TORQUE_ABOUT_1:].sum() > 0, counts


def test_rank_ranges_and_rank_arrays_give_the_same_codes(box40):
    points, normals = box40
    total = grasp_count(40)
    whole = reasons_of_ranks(points, normals, 0, total, THETA, *TOLERANCES)
    for start, stop in ((0, 0), (0, 1), (12_345, 12_346), (5_000, 17_777), (total - 999, total)):
        part = reasons_of_ranks(points, normals, start, stop, THETA, *TOLERANCES)
        np.testing.assert_array_equal(part, whole[start:stop])
    ranks = np.sort(np.random.default_rng(3).choice(total, 5_000, replace=False))
    ranks[100:200] = np.arange(ranks[99] + 1, ranks[99] + 101)  # runs of consecutive ranks too
    ranks = np.unique(ranks)
    np.testing.assert_array_equal(reasons_of_rank_array(points, normals, ranks, THETA, *TOLERANCES), whole[ranks])


def test_survivors_are_the_passing_grasps_and_counts_add_up(box40):
    points, normals = box40
    start, stop = 1_000, 61_000
    reasons = reasons_of_ranks(points, normals, start, stop, THETA, *TOLERANCES)
    combos, ranks, force, torque = survivors_of_ranks(points, normals, start, stop, THETA, *TOLERANCES)
    passing = start + np.flatnonzero(reasons == Reason.PASSED)
    np.testing.assert_array_equal(ranks, passing)
    np.testing.assert_array_equal(combos, combinations_from_ranks(passing, 40))
    assert combos.dtype == np.int64 and combos.shape == (passing.size, 4)
    assert force == np.count_nonzero(reasons == Reason.FORCE) and torque == np.count_nonzero(reasons >= Reason.TORQUE_ABOUT_1)
    assert passing.size + force + torque == stop - start
    sample = np.arange(start, stop, 7)
    combos_a, ranks_a, force_a, torque_a = survivors_of_rank_array(points, normals, sample, THETA, *TOLERANCES)
    chosen = reasons[sample - start]
    np.testing.assert_array_equal(ranks_a, sample[chosen == Reason.PASSED])
    np.testing.assert_array_equal(combos_a, combinations_from_ranks(ranks_a, 40))
    assert (force_a, torque_a) == (np.count_nonzero(chosen == Reason.FORCE), np.count_nonzero(chosen >= Reason.TORQUE_ABOUT_1))


def test_bad_rank_ranges_and_normals_raise_value_error(box40):
    points, normals = box40
    total = grasp_count(40)
    for start, stop in ((-1, 3), (5, 4), (0, total + 1)):
        with pytest.raises(ValueError, match="rank range"):
            reasons_of_ranks(points, normals, start, stop, THETA, *TOLERANCES)
    with pytest.raises(ValueError, match="ranks"):
        reasons_of_rank_array(points, normals, np.array([0, total]), THETA, *TOLERANCES)
    zero = normals.copy()
    zero[3] = 0.0
    with pytest.raises(ValueError, match="non-zero"):
        reasons_of_ranks(points, zero, 0, 10, THETA, *TOLERANCES)
    with pytest.raises(ValueError, match="shape"):
        reasons_of_grasps(np.ascontiguousarray(points[None, :3]), np.ascontiguousarray(normals[None, :3]), THETA, *TOLERANCES)


# --------------------------------------------------------------------------
# unranking


def test_unranking_equals_combinations_from_ranks_for_small_n():
    for n in (4, 5, 9, 23):
        total = grasp_count(n)
        expected = combinations_from_ranks(np.arange(total), n)
        combo = chunks.combination_from_rank(0, n)
        for rank in range(total):
            assert chunks.combination_from_rank(rank, n) == tuple(expected[rank]), (n, rank)
            assert combo == tuple(expected[rank]), (n, rank)  # the successor chain
            combo = chunks.next_combination(*combo, n)


def test_unranking_is_exact_near_the_top_of_n_100000():
    """int64 exactness: C(100000, 4) ~ 4.2e18, near 2**63; ranks at both ends and in between."""
    n = 100_000
    total = grasp_count(n)
    rng = np.random.default_rng(11)
    ranks = np.unique(np.concatenate([
        np.arange(total - 2_000, total), np.arange(0, 500), rng.integers(0, total, 2_000, dtype=np.int64),
        total - 1 - rng.integers(0, 10**12, 500, dtype=np.int64),
    ]))
    expected = combinations_from_ranks(ranks, n)
    got = np.array([chunks.combination_from_rank(int(rank), n) for rank in ranks])
    np.testing.assert_array_equal(got, expected)
    combo = chunks.combination_from_rank(total - 2_000, n)
    for row in expected[ranks >= total - 2_000]:
        assert combo == tuple(row)
        combo = chunks.next_combination(*combo, n)
    assert tuple(expected[-1]) == (n - 4, n - 3, n - 2, n - 1)


def test_binomials_are_exact_up_to_the_largest_n():
    xs = [0, 1, 2, 3, 4, 5, 1_000, 65_537, 100_000, MAX_CONTACTS - 1, MAX_CONTACTS]
    xs += np.random.default_rng(5).integers(0, MAX_CONTACTS + 1, 200).tolist()
    for x in xs:
        for m in (1, 2, 3, 4):
            assert chunks.binomial(x, m) == comb(x, m), (x, m)


def test_theta_constants_are_computed_as_python_computes_them():
    """The kernel takes sin and cos of theta itself: they must round as math.sin/math.cos do."""
    sign, parallel, coincident = TOLERANCES
    for degrees in np.linspace(0.01, 89.99, 997):
        theta = math.radians(float(degrees))
        circle, member, parallel_squared, cos_theta, sin_theta, _, _ = filter_constants(theta, *TOLERANCES)
        assert (sin_theta, cos_theta) == (math.sin(theta), math.cos(theta)), degrees
        assert (circle, member) == (math.sin(theta) + tol_filter.sign, math.sin(theta) + 0.5 * tol_filter.sign)
        assert parallel_squared == tol_filter.parallel * tol_filter.parallel


