"""The positive-span filter compiled: from a rank range to reason codes in one pass.

Paper §3.1: a four-finger grasp can be force closure only if its friction
cones positively span the force space (test 1, §4) and, with the origin at
each contact in turn, the torque sets of the other three positively span the
torque space (tests 2 to 5, §5). Each grasp gets the code of the first test
it fails:

    0  passed (may be force closure)     1  rejected by the force test
    2 + c  rejected by the torque test about contact c (c = 0..3)

This module does the whole per-grasp job in compiled code: unrank (the
combinatorial number system of ``combinations.combinations_from_ranks``),
gather the four contacts from the (n, 3) contact arrays, the force test and
the four torque tests. The functions are plain functions of scalars, 3-tuples
(vectors) and arrays, ``@njit(cache=True, nogil=True)``; the filter's
tolerances come in as float arguments (``filter_tolerances``). Run
uncompiled (``.py_func``, or ``NUMBA_DISABLE_JIT=1``) they are the readable
reference: the compiled and uncompiled runs give the same codes.

The decisions are, operation for operation, those of the vectorized filter
(``span.reasons_of``: ``force_span.force_test``, ``torque_span.torque_tests``)
and so, like it, agree with the one-grasp reference
(``span.reference_reason``):

- the same floating-point operations in the same order for every quantity
  that decides (dot and cross products written out left to right, unit
  normals as ``n / sqrt(n . n)``), so the codes are identical on every grasp,
  ties and near-degenerate input included; no ``fastmath`` (it would reorder
  and contract them);
- the same tie rule: a product of unit vectors within ``sign`` of zero is a
  tie, and every tie is resolved towards "passes" (design.md).

The paper's errata and the deviations these tests make from it (a plane
torque set when the LINE through the lever arm meets the cone, the order
rule of §5.2.1, the exact force test instead of the §4 relaxation, repeated
contacts) are listed in ``force_span`` and ``torque_span``; the comments
here cite the section each step follows.

Shapes: a vector is a tuple of three floats; a grasp's contacts are a tuple
of four vectors (``points``, ``normals``, slots 0..3); contact arrays are
(n, 3) float64.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..constants import tol_filter

__all__ = [
    "combination_from_rank",
    "five_test_outcomes",
    "filter_tolerances",
    "next_combination",
    "reason_of_grasp",
    "reasons_of_grasps",
    "reasons_of_rank_array",
    "reasons_of_ranks",
    "survivors_of_rank_array",
    "survivors_of_ranks",
]

# error_model="numpy": float division follows IEEE (inf/nan) as in the numpy
# filter, instead of a Python ZeroDivisionError check on every division. No
# division by zero happens on valid input (each is guarded by the case that
# reaches it), and a NaN sign is a tie, so this changes no code; it only
# removes the checks from the hot loop.
kernel = njit(cache=True, nogil=True, error_model="numpy")
# The per-grasp path from the chunk loop down to the torque sets is inlined
# into its caller (numba IR inlining): those functions pass tens of floats
# in tuples, and a call cost more than their work (on the box, 3.1 -> 4.5 M
# grasps/s). Only there: each call site gets a copy, which costs compile time.
hot = njit(cache=True, nogil=True, error_model="numpy", inline="always")

PASSED = 0
REJECTED_BY_FORCE = 1
FIRST_TORQUE_TEST = 2  # + the origin contact c

FINGERS = 4

#: Kinds of torque set (paper §5), as in ``torque_span.TorqueSetKind``.
ZERO = 0  # a repeated contact: T = {0}
PLANE = 1  # the line through the lever arm meets the cone: T is the plane P
FAN = 2  # the positive span of two boundary torques

#: size^2 <= 4 max |p_i - p_k|^2 (triangle inequality); the extra half keeps
#: rounding on the safe side when the exact repeated-contact test is skipped.
SIZE_BOUND = 4.5


def filter_tolerances(tolerances=tol_filter) -> tuple[float, float, float]:
    """The filter's tolerances as the kernels take them: (sign, parallel, coincident).

    sign : a product of unit vectors within it of zero is a tie (``tol_filter.sign``);
    parallel : two unit normals whose cross product is at most it are parallel
        for the force test (``tol_filter.parallel``);
    coincident : two contacts within it (relative to the grasp size) are one
        point, a ZERO torque set (``tol_filter.coincident``).
    """
    return float(tolerances.sign), float(tolerances.parallel), float(tolerances.coincident)


# --------------------------------------------------------------------------
# vectors: 3-tuples, every product written out left to right
# --------------------------------------------------------------------------


@kernel
def dot(a, b):
    """a . b, summed x + y then + z (the order the numpy filter sums in)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross(a, b):
    """a x b; cross(b, a) is exactly its negative."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def triple(x, y, z):
    """det(x, y, z) = (x x y) . z: the side of z relative to the plane of x, y."""
    return dot(cross(x, y), z)


@kernel
def scaled(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@kernel
def difference(a, b):
    """a - b."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def row(array, i):
    """Row i of an (n, 3) array as a vector."""
    return (array[i, 0], array[i, 1], array[i, 2])


@kernel
def unit(v):
    """v / |v| (the caller has excluded v = 0)."""
    length = math.sqrt(dot(v, v))
    return (v[0] / length, v[1] / length, v[2] / length)


@kernel
def strict_sign(value, limit):
    """-1, 0 or +1: below -limit, within limit of zero (a tie), above limit."""
    return int(value > limit) - int(value < -limit)


