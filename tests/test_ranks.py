"""Ranking and unranking of 4-combinations."""

import itertools

import numpy as np
import pytest

from graspscan.ranks import chunk_ranges, combinations_from_ranks, grasp_count, ranks_from_combinations


@pytest.mark.parametrize("n", [4, 5, 9, 23])
def test_unranking_matches_itertools_combinations_in_order(n):
    expected = np.array(list(itertools.combinations(range(n), 4)))
    got = combinations_from_ranks(np.arange(grasp_count(n)), n)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(ranks_from_combinations(expected, n), np.arange(len(expected)))


def test_round_trip_for_large_n_at_both_ends_and_random_ranks():
    n = 3000
    total = grasp_count(n)
    rng = np.random.default_rng(0)
    ranks = np.r_[0, 1, total - 2, total - 1, rng.integers(0, total, 10_000)]
    combos = combinations_from_ranks(ranks, n)
    assert (np.diff(combos, axis=1) > 0).all() and combos.min() >= 0 and combos.max() < n
    np.testing.assert_array_equal(ranks_from_combinations(combos, n), ranks)
    np.testing.assert_array_equal(combos[0], [0, 1, 2, 3])
    np.testing.assert_array_equal(combos[3], [n - 4, n - 3, n - 2, n - 1])


def test_out_of_range_ranks_are_rejected():
    with pytest.raises(ValueError):
        combinations_from_ranks(np.array([grasp_count(6)]), 6)


def test_chunk_ranges_cover_the_space_once():
    ranges = list(chunk_ranges(grasp_count(10), 37))
    assert ranges[0][0] == 0 and ranges[-1][1] == grasp_count(10)
    assert all(a < b <= a + 37 for a, b in ranges)
    assert all(ranges[i][1] == ranges[i + 1][0] for i in range(len(ranges) - 1))
