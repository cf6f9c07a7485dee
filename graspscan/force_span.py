"""Force-space test of the positive-span filter (paper §3.1 test 1, §4).

Do the four friction cones ``F_i = {f : f.n_i >= |f| cos(theta)}`` positively
span the force space R^3? ``n_i`` are unit inward normals, ``theta =
arctan(mu)`` (§4 writes "theta = tan(mu)": a typo). ``F'_i`` is the cone about
``n_i`` with half angle ``2 theta`` (the enlarged cone of §4.2).

Two implementations of one predicate:

- ``force_test_reference``: one grasp, §4.1 -> §4.2 -> §4.3 case by case;
- ``force_test``: vectorized over (K, 4, 3) chunks, in the dual form below.

What the paper's test decides
-----------------------------
§4.1 passes when ``F1, F2`` span R^3; §4.2 when ``-n3`` lies in
``int Psi(F'1 u F'2)``; §4.3 when ``-n4`` lies in ``int Psi(F'1 u F'2 u F'3)``.
A pass at §4.1 or §4.2 already makes ``Psi(F'1 u F'2 u F'3)`` all of R^3 (an
interior point and its negative are both interior), so the whole test is the
single predicate

    PASS  <=>  -n4 in int Psi(F'1 u F'2 u F'3)
    REJECT <=> some unit v has v.n_i >= sin(2 theta) (i = 1, 2, 3) and v.n4 >= 0

(the second line is the first by cone duality: the dual of ``F'_i`` is
``{v : v.n_i >= |v| sin(2 theta)}``). It is a sound necessary condition: such
a ``v``, turned towards ``n4`` by ``theta`` (or onto ``n4`` if closer), is a
``w`` with ``w.n_i >= sin(theta)`` for all four contacts, and by Proposition
3.3 the four true cones then do not span R^3. It is not exact (see
"relaxation" below). The verdict depends on which contact is fourth, as in
the paper.

Where the paper is wrong or silent (each pinned by tests/test_force_span.py)
---------------------------------------------------------------------------
- Relaxation (§4.2, §4.3): the paper calls "``int(-F3)`` meets
  ``int Psi(F1 u F2)``" *the same as* "``-n3`` in ``int Psi(F'1 u F'2)``". The
  second contains the first (the theta-neighbourhood of ``Psi(F1 u F2)`` lies
  in ``Psi(F'1 u F'2)``) but is strictly larger: the hull of the enlarged caps
  bulges beyond the theta-neighbourhood of the hull. The test stays sound and
  we keep the paper's test.
- §4.2 tangent vectors: neither the text ("rotate ``n1`` about ``r1`` by
  -theta, +theta") nor Figure 6 ("by -2 theta, +2 theta") is right. Vectors in
  the plane normal to ``r1`` are not where the common tangent planes touch
  ``F'1``; a plane through two of them cuts into both cones, so the paper's
  pyramid misses part of the hull, and the printed test rejects some grasps
  whose true cones span R^3 (random grasps show them). The true touching
  generators are ``t = n1 - sin(2 theta) m`` for the tangent-plane normals
  ``m`` (derived in ``_pair_tangent_generators``), and the left plane is the
  plane through ``t1a, t1b`` (as the text says), whose normal is not ``r1``.
- §4.2 pointedness: the pyramid exists only when ``Psi(F'1 u F'2)`` is
  pointed. If ``angle(n1, -n2) < 4 theta`` the enlarged pair spans R^3 and
  everything is inside; if ``n1 = n2`` the region is ``F'1``.
- ``2 theta >= 90 degrees`` (mu >= 1): every enlarged cone is at least a half
  space and every grasp passes.
- §4.3 pointedness: "pair regions plus the pyramid of the axes" is the hull
  only when ``Psi(F'1 u F'2 u F'3)`` is pointed, i.e. when ``n1, n2, n3`` fit
  in a closed cap of angular radius ``90 deg - 2 theta``. Otherwise the three
  enlarged cones span R^3 and every ``-n4`` is inside. (Three side faces of a
  triangular prism: coplanar axes 120 degrees apart, the paper's orientation
  of the axes pyramid is undefined and the printed decomposition leaves out a
  large part of a hull that is all of R^3; the true side cones alone span
  R^3. In the whole test the prism grasp passes at §4.2 first.) When the axes
  are coplanar the axes pyramid has no interior and the pair regions already
  cover its plane. Without this case §4.3 rejects more grasps (about 1.7% of
  random ones at 10 degrees); every one of them that we checked was truly
  non-spanning, but we know no proof that this is always so, so we compute
  the stated predicate.

Tie policy
----------
design.md: "where floating point makes a sign uncertain, it passes". Every
pass condition is evaluated leniently with ``tol.sign``: a cosine is compared
with a threshold minus ``tol.sign``, a dot product with an inward plane
normal counts as inside from ``-tol.sign`` on. Conditions that lead to a pass
when true ("the enlarged pair spans R^3", "the axes do not fit in the cap")
are likewise taken as true within ``tol.sign``. The vectorized dual form
rejects only on a witness with a margin: ``v.n_i >= sin(2 theta) + tol.sign /
2`` and ``v.n4 >= tol.sign / 2``. Two normals whose cross product is at most
``tol.parallel`` are parallel (or antipodal): the tangent planes and circle
intersections between their cones are then too ill-conditioned to use, and
both implementations fall back to a lenient bound. ``2 theta`` counts as 90
degrees when ``sin(2 theta) >= 1 - tol.sign``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constants import tol
from .errors import InvalidInputError

__all__ = ["force_test", "force_test_reference"]

#: Grasps per block in ``force_test``: a speed knob (the per-grasp scalars of
#: one block stay in cache), not a tolerance. Any value gives the same verdicts.
_GRASPS_PER_BLOCK = 16_384


# --------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------


def _check_friction_angle(theta) -> float:
    """Return ``theta`` (radians) as a float; it must be finite, in (0, pi/2)."""
    try:
        value = float(theta)
    except (TypeError, ValueError):
        raise InvalidInputError(f"theta must be a number, got {theta!r}") from None
    if not (math.isfinite(value) and 0.0 < value < math.pi / 2):
        raise InvalidInputError(
            f"theta (friction cone half angle, radians) must be in (0, pi/2), got {theta!r}"
        )
    return value


def _check_normals(normals, grasp_shape: tuple[int, ...]) -> np.ndarray:
    """``normals`` as float64 of shape ``grasp_shape`` + (4, 3), finite; not yet unit."""
    n = np.asarray(normals, dtype=np.float64)
    expected = ("K, " * len(grasp_shape)) + "4, 3"
    if n.ndim != len(grasp_shape) + 2 or n.shape[-2:] != (4, 3):
        raise InvalidInputError(f"normals must have shape ({expected}), got {n.shape}")
    if not np.isfinite(n).all():
        raise InvalidInputError("normals must be finite (found NaN or inf)")
    return n


def _zero_normal_error() -> InvalidInputError:
    return InvalidInputError("normals must be non-zero vectors (found a zero normal)")


@dataclass(frozen=True)
class _EnlargedCones:
    """Trigonometry of the enlarged cones F'_i (half angle 2 theta), §4.2."""

    #: 2 theta, the half angle of F'_i.
    enlarged_half_angle: float
    #: cos(2 theta) and sin(2 theta): the enlarged cones F'_i (and cos(2 theta)
    #: is also the §4.1 bound, two true cones spanning when angle(n1, -n2) < 2
    #: theta). In the dual, v.n_i >= sin(2 theta) is the cap of angular radius
    #: 90 deg - 2 theta.
    cos_enlarged: float
    sin_enlarged: float
    #: cos(4 theta): two enlarged cones span R^3 when angle(n1, -n2) < 4 theta.
    cos_pair_spans: float

    @classmethod
    def about(cls, theta: float) -> _EnlargedCones:
        return cls(2 * theta, math.cos(2 * theta), math.sin(2 * theta), math.cos(4 * theta))

    @property
    def are_half_spaces(self) -> bool:
        """2 theta >= 90 deg (mu >= 1) within tol.sign: every grasp passes."""
        return self.cos_enlarged <= 0.0 or self.sin_enlarged >= 1.0 - tol.sign