@kernel
def orient(x, y, z, sign):
    """Side of z relative to the plane of x, y (normal x x y), ties within ``sign``."""
    return strict_sign(triple(x, y, z), sign)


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
# test 1, the force space (§3.1 test 1; Proposition 3.3, decided exactly)
# --------------------------------------------------------------------------
#
# The cone F_i = {f : f . n_i >= |f| cos(theta)}. By cone duality the four
# cones fail to span R^3 iff some unit w has w . f >= 0 on all of them, i.e.
# w . n_i >= sin(theta) for i = 1..4: w lies in all four caps C_i of angular
# radius 90 deg - theta about the normals; w is the plane of Proposition 3.3.
# Where the caps meet, their common part is a convex spherical polygon with a
# vertex (a point on two circles inside the other two caps) or it is a whole
# cap, and then that cap's centre is in every cap. So 4 + 12 candidates
# decide (force_span's docstring explains why this replaces the §4.1-4.3
# relaxation, whose verdict depends on which contact is fourth). Candidates
# are built on the circles w . n = circle = sin(theta) + sign and are a
# witness only inside every cap by member = sin(theta) + sign / 2: a grasp
# whose caps only touch passes.


@kernel
def caps_disjoint(gram_ij, two_circle_squared):
    """Caps about n_i, n_j are disjoint: angle(n_i, n_j) > 180 deg - 2 theta (any pair passes the grasp)."""
    return 1.0 + gram_ij - two_circle_squared < 0.0


@kernel
def circle_vertex_in_caps(ni, nj, nk, nl, gram_ij, gram_ik, gram_jk, gram_il, gram_jl, circle, member, parallel_squared):
    """Does a point on both circles dC_i, dC_j lie in the caps C_k and C_l?

    The two points with w . n_i = w . n_j = circle and |w| = 1 are
    A (n_i + n_j) +- B (n_i x n_j) with A = circle / (1 + c), c = n_i . n_j,
    B^2 = (1 + c - 2 circle^2) / ((1 + c) |n_i x n_j|^2) (real: the caps are
    not disjoint). Their dot products with n_k: A (c_ik + c_jk) +- B (n_i x n_j) . n_k.
    A (near) parallel pair, |n_i x n_j| <= parallel, is too ill-conditioned
    to build and is skipped (lenient: a cap's centre then decides).
    """
    w = cross(ni, nj)
    sin_squared = dot(w, w)
    if not sin_squared > parallel_squared:
        return False
    one_plus = 1.0 + gram_ij
    along = circle / one_plus
    across = math.sqrt((one_plus - 2.0 * circle * circle) / (one_plus * sin_squared))
    centre_k, centre_l = along * (gram_ik + gram_jk), along * (gram_il + gram_jl)
    spread_k, spread_l = across * dot(w, nk), across * dot(w, nl)
    if centre_k + spread_k >= member and centre_l + spread_l >= member:
        return True
    return centre_k - spread_k >= member and centre_l - spread_l >= member


@kernel
def force_test_passes(n0, n1, n2, n3, circle, member, parallel_squared):
    """Test 1: may the four friction cones positively span R^3?

    Parameters
    ----------
    n0, n1, n2, n3 : vectors
        Unit inward normals.
    circle, member : float
        sin(theta) + sign, sin(theta) + sign / 2 (the caps' levels, above).
    parallel_squared : float
        parallel^2.

    Returns
    -------
    bool
        False: a unit w has w . n_i > sin(theta) for all four (by sign / 2),
        so the cones do not span and the grasp is not force closure.
    """
    g01, g02, g03 = dot(n0, n1), dot(n0, n2), dot(n0, n3)
    g12, g13, g23 = dot(n1, n2), dot(n1, n3), dot(n2, n3)
    two_circle_squared = 2.0 * circle * circle
    # 1. Two disjoint caps have no common point: pass.
    if (
        caps_disjoint(g01, two_circle_squared)
        or caps_disjoint(g02, two_circle_squared)
        or caps_disjoint(g03, two_circle_squared)
        or caps_disjoint(g12, two_circle_squared)
        or caps_disjoint(g13, two_circle_squared)
        or caps_disjoint(g23, two_circle_squared)
    ):
        return True
    # 2. A cap's centre n_i inside the other three caps is a witness w.
    if g01 >= member and g02 >= member and g03 >= member:
        return False
    if g01 >= member and g12 >= member and g13 >= member:
        return False
    if g02 >= member and g12 >= member and g23 >= member:
        return False
    if g03 >= member and g13 >= member and g23 >= member:
        return False
    # 3. A vertex of two circles inside the other two caps is a witness.
    if circle_vertex_in_caps(n0, n1, n2, n3, g01, g02, g12, g03, g13, circle, member, parallel_squared):
        return False
    if circle_vertex_in_caps(n0, n2, n1, n3, g02, g01, g12, g03, g23, circle, member, parallel_squared):
        return False
    if circle_vertex_in_caps(n0, n3, n1, n2, g03, g01, g13, g02, g23, circle, member, parallel_squared):
        return False
    if circle_vertex_in_caps(n1, n2, n0, n3, g12, g01, g02, g13, g23, circle, member, parallel_squared):
        return False
    if circle_vertex_in_caps(n1, n3, n0, n2, g13, g01, g03, g12, g23, circle, member, parallel_squared):
        return False
    if circle_vertex_in_caps(n2, n3, n0, n1, g23, g02, g03, g12, g13, circle, member, parallel_squared):
        return False
    # 4. No common point with a margin: pass.
    return True


