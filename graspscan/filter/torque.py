"""Torque-space positive span: tests 2 to 5 of the paper's necessary condition.

Paper §3.1: put the origin at contact ``k``; the torque sets ``T_i`` of the
other three contacts must positively span R^3, or the grasp is certainly not
force closure. This module builds the torque sets (paper §5) and decides the
spanning question twice:

* ``torque_test_reference`` follows §5.1 and §5.2 case by case for one grasp,
  readable first;
* ``torque_test`` / ``torque_tests`` decide the same predicate for a batch
  ``(K, 4, 3)`` with no Python loop over grasps, by an equivalent formulation
  (a separating plane through two generators, below).

Conventions
-----------
Normals are unit and point INTO the object. The friction cone of contact i is
``F_i = {f : f.n_i >= |f| cos(theta)}`` with ``theta = arctan(mu)`` (the
paper's "theta = tan(mu)" is a typo). About origin ``p_k`` contact i has lever
arm ``r_i = p_i - p_k`` and torque set ``T_i = {r_i x f : f in F_i}``, which
lies in the plane ``P_i`` perpendicular to ``r_i``. ``T_i`` is one of (§5):

ZERO
    ``|r_i| <= tol_filter.coincident * size``: a repeated contact, ``T_i = {0}``.
    The grasp *size* is the largest distance between two of its four
    contacts. ``tol_filter.coincident`` is 0: only an exactly repeated contact. A
    short lever arm still has a fan or plane of torque *directions*, and a
    grasp may need it: two pinches 1e-10 wide balance each other's small
    torques with it, and a certificate proves some such grasps force closure.
PLANE
    The line through ``r_i`` meets the interior of ``F_i``:
    ``|r_hat . n| > cos(theta)``, i.e. ``r_i`` *or* ``-r_i`` is inside the
    cone (the paper only names ``r_i``). When the line only touches the cone
    the set is an open half plane plus {0}; it, and every lever arm within
    ``tol_filter.sign`` of touching (``|r_hat . n| >= cos(theta) - tol_filter.sign``), is
    taken as the whole plane: a superset, so the test stays sound.
FAN
    Otherwise: the positive span of two boundary torques, an angle < pi.

Tie policy
----------
A dot or triple product of unit vectors whose magnitude is at most
``tol_filter.sign`` is a tie: the vector lies on the plane (the product is taken as
0). Every tie is resolved towards "passes": at each decision of the case
analysis a tie counts for the outcome "the sets span". On exactly degenerate
input (collinear or coplanar contacts, repeated contacts, axis-aligned
normals...: the products that vanish do so together, up to rounding) this is
the robust predicate: reject iff some direction ``v`` has ``v . g > 0`` for
every fan boundary vector ``g`` and lies along the normal of the plane set
if there is one -- so a half space (§5.1.1), two coplanar fans whose union
spans their plane (§5.1.2), two parallel planes, a boundary vector on a plane
set all pass, while a repeated or collinear boundary vector (no resolution
of which makes the sets span) does not save a grasp. On NEARLY degenerate
input (e.g. three contacts collinear to 1e-8) some of the products that
vanish together in the limit fall below ``tol_filter.sign`` and others not; the
case analysis then passes some grasps whose sets do not span (specificity
lost, not soundness) and may reject sets that span by a margin of order
``tol_filter.sign`` (far below what ``tol_exact.margin`` calls force closure). Both
implementations take exactly the same decisions there too.

Contact order
-------------
§5.1 picks the order of the three sets arbitrarily, and in exact
arithmetic the verdict does not depend on it; in floating point, near ties
(nearly collinear contacts) it did. Both implementations therefore take the
three contacts other than the origin in one canonical order, lexicographic
in ``(x, y, z, nx, ny, nz)`` (``_lex_ranks``), so that the torque test about
a contact is a function of the four contacts alone: the same verdict, with
the same rounding, whatever order the caller gives. The batch
code builds each set as before (a set depends on its own contact only) and
reorders the three sets only for the grasps that go through the case
analysis (``_fans_in_canonical_order``); its 20-sign decision for the other
grasps is symmetric in the sets.

Batch formulation
-----------------
Where none of the 20 triple products of the six boundary vectors is a tie,
the three fans fail to span iff some plane through two boundary vectors has
the other four strictly on one side: the 3 planes of the fans and the 12
through vectors of two fans, decided from those 20 signs. The few grasps with
a tie, or with a ZERO set, go through a vectorised copy of the reference's
case analysis (``_batch_fans_rejects``), so that a tie is resolved as the
reference resolves it. With one plane set the test is that plane's; with two
the sets pass.

Deviations from the paper (each also marked where it happens)
--------------------------------------------------------------
* §5: a plane set whenever the LINE through ``r_i`` meets ``int(F_i)``.
* §5, fan construction: the paper assumes ``p.n > 0``. When ``p.n < 0`` the
  circle on the plane Pi belongs to ``-F``; its tangent points are the
  negatives of the boundary forces (the torques flip sign). When ``p.n = 0``
  Pi passes through the origin and the construction collapses; the limit
  (every length divided by ``|p.n|``) is used.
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
  ``ri(-T3)``) is then contained in case 2 (that edge's facet meets
  ``-T3``).
* §5.2.1: the rule that orders the four hull vectors swaps p and q: the
  order of ``p_1, p_2`` follows ``t^p`` (the side of the q's), and the order
  of ``q_1, q_2`` follows ``t^q``. Checked against brute force in the tests.
* Figure 6 caption vs §4.2 text (force cones, not this module) and the
  ``n_f`` typo of Figure 8 do not matter here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from itertools import combinations

import numpy as np

from ..constants import tol_filter
from ..errors import InvalidInputError
from ..validation import check_friction_angle, check_grasps

__all__ = [
    "TorqueSet",
    "TorqueSetKind",
    "check_friction_angle",
    "grasp_size",
    "torque_fans_from_contacts",
    "torque_set_reference",
    "torque_sets_span_reference",
    "torque_test",
    "torque_test_reference",
    "torque_tests",
]

# A grasp passes every torque test: the code returned by ``torque_tests``.
ALL_TORQUE_TESTS_PASS = 0
# The paper numbers the torque tests 2..5 (§3.1); test ``2 + k`` puts the
# origin at contact k.
FIRST_TORQUE_TEST = 2
N_CONTACTS = 4


class TorqueSetKind(IntEnum):
    """Shape of a torque set ``T_i`` (paper §5)."""

    ZERO = 0
    PLANE = 1
    FAN = 2


@dataclass(frozen=True)
class TorqueSet:
    """The torque set of one contact about an origin (paper §5).

    Attributes
    ----------
    kind : TorqueSetKind
    axis : (3,) float
        Unit ``r_hat``: the set lies in ``P = {tau : tau . axis = 0}``.
        Zero for a ZERO set.
    boundary : (2, 3) float, or (0, 3) unless kind is FAN
        Unit boundary torques; the fan is their positive span. Ordered so
        that ``boundary[0] x boundary[1]`` points along ``axis``.
    """

    kind: TorqueSetKind
    axis: np.ndarray
    boundary: np.ndarray


# --------------------------------------------------------------------------
# validation and shared small pieces


def _check_origin(k) -> int:
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
        raise InvalidInputError(f"k (origin contact index) must be an integer, got {k!r}")
    if not 0 <= int(k) < N_CONTACTS:
        raise InvalidInputError(f"k (origin contact index) must be in 0..3, got {k!r}")
    return int(k)


def _other_contacts(k: int) -> tuple[int, int, int]:
    return tuple(i for i in range(N_CONTACTS) if i != k)


def _dot3(a, b):
    """``a . b`` written out, so that one grasp and a batch round identically.

    ``a``, ``b``: three floats, or three (M,) arrays (accumulated in place).
    """
    total = a[0] * b[0]
    total += a[1] * b[1]
    total += a[2] * b[2]
    return total


def _cross3(a, b) -> tuple:
    """``a x b`` as a tuple of three components (floats, or arrays in a batch)."""
    c0 = a[1] * b[2]
    c0 -= a[2] * b[1]
    c1 = a[2] * b[0]
    c1 -= a[0] * b[2]
    c2 = a[0] * b[1]
    c2 -= a[1] * b[0]
    return (c0, c1, c2)


def _scaled(a, s) -> tuple:
    return (a[0] * s, a[1] * s, a[2] * s)


def _as_vector(a) -> tuple:
    """A (3,) array as a tuple of Python floats: the same IEEE arithmetic, faster."""
    return tuple(float(c) for c in a)


def _triple(x, y, z) -> float:
    """``det(x, y, z) = (x x y) . z``."""
    return _dot3(_cross3(x, y), z)


def _sign(value: float) -> int:
    """-1, 0 or +1; a magnitude at most ``tol_filter.sign`` is a tie (0)."""
    if value > tol_filter.sign:
        return 1
    if value < -tol_filter.sign:
        return -1
    return 0


def _orient(x, y, z) -> int:
    """Side of ``z`` relative to the plane of ``x, y`` (normal ``x x y``), with ties."""
    return _sign(_triple(x, y, z))


def _size_squared(points) -> float:
    """Squared grasp size: the largest squared distance between two contacts.

    points : (4, 3) float
    """
    best = 0.0
    for i, j in combinations(range(N_CONTACTS), 2):
        d = points[j] - points[i]
        best = max(best, _dot3(d, d))
    return best


def grasp_size(points) -> float:
    """Largest distance between two of the four contacts of one grasp.

    points : (4, 3) float
    """
    p = np.asarray(points, dtype=np.float64)
    if p.shape != (N_CONTACTS, 3):
        raise InvalidInputError(f"points must have shape (4, 3), got {p.shape}")
    return math.sqrt(_size_squared(p))


# --------------------------------------------------------------------------
# reference: the torque set of one contact, paper §5


def torque_set_reference(position, normal, theta: float, size: float) -> TorqueSet:
    """Torque set of one contact about the origin, built the paper's way (§5).

    Parameters
    ----------
    position : (3,) float
        Lever arm ``r = p_i - p_k`` (the contact relative to the origin).
    normal : (3,) float
        Unit inward normal ``n_i``.
    theta : float
        Friction cone half angle, radians.
    size : float
        Grasp size (``grasp_size``), the scale for a repeated contact.

    Returns
    -------
    TorqueSet
    """
    r = np.asarray(position, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    theta = check_friction_angle(theta)
    # The kind is decided by the same expressions, in the same order, as in
    # the batch code (``_fan_data``), so both round alike.
    rr = _dot3(r, r)
    if rr <= tol_filter.coincident**2 * (size * size):
        return TorqueSet(TorqueSetKind.ZERO, np.zeros(3), np.zeros((0, 3)))
    r_hat = r * (1.0 / math.sqrt(rr))
    if abs(_dot3(r_hat, n)) >= math.cos(theta) - tol_filter.sign:
        # The line through r meets int(F) (or touches F: a half plane, taken whole).
        return TorqueSet(TorqueSetKind.PLANE, r_hat, np.zeros((0, 3)))

    # §5, Figure 8b: the planes through the origin that contain r and touch
    # the cone F touch it along the boundary forces f_a, f_b; their torques
    # r x f_a, r x f_b bound the fan.
    h = _dot3(r, n)  # signed distance of the plane Pi (normal n) from the origin
    tan_theta = math.tan(theta)
    if h != 0.0:
        point_b = h * n  # B: the cone axis meets Pi
        point_a = r  # A: the line through r meets Pi (r . n = h)
        ab = point_a - point_b
        ab_length = math.sqrt(_dot3(ab, ab))
        # Radius of the circle F n Pi. The paper writes tan(theta) (p . n),
        # assuming p . n > 0; for p . n < 0 the circle belongs to -F and
        # its radius is tan(theta) |p . n|.
        radius = tan_theta * abs(h)
        phi = math.acos(radius / ab_length)  # angle at B between BA and a tangent point
        u = ab / ab_length
        v = np.array(_cross3(n, u))
        tangent_points = [
            point_b + radius * (math.cos(phi) * u + s * math.sin(phi) * v) for s in (1.0, -1.0)
        ]
        # For p . n < 0 the tangent points lie on -F: the forces are their negatives.
        forces = [math.copysign(1.0, h) * g for g in tangent_points]
    else:
        # r _|_ n: Pi passes through the origin and the construction collapses.
        # Divided by |h|, the tangent points tend to n +/- tan(theta) (n x r_hat).
        v = np.array(_cross3(n, r_hat))
        forces = [n + s * tan_theta * v for s in (1.0, -1.0)]
    torques = [np.array(_cross3(r, f)) for f in forces]
    boundary = np.array([t / math.sqrt(_dot3(t, t)) for t in torques])
    if _triple(boundary[0], boundary[1], r_hat) < 0.0:
        boundary = boundary[::-1].copy()  # one order in both implementations: a x b along +r_hat
    return TorqueSet(TorqueSetKind.FAN, r_hat, boundary)


# --------------------------------------------------------------------------
# reference: do three torque sets positively span R^3?  Paper §5.1, §5.2


def _common_normal(vectors):
    """Unit normal of the plane of (nearly) coplanar vectors; None if all parallel."""
    best, best_norm = None, tol_filter.sign
    for x, y in combinations(vectors, 2):
        c = _cross3(x, y)
        norm = math.sqrt(_dot3(c, c))
        if norm > best_norm:
            best, best_norm = _scaled(c, 1.0 / norm), norm
    return best


def _coplanar_vectors_span(vectors, normal) -> bool:
    """Is 0 in the convex hull of coplanar unit vectors (the 2-D question)?

    ``normal`` is the unit normal of their plane, or None when they are all
    parallel. 0 is outside the hull iff one vector has every other one
    strictly counterclockwise of it (about ``normal``) or along it.
    """
    if normal is None:
        return any(_dot3(x, y) < 0.0 for x, y in combinations(vectors, 2))
    for i, a in enumerate(vectors):
        if all(
            j == i
            or _orient(a, c, normal) > 0
            or (_orient(a, c, normal) == 0 and _dot3(a, c) > 0.0)
            for j, c in enumerate(vectors)
        ):
            return False
    return True


def _coplanar_wedge(vectors, normal):
    """The two extreme vectors of coplanar vectors lying in an open half plane.

    Either is None when no vector qualifies (only with inconsistent ties).
    """
    first = last = None
    for i, a in enumerate(vectors):
        others = [c for j, c in enumerate(vectors) if j != i]
        sides = [_orient(a, c, normal) for c in others]
        along = [_dot3(a, c) > 0.0 for c in others]  # used where the side is a tie
        if all(side > 0 or (side == 0 and same) for side, same in zip(sides, along)):
            first = a  # every other vector counterclockwise of a
        if all(side < 0 or (side == 0 and same) for side, same in zip(sides, along)):
            last = a  # every other vector clockwise of a
    return first, last


def _is_coplanar(w) -> bool:
    """Every triple of the four vectors is a tie: they lie in one plane."""
    return all(_orient(*(w[j] for j in range(4) if j != i)) == 0 for i in range(4))


def _four_vectors_span(w) -> bool:
    """Do four unit vectors positively span R^3, ties resolved towards yes?

    Proposition 3.2: they span iff the negative of one of them lies in the
    pyramid of the other three (§4.3 gives the pyramid test: facets oriented
    so that the third vector is on their positive side). With the tie policy
    the pyramid is closed, so this answers "is 0 in their convex hull".
    When every triple is a tie the four vectors are coplanar and the question
    is the 2-D one.
    """
    degenerate = 0
    for i in range(4):
        a, b, c = (w[j] for j in range(4) if j != i)
        sigma = _orient(a, b, c)
        if sigma == 0:  # a, b, c coplanar: no pyramid to test -w_i against
            degenerate += 1
            continue
        neg = _scaled(w[i], -1.0)
        if all(sigma * _orient(x, y, neg) >= 0 for x, y in ((a, b), (b, c), (c, a))):
            return True
    if degenerate < 4:
        return False
    return _coplanar_vectors_span(w, _common_normal(w))


def _pyramid_sequence(p1, p2, q1, q2) -> list:
    """Boundary vectors of the pyramid Psi(P u Q) in order (paper §5.2).

    P = fan(p1, p2), Q = fan(q1, q2), and 0 is not in the hull of the four.
    Consecutive vectors ``v_i, v_{i+1}`` span a facet whose normal
    ``v_i x v_{i+1}`` points into the pyramid.
    """
    tp = (_orient(p1, p2, q1), _orient(p1, p2, q2))  # sides of q1, q2 w.r.t. P's plane
    tq = (_orient(q1, q2, p1), _orient(q1, q2, p2))  # sides of p1, p2 w.r.t. Q's plane
    p, q = (p1, p2), (q1, q2)
    if tp[0] == tp[1] and tq[0] == tq[1]:
        # §5.2.1: the hull is P then Q. Deviation: the paper takes the order of
        # p from t^q and of q from t^p; the facet (p_k, p_l) needs the q's on
        # its positive side, so its order follows t^p (and Q's follows t^q).
        first = (p1, p2) if tp[0] > 0 else (p2, p1)
        second = (q1, q2) if tq[0] > 0 else (q2, q1)
        return [*first, *second]
    if tp[0] != tp[1] and tq[0] != tq[1]:
        # §5.2.2: the fans cross; the hull interleaves them, q_m on the
        # negative side of P's plane (t^p_m = -1) or q_n on its positive side.
        m, n = (0, 1) if (tp[0] == -1 or tp[1] == 1) else (1, 0)
        return [p1, q[m], p2, q[n]]
    if tp[0] == tp[1]:
        # §5.2.3: both q's on one side of P, the p's on both sides of Q: one q
        # lies inside; keep q_m with t^q_m = -1 (resp. +1), else t^q_m = 0.
        want = -1 if tp[0] > 0 else 1
        m = tq.index(want) if want in tq else tq.index(0)
        return [p1, p2, q[m]] if tp[0] > 0 else [p2, p1, q[m]]
    # §5.2.3, the other way round: one p lies inside.
    want = -1 if tq[0] > 0 else 1
    m = tp.index(want) if want in tp else tp.index(0)
    return [q1, q2, p[m]] if tq[0] > 0 else [q2, q1, p[m]]


def _fan_meets_negative_pyramid(sequence, fan) -> bool:
    """Lemma 5.1: does ``-T3`` meet the (closed) pyramid given by ``sequence``?

    sequence : list of unit vectors, §5.2 order; fan : the two boundary vectors of T3.
    """
    facets = [(sequence[i], sequence[(i + 1) % len(sequence)]) for i in range(len(sequence))]
    # Case 1: the middle vector of -T3 lies in the pyramid.
    middle = tuple(-(x + y) for x, y in zip(fan[0], fan[1]))
    middle = _scaled(middle, 1.0 / math.sqrt(_dot3(middle, middle)))
    if all(_orient(a, b, middle) >= 0 for a, b in facets):
        return True
    # Case 2: -T3 meets a facet B_i, i.e. B_i and T3 positively span R^3.
    # Case 3 (an edge of the pyramid on ri(-T3)) is contained in case 2 once
    # the pyramid is closed: the edge belongs to its two facets.
    return any(_four_vectors_span([a, b, fan[0], fan[1]]) for a, b in facets)


def _three_fans_span(t1, t2, t3) -> bool:
    """§5.1 for three fans; each argument is a fan's two unit boundary vectors."""
    w = [t1[0], t1[1], t2[0], t2[1]]
    # Do T1 and T2 positively span R^3 (Proposition 3.2 on their four
    # boundary vectors)? With ties as zeros this also passes the §5.1.1
    # half-space case (a boundary vector exactly on the other fan's plane,
    # its negative inside that fan) and the §5.1.2 plane case: both are ties
    # that a perturbation can turn into T1, T2 spanning R^3 by themselves.
    if _four_vectors_span(w):
        return True
    if _is_coplanar(w):
        # §5.1.2, fan case: Psi(T1 u T2) is the wedge of their common plane
        # between its two extreme vectors; test it against T3 as two fans.
        normal = _common_normal(w)
        first, last = _coplanar_wedge(w, normal) if normal is not None else (None, None)
        if first is None or last is None:
            return True  # ties that no exact configuration has: pass
        return _four_vectors_span([first, last, t3[0], t3[1]])
    # §5.1.3: Psi(T1 u T2) is a pyramid; §5.2 gives its facets.
    return _fan_meets_negative_pyramid(_pyramid_sequence(*w), t3)