# --------------------------------------------------------------------------
# the reference: one grasp, section by section
# --------------------------------------------------------------------------


def force_test_reference(normals, theta: float) -> bool:
    """The paper's force-space test (§3.1 test 1, §4) on one grasp.

    Parameters
    ----------
    normals : (4, 3) float
        Inward contact normals n1..n4 (any positive length; normalised here).
    theta : float
        Friction cone half angle in radians, ``arctan(mu)``, in (0, pi/2).

    Returns
    -------
    bool
        True: passes (the four cones may positively span R^3). False: the four
        friction cones certainly do not positively span R^3, so the grasp is
        not force closure.
    """
    n = _check_normals(normals, ())
    length = np.sqrt((n * n).sum(axis=-1))
    if (length == 0.0).any():
        raise _zero_normal_error()
    n1, n2, n3, n4 = n / length[:, None]
    cones = _EnlargedCones.about(_check_friction_angle(theta))

    # Paper silent: with 2 theta >= 90 deg every F'_i is at least a half space.
    if cones.are_half_spaces:
        return True
    # §4.1: F1 and F2 alone span R^3 iff angle(n1, -n2) < 2 theta.
    if _cones_span(n1, n2, cones.cos_enlarged):
        return True
    # §4.2: F1, F2, F3 span (relaxed) iff -n3 in int Psi(F'1 u F'2).
    if _in_enlarged_pair_hull(-n3, n1, n2, cones):
        return True
    # §4.3: all four span (relaxed) iff -n4 in int Psi(F'1 u F'2 u F'3).
    return _in_enlarged_triple_hull(-n4, n1, n2, n3, cones)