# --------------------------------------------------------------------------
# torque sets (paper §5)
# --------------------------------------------------------------------------
#
# About the origin p_k, contact i has lever arm r = p_i - p_k and torque set
# T = {r x f : f in F_i}, in the plane P perpendicular to r. A set is a tuple
# (kind, r_hat, a, b, sin_2alpha): its kind, the unit lever arm r_hat (P's
# normal), for a FAN its unit boundary torques a, b (a x b along +r_hat) and
# sin_2alpha = |a x b|; unused fields are zero.


@kernel
def grasp_size_squared(points):
    """The largest squared distance between two of the four contacts."""
    best = 0.0
    for i in range(FINGERS):
        for j in range(i + 1, FINGERS):
            d = difference(points[j], points[i])
            best = max(best, dot(d, d))
    return best


@kernel
def lever_arm_is_zero(rr, longest_rr, points, coincident):
    """A repeated contact: |r| <= coincident * size (the grasp size, largest contact distance).

    The exact test needs the size; it can only hold when rr <= 4.5
    coincident^2 max |r|^2 (size^2 <= 4 max |r|^2), so it runs only then.
    With coincident = 0 (the default) this is r = 0.
    """
    coincident_squared = coincident * coincident
    if not rr <= longest_rr * (SIZE_BOUND * coincident_squared):
        return False
    size = math.sqrt(grasp_size_squared(points))
    return rr <= coincident_squared * (size * size)


@hot
def torque_set(r, rr, zero, normal, cos_theta, sin_theta, sign):
    """The torque set of one contact about the origin (paper §5).

    Parameters
    ----------
    r : vector
        Lever arm p_i - p_k; rr = r . r.
    zero : bool
        A repeated contact (``lever_arm_is_zero``).
    normal : vector
        Unit inward normal n.

    Returns
    -------
    (kind, r_hat, a, b, sin_2alpha)
    """
    nothing = (0.0, 0.0, 0.0)
    if zero:
        return ZERO, nothing, nothing, nothing, 0.0
    r_hat = scaled(r, 1.0 / math.sqrt(rr))
    d = dot(r_hat, normal)
    abs_d = abs(d)
    if abs_d >= cos_theta - sign:
        # §5 (and the errata): the LINE through r meets int(F) (r or -r in the
        # cone), so T is the whole plane P; a line that only touches the cone
        # (a half plane) is taken whole too, within ``sign``: a superset.
        return PLANE, r_hat, nothing, nothing, 0.0
    # §5, Figure 8: the planes through r that touch F bound the fan. In closed
    # form: projected along r_hat onto P, F is a 2-D cone about
    # x = n - (r_hat . n) r_hat of half angle alpha, sin(alpha) =
    # sin(theta) / |r_hat x n|; f -> r x f turns it by 90 degrees about r_hat,
    # so the fan is centred on w = r_hat x n (|w| = |x| = s) and
    #     a, b = cos(alpha) w / s +- sin(alpha) x / s = (q w +- sin(theta) x) / s^2
    # with q = s cos(alpha) = sqrt(cos^2 theta - d^2). This holds for either
    # sign of r . n and for r . n = 0, where the paper's construction on the
    # plane Pi (at distance r . n) needs a case each.
    w = cross(r_hat, normal)
    inverse_s_squared = 1.0 / (1.0 - d * d)
    q_scale = math.sqrt((cos_theta - abs_d) * (cos_theta + abs_d)) * inverse_s_squared
    x_scale = sin_theta * inverse_s_squared
    qw = scaled(w, q_scale)
    sx = (
        (normal[0] - d * r_hat[0]) * x_scale,
        (normal[1] - d * r_hat[1]) * x_scale,
        (normal[2] - d * r_hat[2]) * x_scale,
    )
    a = (qw[0] + sx[0], qw[1] + sx[1], qw[2] + sx[2])
    b = (qw[0] - sx[0], qw[1] - sx[1], qw[2] - sx[2])
    # a x b = 2 q sin(theta) / s^2 r_hat = sin(2 alpha) r_hat
    return FAN, r_hat, a, b, 2.0 * sin_theta * q_scale


# --------------------------------------------------------------------------
# do four vectors positively span R^3? (Proposition 3.2, ties pass)
# --------------------------------------------------------------------------


@kernel
def negative_in_pyramid(x, a, b, c, sign):
    """(degenerate, inside): is -x in the closed pyramid of a, b, c (§4.3's test)?

    The pyramid's facets are oriented so that the third vector is on their
    positive side (sigma = side of c relative to a, b); degenerate when a, b,
    c are coplanar (a tie): there is no pyramid.
    """
    sigma = orient(a, b, c, sign)
    if sigma == 0:
        return True, False
    neg = scaled(x, -1.0)
    inside = (
        sigma * orient(a, b, neg, sign) >= 0
        and sigma * orient(b, c, neg, sign) >= 0
        and sigma * orient(c, a, neg, sign) >= 0
    )
    return False, inside


@kernel
def common_normal(w, sign):
    """(found, normal): unit normal of the plane of (nearly) coplanar vectors w (a 4-tuple).

    The best-conditioned pair's cross product; not found when every pair is
    parallel within ``sign``.
    """
    best = (0.0, 0.0, 0.0)
    best_norm = sign
    for i in range(4):
        for j in range(i + 1, 4):
            c = cross(w[i], w[j])
            norm = math.sqrt(dot(c, c))
            if norm > best_norm:
                best = scaled(c, 1.0 / norm)
                best_norm = norm
    return best_norm > sign, best


@kernel
def counterclockwise_of(a, c, normal, sign):
    """c lies strictly counterclockwise of a about ``normal``, or along a (a tie that points the same way)."""
    side = orient(a, c, normal, sign)
    return side > 0 or (side == 0 and dot(a, c) > 0.0)


