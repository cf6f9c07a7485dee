"""Torque sets and their case analysis (paper §5, §5.1, §5.2), for tests 2 to 5.

Conventions
-----------
Normals are unit and point INTO the object. The friction cone of contact i is
``F_i = {f : f . n_i >= |f| cos(theta)}`` with ``theta = arctan(mu)``. About
origin ``p_k`` contact i has lever arm ``r_i = p_i - p_k`` and torque set
``T_i = {r_i x f : f in F_i}``, which lies in the plane ``P_i`` perpendicular
to ``r_i``. ``T_i`` is one of (§5):

ZERO
    ``|r_i| <= coincident * size``: a repeated contact, ``T_i = {0}``. The
    grasp *size* is the largest distance between two of its four contacts.
    ``tol_filter.coincident`` is 0: only an exactly repeated contact. A short
    lever arm still has a fan or plane of torque *directions*, and a grasp may
    need it: two pinches 1e-10 wide balance each other's small torques with
    it, and a certificate proves some such grasps force closure.
PLANE
    The line through ``r_i`` meets the interior of ``F_i``:
    ``|r_hat . n| > cos(theta)``, i.e. ``r_i`` *or* ``-r_i`` is inside the cone
    (the paper only names ``r_i``). When the line only touches the cone the set
    is an open half plane plus {0}; it, and every lever arm within ``sign`` of
    touching (``|r_hat . n| >= cos(theta) - sign``), is taken as the whole
    plane: a superset, so the test stays sound.
FAN
    Otherwise: the positive span of two boundary torques, an angle < pi.

A set is a tuple ``(kind, r_hat, a, b, sin_2alpha)``: its kind, the unit lever
arm ``r_hat`` (P's normal), for a FAN its unit boundary torques ``a, b`` (``a x
b`` along ``+r_hat``) and ``sin_2alpha = |a x b|``; unused fields are zero.

Tie policy
----------
A dot or triple product of unit vectors whose magnitude is at most ``sign``
(``tol_filter.sign``) is a tie: the vector lies on the plane. Every tie is
resolved towards "passes": at each decision of the case analysis a tie counts
for the outcome "the sets span". On exactly degenerate input (collinear or
coplanar contacts, repeated contacts, axis-aligned normals...) this is the
robust predicate: reject iff some direction ``v`` has ``v . g > 0`` for every
fan boundary vector ``g`` and lies along the normal of the plane set if there
is one -- so a half space (§5.1.1), two coplanar fans whose union spans their
plane (§5.1.2), two parallel planes, a boundary vector on a plane set all
pass, while a repeated or collinear boundary vector does not save a grasp. On
NEARLY degenerate input (three contacts collinear to 1e-8) some of the
products that vanish together in the limit fall below ``sign`` and others
not; the case analysis then passes some grasps whose sets do not span
(specificity lost, not soundness) and may reject sets that span by a margin of
order ``sign`` (far below what ``tol_exact.margin`` calls force closure).

Deviations from the paper (each also marked where it happens)
--------------------------------------------------------------
* §5: a plane set whenever the LINE through ``r_i`` meets ``int(F_i)``.
* §5, fan construction: the paper assumes ``p . n > 0``. When ``p . n < 0``
  the circle on the plane Pi belongs to ``-F`` (the torques flip sign); when
  ``p . n = 0`` the construction collapses. The closed form of ``torque_set``
  holds for every sign.
* §5.1: ZERO sets (repeated contacts) are not in the paper; they contribute
  nothing. One fan alone, or no torque at all, never spans R^3.
* §5.1, two planes: parallel normals are a tie, so two planes always pass.
* §5.1.2: the paper's criterion for the union of two coplanar fans being the
  whole plane ("each fan has the negatives of the other's boundary vectors
  inside it") is too strict; the correct test is whether 0 is in their 2-D
  convex hull. Under the tie policy that case, and the §5.1.1 half space,
  pass (they are ties: a vector exactly on the other fan's plane).
* §5.1.3, Lemma 5.1: with the tie policy the question is whether ``-T3``
  meets the *closed* pyramid; case 3 (an edge of the pyramid inside
  ``ri(-T3)``) is then contained in case 2 (that edge's facet meets ``-T3``).
* §5.2.1: the rule that orders the four hull vectors swaps p and q: the order
  of ``p_1, p_2`` follows ``t^p`` (the side of the q's), and the order of
  ``q_1, q_2`` follows ``t^q``. Checked against brute force in the tests.
"""

from __future__ import annotations

import math

from ..compiled.marks import kernel
from .vectors import FINGERS, cross, difference, dot, orient, scaled

__all__ = ["FAN", "PLANE", "ZERO", "four_vectors_span", "lever_arm_is_zero", "pyramid_sequence",
           "three_fans_span", "torque_set"]

#: Kinds of torque set (paper §5).
ZERO = 0  # a repeated contact: T = {0}
PLANE = 1  # the line through the lever arm meets the cone: T is the plane P
FAN = 2  # the positive span of two boundary torques

#: size^2 <= 4 max |p_i - p_k|^2 (triangle inequality); the extra half keeps
#: rounding on the safe side when the exact repeated-contact test is skipped.
SIZE_BOUND = 4.5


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


@kernel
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


