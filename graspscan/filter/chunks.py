"""The filter over a chunk: grasps or ranks in, reason codes (or the survivors) out.

A worker's chunk is a range (or an array) of ranks of the C(n, 4) grasps of n
contacts. ``reasons_of_ranks`` and ``reasons_of_rank_array`` unrank each
grasp (the combinatorial number system of ``ranks.combinations_from_ranks``;
a rank one above the previous by the successor), gather its four contacts
from the (n, 3) arrays and run the five tests (``grasp.reason_of_contacts``)
in one compiled pass; ``survivors_of_ranks`` and ``survivors_of_rank_array``
keep the passing grasps and count the rest. ``reasons_of_grasps`` takes
grasps already gathered, (K, 4, 3).

Every entry point takes the friction cone half angle theta and the filter's
tolerances as floats (``grasp.filter_tolerances()``) and raises ValueError on
a bad rank range or a zero normal; the Python-facing functions of
``reasons`` validate their input before.
"""

from __future__ import annotations

import math

import numpy as np

from ..codes import Reason
from .grasp import check_grasp_arrays, filter_constants, grasp_from_arrays, reason_of_contacts
from .vectors import FINGERS, dot, hot, kernel, row

__all__ = [
    "combination_from_rank",
    "next_combination",
    "reasons_of_grasps",
    "reasons_of_rank_array",
    "reasons_of_ranks",
    "survivors_of_rank_array",
    "survivors_of_ranks",
]


# --------------------------------------------------------------------------
# ranks: the combinatorial number system of combinations.combinations_from_ranks
# --------------------------------------------------------------------------


@kernel
def binomial(x, m):
    """C(x, m) for m = 1..4, exact in int64 for every x up to MAX_CONTACTS.

    Built up C(x, 2) -> C(x, 3) -> C(x, 4), each an exact division; the last
    step divides C(x, 3) (x - 3) by 4 as q (x - 3) + r (x - 3) / 4 with
    C(x, 3) = 4 q + r, so no intermediate exceeds C(x, 4) (which is below
    2**63 for x <= 121,977).
    """
    if x < m:
        return 0
    if m == 1:
        return x
    c2 = x * (x - 1) // 2
    if m == 2:
        return c2
    c3 = c2 * (x - 2) // 3
    if m == 3:
        return c3
    q, r = c3 // 4, c3 % 4
    return q * (x - 3) + r * (x - 3) // 4


@kernel
def largest_with_binomial_at_most(value, m, n):
    """The largest x in [0, n] with C(x, m) <= value (binary search; C(x, m) grows with x)."""
    low, high = 0, n  # C(low, m) <= value always holds (C(0, m) = 0)
    while low < high:
        middle = (low + high + 1) // 2
        if binomial(middle, m) <= value:
            low = middle
        else:
            high = middle - 1
    return low


@kernel
def combination_from_rank(rank, n):
    """The combination i < j < k < l of lexicographic rank ``rank`` among n contacts.

    Lexicographic rank r is the colex rank (C(n, 4) - 1 - r) of the mirrored
    combination (n-1-l, n-1-k, n-1-j, n-1-i), and colex rank is
    C(d, 4) + C(c, 3) + C(b, 2) + C(a, 1): the greedy digits, largest first.
    """
    remainder = binomial(n, 4) - 1 - rank
    d = largest_with_binomial_at_most(remainder, 4, n)
    remainder -= binomial(d, 4)
    c = largest_with_binomial_at_most(remainder, 3, n)
    remainder -= binomial(c, 3)
    b = largest_with_binomial_at_most(remainder, 2, n)
    remainder -= binomial(b, 2)
    a = remainder  # C(a, 1) = a
    return n - 1 - d, n - 1 - c, n - 1 - b, n - 1 - a


@kernel
def next_combination(i, j, k, l, n):
    """The combination of the next rank: the lexicographic successor of i < j < k < l < n."""
    if l + 1 < n:
        return i, j, k, l + 1
    if k + 1 < n - 1:
        return i, j, k + 1, k + 2
    if j + 1 < n - 2:
        return i, j + 1, j + 2, j + 3
    return i + 1, i + 2, i + 3, i + 4