@kernel
def clockwise_of(a, c, normal, sign):
    """c lies strictly clockwise of a about ``normal``, or along a."""
    side = orient(a, c, normal, sign)
    return side < 0 or (side == 0 and dot(a, c) > 0.0)


@kernel
def coplanar_vectors_span(w, sign):
    """Is 0 in the convex hull of four coplanar unit vectors w (the 2-D question)?

    0 is outside the hull iff one vector has every other one counterclockwise
    of it or along it. With all four parallel (no normal): iff two point
    opposite ways.
    """
    found, normal = common_normal(w, sign)
    if not found:
        for i in range(4):
            for j in range(i + 1, 4):
                if dot(w[i], w[j]) < 0.0:
                    return True
        return False
    for i in range(4):
        extreme = True
        for j in range(4):
            if j != i and not counterclockwise_of(w[i], w[j], normal, sign):
                extreme = False
        if extreme:
            return False
    return True


@kernel
def four_vectors_span(w0, w1, w2, w3, sign):
    """Do four unit vectors positively span R^3, ties resolved towards yes?

    Proposition 3.2: iff the negative of one of them lies in the pyramid of
    the other three; with closed pyramids (ties) this asks "is 0 in their
    convex hull". When every triple is a tie the four are coplanar and the
    question is the 2-D one.
    """
    degenerate, inside = negative_in_pyramid(w0, w1, w2, w3, sign)
    if inside:
        return True
    count = degenerate
    degenerate, inside = negative_in_pyramid(w1, w0, w2, w3, sign)
    if inside:
        return True
    count += degenerate
    degenerate, inside = negative_in_pyramid(w2, w0, w1, w3, sign)
    if inside:
        return True
    count += degenerate
    degenerate, inside = negative_in_pyramid(w3, w0, w1, w2, sign)
    if inside:
        return True
    count += degenerate
    if count < 4:
        return False
    return coplanar_vectors_span((w0, w1, w2, w3), sign)


# --------------------------------------------------------------------------
# three fans: the case analysis of §5.1 and §5.2
# --------------------------------------------------------------------------


@kernel
def is_coplanar(w0, w1, w2, w3, sign):
    """Every triple of the four vectors is a tie: they lie in one plane."""
    return (
        orient(w1, w2, w3, sign) == 0
        and orient(w0, w2, w3, sign) == 0
        and orient(w0, w1, w3, sign) == 0
        and orient(w0, w1, w2, sign) == 0
    )


@kernel
def coplanar_wedge(w, normal, sign):
    """(found, first, last): the extreme vectors of coplanar vectors w in an open half plane.

    first has every other vector counterclockwise of it (or along it), last
    every other clockwise; found is False when either is missing (only with
    inconsistent ties). Later vectors win ties between equal candidates.
    """
    first, last = w[0], w[0]
    has_first, has_last = False, False
    for i in range(4):
        is_first, is_last = True, True
        for j in range(4):
            if j != i:
                is_first = is_first and counterclockwise_of(w[i], w[j], normal, sign)
                is_last = is_last and clockwise_of(w[i], w[j], normal, sign)
        if is_first:
            first, has_first = w[i], True
        if is_last:
            last, has_last = w[i], True
    return has_first and has_last, first, last


@kernel
def first_index_of(t0, t1, want):
    """0 or 1: where ``want`` is in (t0, t1), else where 0 is (``tuple.index``, §5.2.3)."""
    if t0 == want:
        return 0
    if t1 == want:
        return 1
    return 0 if t0 == 0 else 1


@kernel
def pyramid_sequence(p1, p2, q1, q2, sign):
    """Boundary vectors of the pyramid Psi(P u Q) in order (paper §5.2).

    P = fan(p1, p2), Q = fan(q1, q2), 0 not in their hull. Returns (v0, v1,
    v2, v3, four): consecutive v_i, v_i+1 span a facet whose normal
    v_i x v_i+1 points into the pyramid; with three vectors (four False) v3
    is v0.
    """
    tp0, tp1 = orient(p1, p2, q1, sign), orient(p1, p2, q2, sign)  # sides of q1, q2 w.r.t. P's plane
    tq0, tq1 = orient(q1, q2, p1, sign), orient(q1, q2, p2, sign)  # sides of p1, p2 w.r.t. Q's plane
    if tp0 == tp1 and tq0 == tq1:
        # §5.2.1: the hull is P then Q. Erratum: the order of p follows t^p
        # (the facet p_k p_l needs the q's on its positive side), of q t^q.
        first, second = (p1, p2) if tp0 > 0 else (p2, p1)
        third, fourth = (q1, q2) if tq0 > 0 else (q2, q1)
        return first, second, third, fourth, True
    if tp0 != tp1 and tq0 != tq1:
        # §5.2.2: the fans cross; interleave them, q_m on the negative side of
        # P's plane (t^p_m = -1) or q_n on its positive side.
        if tp0 == -1 or tp1 == 1:
            return p1, q1, p2, q2, True
        return p1, q2, p2, q1, True
    if tp0 == tp1:
        # §5.2.3: both q's on one side of P, one of them inside the hull:
        # keep q_m with t^q_m = -1 (+1 below P), else the one with t^q_m = 0.
        m = first_index_of(tq0, tq1, -1 if tp0 > 0 else 1)
        kept = q1 if m == 0 else q2
        if tp0 > 0:
            return p1, p2, kept, p1, False
        return p2, p1, kept, p2, False
    # §5.2.3 the other way round: one p lies inside.
    m = first_index_of(tp0, tp1, -1 if tq0 > 0 else 1)
    kept = p1 if m == 0 else p2
    if tq0 > 0:
        return q1, q2, kept, q1, False
    return q2, q1, kept, q2, False