def torque_sets_span_reference(sets) -> bool:
    """Do three torque sets positively span R^3 (paper §5.1)? Ties pass.

    Parameters
    ----------
    sets : sequence of 3 TorqueSet

    Returns
    -------
    bool
        False only when the sets fail to span robustly (module docstring).
    """
    live = [s for s in sets if s.kind is not TorqueSetKind.ZERO]  # {0} adds nothing
    planes = [_as_vector(s.axis) for s in live if s.kind is TorqueSetKind.PLANE]
    fans = [[_as_vector(t) for t in s.boundary] for s in live if s.kind is TorqueSetKind.FAN]
    if len(planes) >= 2:
        # §5.1: two planes span R^3 iff their normals are not parallel. Parallel
        # normals (the same plane: collinear contacts) are a tie: pass.
        return True
    if len(planes) == 1:
        # §5.1: the other sets need vectors strictly on both sides of the
        # plane; a vector on it (a tie) may be on either. With no other
        # vectors (two repeated contacts) only the plane remains: no span.
        m = planes[0]
        sides = [_sign(_dot3(m, t)) for fan in fans for t in fan]
        return not (all(s > 0 for s in sides) or all(s < 0 for s in sides))
    if len(fans) <= 1:
        # Not in the paper (repeated contacts): one fan spans at most a half
        # plane, no fan at all only {0}.
        return False
    if len(fans) == 2:
        # One ZERO set: the two fans must span R^3 by themselves (Prop. 3.2).
        return _four_vectors_span([*fans[0], *fans[1]])
    return _three_fans_span(*fans)


