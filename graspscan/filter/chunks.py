"""The filter over a chunk: ranks in, each grasp's reason, the survivors and the counts out; and gathered grasps.

A worker's chunk is a range (or an array) of ranks of the C(n, 4) grasps of n
contacts. ``filter_chunk`` unranks each grasp (the combinatorial number
system of ``ranks.combinations_from_ranks``; a rank one above the previous
by the successor), skips it if two of its fingertips would overlap (the
close pairs of ``fingers.close_pairs``), gathers its four contacts from the
(n, 3) arrays and runs the five tests (``grasp.reason_of_contacts``), then
keeps the passing grasps and counts the rest, all in one compiled call.
``combinations_of_ranks`` is the unranker alone; ``filter_grasps`` takes
grasps already gathered, (K, 4, 3), checks and scales them
(``grasp_arrays.prepared_grasp``) and tests them, in one pass.

Every entry point takes the friction cone half angle theta and the filter's
tolerances as floats (``grasp.filter_tolerances()``) and raises ValueError on
a bad rank or a zero normal; ``reasons`` has the Python-facing functions.
"""

from __future__ import annotations

import math

import numpy as np

from ..codes import Reason
from ..compiled.marks import inlined, kernel
from ..grasp_arrays import NOT_FINITE, VALID, check_grasp_batch, first_problem, prepared_grasp
from .grasp import filter_constants, grasp_from_arrays, reason_of_contacts
from .vectors import FINGERS, dot, row

__all__ = ["combination_from_rank", "combinations_of_ranks", "filter_chunk", "filter_grasps", "next_combination"]

#: The most contacts whose C(n, 4) ranks fit in int64 (``ranks.MAX_CONTACTS``).
MAX_CONTACTS = 121_977


# --------------------------------------------------------------------------
# ranks: the combinatorial number system of ranks.combinations_from_ranks
# --------------------------------------------------------------------------