@kernel
def fan_meets_negative_pyramid(v0, v1, v2, v3, four, e, f, sign):
    """Lemma 5.1: does -T3 = -fan(e, f) meet the closed pyramid (v0, v1, v2[, v3])?

    Case 1: the middle vector of -T3 lies in the pyramid. Case 2: -T3 meets
    a facet B_i, i.e. B_i and T3 positively span R^3. Case 3 (an edge on
    ri(-T3)) is inside case 2 once the pyramid is closed (ties).
    """
    middle = (-(e[0] + f[0]), -(e[1] + f[1]), -(e[2] + f[2]))
    middle = scaled(middle, 1.0 / math.sqrt(dot(middle, middle)))
    inside = orient(v0, v1, middle, sign) >= 0 and orient(v1, v2, middle, sign) >= 0
    if four:
        inside = inside and orient(v2, v3, middle, sign) >= 0 and orient(v3, v0, middle, sign) >= 0
    else:
        inside = inside and orient(v2, v0, middle, sign) >= 0
    if inside:
        return True
    if four_vectors_span(v0, v1, e, f, sign) or four_vectors_span(v1, v2, e, f, sign):
        return True
    if not four:
        return four_vectors_span(v2, v0, e, f, sign)
    return four_vectors_span(v2, v3, e, f, sign) or four_vectors_span(v3, v0, e, f, sign)


@kernel
def three_fans_span(a1, b1, a2, b2, a3, b3, sign):
    """§5.1 for three fans fan(a_i, b_i), ties pass.

    First T1 and T2 alone (Proposition 3.2 on their boundary vectors; this
    also passes the §5.1.1 half-space and §5.1.2 plane cases, ties that a
    perturbation turns into spanning). Coplanar T1, T2 (§5.1.2, fan case):
    their span is the wedge between its extreme vectors, tested with T3 as
    two fans. Otherwise Psi(T1 u T2) is a pyramid (§5.1.3), its facets from
    §5.2.
    """
    if four_vectors_span(a1, b1, a2, b2, sign):
        return True
    if is_coplanar(a1, b1, a2, b2, sign):
        w = (a1, b1, a2, b2)
        found, normal = common_normal(w, sign)
        has_both, first, last = coplanar_wedge(w, normal, sign)
        if not (found and has_both):
            return True  # ties that no exact configuration has: pass
        return four_vectors_span(first, last, a3, b3, sign)
    v0, v1, v2, v3, four = pyramid_sequence(a1, b1, a2, b2, sign)
    return fan_meets_negative_pyramid(v0, v1, v2, v3, four, a3, b3, sign)


# --------------------------------------------------------------------------
# three fans without ties: a separating plane (Proposition 3.3)
# --------------------------------------------------------------------------
#
# Three fans fail to span R^3 iff a plane through the origin has all six
# boundary vectors on one side (Proposition 3.3); turned until it holds two
# boundary vectors, it is the plane of a fan or a plane through one boundary
# vector of each of two fans. Where none of the 20 triple products of the six
# vectors is a tie, the 3 + 12 candidates decide from those 20 signs, with no
# dependence on the order of the fans. Where one is a tie, the case analysis
# above decides (in the canonical order), as the reference does.


@kernel
def one_side(s1, s2, s3, s4):
    """Four signs all +1 or all -1 (no tie)."""
    return abs(s1 + s2 + s3 + s4) == 4


@kernel
def fan_side(r_hat, limit, x):
    """Side of x relative to the plane of fan(a, b): the sign of det(a, b, x) = sin(2 alpha) (r_hat . x).

    A tie when |det| <= sign, i.e. |r_hat . x| <= limit = sign / sin(2 alpha).
    """
    return strict_sign(dot(r_hat, x), limit)