def _cones_span(na: np.ndarray, nb: np.ndarray, cos_sum_of_half_angles: float) -> bool:
    """Two circular cones about the unit axes na, nb positively span R^3 (§4.1).

    They do iff one meets the negative of the other, i.e. iff angle(na, -nb)
    is less than the sum of their half angles. Lenient: within tol.sign it spans.
    """
    return float(-na @ nb) > cos_sum_of_half_angles - tol.sign


def _in_cone(x: np.ndarray, axis: np.ndarray, cos_half_angle: float) -> bool:
    """x in the interior of the circular cone about the unit ``axis`` (lenient)."""
    return float(x @ axis) > cos_half_angle - tol.sign


def _in_enlarged_pair_hull(x, na, nb, cones: _EnlargedCones) -> bool:
    """The unit vector x lies in int Psi(F'a u F'b) (§4.2), leniently.

    Parameters
    ----------
    x, na, nb : (3,) float
        Unit vectors; na, nb are the cone axes.
    cones : _EnlargedCones
    """
    # Paper silent: the pyramid exists only if Psi(F'a u F'b) is pointed. If
    # angle(na, -nb) < 4 theta the enlarged pair spans R^3: everything is inside.
    if _cones_span(na, nb, cones.cos_pair_spans):
        return True
    # §4.2 areas 1) and 2): int F'a, int F'b.
    if _in_cone(x, na, cones.cos_enlarged) or _in_cone(x, nb, cones.cos_enlarged):
        return True
    axis_normal = np.cross(na, nb)
    sin_between = math.sqrt(float(axis_normal @ axis_normal))
    if sin_between <= tol.parallel:
        # Paper silent: parallel axes, the hull is F'a itself. Within
        # tol.parallel of parallel (not antipodal: that case spans, above), the
        # tangent planes are ill-conditioned; take the circular cone about
        # na + nb that encloses both cones, a superset of the hull (lenient).
        middle = (na + nb) / np.linalg.norm(na + nb)
        half_between = 0.5 * math.atan2(sin_between, float(na @ nb))
        return _in_cone(x, middle, math.cos(cones.enlarged_half_angle + half_between))
    # §4.2 area 3): the four-sided pyramid between the cones.
    planes = _pair_pyramid_planes(na, nb, axis_normal / sin_between, cones.sin_enlarged)
    return bool((planes @ x > -tol.sign).all())


