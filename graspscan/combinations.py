"""Ranks of 4-combinations (combinatorial number system) and chunk ranges.

Rank r in [0, C(n, 4)) names the r-th combination i < j < k < l of n contacts
in lexicographic order, so the grasp space splits into rank ranges [a, b)
without ever being listed. Lexicographic rank is derived from the colex rank
of the mirrored combination (n-1-l, n-1-k, n-1-j, n-1-i): mirroring reverses
the order, and colex rank is C(d, 4) + C(c, 3) + C(b, 2) + C(a, 1).
"""

from __future__ import annotations

from math import comb

import numpy as np

from .errors import InvalidInputError

FINGERS = 4


def grasp_count(n: int) -> int:
    """C(n, 4): the number of four-finger grasps of n contacts."""
    return comb(n, FINGERS)


def _binomial_table(n: int) -> np.ndarray:
    """(FINGERS + 1, n + 1) int64 with table[m, x] = C(x, m)."""
    return np.array([[comb(x, m) for x in range(n + 1)] for m in range(FINGERS + 1)], dtype=np.int64)


def combinations_from_ranks(ranks: np.ndarray, n: int) -> np.ndarray:
    """The 4-combinations with the given lexicographic ranks.

    Parameters
    ----------
    ranks : (K,) int
        Each in [0, C(n, 4)).
    n : int
        Number of contacts.

    Returns
    -------
    (K, 4) int64
        Rows i < j < k < l.
    """
    ranks = np.asarray(ranks, dtype=np.int64)
    total = grasp_count(n)
    if ranks.size and (ranks.min() < 0 or ranks.max() >= total):
        raise InvalidInputError(f"ranks must lie in [0, {total}) for n = {n}")
    table = _binomial_table(n)
    remainder = (total - 1) - ranks  # colex rank of the mirrored combination
    mirrored = np.empty((ranks.size, FINGERS), dtype=np.int64)
    for m in range(FINGERS, 0, -1):
        # greedy step of the number system: the largest x with C(x, m) <= remainder
        x = np.searchsorted(table[m], remainder, side="right") - 1
        mirrored[:, m - 1] = x
        remainder = remainder - table[m, x]
    return (n - 1) - mirrored[:, ::-1]


def ranks_from_combinations(combinations: np.ndarray, n: int) -> np.ndarray:
    """Lexicographic ranks of 4-combinations (inverse of ``combinations_from_ranks``).

    Parameters
    ----------
    combinations : (K, 4) int
        Rows i < j < k < l, each in [0, n).
    n : int

    Returns
    -------
    (K,) int64
    """
    c = np.asarray(combinations, dtype=np.int64)
    table = _binomial_table(n)
    mirrored = (n - 1) - c[:, ::-1]
    colex = sum(table[m + 1, mirrored[:, m]] for m in range(FINGERS))
    return (grasp_count(n) - 1) - colex


def chunk_ranges(total: int, chunk_size: int) -> list[tuple[int, int]]:
    """Split ranks [0, total) into consecutive ranges of at most chunk_size."""
    if chunk_size < 1:
        raise InvalidInputError(f"chunk size must be >= 1, got {chunk_size}")
    return [(start, min(start + chunk_size, total)) for start in range(0, total, chunk_size)]