@hot
def separating_plane(fan0, fan1, fan2, sign):
    """(tied, separated) for three FAN torque sets (contacts in ascending slot order).

    tied: one of the 20 triple products is within ``sign`` of zero (then
    ``separated`` is meaningless); separated: one of the 15 candidate planes
    has the other four boundary vectors strictly on one side.
    """
    _, r0, a0, b0, s0 = fan0
    _, r1, a1, b1, s1 = fan1
    _, r2, a2, b2, s2 = fan2
    # d(i, x): side of x relative to the plane of fan i.
    limit0, limit1, limit2 = sign / s0, sign / s1, sign / s2
    d0a1, d0b1 = fan_side(r0, limit0, a1), fan_side(r0, limit0, b1)
    d0a2, d0b2 = fan_side(r0, limit0, a2), fan_side(r0, limit0, b2)
    d1a0, d1b0 = fan_side(r1, limit1, a0), fan_side(r1, limit1, b0)
    d1a2, d1b2 = fan_side(r1, limit1, a2), fan_side(r1, limit1, b2)
    d2a0, d2b0 = fan_side(r2, limit2, a0), fan_side(r2, limit2, b0)
    d2a1, d2b1 = fan_side(r2, limit2, a1), fan_side(r2, limit2, b1)
    # e_xyz = det(x0, y1, z2), one boundary vector of each fan.
    eaaa, eaab = orient(a0, a1, a2, sign), orient(a0, a1, b2, sign)
    eaba, eabb = orient(a0, b1, a2, sign), orient(a0, b1, b2, sign)
    ebaa, ebab = orient(b0, a1, a2, sign), orient(b0, a1, b2, sign)
    ebba, ebbb = orient(b0, b1, a2, sign), orient(b0, b1, b2, sign)
    product = d0a1 * d0b1 * d0a2 * d0b2 * d1a0 * d1b0 * d1a2 * d1b2 * d2a0 * d2b0 * d2a1 * d2b1
    product *= eaaa * eaab * eaba * eabb * ebaa * ebab * ebba * ebbb
    if product == 0:
        return True, False
    # The planes of the fans: the other two fans' vectors.
    if one_side(d0a1, d0b1, d0a2, d0b2) or one_side(d1a0, d1b0, d1a2, d1b2) or one_side(d2a0, d2b0, d2a1, d2b1):
        return False, True
    # Through x0 and y1: the sides of fan 0's other vector (det(x0, y1, x0') =
    # +d(0, y1) if x0 = b0, else -), of fan 1's other vector (+d(1, x0) if
    # y1 = a1) and of fan 2's two vectors (det(x0, y1, z2)).
    separated = (
        one_side(-d0a1, d1a0, eaaa, eaab)
        or one_side(-d0b1, -d1a0, eaba, eabb)
        or one_side(d0a1, d1b0, ebaa, ebab)
        or one_side(d0b1, -d1b0, ebba, ebbb)
        # through x0 and z2: det(x0, z2, y1) = -det(x0, y1, z2)
        or one_side(-d0a2, d2a0, -eaaa, -eaba)
        or one_side(-d0b2, -d2a0, -eaab, -eabb)
        or one_side(d0a2, d2b0, -ebaa, -ebba)
        or one_side(d0b2, -d2b0, -ebab, -ebbb)
        # through y1 and z2: det(y1, z2, x0) = +det(x0, y1, z2)
        or one_side(-d1a2, d2a1, eaaa, ebaa)
        or one_side(-d1b2, -d2a1, eaab, ebab)
        or one_side(d1a2, d2b1, eaba, ebba)
        or one_side(d1b2, -d2b1, eabb, ebbb)
    )
    return False, separated


# --------------------------------------------------------------------------
# tests 2 to 5, the torque space about one contact (§3.1, §5.1)
# --------------------------------------------------------------------------
#
# A contact is passed as (position, unit normal, slot): the slot (0..3, its
# place in the grasp) only breaks ties of the canonical order.


@kernel
def precedes(p, n, slot, q, m, other_slot):
    """Contact (p, n) sorts before (q, m): lexicographic in (x, y, z, nx, ny, nz), then slot.

    The canonical order of the three sets in the case analysis: the verdict
    about a contact is then a function of the four contacts alone, whatever
    order the caller gives them in (§5.1 picks the order arbitrarily).
    """
    if p[0] != q[0]:
        return p[0] < q[0]
    if p[1] != q[1]:
        return p[1] < q[1]
    if p[2] != q[2]:
        return p[2] < q[2]
    if n[0] != m[0]:
        return n[0] < m[0]
    if n[1] != m[1]:
        return n[1] < m[1]
    if n[2] != m[2]:
        return n[2] < m[2]
    return slot < other_slot


@kernel
def canonical_positions(p0, n0, s0, p1, n1, s1, p2, n2, s2):
    """The positions (0, 1, 2) of three contacts sorted by ``precedes`` (a sorting network)."""
    x, y, z = 0, 1, 2
    px, nx, sx, py, ny, sy, pz, nz, sz = p0, n0, s0, p1, n1, s1, p2, n2, s2
    if precedes(py, ny, sy, px, nx, sx):
        x, y = y, x
        px, nx, sx, py, ny, sy = py, ny, sy, px, nx, sx
    if precedes(pz, nz, sz, py, ny, sy):
        y, z = z, y
        py, ny, sy, pz, nz, sz = pz, nz, sz, py, ny, sy
    if precedes(py, ny, sy, px, nx, sx):
        x, y = y, x
    return x, y, z


@kernel
def pick(position, set0, set1, set2):
    """set0, set1 or set2 by position 0, 1, 2."""
    if position == 0:
        return set0
    if position == 1:
        return set1
    return set2


@kernel
def fan_sides(m, fan, sign):
    """(above, below): both boundary vectors of ``fan`` strictly above (below) the plane of normal m.

    A set that is not a FAN has no vectors: (True, True).
    """
    kind, _, a, b, _ = fan
    if kind != FAN:
        return True, True
    side_a, side_b = dot(m, a), dot(m, b)
    return side_a > sign and side_b > sign, side_a < -sign and side_b < -sign


@kernel
def plane_splits_fans(plane, other0, other1, sign):
    """§5.1, one PLANE set: the other sets' fan vectors lie on both sides of it (or on it: a tie).

    ZERO sets add nothing; with no fan at all only the plane remains: no span.
    """
    m = plane[1]
    above0, below0 = fan_sides(m, other0, sign)
    above1, below1 = fan_sides(m, other1, sign)
    return not ((above0 and above1) or (below0 and below1))