def _pair_tangent_generators(na, nb, unit_axis_normal, sin_enlarged: float):
    """Where the two planes tangent to both F'a and F'b touch the cones (§4.2).

    Derivation (the paper's "rotate n1 about r1" is not it, see the module
    docstring). A plane through the origin with unit normal m is tangent to
    F'a, with F'a on its positive side, iff m.na = sin(2 theta); tangent to
    both iff also m.nb = sin(2 theta). Such m is symmetric in na, nb:
    m = a u + b e with u = (na + nb)/|na + nb|, e = na x nb / |na x nb|,
    a = sin(2 theta) / (u.na), b = +-sqrt(1 - a^2) (real because the pair is
    pointed: u.na = cos(angle(na, nb)/2) >= sin(2 theta)). The plane touches
    F'a along the generator of F'a nearest to it, na - sin(2 theta) m (unit
    after dividing by cos(2 theta)).

    Parameters
    ----------
    na, nb : (3,) float
        Unit axes of a pointed, non-parallel pair.
    unit_axis_normal : (3,) float
        na x nb normalised.
    sin_enlarged : float
        sin(2 theta).

    Returns
    -------
    upper, lower : (3,) float
        Unit normals of the upper and lower tangent planes (the pair on their
        positive side).
    t1a, t1b, t2a, t2b : (3,) float
        Unit generators: t1a, t2b on the upper plane, t1b, t2a on the lower
        one (the paper's naming: upper normal ~ t2b x t1a, lower ~ t1b x t2a);
        t1* on F'a, t2* on F'b.
    """
    middle = na + nb
    cos_half_between = 0.5 * math.sqrt(float(middle @ middle))
    middle = middle / (2.0 * cos_half_between)
    a = sin_enlarged / cos_half_between
    b = math.sqrt(max(1.0 - a * a, 0.0))
    upper = a * middle + b * unit_axis_normal
    lower = a * middle - b * unit_axis_normal
    cos_enlarged = math.sqrt(1.0 - sin_enlarged * sin_enlarged)
    t1a = (na - sin_enlarged * upper) / cos_enlarged
    t2b = (nb - sin_enlarged * upper) / cos_enlarged
    t1b = (na - sin_enlarged * lower) / cos_enlarged
    t2a = (nb - sin_enlarged * lower) / cos_enlarged
    return upper, lower, t1a, t1b, t2a, t2b


def _pair_pyramid_planes(na, nb, unit_axis_normal, sin_enlarged: float) -> np.ndarray:
    """Inward unit normals (4, 3) of the §4.2 pyramid: upper, lower, left, right.

    The pyramid is the cone spanned by the four touching generators. The left
    (right) plane is the plane through t1a, t1b (t2a, t2b), as the paper's
    text says; its normal lies in the plane of na, nb but is not the paper's
    r1 (r2), because the touching generators lean away from the other cone.
    Every normal is oriented towards na + nb, which lies inside the pyramid.
    With F'a and F'b the pyramid covers int Psi(F'a u F'b) exactly: beyond
    the left plane the hull is bounded by the arc of F'a between t1a and t1b,
    so that part of the hull lies in F'a.
    """
    upper, lower, t1a, t1b, t2a, t2b = _pair_tangent_generators(na, nb, unit_axis_normal, sin_enlarged)
    middle = na + nb
    planes = [upper, lower]
    for first, second in ((t1a, t1b), (t2a, t2b)):
        side = np.cross(first, second)
        side = side / np.linalg.norm(side)
        planes.append(side if side @ middle > 0.0 else -side)
    return np.array(planes)