@kernel
def check_rank_range(n, start, stop):
    """Raise ValueError unless 0 <= start <= stop <= C(n, 4)."""
    if n < FINGERS or n > 121_977:
        raise ValueError("n must be between 4 and 121977 contacts (64-bit ranks)")
    if start < 0 or stop < start or stop > binomial(n, 4):
        raise ValueError("the rank range must satisfy 0 <= start <= stop <= C(n, 4)")


# --------------------------------------------------------------------------
# grasps already gathered
# --------------------------------------------------------------------------


@kernel
def reasons_of_grasps(points, normals, theta, sign, parallel, coincident):
    """Reason codes of K grasps given by their contacts (already gathered).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Contact positions and inward normals (any positive length,
        normalised here).
    theta, sign, parallel, coincident : float
        As ``reasons_of_ranks``.

    Returns
    -------
    (K,) int8
    """
    constants = filter_constants(theta, sign, parallel, coincident)
    reasons = np.empty(points.shape[0], dtype=np.int8)
    for g in range(points.shape[0]):
        check_grasp_arrays(points[g], normals[g])
        p, n = grasp_from_arrays(points[g], normals[g])
        reasons[g] = reason_of_contacts(p, n, constants)
    return reasons


# --------------------------------------------------------------------------
# chunks: ranks in, reason codes (or the survivors) out
# --------------------------------------------------------------------------


@kernel
def unit_normals(normals):
    """(n, 3) unit normals n / sqrt(n . n), computed once per contact; raises on a zero normal."""
    out = np.empty_like(normals)
    for i in range(normals.shape[0]):
        v = row(normals, i)
        length_squared = dot(v, v)
        if length_squared == 0.0:
            raise ValueError("normals must be non-zero vectors (found a zero normal)")
        length = math.sqrt(length_squared)
        out[i, 0], out[i, 1], out[i, 2] = v[0] / length, v[1] / length, v[2] / length
    return out


@hot
def reason_of_combination(points, unit, i, j, k, l, constants):
    """The reason code of the grasp (i, j, k, l) of the (n, 3) contact arrays (``unit``: unit normals)."""
    p = (row(points, i), row(points, j), row(points, k), row(points, l))
    n = (row(unit, i), row(unit, j), row(unit, k), row(unit, l))
    return reason_of_contacts(p, n, constants)


@kernel
def reasons_of_rank_sequence(points, normals, ranks, start, count, theta, sign, parallel, coincident):
    """The chunk loop: reason codes of ``count`` grasps, of ranks ``ranks`` if it is not empty, else start, start + 1, ...

    The one copy of the compiled per-grasp code that the chunk entry points
    share. A rank one above the previous is reached by the successor, any
    other is unranked afresh.
    """
    n = points.shape[0]
    check_rank_range(n, 0, 0)
    total = binomial(n, 4)
    given = ranks.shape[0] > 0
    unit = unit_normals(normals)
    constants = filter_constants(theta, sign, parallel, coincident)
    reasons = np.empty(count, dtype=np.int8)
    i, j, k, l = 0, 1, 2, 3
    previous = -2
    for g in range(count):
        rank = ranks[g] if given else start + g
        if rank < 0 or rank >= total:
            raise ValueError("ranks must lie in [0, C(n, 4))")
        if rank == previous + 1:
            i, j, k, l = next_combination(i, j, k, l, n)
        else:
            i, j, k, l = combination_from_rank(rank, n)
        previous = rank
        reasons[g] = reason_of_combination(points, unit, i, j, k, l, constants)
    return reasons