@hot
def torque_sets_span(set0, set1, set2, p0, n0, s0, p1, n1, s1, p2, n2, s2, sign):
    """Do three torque sets positively span R^3 (paper §5.1)? Ties pass.

    Parameters
    ----------
    set0, set1, set2 : torque sets
        Of the three contacts other than the origin, in ascending slot order.
    p0, n0, s0, p1, n1, s1, p2, n2, s2 : vector, vector, int
        Those contacts, for their canonical order (``canonical_positions``):
        the case analysis, whose rounding depends on the order of the sets,
        takes them in that order.
    """
    plane0, plane1, plane2 = set0[0] == PLANE, set1[0] == PLANE, set2[0] == PLANE
    n_plane = int(plane0) + int(plane1) + int(plane2)
    n_zero = int(set0[0] == ZERO) + int(set1[0] == ZERO) + int(set2[0] == ZERO)
    if n_plane >= 2:
        # §5.1: two planes span R^3 iff their normals are not parallel;
        # parallel normals (collinear contacts) are a tie: pass.
        return True
    if n_plane == 1:
        if plane0:
            return plane_splits_fans(set0, set1, set2, sign)
        if plane1:
            return plane_splits_fans(set1, set0, set2, sign)
        return plane_splits_fans(set2, set0, set1, sign)
    if n_zero >= 2:
        # Not in the paper (repeated contacts): one fan spans at most a half
        # plane, no fan only {0}.
        return False
    if n_zero == 0:
        tied, separated = separating_plane(set0, set1, set2, sign)
        if not tied:
            return not separated
    positions = canonical_positions(p0, n0, s0, p1, n1, s1, p2, n2, s2)
    first = pick(positions[0], set0, set1, set2)
    second = pick(positions[1], set0, set1, set2)
    third = pick(positions[2], set0, set1, set2)
    if n_zero == 1:
        # One ZERO set: the other two fans must span R^3 by themselves (Prop. 3.2).
        if first[0] == ZERO:
            first, second = second, third
        elif second[0] == ZERO:
            second = third
        return four_vectors_span(first[2], first[3], second[2], second[3], sign)
    return three_fans_span(first[2], first[3], second[2], second[3], third[2], third[3], sign)


@hot
def torque_test_passes(origin, p0, n0, s0, p1, n1, s1, p2, n2, s2, cos_theta, sin_theta, sign, coincident):
    """Test 2 + k: with the origin at contact k, may the other three torque sets span R^3?

    Parameters
    ----------
    origin : vector
        Position of contact k.
    p0, n0, s0, p1, n1, s1, p2, n2, s2 : vector, vector, int
        The other three contacts (position, unit inward normal, slot), in
        ascending slot order.
    cos_theta, sin_theta : float
        Of the friction cone half angle theta.
    sign, coincident : float
        Tolerances (``filter_tolerances``).

    Returns
    -------
    bool
        False: the grasp is certainly not force closure.
    """
    r0, r1, r2 = difference(p0, origin), difference(p1, origin), difference(p2, origin)
    rr0, rr1, rr2 = dot(r0, r0), dot(r1, r1), dot(r2, r2)
    longest = max(max(rr0, rr1), rr2)
    four = (origin, p0, p1, p2)  # the grasp size is order free
    set0 = torque_set(r0, rr0, lever_arm_is_zero(rr0, longest, four, coincident), n0, cos_theta, sin_theta, sign)
    set1 = torque_set(r1, rr1, lever_arm_is_zero(rr1, longest, four, coincident), n1, cos_theta, sin_theta, sign)
    set2 = torque_set(r2, rr2, lever_arm_is_zero(rr2, longest, four, coincident), n2, cos_theta, sin_theta, sign)
    return torque_sets_span(set0, set1, set2, p0, n0, s0, p1, n1, s1, p2, n2, s2, sign)


@hot
def contacts_about(k, p, n):
    """Contact k's position, then the other three contacts (position, normal, slot) in ascending slot order."""
    if k == 0:
        return p[0], p[1], n[1], 1, p[2], n[2], 2, p[3], n[3], 3
    if k == 1:
        return p[1], p[0], n[0], 0, p[2], n[2], 2, p[3], n[3], 3
    if k == 2:
        return p[2], p[0], n[0], 0, p[1], n[1], 1, p[3], n[3], 3
    return p[3], p[0], n[0], 0, p[1], n[1], 1, p[2], n[2], 2


@hot
def torque_tests_code(p, n, cos_theta, sin_theta, sign, coincident):
    """0 when the four torque tests pass, else 2 + the first origin contact whose test fails.

    p, n : 4-tuples of vectors (positions, unit normals).
    """
    for k in range(FINGERS):
        origin, p0, n0, s0, p1, n1, s1, p2, n2, s2 = contacts_about(k, p, n)
        if not torque_test_passes(origin, p0, n0, s0, p1, n1, s1, p2, n2, s2, cos_theta, sin_theta, sign, coincident):
            return FIRST_TORQUE_TEST + k
    return PASSED


@kernel
def torque_test_about(k, p, n, cos_theta, sin_theta, sign, coincident):
    """Test 2 + k on its own (``five_test_outcomes``): True when it passes."""
    origin, p0, n0, s0, p1, n1, s1, p2, n2, s2 = contacts_about(k, p, n)
    return torque_test_passes(origin, p0, n0, s0, p1, n1, s1, p2, n2, s2, cos_theta, sin_theta, sign, coincident)


# --------------------------------------------------------------------------
# one grasp: the five tests in the paper's order (§3.1)
# --------------------------------------------------------------------------


@kernel
def filter_constants(theta, sign, parallel, coincident):
    """What the tests need of theta and the tolerances, computed once per chunk.

    Returns (circle, member, parallel_squared, cos_theta, sin_theta, sign,
    coincident): the force test's cap levels sin(theta) + sign and
    sin(theta) + sign / 2 and parallel^2 (``force_test_passes``), then what
    the torque tests take (``torque_test_passes``).
    """
    sin_theta = math.sin(theta)
    return sin_theta + sign, sin_theta + 0.5 * sign, parallel * parallel, math.cos(theta), sin_theta, sign, coincident