@inlined
def binomial(x, m):
    """C(x, m) for m = 1..4, exact in int64 for every x up to MAX_CONTACTS.

    Built up C(x, 2) -> C(x, 3) -> C(x, 4), each an exact division; the last
    step divides C(x, 3) (x - 3) by 4 as q (x - 3) + r (x - 3) / 4 with
    C(x, 3) = 4 q + r, so no intermediate exceeds C(x, 4) (which is below
    2**63 for x <= 121,977). Inlined: its callers pass m as a constant.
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


@inlined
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


@inlined
def next_combination(i, j, k, l, n):
    """The combination of the next rank: the lexicographic successor of i < j < k < l < n."""
    if l + 1 < n:
        return i, j, k, l + 1
    if k + 1 < n - 1:
        return i, j, k + 1, k + 2
    if j + 1 < n - 2:
        return i, j + 1, j + 2, j + 3
    return i + 1, i + 2, i + 3, i + 4


@inlined
def combination_after(rank, previous, i, j, k, l, n):
    """The combination of ``rank``: the successor of (i, j, k, l), that of rank ``previous``, when rank is the next one; else unranked afresh."""
    if rank == previous + 1:
        return next_combination(i, j, k, l, n)
    return combination_from_rank(rank, n)


@kernel
def grasp_total(n):
    """C(n, 4); raises ValueError unless 4 <= n <= MAX_CONTACTS (64-bit ranks)."""
    if n < FINGERS or n > MAX_CONTACTS:
        raise ValueError("n must be between 4 and 121977 contacts (64-bit ranks)")
    return binomial(n, 4)


@inlined
def rank_at(ranks, given, start, g, total):
    """The g-th rank of a chunk: ``ranks[g]`` if the ranks are given, else start + g; ValueError outside [0, total)."""
    rank = ranks[g] if given else start + g
    if rank < 0 or rank >= total:
        raise ValueError("ranks must lie in [0, C(n, 4))")
    return rank


@kernel
def combinations_of_ranks(ranks, n):
    """(K, 4) int64: the combinations i < j < k < l of the given ranks (K,), each in [0, C(n, 4)).

    Ascending ranks are fastest (runs of consecutive ranks are not unranked one by one).
    """
    total = grasp_total(n)
    combinations = np.empty((ranks.shape[0], FINGERS), dtype=np.int64)
    i, j, k, l = 0, 1, 2, 3
    previous = -2
    for g in range(ranks.shape[0]):
        rank = rank_at(ranks, True, 0, g, total)
        i, j, k, l = combination_after(rank, previous, i, j, k, l, n)
        previous = rank
        combinations[g, 0], combinations[g, 1], combinations[g, 2], combinations[g, 3] = i, j, k, l
    return combinations


# --------------------------------------------------------------------------
# a chunk: ranks in, reason codes, the survivors and the counts out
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


@inlined
def reason_of_combination(points, unit, i, j, k, l, constants):
    """The reason code of the grasp (i, j, k, l) of the (n, 3) contact arrays (``unit``: unit normals)."""
    p = (row(points, i), row(points, j), row(points, k), row(points, l))
    n = (row(unit, i), row(unit, j), row(unit, k), row(unit, l))
    return reason_of_contacts(p, n, constants)


@inlined
def pair_is_close(offsets, neighbours, a, b):
    """Whether contacts a < b are closer than twice the finger radius (b among a's ascending neighbours)."""
    for e in range(offsets[a], offsets[a + 1]):
        if neighbours[e] >= b:
            return neighbours[e] == b
    return False


@inlined
def fingertips_overlap(offsets, neighbours, i, j, k, l):
    """Whether two of the grasp's contacts are a close pair (``fingers.close_pairs``' neighbour lists)."""
    return (
        pair_is_close(offsets, neighbours, i, j)
        or pair_is_close(offsets, neighbours, i, k)
        or pair_is_close(offsets, neighbours, i, l)
        or pair_is_close(offsets, neighbours, j, k)
        or pair_is_close(offsets, neighbours, j, l)
        or pair_is_close(offsets, neighbours, k, l)
    )


@kernel
def survivors(reasons, ranks, start, n):
    """The grasps of a chunk that passed (``Reason.PASSED``), and the counts of the rest.

    Returns (combinations (m, 4), their ranks (m,), rejected (3,): with
    overlapping fingertips, by the force test, by the torque tests). A rank
    range is walked by the successor; given ranks are unranked only where
    they passed.
    """
    given = ranks.shape[0] > 0
    rejected = np.zeros(3, dtype=np.int64)
    kept_count = 0
    for g in range(reasons.shape[0]):
        reason = reasons[g]
        if reason == Reason.PASSED:
            kept_count += 1
        elif reason == Reason.FINGERS:
            rejected[0] += 1
        elif reason == Reason.FORCE:
            rejected[1] += 1
        else:
            rejected[2] += 1
    combinations = np.empty((kept_count, FINGERS), dtype=np.int64)
    kept_ranks = np.empty(kept_count, dtype=np.int64)
    kept = 0
    i, j, k, l = 0, 1, 2, 3
    previous = -2
    for g in range(reasons.shape[0]):
        passed = reasons[g] == Reason.PASSED
        if given and not passed:
            continue
        rank = ranks[g] if given else start + g
        i, j, k, l = combination_after(rank, previous, i, j, k, l, n)
        previous = rank
        if passed:
            combinations[kept, 0], combinations[kept, 1], combinations[kept, 2], combinations[kept, 3] = i, j, k, l
            kept_ranks[kept] = rank
            kept += 1
    return combinations, kept_ranks, rejected


@kernel
def filter_chunk(points, normals, ranks, start, count, offsets, neighbours, theta, sign, parallel, coincident, test):
    """The chunk worker's filter: the reason of every grasp of a chunk, its survivors and the counts of the rest.

    Parameters
    ----------
    points : (n, 3) float64
        Contact positions (finite; validated by the caller).
    normals : (n, 3) float64
        Inward contact normals, any positive length (normalised here, once
        per contact).
    ranks : (count,) int64
        The chunk's ranks, each in [0, C(n, 4)), ascending for speed; or
        empty for the range [start, start + count).
    start, count : int
    offsets, neighbours : int64 arrays
        ``fingers.close_pairs``' neighbour lists (offsets (n + 1,)): a grasp
        with a close pair is ``Reason.FINGERS`` and not tested; empty offsets:
        no finger radius.
    theta : float
        Friction cone half angle, radians, in (0, pi/2).
    sign, parallel, coincident : float
        ``filter_tolerances()``.
    test : bool
        False: every grasp whose fingertips fit passes untested (a run without the filter).

    Returns
    -------
    reasons : (count,) int8
        ``Reason`` codes: PASSED, FORCE, TORQUE_ABOUT_1 + c, FINGERS.
    combinations : (m, 4) int64
        The passing grasps, rows i < j < k < l in the chunk's order.
    survivor_ranks : (m,) int64
    rejected : (3,) int64
        Grasps with overlapping fingertips, rejected by the force test, by the torque tests.
    """
    n = points.shape[0]
    if points.shape[1] != 3 or normals.shape[0] != n or normals.shape[1] != 3:
        raise ValueError("points and normals must have shape (n, 3)")
    total = grasp_total(n)
    given = ranks.shape[0] > 0
    if (given and count != ranks.shape[0]) or count < 0 or (not given and (start < 0 or start + count > total)):
        raise ValueError("the rank range must satisfy 0 <= start <= stop <= C(n, 4)")
    fingers = offsets.shape[0] > 0
    if fingers and offsets.shape[0] != n + 1:
        raise ValueError("the close pairs' offsets must have n + 1 entries")
    unit = unit_normals(normals)
    constants = filter_constants(theta, sign, parallel, coincident)
    reasons = np.empty(count, dtype=np.int8)
    i, j, k, l = 0, 1, 2, 3
    previous = -2
    for g in range(count):
        rank = rank_at(ranks, given, start, g, total)
        i, j, k, l = combination_after(rank, previous, i, j, k, l, n)
        previous = rank
        if fingers and fingertips_overlap(offsets, neighbours, i, j, k, l):
            reasons[g] = Reason.FINGERS
        elif test:
            reasons[g] = reason_of_combination(points, unit, i, j, k, l, constants)
        else:
            reasons[g] = Reason.PASSED
    combinations, survivor_ranks, rejected = survivors(reasons, ranks, start, n)
    return reasons, combinations, survivor_ranks, rejected


# --------------------------------------------------------------------------
# grasps already gathered: checked, scaled and tested in one pass
# --------------------------------------------------------------------------


@kernel
def filter_grasps(points, normals, bound, theta, sign, parallel, coincident):
    """Reason codes of K gathered grasps, each checked and scaled first (``grasp_arrays.prepared_grasp``).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Contact positions and inward normals, as given.
    bound : float
        ``constants.MAX_MESH_COORDINATE``.
    theta, sign, parallel, coincident : float
        As ``filter_chunk``.

    Returns
    -------
    status, index, magnitude : int, int, float
        ``grasp_arrays.prepare_grasps``' report: VALID, or the batch's problem
        (the reasons are then meaningless).
    reasons : (K,) int8
    """
    check_grasp_batch(points, normals)
    constants = filter_constants(theta, sign, parallel, coincident)
    reasons = np.empty(points.shape[0], dtype=np.int8)
    p, n = np.empty((FINGERS, 3)), np.empty((FINGERS, 3))
    status, where, value = VALID, 0, 0.0
    for g in range(points.shape[0]):
        found, at, magnitude = prepared_grasp(points[g], normals[g], bound, p, n)
        status, where, value = first_problem(status, where, value, found, FINGERS * g + at, magnitude)
        if status == NOT_FINITE:
            break
        if status == VALID:
            contacts, unit = grasp_from_arrays(p, n)
            reasons[g] = reason_of_contacts(contacts, unit, constants)
    return status, where, value, reasons