def torque_test_reference(points, normals, theta: float, k: int) -> bool:
    """Torque test about contact ``k`` for ONE grasp, the paper's way (§5, §5.1).

    Parameters
    ----------
    points : (4, 3) float
        Contact positions.
    normals : (4, 3) float
        Inward contact normals (normalised here).
    theta : float
        Friction cone half angle, radians.
    k : int
        Origin contact, 0..3 (paper §3.1 test ``2 + k``).

    Returns
    -------
    bool
        True when the test passes (the torque sets of the other three contacts
        positively span R^3, ties resolved towards passing); False means the
        grasp is certainly not force closure.
    """
    p, n, theta, single = _prepare(points, normals, theta)
    if not single:
        raise InvalidInputError(
            f"torque_test_reference takes one grasp of shape (4, 3), got {np.shape(points)}"
        )
    k = _check_origin(k)
    p = p[0]
    n = _unit_normals(n[0].T.copy()).T
    size = math.sqrt(_size_squared(p))
    # The other three in canonical order (module docstring, "Contact order").
    others = sorted(_other_contacts(k), key=lambda i: (tuple(p[i]) + tuple(n[i]), i))
    sets = [torque_set_reference(p[i] - p[k], n[i], theta, size) for i in others]
    return torque_sets_span_reference(sets)