@hot
def reason_of_contacts(p, n, constants):
    """The reason code of one grasp (module docstring); the first failing test decides.

    p, n : 4-tuples of vectors (positions, unit normals); constants : ``filter_constants``.
    """
    circle, member, parallel_squared, cos_theta, sin_theta, sign, coincident = constants
    if not force_test_passes(n[0], n[1], n[2], n[3], circle, member, parallel_squared):
        return REJECTED_BY_FORCE
    return torque_tests_code(p, n, cos_theta, sin_theta, sign, coincident)

@kernel
def grasp_from_arrays(points, normals):
    """One grasp's (4, 3) arrays as 4-tuples of vectors, normals made unit (n / sqrt(n . n))."""
    p = (row(points, 0), row(points, 1), row(points, 2), row(points, 3))
    n = (unit(row(normals, 0)), unit(row(normals, 1)), unit(row(normals, 2)), unit(row(normals, 3)))
    return p, n


@kernel
def check_grasp_arrays(points, normals):
    """Raise ValueError unless points, normals are (4, 3) with non-zero normals."""
    if points.shape[0] != FINGERS or points.shape[1] != 3 or normals.shape[0] != FINGERS or normals.shape[1] != 3:
        raise ValueError("points and normals must have shape (4, 3)")
    for i in range(FINGERS):
        if dot(row(normals, i), row(normals, i)) == 0.0:
            raise ValueError("normals must be non-zero vectors (found a zero normal)")


@kernel
def reason_of_grasp(points, normals, theta, sign, parallel, coincident):
    """The reason code of one grasp: 0 passed, 1 force test, 2 + c torque test about contact c.

    Parameters
    ----------
    points : (4, 3) float64
        Contact positions.
    normals : (4, 3) float64
        Inward normals, any positive length (normalised here).
    theta : float
        Friction cone half angle, radians, in (0, pi/2).
    sign, parallel, coincident : float
        ``filter_tolerances()``.

    Returns
    -------
    int
    """
    check_grasp_arrays(points, normals)
    # One grasp is a batch of one: the per-grasp code is compiled once, in reasons_of_grasps.
    batch_points = np.ascontiguousarray(points).reshape((1, FINGERS, 3))
    batch_normals = np.ascontiguousarray(normals).reshape((1, FINGERS, 3))
    return reasons_of_grasps(batch_points, batch_normals, theta, sign, parallel, coincident)[0]


@kernel
def five_test_outcomes(points, normals, theta, sign, parallel, coincident):
    """All five outcomes of one grasp, no early exit (for ``graspscan check``).

    Same parameters as ``reason_of_grasp``. Returns a 5-tuple of bool: the
    force test, then the torque tests about contacts 0..3; True is "passes".
    """
    check_grasp_arrays(points, normals)
    p, n = grasp_from_arrays(points, normals)
    circle, member, parallel_squared, cos_theta, sin_theta, _, _ = filter_constants(theta, sign, parallel, coincident)
    force = force_test_passes(n[0], n[1], n[2], n[3], circle, member, parallel_squared)
    return (
        force,
        torque_test_about(0, p, n, cos_theta, sin_theta, sign, coincident),
        torque_test_about(1, p, n, cos_theta, sin_theta, sign, coincident),
        torque_test_about(2, p, n, cos_theta, sin_theta, sign, coincident),
        torque_test_about(3, p, n, cos_theta, sin_theta, sign, coincident),
    )


@kernel
def reasons_of_grasps(points, normals, theta, sign, parallel, coincident):
    """Reason codes of K grasps given by their contacts (already gathered).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Contact positions and inward normals (any positive length,
        normalised here as the numpy filter normalises them).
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
        per contact, as the numpy filter normalises them).
    start, stop : int
        0 <= start <= stop <= C(n, 4).
    theta : float
        Friction cone half angle, radians, in (0, pi/2).
    sign, parallel, coincident : float
        ``filter_tolerances()``.

    Returns
    -------
    (stop - start,) int8
        0 passed, 1 force test, 2 + c torque test about contact c.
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
    return reasons_of_rank_sequence(points, normals, ranks, 0, ranks.shape[0], theta, sign, parallel, coincident)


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
        kept_count += reasons[g] == PASSED
    combinations = np.empty((kept_count, FINGERS), dtype=np.int64)
    ranks = np.empty(kept_count, dtype=np.int64)
    kept, rejected_force = 0, 0
    if stop > start:
        n = points.shape[0]
        i, j, k, l = combination_from_rank(start, n)
        for g in range(reasons.shape[0]):
            if reasons[g] == PASSED:
                combinations[kept, 0], combinations[kept, 1] = i, j
                combinations[kept, 2], combinations[kept, 3] = k, l
                ranks[kept] = start + g
                kept += 1
            elif reasons[g] == REJECTED_BY_FORCE:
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
        kept_count += reasons[g] == PASSED
    combinations = np.empty((kept_count, FINGERS), dtype=np.int64)
    kept_ranks = np.empty(kept_count, dtype=np.int64)
    kept, rejected_force = 0, 0
    for g in range(reasons.shape[0]):
        if reasons[g] == PASSED:
            i, j, k, l = combination_from_rank(ranks[g], n)
            combinations[kept, 0], combinations[kept, 1], combinations[kept, 2], combinations[kept, 3] = i, j, k, l
            kept_ranks[kept] = ranks[g]
            kept += 1
        elif reasons[g] == REJECTED_BY_FORCE:
            rejected_force += 1
    return combinations, kept_ranks, rejected_force, reasons.shape[0] - kept - rejected_force
