"""Tests 2 to 5 of the positive-span filter: the torque space about each contact (paper §3.1, §5.1).

Put the origin at contact ``k``; the torque sets ``T_i`` of the other three
contacts (``torque_sets``) must positively span R^3, or the grasp is
certainly not force closure. Test ``2 + k`` (reason ``Reason.TORQUE_ABOUT_1 +
k``) decides it:

- one PLANE set: the other sets' fan vectors must lie on both sides of it;
  two PLANE sets pass (§5.1); two ZERO sets reject;
- three FANs with no tie among the 20 triple products of their six boundary
  vectors: a separating plane through two boundary vectors decides
  (Proposition 3.3; symmetric in the sets);
- otherwise (a tie, or one ZERO set) the case analysis of §5.1 and §5.2
  (``torque_sets.three_fans_span``), with the sets in a canonical order.

Contact order
-------------
§5.1 picks the order of the three sets arbitrarily, and in exact arithmetic
the verdict does not depend on it; in floating point, near ties (nearly
collinear contacts) it can. The case analysis therefore takes the three
contacts other than the origin in one canonical order, lexicographic in
``(x, y, z, nx, ny, nz)`` (``precedes``), so that the torque test about a
contact is a function of the four contacts alone: the same verdict, with the
same rounding, whatever order the caller gives. Only the reason can change
with the order, and only in which failing torque test is named first.
"""

from __future__ import annotations

from ..codes import Reason
from .torque_sets import FAN, PLANE, ZERO, four_vectors_span, lever_arm_is_zero, three_fans_span, torque_set
from ..compiled.marks import inlined, kernel
from .vectors import FINGERS, difference, dot, orient, strict_sign

__all__ = ["torque_test_about", "torque_tests_code"]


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
# of torque_sets decides, in the canonical order (below).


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


@kernel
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


@inlined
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


@inlined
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


@inlined
def contacts_about(k, p, n):
    """Contact k's position, then the other three contacts (position, normal, slot) in ascending slot order."""
    if k == 0:
        return p[0], p[1], n[1], 1, p[2], n[2], 2, p[3], n[3], 3
    if k == 1:
        return p[1], p[0], n[0], 0, p[2], n[2], 2, p[3], n[3], 3
    if k == 2:
        return p[2], p[0], n[0], 0, p[1], n[1], 1, p[3], n[3], 3
    return p[3], p[0], n[0], 0, p[1], n[1], 1, p[2], n[2], 2


@inlined
def torque_tests_code(p, n, cos_theta, sin_theta, sign, coincident):
    """Reason.PASSED, or Reason.TORQUE_ABOUT_1 + k for the first origin contact k whose test fails.

    p, n : 4-tuples of vectors (positions, unit normals).
    """
    for k in range(FINGERS):
        origin, p0, n0, s0, p1, n1, s1, p2, n2, s2 = contacts_about(k, p, n)
        if not torque_test_passes(origin, p0, n0, s0, p1, n1, s1, p2, n2, s2, cos_theta, sin_theta, sign, coincident):
            return Reason.TORQUE_ABOUT_1 + k
    return Reason.PASSED


@kernel
def torque_test_about(k, p, n, cos_theta, sin_theta, sign, coincident):
    """Test 2 + k on its own (``five_test_outcomes``): True when it passes."""
    origin, p0, n0, s0, p1, n1, s1, p2, n2, s2 = contacts_about(k, p, n)
    return torque_test_passes(origin, p0, n0, s0, p1, n1, s1, p2, n2, s2, cos_theta, sin_theta, sign, coincident)


