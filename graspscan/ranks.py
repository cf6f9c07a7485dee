"""Ranks of 4-combinations (combinatorial number system) and chunk ranges.

Rank r in [0, C(n, 4)) names the r-th combination i < j < k < l of n contacts
in lexicographic order, so the grasp space splits into rank ranges [a, b)
without ever being listed. Lexicographic rank is derived from the colex rank
of the mirrored combination (n-1-l, n-1-k, n-1-j, n-1-i): mirroring reverses
the order, and colex rank is C(d, 4) + C(c, 3) + C(b, 2) + C(a, 1).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache
from math import comb

import numpy as np

from .errors import InvalidInputError

FINGERS = 4

#: Ranks are int64 (numpy), so C(n, 4) must fit in int64 (below 2**63): at most
#: this many contacts (C(121_977, 4) ~ 9.22e18). Unranking is integer
#: arithmetic throughout (binomial tables of running integer sums, a search
#: with ``searchsorted``), so it is exact up to here.
MAX_CONTACTS = 121_977


def grasp_count(n: int) -> int:
    """C(n, 4): the number of four-finger grasps of n contacts."""
    return comb(n, FINGERS)


def check_rank_space(n: int) -> int:
    """C(n, 4) if its ranks fit int64, else a one-line ``InvalidInputError``."""
    if n > MAX_CONTACTS:
        raise InvalidInputError(
            f"n = {n:,} contacts give {grasp_count(n):.2e} grasps: graspscan numbers grasps with 64-bit ranks, "
            f"so at most {MAX_CONTACTS:,} contacts"
        )
    return grasp_count(n)


@lru_cache(maxsize=4)
def _binomial_table(n: int) -> np.ndarray:
    """(FINGERS + 1, n + 1) int64 with table[m, x] = C(x, m), built once per n.

    Row m is the running sum of row m - 1 (C(x, m) = sum of C(y, m - 1) over
    y < x): integer sums only, each at most C(n, 4), so exact in int64.
    """
    check_rank_space(n)
    table = np.zeros((FINGERS + 1, n + 1), dtype=np.int64)
    table[0] = 1
    for m in range(1, FINGERS + 1):
        table[m, 1:] = np.cumsum(table[m - 1, :-1])
    table.flags.writeable = False  # shared by every call for this n
    return table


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


@dataclass(frozen=True)
class ChunkPlan:
    """Ranks [start, stop) cut into consecutive chunks of ``chunk_size`` (the last may be shorter).

    Chunk c is [start + c * chunk_size, min(start + (c + 1) * chunk_size, stop)):
    any chunk is computed from its index, so no list of chunks is ever built
    (C(3000, 4) / 50,000 is 67 million chunks) and a resumed run starts at
    its first unfinished chunk in constant time.
    """

    start: int
    stop: int
    chunk_size: int

    def __post_init__(self):
        if self.chunk_size < 1:
            raise InvalidInputError(f"chunk size must be >= 1, got {self.chunk_size}")
        if not 0 <= self.start <= self.stop:
            raise InvalidInputError(f"a rank range needs 0 <= start <= stop, got {self.start}:{self.stop}")

    @property
    def grasps(self) -> int:
        return self.stop - self.start

    def __len__(self) -> int:
        """The number of chunks."""
        return -(-self.grasps // self.chunk_size)

    def chunk(self, index: int) -> tuple[int, int]:
        """Ranks [a, b) of chunk ``index``."""
        if not 0 <= index < len(self):
            raise IndexError(f"chunk {index} of {len(self)}")
        first = self.start + index * self.chunk_size
        return first, min(first + self.chunk_size, self.stop)

    def ranges(self, first_chunk: int = 0) -> Iterator[tuple[int, int]]:
        """Chunks ``first_chunk``, ``first_chunk + 1``, ... as rank ranges, made one at a time."""
        for first in range(self.start + first_chunk * self.chunk_size, self.stop, self.chunk_size):
            yield first, min(first + self.chunk_size, self.stop)


def chunk_ranges(total: int, chunk_size: int) -> Iterator[tuple[int, int]]:
    """Ranks [0, total) as consecutive ranges of at most chunk_size, generated lazily."""
    return ChunkPlan(0, total, chunk_size).ranges()