def _in_enlarged_triple_hull(x, n1, n2, n3, cones: _EnlargedCones) -> bool:
    """The unit vector x lies in int Psi(F'1 u F'2 u F'3) (§4.3), leniently.

    Parameters
    ----------
    x, n1, n2, n3 : (3,) float
        Unit vectors; n1, n2, n3 are the cone axes.
    cones : _EnlargedCones
    """
    # §4.3: the three pair regions, each by the §4.2 method.
    for na, nb in ((n1, n2), (n2, n3), (n1, n3)):
        if _in_enlarged_pair_hull(x, na, nb, cones):
            return True
    # Paper silent: pair regions plus the axes pyramid make up the hull only
    # when it is pointed, i.e. when the axes fit in a cap of angular radius
    # 90 deg - 2 theta (cosine sin(2 theta)). Otherwise the three enlarged
    # cones span R^3 and x is inside.
    if not _axes_fit_in_cap(n1, n2, n3, cones.sin_enlarged):
        return True
    return _in_axes_pyramid(x, n1, n2, n3)


def _axes_fit_in_cap(n1, n2, n3, cos_radius: float) -> bool:
    """n1, n2, n3 lie in a closed spherical cap of angular radius arccos(cos_radius).

    The smallest cap holding three points has two of them on a diameter (it
    is centred at their midpoint) or all three on its boundary (the
    circumscribed cap). Each candidate centre, with the radius reaching the
    farthest of the three points, is a cap that holds them, and the smallest
    such cap is among the candidates, so the best candidate decides (no
    "does it hold the third point" test, which would tie on repeated axes).
    Lenient: within tol.sign of the radius the axes do not fit (then the three
    enlarged cones span R^3 and the grasp passes).

    Parameters
    ----------
    n1, n2, n3 : (3,) float
        Unit vectors.
    cos_radius : float
        Cosine of the cap's angular radius, in (0, 1).
    """
    best_cos = -1.0
    for a, b, c in ((n1, n2, n3), (n2, n3, n1), (n1, n3, n2)):
        middle = a + b
        length = math.sqrt(float(middle @ middle))
        if length > 0.0:  # a, b not antipodal
            best_cos = max(best_cos, min(0.5 * length, float(middle @ c) / length))
    # The circumscribed cap: its centre is normal to the plane through the
    # three points, (n2 - n1) x (n3 - n1); radius at most 90 deg.
    centre = np.cross(n2 - n1, n3 - n1)
    length = math.sqrt(float(centre @ centre))
    if length > 0.0:  # zero only when two points coincide: a pair cap holds all
        best_cos = max(best_cos, abs(float(centre @ n1)) / length)
    return best_cos > cos_radius + tol.sign


def _in_axes_pyramid(x, n1, n2, n3) -> bool:
    """x in the pyramid (triangular cone) spanned by the axes n1, n2, n3 (§4.3).

    §4.3 orders the axes so that the facet normal of (n1, n2) has a positive
    dot product with n3, i.e. by the sign of det(n1, n2, n3). When the axes are
    coplanar (|det| <= tol.sign) the pyramid has no interior: it is a planar
    wedge, inside the pair regions that were already tested, so it adds
    nothing. The facet normals need not be unit: the tolerance only matters
    on the facets, which lie inside the pair regions too.
    """
    facet_12, facet_23, facet_31 = np.cross(n1, n2), np.cross(n2, n3), np.cross(n3, n1)
    orientation = float(facet_12 @ n3)
    if abs(orientation) <= tol.sign:
        return False
    sign = 1.0 if orientation > 0.0 else -1.0  # order (n1, n2, n3) or (n2, n1, n3)
    return all(sign * float(facet @ x) > -tol.sign for facet in (facet_12, facet_23, facet_31))


# --------------------------------------------------------------------------
# the vectorized test
# --------------------------------------------------------------------------