# --------------------------------------------------------------------------
# batch: the same predicate, vectorised
#
# A vector quantity of a batch of M grasps is a tuple of three contiguous
# (M,) float arrays (components), or a (3, M) array, which indexes alike.

#: Grasps per block in the batch functions: small enough that the few dozen
#: working arrays of a block stay in cache (a speed setting, not a tolerance).
BLOCK_SIZE = 16384
#: ``torque_tests`` lays out this many blocks at a time, and regroups the
#: grasps that survive one origin into full blocks for the next.
CHUNK_BLOCKS = 4
#: size^2 <= 4 max_i |p_i - p_k|^2 (triangle inequality); the extra half
#: keeps rounding on the safe side when ``_zero_sets`` skips the exact test.
_SIZE_BOUND = 4.5


class _Fans:
    """Torque sets of one contact about the origin, for a batch (paper §5).

    zero, plane : (M,) bool -- ZERO and PLANE sets (a FAN otherwise)
    r_hat : 3 x (M,) float -- unit lever arm, the normal of P (garbage if zero)
    a, b : 3 x (M,) float -- unit boundary torques (garbage unless a fan)
    sin_2alpha : (M,) float -- |a x b|, with a x b = sin_2alpha * r_hat
    """

    __slots__ = ("zero", "plane", "r_hat", "a", "b", "sin_2alpha")

    def __init__(self, zero, plane, r_hat, a, b, sin_2alpha):
        self.zero, self.plane, self.r_hat = zero, plane, r_hat
        self.a, self.b, self.sin_2alpha = a, b, sin_2alpha

    def take(self, idx):
        """The same sets for the grasps ``idx`` only."""
        return _Fans(
            self.zero[idx],
            self.plane[idx],
            tuple(c[idx] for c in self.r_hat),
            tuple(c[idx] for c in self.a),
            tuple(c[idx] for c in self.b),
            self.sin_2alpha[idx],
        )


def _fan_data(r, rr, zero, n, cos_theta, sin_theta) -> _Fans:
    """Torque set of one contact about the origin for a batch, the fast way.

    r : 3 x (M,) float -- lever arms (consumed: scaled to unit in place)
    rr : (M,) float -- ``r . r``
    zero : (M,) bool -- ZERO sets (``_zero_sets``)
    n : 3 x (M,) float -- unit normals
    """
    inv = np.sqrt(rr)
    np.divide(1.0, inv, out=inv)
    r_hat = r
    for c in range(3):
        r_hat[c] *= inv
    d = _dot3(r_hat, n)
    abs_d = np.abs(d)
    plane = abs_d >= cos_theta - tol_filter.sign
    plane &= ~zero  # a ZERO set's direction means nothing
    # The projection of F along r_hat onto P is a 2-D cone about the
    # projection x = n - (r_hat . n) r_hat of n, of half angle alpha with
    # sin(alpha) = sin(theta) / |r_hat x n|; the map f -> r x f turns it by
    # 90 degrees about r_hat, so the fan is centred on w = r_hat x n. With
    # s = |w| = |x|:  a, b = cos(alpha) w / s  +/-  sin(alpha) x / s
    #                      = (q w +/- sin(theta) x) / s^2,
    # q = s cos(alpha) = sqrt(cos^2 theta - d^2).
    w = _cross3(r_hat, n)
    inv_s2 = 1.0 / (1.0 - d * d)
    q_scale = np.sqrt((cos_theta - abs_d) * (cos_theta + abs_d)) * inv_s2
    x_scale = sin_theta * inv_s2
    a, b = [], []
    for c in range(3):
        qw = w[c]
        qw *= q_scale
        sx = d * r_hat[c]
        np.subtract(n[c], sx, out=sx)
        sx *= x_scale
        a.append(qw + sx)
        qw -= sx
        b.append(qw)
    # a x b = 2 q sin(theta) / s^2 r_hat = sin(2 alpha) r_hat.
    sin_2alpha = 2.0 * sin_theta * q_scale
    return _Fans(zero, plane, r_hat, tuple(a), tuple(b), sin_2alpha)