@kernel
def reasons_of_ranks(points, normals, start, stop, theta, sign, parallel, coincident):
    """Reason codes of the grasps of ranks [start, stop) of the C(n, 4) combinations.

    Parameters
    ----------
    points : (n, 3) float64
        Contact positions (finite; validated by the caller).
    normals : (n, 3) float64
        Inward contact normals, any positive length (normalised here, once
        per contact).
    start, stop : int
        0 <= start <= stop <= C(n, 4).
    theta : float
        Friction cone half angle, radians, in (0, pi/2).
    sign, parallel, coincident : float
        ``filter_tolerances()``.

    Returns
    -------
    (stop - start,) int8
        ``Reason`` codes: PASSED, FORCE, TORQUE_ABOUT_1 + c for the torque test about contact c.
    """
    check_rank_range(points.shape[0], start, stop)
    no_ranks = np.empty(0, dtype=np.int64)
    return reasons_of_rank_sequence(points, normals, no_ranks, start, stop - start, theta, sign, parallel, coincident)


@kernel
def reasons_of_rank_array(points, normals, ranks, theta, sign, parallel, coincident):
    """Reason codes of the grasps of the given ranks (K,) int64, each in [0, C(n, 4)).

    As ``reasons_of_ranks``; ascending ranks are fastest (runs of
    consecutive ranks are not unranked one by one).
    """
    return reasons_of_rank_sequence(points, normals, ranks, np.int64(0), ranks.shape[0], theta, sign, parallel, coincident)


@kernel
def survivors_of_ranks(points, normals, start, stop, theta, sign, parallel, coincident):
    """The grasps of ranks [start, stop) that pass the filter, and the counts of the rest.

    Parameters as ``reasons_of_ranks``.

    Returns
    -------
    combinations : (m, 4) int64
        The passing grasps, rows i < j < k < l in rank order.
    ranks : (m,) int64
        Their ranks.
    rejected_force, rejected_torque : int
        How many grasps the force test and the torque tests rejected
        (m + rejected_force + rejected_torque = stop - start).
    """
    reasons = reasons_of_ranks(points, normals, start, stop, theta, sign, parallel, coincident)
    kept_count = 0
    for g in range(reasons.shape[0]):
        kept_count += reasons[g] == Reason.PASSED
    combinations = np.empty((kept_count, FINGERS), dtype=np.int64)
    ranks = np.empty(kept_count, dtype=np.int64)
    kept, rejected_force = 0, 0
    if stop > start:
        n = points.shape[0]
        i, j, k, l = combination_from_rank(start, n)
        for g in range(reasons.shape[0]):
            if reasons[g] == Reason.PASSED:
                combinations[kept, 0], combinations[kept, 1] = i, j
                combinations[kept, 2], combinations[kept, 3] = k, l
                ranks[kept] = start + g
                kept += 1
            elif reasons[g] == Reason.FORCE:
                rejected_force += 1
            i, j, k, l = next_combination(i, j, k, l, n)
    return combinations, ranks, rejected_force, reasons.shape[0] - kept - rejected_force


@kernel
def survivors_of_rank_array(points, normals, ranks, theta, sign, parallel, coincident):
    """``survivors_of_ranks`` over the given ranks (K,) int64: (combinations, ranks, rejected_force, rejected_torque)."""
    reasons = reasons_of_rank_array(points, normals, ranks, theta, sign, parallel, coincident)
    n = points.shape[0]
    kept_count = 0
    for g in range(reasons.shape[0]):
        kept_count += reasons[g] == Reason.PASSED
    combinations = np.empty((kept_count, FINGERS), dtype=np.int64)
    kept_ranks = np.empty(kept_count, dtype=np.int64)
    kept, rejected_force = 0, 0
    for g in range(reasons.shape[0]):
        if reasons[g] == Reason.PASSED:
            i, j, k, l = combination_from_rank(ranks[g], n)
            combinations[kept, 0], combinations[kept, 1], combinations[kept, 2], combinations[kept, 3] = i, j, k, l
            kept_ranks[kept] = ranks[g]
            kept += 1
        elif reasons[g] == Reason.FORCE:
            rejected_force += 1
    return combinations, kept_ranks, rejected_force, reasons.shape[0] - kept - rejected_force