def force_test(normals, theta: float) -> np.ndarray:
    """The paper's force-space test (§3.1 test 1, §4), vectorized.

    Gives exactly ``force_test_reference``'s verdict, by the dual form of the
    module docstring: a grasp is rejected iff some unit v lies in the caps
    C_i = {v.n_i >= sin(2 theta) + tol.sign} (i = 1, 2, 3) with v.n4 > 0 (by
    a margin, see the tie policy). The largest v.n4 over C_1 n C_2 n C_3 is
    reached at n4 itself, at the point of a circle dC_i nearest n4, or at an
    intersection point of two circles dC_i, dC_j; those candidates decide.
    Grasps decided by the cheap tests on the Gram matrix alone leave the
    working arrays before the candidates are computed.

    Parameters
    ----------
    normals : (K, 4, 3) float
        Inward contact normals of K grasps (any positive length; normalised).
    theta : float
        Friction cone half angle in radians, ``arctan(mu)``, in (0, pi/2).

    Returns
    -------
    (K,) bool
        True where a grasp passes (its four cones may positively span R^3);
        False where its friction cones certainly do not positively span R^3.
    """
    n = _check_normals(normals, (0,))
    cones = _EnlargedCones.about(_check_friction_angle(theta))
    passes = np.ones(n.shape[0], dtype=bool)
    for start in range(0, n.shape[0], _GRASPS_PER_BLOCK):
        block = n[start : start + _GRASPS_PER_BLOCK]
        if cones.are_half_spaces:
            _unit_components(block)  # still reject zero normals
            continue
        passes[start : start + block.shape[0]] = _force_test_block(block, cones)
    return passes


def _unit_components(block: np.ndarray) -> np.ndarray:
    """(4, 3, B) contiguous unit normals of a (B, 4, 3) block: [contact, axis, grasp]."""
    comp = np.ascontiguousarray(block.transpose(1, 2, 0))
    squared_length = (comp * comp).sum(axis=1)
    if not (squared_length > 0.0).all():
        raise _zero_normal_error()
    comp /= np.sqrt(squared_length)[:, None, :]
    return comp