def torque_fans_from_contacts(positions, normals, theta: float, sizes):
    """Torque sets of a batch of contacts about the origin, the fast way.

    Parameters
    ----------
    positions : (M, 3) float
        Lever arms ``r = p_i - p_k``.
    normals : (M, 3) float
        Unit inward normals.
    theta : float
        Friction cone half angle, radians.
    sizes : (M,) float
        Grasp sizes (scale of a repeated contact).

    Returns
    -------
    kinds : (M,) int8
        ``TorqueSetKind`` values.
    axes : (M, 3) float
        Unit lever arms (normals of the planes P); zero for ZERO sets.
    boundaries : (M, 2, 3) float
        Unit boundary torques of FAN sets; zero for the other kinds.
    """
    theta = check_friction_angle(theta)
    r = np.array(np.asarray(positions, dtype=np.float64).T, order="C")  # a copy: scaled in place
    n = np.ascontiguousarray(np.asarray(normals, dtype=np.float64).T)
    size = np.asarray(sizes, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        rr = _dot3(r, r)
        zero = rr <= tol_filter.coincident**2 * (size * size)
        fans = _fan_data(r, rr, zero, n, math.cos(theta), math.sin(theta))
    kinds = np.full(size.shape, TorqueSetKind.FAN, dtype=np.int8)
    kinds[fans.plane] = TorqueSetKind.PLANE
    kinds[fans.zero] = TorqueSetKind.ZERO
    axes = np.where(fans.zero, 0.0, np.array(fans.r_hat)).T
    fan = kinds == TorqueSetKind.FAN
    boundaries = np.where(fan, np.array([fans.a, fans.b]), 0.0).transpose(2, 0, 1)
    return kinds, np.ascontiguousarray(axes), np.ascontiguousarray(boundaries)


def _strict_signs(value, limit):
    """int8 -1 / 0 / +1: ``value`` below ``-limit``, a tie, above ``limit``."""
    return (value > limit).view(np.int8) - (value < -limit).view(np.int8)


# The three-fan test below decides 15 candidate separating planes from 20
# distinct triple products of the six boundary vectors g_i^e (fan i = 0, 1, 2;
# e = 0 for a_i, 1 for b_i):
#   ("d", i, j, e) = det(a_i, b_i, g_j^e) = sin(2 alpha_i) (r_hat_i . g_j^e), j != i,
#   ("e", e0, e1, e2) = det(g_0^e0, g_1^e1, g_2^e2).
# A candidate is a list of (sign, quantity): the triple products of its two
# generators with each of the other four are sign * quantity.


def _fan_plane_candidates():
    """The plane P_i of each fan: the quantities (all with sign +1)."""
    return [[("d", i, j, e) for j in range(3) if j != i for e in range(2)] for i in range(3)]


def _cross_plane_candidates():
    """The planes through g_i^ei and g_j^ej, i < j."""
    candidates = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        (l,) = {0, 1, 2} - {i, j}
        for ei in range(2):
            for ej in range(2):
                terms = [
                    # det(g_i^ei, g_j^ej, g_i^other) = +det(a_i, b_i, g_j^ej) iff ei == 1
                    (1 if ei == 1 else -1, ("d", i, j, ej)),
                    # det(g_i^ei, g_j^ej, g_j^other) = +det(a_j, b_j, g_i^ei) iff ej == 0
                    (1 if ej == 0 else -1, ("d", j, i, ei)),
                ]
                for el in range(2):
                    picks = [(i, ei), (j, ej), (l, el)]
                    even = [fan for fan, _ in picks] in ([0, 1, 2], [1, 2, 0], [2, 0, 1])
                    terms.append((1 if even else -1, ("e", *(e for _, e in sorted(picks)))))
                candidates.append(terms)
    return candidates


_FAN_PLANES = _fan_plane_candidates()
_CROSS_PLANES = _cross_plane_candidates()


def _all_strict(terms):
    """(M,) bool: four int8 signs all +1 or all -1 (no tie)."""
    total = terms[0] + terms[1]
    for t in terms[2:]:
        total += t
    return np.abs(total) == len(terms)


def _fan_plane_signs(fans):
    """Signs of the ("d", i, j, e) products, and the fan-plane candidates.

    fans : list of three _Fans over the same M grasps

    Returns
    -------
    signs : dict of (M,) int8 -- -1, 0 (a tie) or +1 per quantity. For a
        PLANE set i the sign is that of r_hat_i . g_j^e (its normal), with
        the tie tolerance on that dot product of unit vectors.
    plane_hits : list of three (M,) bool -- every boundary vector of the other
        two sets strictly on one side of P_i. Where set i is a PLANE and the
        others fans this is exactly the §5.1 plane test.
    """
    signs = {}
    for i in range(3):
        limit = np.where(fans[i].plane, tol_filter.sign, tol_filter.sign / fans[i].sin_2alpha)
        for j in range(3):
            if j != i:
                for e, g in enumerate((fans[j].a, fans[j].b)):
                    signs["d", i, j, e] = _strict_signs(_dot3(fans[i].r_hat, g), limit)
    plane_hits = [_all_strict([signs[key] for key in keys]) for keys in _FAN_PLANES]
    return signs, plane_hits


def _cross_plane_rejects(gens, signs):
    """The 12 candidates through boundary vectors of two different fans.

    gens : list of three (a, b) pairs of 3 x (M,) float
    signs : dict of (M,) int8 from ``_fan_plane_signs``; completed here

    Returns
    -------
    reject : (M,) bool -- one of the 12 planes separates
    tied : (M,) bool -- some of the 20 triple products is a tie
    """
    for e0 in range(2):
        for e1 in range(2):
            c01 = _cross3(gens[0][e0], gens[1][e1])
            for e2 in range(2):
                signs["e", e0, e1, e2] = _strict_signs(_dot3(c01, gens[2][e2]), tol_filter.sign)
    values = list(signs.values())
    product = values[0] * values[1]
    for v in values[2:]:
        product *= v
    tied = product == 0
    negated = {}
    reject = None
    for terms in _CROSS_PLANES:
        row = []
        for sign, key in terms:
            if sign < 0:
                if key not in negated:
                    negated[key] = -signs[key]
                row.append(negated[key])
            else:
                row.append(signs[key])
        hit = _all_strict(row)
        reject = hit if reject is None else (reject | hit)
    return reject, tied


# --------------------------------------------------------------------------
# batch: the reference's case analysis (§5.1, §5.2), vectorised, for the few
# grasps where some triple product is a tie. With a tie the separating-plane
# formulation and the case analysis can resolve it differently (a near-
# degenerate grasp can have some of the products that vanish together in
# the exact limit above tol_filter.sign and others below), so these grasps are
# decided exactly as the reference decides them: the same questions on the
# same products, one mask per branch. Each function mirrors the scalar one
# above of the same name without ``_batch``.


def _select(mask, x, y) -> tuple:
    """Per grasp, vector ``x`` where ``mask`` else ``y``."""
    return tuple(np.where(mask, xc, yc) for xc, yc in zip(x, y))


def _batch_orient(x, y, z):
    return _strict_signs(_triple(x, y, z), tol_filter.sign)


def _batch_common_normal(vectors):
    """Unit normal of the best-conditioned pair, and where one exists."""
    best = tuple(np.zeros(vectors[0][0].shape) for _ in range(3))
    best_norm = np.full(vectors[0][0].shape, tol_filter.sign)
    for x, y in combinations(vectors, 2):
        c = _cross3(x, y)
        norm = np.sqrt(_dot3(c, c))
        better = norm > best_norm
        best = _select(better, _scaled(c, 1.0 / norm), best)
        best_norm = np.where(better, norm, best_norm)
    return best, best_norm > tol_filter.sign


def _batch_coplanar_vectors_span(vectors, normal, found):
    some_opposite = np.zeros(found.shape, dtype=bool)
    for x, y in combinations(vectors, 2):
        some_opposite |= _dot3(x, y) < 0.0
    outside = np.zeros(found.shape, dtype=bool)
    for i, a in enumerate(vectors):
        extreme = np.ones(found.shape, dtype=bool)
        for j, c in enumerate(vectors):
            if j != i:
                side = _batch_orient(a, c, normal)
                extreme &= (side > 0) | ((side == 0) & (_dot3(a, c) > 0.0))
        outside |= extreme
    return np.where(found, ~outside, some_opposite)


def _batch_coplanar_wedge(vectors, normal):
    """(first, last, found): the extreme vectors, where both exist."""
    first, last = vectors[0], vectors[0]
    has_first = np.zeros(vectors[0][0].shape, dtype=bool)
    has_last = has_first.copy()
    for i, a in enumerate(vectors):
        is_first = np.ones(has_first.shape, dtype=bool)
        is_last = is_first.copy()
        for j, c in enumerate(vectors):
            if j != i:
                side = _batch_orient(a, c, normal)
                along = (side == 0) & (_dot3(a, c) > 0.0)
                is_first &= (side > 0) | along
                is_last &= (side < 0) | along
        first, last = _select(is_first, a, first), _select(is_last, a, last)
        has_first |= is_first
        has_last |= is_last
    return first, last, has_first & has_last


def _batch_is_coplanar(w):
    flat = np.ones(w[0][0].shape, dtype=bool)
    for i in range(4):
        flat &= _batch_orient(*(w[j] for j in range(4) if j != i)) == 0
    return flat


def _batch_four_vectors_span(w):
    spans = np.zeros(w[0][0].shape, dtype=bool)
    degenerate = np.zeros(w[0][0].shape, dtype=np.int8)
    for i in range(4):
        a, b, c = (w[j] for j in range(4) if j != i)
        sigma = _batch_orient(a, b, c)
        neg = _scaled(w[i], -1.0)
        inside = sigma != 0
        for x, y in ((a, b), (b, c), (c, a)):
            inside &= sigma * _batch_orient(x, y, neg) >= 0
        spans |= inside
        degenerate += sigma == 0
    flat = np.flatnonzero((degenerate == 4) & ~spans)
    if flat.size:
        sub = [tuple(c[flat] for c in v) for v in w]
        normal, found = _batch_common_normal(sub)
        spans[flat] = _batch_coplanar_vectors_span(sub, normal, found)
    return spans


def _batch_pyramid_sequence(p1, p2, q1, q2):
    """(v0, v1, v2, v3, four): the §5.2 sequence; v3 is used where ``four``."""
    tp = (_batch_orient(p1, p2, q1), _batch_orient(p1, p2, q2))
    tq = (_batch_orient(q1, q2, p1), _batch_orient(q1, q2, p2))

    def first_index(t, want):  # index of want in t, else of 0 (as tuple.index)
        return np.where(t[0] == want, 0, np.where(t[1] == want, 1, np.where(t[0] == 0, 0, 1)))

    def pick(index, pair):
        return _select(index == 0, pair[0], pair[1])

    same_p, same_q = tp[0] == tp[1], tq[0] == tq[1]
    # §5.2.1 (with the order of p following t^p, of q following t^q)
    up_p, up_q = tp[0] > 0, tq[0] > 0
    s1 = [_select(up_p, p1, p2), _select(up_p, p2, p1), _select(up_q, q1, q2), _select(up_q, q2, q1)]
    # §5.2.2
    m = np.where((tp[0] == -1) | (tp[1] == 1), 0, 1)
    s2 = [p1, pick(m, (q1, q2)), p2, pick(1 - m, (q1, q2))]
    # §5.2.3, t^p equal: keep one q
    q_kept = pick(first_index(tq, np.where(up_p, -1, 1)), (q1, q2))
    s3 = [_select(up_p, p1, p2), _select(up_p, p2, p1), q_kept]
    # §5.2.3, t^q equal: keep one p
    p_kept = pick(first_index(tp, np.where(up_q, -1, 1)), (p1, p2))
    s4 = [_select(up_q, q1, q2), _select(up_q, q2, q1), p_kept]
    case1, case2 = same_p & same_q, ~same_p & ~same_q
    four = case1 | case2
    three = np.where(same_p, 0, 1)  # which 3-vector case applies where not four
    sequence = []
    for slot in range(3):
        three_vec = _select(three == 0, s3[slot], s4[slot])
        sequence.append(_select(case1, s1[slot], _select(case2, s2[slot], three_vec)))
    sequence.append(_select(case1, s1[3], s2[3]))
    return (*sequence, four)


def _batch_fan_meets_negative_pyramid(sequence, e, f):
    v0, v1, v2, v3, four = sequence
    facets = [(v0, v1), (v1, v2), (v2, _select(four, v3, v0)), (v3, v0)]
    in_use = [None, None, None, four]  # the fourth facet exists for four vectors only
    middle = tuple(-(x + y) for x, y in zip(e, f))
    middle = _scaled(middle, 1.0 / np.sqrt(_dot3(middle, middle)))
    inside = np.ones(four.shape, dtype=bool)
    meets = np.zeros(four.shape, dtype=bool)
    for (a, b), use in zip(facets, in_use):
        side_ok = _batch_orient(a, b, middle) >= 0
        crossing = _batch_four_vectors_span([a, b, e, f])
        if use is not None:
            side_ok |= ~use
            crossing &= use
        inside &= side_ok
        meets |= crossing
    return inside | meets


def _batch_three_fans_span(t1, t2, t3):
    w = [t1[0], t1[1], t2[0], t2[1]]
    spans = _batch_four_vectors_span(w)
    coplanar = _batch_is_coplanar(w) & ~spans
    idx = np.flatnonzero(coplanar)
    if idx.size:
        sub = [tuple(c[idx] for c in v) for v in w]
        e, f = (tuple(c[idx] for c in v) for v in t3)
        normal, found = _batch_common_normal(sub)
        first, last, has_both = _batch_coplanar_wedge(sub, normal)
        # Without a normal or both extremes the ties are inconsistent: pass.
        spans[idx] = ~(found & has_both) | _batch_four_vectors_span([first, last, e, f])
    idx = np.flatnonzero(~spans & ~coplanar)
    if idx.size:
        sub = [tuple(c[idx] for c in v) for v in w]
        e, f = (tuple(c[idx] for c in v) for v in t3)
        spans[idx] = _batch_fan_meets_negative_pyramid(_batch_pyramid_sequence(*sub), e, f)
    return spans


def _batch_fans_rejects(fans):
    """The reference's verdict for grasps without a PLANE set (§5.1), vectorised.

    fans : list of three _Fans (ZERO allowed) over the same M grasps
    """
    n_zero = fans[0].zero.view(np.int8) + fans[1].zero.view(np.int8) + fans[2].zero.view(np.int8)
    reject = n_zero >= 2  # one fan or none: no span
    idx = np.flatnonzero(n_zero == 0)
    if idx.size:
        sub = [f.take(idx) for f in fans]
        reject[idx] = ~_batch_three_fans_span(*((f.a, f.b) for f in sub))
    for z in range(3):  # one ZERO set: the other two fans alone, in order
        idx = np.flatnonzero((n_zero == 1) & fans[z].zero)
        if idx.size:
            sub = [fans[i].take(idx) for i in range(3) if i != z]
            reject[idx] = ~_batch_four_vectors_span([sub[0].a, sub[0].b, sub[1].a, sub[1].b])
    return reject


def _special_rejects(fans):
    """Torque test for grasps with a ZERO set (§5.1), small batches.

    fans : list of three _Fans over the same M grasps
    """
    n_plane = fans[0].plane.view(np.int8) + fans[1].plane.view(np.int8) + fans[2].plane.view(np.int8)
    is_fan = [~(f.zero | f.plane) for f in fans]
    reject = np.zeros(n_plane.shape, dtype=bool)  # two or more planes: pass (§5.1, ties)
    # Exactly one plane: reject iff every fan vector is strictly on one side.
    for s in range(3):
        sel = np.flatnonzero((n_plane == 1) & fans[s].plane)
        if not sel.size:
            continue
        axis = tuple(c[sel] for c in fans[s].r_hat)
        above = np.ones(sel.size, dtype=bool)
        below = np.ones(sel.size, dtype=bool)
        for o in range(3):
            if o == s:
                continue
            present = is_fan[o][sel]
            for g in (fans[o].a, fans[o].b):
                side = _dot3(axis, tuple(c[sel] for c in g))
                above &= (side > tol_filter.sign) | ~present
                below &= (side < -tol_filter.sign) | ~present
        reject[sel] = above | below
    sel = np.flatnonzero(n_plane == 0)
    if sel.size:
        reject[sel] = _batch_fans_rejects([f.take(sel) for f in fans])
    return reject


def _zero_sets(pts, k, rr):
    """Which lever arms about contact k are ZERO (a repeated contact).

    pts : (4, 3, M) float; rr : list of three (M,) float, ``|p_i - p_k|^2``.
    The exact test ``rr <= tol_filter.coincident**2 * size**2`` (as in the reference)
    runs only where it can hold: size^2 <= 4 max_i rr_i by the triangle
    inequality.
    """
    longest = np.maximum(rr[0], rr[1])
    np.maximum(longest, rr[2], out=longest)
    longest *= _SIZE_BOUND * tol_filter.coincident**2
    maybe = (rr[0] <= longest) | (rr[1] <= longest) | (rr[2] <= longest)
    zero = [np.zeros(longest.shape, dtype=bool) for _ in range(3)]
    idx = np.flatnonzero(maybe)
    if idx.size:
        limit = _zero_limit(pts[:, :, idx])
        for j in range(3):
            zero[j][idx] = rr[j][idx] <= limit
    return zero


def _origin_rejects(pts, nrm, k, cos_theta, sin_theta, ranks):
    """Torque test about contact k for a batch: True where it fails.

    pts, nrm : (4, 3, M) float (component-major); ranks : (4, M) (``_lex_ranks``)

    Three fans, no tie: a separating plane through two boundary vectors (the
    planes of the fans, then the 12 planes through vectors of two fans), a
    decision symmetric in the three sets. Grasps with a PLANE or ZERO set, or
    with a tie, are decided again by the case analysis, which depends on the
    order of the sets: it gets them in the canonical order.
    """
    others = _other_contacts(k)
    arms = [[pts[i, c] - pts[k, c] for c in range(3)] for i in others]
    rr = [_dot3(r, r) for r in arms]
    zero = _zero_sets(pts, k, rr)
    fans = [
        _fan_data(arms[j], rr[j], zero[j], nrm[i], cos_theta, sin_theta) for j, i in enumerate(others)
    ]
    signs, plane_hits = _fan_plane_signs(fans)
    reject = plane_hits[0] | plane_hits[1]
    reject |= plane_hits[2]
    plane = [f.plane for f in fans]
    any_zero = fans[0].zero | fans[1].zero | fans[2].zero
    special = plane[0] | plane[1] | plane[2] | any_zero
    if special.any():
        n_plane = plane[0].view(np.int8) + plane[1].view(np.int8) + plane[2].view(np.int8)
        # Two or more planes pass (§5.1, ties). One plane, two fans: the
        # plane's candidate above is the §5.1 test.
        one_plane = (n_plane == 1) & ~any_zero
        reject &= ~special
        for s in range(3):
            reject |= one_plane & plane[s] & plane_hits[s]
        redo = np.flatnonzero(any_zero & (n_plane <= 1))
        if redo.size:
            reject[redo] = _special_rejects(_fans_in_canonical_order(fans, redo, ranks, others))
    # Three fans: the 12 planes through boundary vectors of two fans. A grasp
    # with a tie among the 20 triple products is decided by the reference's
    # case analysis instead (``_batch_fans_rejects``).
    rest = np.flatnonzero(~special)
    if rest.size:
        gens = [(tuple(c[rest] for c in f.a), tuple(c[rest] for c in f.b)) for f in fans]
        cross_reject, tied = _cross_plane_rejects(gens, {key: v[rest] for key, v in signs.items()})
        reject[rest] |= cross_reject
        redo = rest[tied]
        if redo.size:
            reject[redo] = _batch_fans_rejects(_fans_in_canonical_order(fans, redo, ranks, others))
    return reject


def _prepare(points, normals, theta):
    """Validate like ``check_grasps``, cheaply when the input is good.

    Returns the (K, 4, 3) float64 arrays (normals not yet normalised), the
    validated theta and whether one grasp of shape (4, 3) was given.
    """
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    theta = check_friction_angle(theta)
    single = p.ndim == 2
    if single:
        p, n = p[None], n[None]
    if (
        p.ndim != 3
        or p.shape[1:] != (N_CONTACTS, 3)
        or n.shape != p.shape
        or not (np.isfinite(p).all() and np.isfinite(n).all())
    ):
        check_grasps(points, normals)  # raises the error that names the problem
        raise InvalidInputError("points and normals must be finite arrays of shape (K, 4, 3)")
    return p, n, theta, single


def _layout(p, n, start, stop):
    """Grasps [start, stop) component-major: (4, 3, M) points and unit normals.

    Transposed one block at a time (cache-friendly); the normals are
    normalised by ``_unit_normals``, the rounding ``torque_test_reference``
    uses too.
    """
    m = min(stop, p.shape[0]) - start
    pts = np.empty((N_CONTACTS, 3, m))
    nrm = np.empty((N_CONTACTS, 3, m))
    flat_p, flat_n = pts.reshape(3 * N_CONTACTS, m), nrm.reshape(3 * N_CONTACTS, m)
    for b in range(0, m, BLOCK_SIZE):
        rows = slice(start + b, start + min(b + BLOCK_SIZE, m))
        np.copyto(flat_p[:, b : b + BLOCK_SIZE], p[rows].reshape(-1, 3 * N_CONTACTS).T)
        np.copyto(flat_n[:, b : b + BLOCK_SIZE], n[rows].reshape(-1, 3 * N_CONTACTS).T)
    for i in range(N_CONTACTS):
        _unit_normals(nrm[i])
    return pts, nrm


def _lex_ranks(pts, nrm):
    """Rank of each contact in the lexicographic order of (x, y, z, nx, ny, nz).

    pts, nrm : (4, 3, M) float (normals already unit). Identical contacts are
    ranked by slot (they give identical torque sets, so their order does not
    matter). Returns (4, M) int8, a permutation of 0..3 per grasp: the order
    ``torque_test_reference`` sorts by. Most pairs differ in x; the other keys
    are compared only where x ties.
    """
    m = pts.shape[2]
    ranks = np.zeros((N_CONTACTS, m), dtype=np.int8)
    for i, j in combinations(range(N_CONTACTS), 2):
        before = pts[i, 0] < pts[j, 0]  # contact i sorts before contact j
        tie = np.flatnonzero(pts[i, 0] == pts[j, 0])
        if tie.size:
            less, equal = np.zeros(tie.size, dtype=bool), np.ones(tie.size, dtype=bool)
            for key in (pts[:, 1], pts[:, 2], nrm[:, 0], nrm[:, 1], nrm[:, 2]):
                a, b = key[i, tie], key[j, tie]
                less |= equal & (a < b)
                equal &= a == b
            before[tie] = less | equal  # equal: slot order, i < j
        ranks[j] += before
        ranks[i] += ~before
    return ranks


def _fans_in_canonical_order(fans, idx, ranks, others):
    """The three torque sets of the grasps ``idx``, in canonical order per grasp.

    fans : list of three _Fans over M grasps, for the contacts ``others``
    (ascending); ranks : (4, M) from ``_lex_ranks``. The j-th set returned is
    the one whose contact has the j-th smallest rank among the three: the
    order ``torque_test_reference`` sorts the contacts in.
    """
    sub = [f.take(idx) for f in fans]
    r = [ranks[i, idx] for i in others]
    position = [(r[j] > r[(j + 1) % 3]).view(np.int8) + (r[j] > r[(j + 2) % 3]).view(np.int8) for j in range(3)]

    def pick(place, x0, x1, x2):
        return np.where(position[0] == place, x0, np.where(position[1] == place, x1, x2))

    def pick3(place, v0, v1, v2):
        return tuple(pick(place, v0[c], v1[c], v2[c]) for c in range(3))

    return [
        _Fans(
            pick(place, *(f.zero for f in sub)),
            pick(place, *(f.plane for f in sub)),
            pick3(place, *(f.r_hat for f in sub)),
            pick3(place, *(f.a for f in sub)),
            pick3(place, *(f.b for f in sub)),
            pick(place, *(f.sin_2alpha for f in sub)),
        )
        for place in range(3)
    ]


def _unit_normals(n):
    """Normalise normals in place; n : (3, M) float (or (3,) for one)."""
    length_sq = n[0] * n[0] + n[1] * n[1] + n[2] * n[2]
    if not np.all(length_sq):
        raise InvalidInputError("normals must be non-zero vectors (found a zero normal)")
    n /= np.sqrt(length_sq)
    return n


def _zero_limit(pts):
    """``tol_filter.coincident**2 * size**2`` per grasp; pts : (4, 3, M) float."""
    size_sq = np.zeros(pts.shape[2])
    for i, j in combinations(range(N_CONTACTS), 2):
        d = (pts[j, 0] - pts[i, 0], pts[j, 1] - pts[i, 1], pts[j, 2] - pts[i, 2])
        np.maximum(size_sq, _dot3(d, d), out=size_sq)
    size = np.sqrt(size_sq)  # rounded as ``grasp_size`` in the reference
    return tol_filter.coincident**2 * (size * size)


def torque_test(points, normals, theta: float, k: int):
    """Torque test about contact ``k`` (paper §3.1 test ``2 + k``) for a batch.

    The same predicate as ``torque_test_reference``, vectorised.

    Parameters
    ----------
    points : (K, 4, 3) float
        Contact positions of K grasps.
    normals : (K, 4, 3) float
        Inward contact normals (normalised here).
    theta : float
        Friction cone half angle, radians.
    k : int
        Origin contact, 0..3.

    Returns
    -------
    (K,) bool
        True where the test passes; a 0-d bool for one grasp of shape (4, 3).
    """
    k = _check_origin(k)
    p, n, theta, single = _prepare(points, normals, theta)
    cos_theta, sin_theta = math.cos(theta), math.sin(theta)
    passed = np.empty(p.shape[0], dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for start in range(0, p.shape[0], BLOCK_SIZE):
            bp, bn = _layout(p, n, start, start + BLOCK_SIZE)
            rejected = _origin_rejects(bp, bn, k, cos_theta, sin_theta, _lex_ranks(bp, bn))
            passed[start : start + BLOCK_SIZE] = ~rejected
    return passed[0] if single else passed


def torque_tests(points, normals, theta: float):
    """All four torque tests (paper §3.1 tests 2 to 5) for a batch.

    Origins are tried in the order 0, 1, 2, 3; a grasp rejected about one
    origin is dropped before the next.

    Parameters
    ----------
    points : (K, 4, 3) float
    normals : (K, 4, 3) float
    theta : float
        Friction cone half angle, radians.

    Returns
    -------
    (K,) int8
        0 where all four pass, else ``2 + k`` for the first origin k whose
        test fails (the paper's test number). 0-d for one grasp.
    """
    p, n, theta, single = _prepare(points, normals, theta)
    cos_theta, sin_theta = math.cos(theta), math.sin(theta)
    codes = np.full(p.shape[0], ALL_TORQUE_TESTS_PASS, dtype=np.int8)
    chunk = CHUNK_BLOCKS * BLOCK_SIZE
    with np.errstate(divide="ignore", invalid="ignore"):
        for start in range(0, p.shape[0], chunk):
            cp, cn = _layout(p, n, start, start + chunk)
            ranks = _lex_ranks(cp, cn)
            alive = np.arange(start, start + cp.shape[2])
            for k in range(N_CONTACTS):
                rejected = np.empty(alive.size, dtype=bool)
                for b in range(0, alive.size, BLOCK_SIZE):
                    block = slice(b, b + BLOCK_SIZE)
                    rejected[block] = _origin_rejects(
                        cp[:, :, block], cn[:, :, block], k, cos_theta, sin_theta, ranks[:, block]
                    )
                codes[alive[rejected]] = FIRST_TORQUE_TEST + k
                # Keep the survivors only, packed into full blocks for the next origin.
                kept = ~rejected
                if not kept.any():
                    break
                alive, cp, cn, ranks = alive[kept], cp[:, :, kept], cn[:, :, kept], ranks[:, kept]
    return codes[0] if single else codes