def _force_test_block(block: np.ndarray, cones: _EnlargedCones) -> np.ndarray:
    """``force_test`` on one block of normals (B, 4, 3); returns (B,) bool."""
    comp = _unit_components(block)
    x, y, z = comp[:, 0], comp[:, 1], comp[:, 2]  # each (4, B)

    def dot(i, j):
        return x[i] * x[j] + y[i] * y[j] + z[i] * z[j]

    c12, c13, c23 = dot(0, 1), dot(0, 2), dot(1, 2)
    c14, c24, c34 = dot(0, 3), dot(1, 3), dot(2, 3)
    # Candidates are built on the circles v.n_i = cap; a candidate is a witness
    # when it lies in every cap to within half the margin, v.n_i >= member,
    # and has v.n4 >= toward_n4. The half margin keeps a candidate built on
    # dC_i inside C_k when n_k repeats n_i (then it lies exactly on dC_k, and
    # rounding must not throw it out); ties still pass, being tol.sign / 2
    # outside every witness.
    cap = cones.sin_enlarged + tol.sign
    member = cones.sin_enlarged + 0.5 * tol.sign
    toward_n4 = 0.5 * tol.sign

    # Cheap passes. An enlarged pair among n1..n3 spans R^3, so nothing is
    # left for a witness: C_i n C_j is empty. Or -n4 in int F'_i: then every
    # v in C_i has v.n4 < 0. (Same lenient thresholds as the reference.)
    pair_spans = cones.cos_pair_spans - tol.sign
    in_enlarged = cones.cos_enlarged - tol.sign
    decided_pass = (
        (-c12 > pair_spans) | (-c13 > pair_spans) | (-c23 > pair_spans)
        | (-c14 > in_enlarged) | (-c24 > in_enlarged) | (-c34 > in_enlarged)
    )
    # Cheap witnesses: n4 itself, or one of the axes n1..n3.
    decided_reject = ~decided_pass & (
        ((c14 >= member) & (c24 >= member) & (c34 >= member))
        | ((c12 >= member) & (c13 >= member) & (c14 >= toward_n4))
        | ((c12 >= member) & (c23 >= member) & (c24 >= toward_n4))
        | ((c13 >= member) & (c23 >= member) & (c34 >= toward_n4))
    )
    passes = ~decided_reject
    open_ = np.flatnonzero(~(decided_pass | decided_reject))
    if open_.size == 0:
        return passes

    # Working arrays: only the grasps still open.
    x, y, z = x[:, open_], y[:, open_], z[:, open_]
    c12, c13, c23, c14, c24, c34 = (c[open_] for c in (c12, c13, c23, c14, c24, c34))

    def cross(i, j):
        return y[i] * z[j] - z[i] * y[j], z[i] * x[j] - x[i] * z[j], x[i] * y[j] - y[i] * x[j]

    def dot_with(w, k):
        return w[0] * x[k] + w[1] * y[k] + w[2] * z[k]

    w12, w13, w23 = cross(0, 1), cross(0, 2), cross(1, 2)
    d123 = dot_with(w12, 2)  # det(n1, n2, n3)
    found = np.zeros(open_.size, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        # Intersection points of two circles dC_i, dC_j (i, j in 1..3, k the
        # third): v = A (n_i + n_j) +- B (n_i x n_j), A = cap / (1 + c_ij),
        # B^2 = (1 + c_ij - 2 cap^2) / ((1 + c_ij) |n_i x n_j|^2). Skipped for a
        # (near) parallel pair, where they are ill-conditioned (lenient).
        for w, c_ij, ck_sum, c4_sum, det_k, det_4 in (
            (w12, c12, c13 + c23, c14 + c24, d123, dot_with(w12, 3)),
            (w13, c13, c12 + c23, c14 + c34, -d123, dot_with(w13, 3)),
            (w23, c23, c12 + c13, c24 + c34, d123, dot_with(w23, 3)),
        ):
            sin_squared = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]  # |n_i x n_j|^2
            one_plus = 1.0 + c_ij
            a = cap / one_plus
            b = np.sqrt((one_plus - 2.0 * cap * cap) / (one_plus * sin_squared))
            usable = sin_squared > tol.parallel * tol.parallel  # NaN b (no crossing) fails below
            centre_k, centre_4 = a * ck_sum, a * c4_sum
            spread_k, spread_4 = b * det_k, b * det_4
            found |= usable & (
                ((centre_k + spread_k >= member) & (centre_4 + spread_4 >= toward_n4))
                | ((centre_k - spread_k >= member) & (centre_4 - spread_4 >= toward_n4))
            )
        # The point of dC_i nearest n4: p = cap n_i + g (n4 - c_i4 n_i) / r_i,
        # g = sqrt(1 - cap^2), r_i = sqrt(1 - c_i4^2); p.n4 = cap c_i4 + g r_i.
        # It matters only when n4 is outside C_i (c_i4 < cap) and p.n4 > 0;
        # there r_i >= min(cap, g). Where r_i -> 0 (n4 near -n_i) the p.n4
        # test fails, whatever the division gives.
        g = math.sqrt(1.0 - cap * cap)
        for c_i4, c_ij, c_j4, c_ik, c_k4 in (
            (c14, c12, c24, c13, c34),
            (c24, c12, c14, c23, c34),
            (c34, c13, c14, c23, c24),
        ):
            r = np.sqrt(1.0 - c_i4 * c_i4)
            found |= (
                (c_i4 < cap)
                & (cap * c_i4 + g * r >= toward_n4)
                & (cap * c_ij + g * (c_j4 - c_i4 * c_ij) / r >= member)
                & (cap * c_ik + g * (c_k4 - c_i4 * c_ik) / r >= member)
            )
    passes[open_[found]] = False
    return passes
