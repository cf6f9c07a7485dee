"""Force-space test of the positive-span filter (paper §3.1 test 1, Proposition 3.3).

Do the four friction cones ``F_i = {f : f.n_i >= |f| cos(theta)}`` positively
span the force space R^3? ``n_i`` are unit inward normals, ``theta =
arctan(mu)`` (§4 writes "theta = tan(mu)": a typo).

The test decided here: Proposition 3.3, exactly
-------------------------------------------------
By cone duality the four cones fail to span R^3 iff some unit ``w`` has
``w.f >= 0`` on all of them, i.e. ``w.n_i >= sin(theta)`` for i = 1..4: ``w``
lies in all four caps ``C_i`` of angular radius ``90 deg - theta`` about the
normals. Such a ``w`` also proves the grasp is not force closure: forces
strictly inside the cones have ``w.f_i > 0``, so they cannot sum to zero.

    REJECT <=> the four caps C_1..C_4 have a common point (with a margin)

The predicate is symmetric in the four contacts, so the verdict does not
depend on their order. Where the caps meet, their intersection is
a convex spherical polygon; it has a vertex (a point on two circles ``dC_i,
dC_j`` inside the other two caps) or it is a whole cap ``C_i``, and then the
centre ``n_i`` is in every cap. So these 4 + 12 candidates decide:

1. two caps are disjoint (``angle(n_i, n_j) > 180 deg - 2 theta``): PASS;
2. a centre ``n_i`` lies in the other three caps: REJECT;
3. a vertex of two circles lies in the other two caps: REJECT;
4. otherwise PASS.

Why not the paper's §4 test
---------------------------
§4.1-4.3 decide a relaxation, ``-n4 in int Psi(F'1 u F'2 u F'3)`` with the
cones ``F'_i`` of half angle ``2 theta``; in dual form "REJECT iff some unit v
has v.n_i >= sin(2 theta) (i = 1, 2, 3) and v.n4 >= 0". It is sound (such a
``v`` turned towards ``n4`` by ``theta`` is a ``w`` above) but it singles out
the fourth contact: on random grasps about 10% of the verdicts change when
another contact is fourth, and its primal (hull) and dual forms tie on
different quantities, so two implementations of it disagree on nearly
coplanar normals (a 5-degree grasp: the sliver axes pyramid of §4.3,
``det(n1, n2, n3) = 1.4e-9``). The exact predicate rejects every grasp the
relaxation rejects (in any order) and more, at about the same cost. The
paper's construction is kept as ``paper_force_test`` (its §4 errata below,
each pinned by tests/test_force_span.py); the filter does not use it.

Two implementations of one predicate
------------------------------------
- ``force_test_reference``: one grasp, steps 1-4 above in a loop;
- ``force_test``: vectorized over (K, 4, 3) chunks, the same steps as masks.

Both compute every quantity that decides (unit normals, Gram entries, cross
products, the candidates' dot products) with the same floating-point
operations in the same order (``_dot``, ``_cross``, ``_unit``), so they take
the same decision on every grasp, ties and near-degenerate input included:
agreement does not rest on tolerances. Reordering the contacts permutes the
candidates without changing how any of them is rounded (``n_j x n_i`` is
exactly ``-(n_i x n_j)``, and both signs of a vertex are tried), so the
verdict is exactly order independent too.

Tie policy
----------
design.md: "where floating point makes a sign uncertain, it passes". The
candidates are built on the circles ``w.n_i = sin(theta) + tol_filter.sign`` and
are a witness only if they lie in every cap ``w.n_i >= sin(theta) +
tol_filter.sign / 2``: a rejected grasp has a direction ``w`` in all four caps by
``tol_filter.sign / 2``, far above the rounding of the candidates (at most about
``3e-16 / tol_filter.parallel``); a grasp whose caps only touch passes. Vertices
of two normals whose cross product is at most ``tol_filter.parallel`` are too
ill-conditioned to build and are skipped (a lenient loss only: if the caps'
common part has no other vertex it holds the centre of one of the two).

Where the paper is wrong or silent in §4 (``paper_force_test``)
--------------------------------------------------------------
- Relaxation (§4.2, §4.3): the paper calls "``int(-F3)`` meets
  ``int Psi(F1 u F2)``" *the same as* "``-n3`` in ``int Psi(F'1 u F'2)``". The
  second contains the first (the theta-neighbourhood of ``Psi(F1 u F2)`` lies
  in ``Psi(F'1 u F'2)``) but is strictly larger: the hull of the enlarged caps
  bulges beyond the theta-neighbourhood of the hull.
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
  space and every grasp passes the paper's test.
- §4.3 pointedness: "pair regions plus the pyramid of the axes" is the hull
  only when ``Psi(F'1 u F'2 u F'3)`` is pointed, i.e. when ``n1, n2, n3`` fit
  in a closed cap of angular radius ``90 deg - 2 theta``. Otherwise the three
  enlarged cones span R^3 and every ``-n4`` is inside. (Three side faces of a
  triangular prism: coplanar axes 120 degrees apart, the paper's orientation
  of the axes pyramid is undefined and the printed decomposition leaves out a
  large part of a hull that is all of R^3.) When the axes are coplanar the
  axes pyramid has no interior and the pair regions already cover its plane.
- Ties in ``paper_force_test`` pass within ``tol_filter.sign``; two normals within
  ``tol_filter.parallel`` of parallel use a lenient enclosing cone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import tol_filter
from ..errors import InvalidInputError

__all__ = ["force_test", "force_test_reference", "paper_force_test"]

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
        """2 theta >= 90 deg (mu >= 1) within tol_filter.sign: every grasp passes."""
        return self.cos_enlarged <= 0.0 or self.sin_enlarged >= 1.0 - tol_filter.sign


# --------------------------------------------------------------------------
# shared arithmetic: one grasp and a batch round identically
# --------------------------------------------------------------------------


def _dot(a, b):
    """``a . b`` of two 3-vectors given as component triples (floats or (B,) arrays)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    """``a x b`` as a component triple; ``_cross(b, a)`` is exactly its negative."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def _unit(v):
    """The unit vector of a component triple (zero length is the caller's error)."""
    length = np.sqrt(_dot(v, v))
    return v[0] / length, v[1] / length, v[2] / length


def _cap_levels(theta: float) -> tuple[float, float]:
    """(circle, member): candidates are built on ``w.n = circle`` and must have ``w.n >= member``."""
    sin_theta = math.sin(theta)
    return sin_theta + tol_filter.sign, sin_theta + 0.5 * tol_filter.sign


_PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def _vertex_parts(c_ij, sin_squared, circle):
    """(A, B) of the two points ``A (n_i + n_j) +- B (n_i x n_j)`` on both circles.

    ``w.n_i = w.n_j = circle`` and ``|w| = 1`` give ``A = circle / (1 + c_ij)``,
    ``B^2 = (1 + c_ij - 2 circle^2) / ((1 + c_ij) |n_i x n_j|^2)``; the
    caller has excluded disjoint caps, so ``1 + c_ij >= 2 circle^2 > 0``.
    """
    one_plus = 1.0 + c_ij
    return circle / one_plus, np.sqrt((one_plus - 2.0 * circle * circle) / (one_plus * sin_squared))


# --------------------------------------------------------------------------
# the reference: one grasp, step by step
# --------------------------------------------------------------------------


def force_test_reference(normals, theta: float) -> bool:
    """The force-space test (§3.1 test 1, Proposition 3.3) on one grasp.

    Parameters
    ----------
    normals : (4, 3) float
        Inward contact normals n1..n4 (any positive length; normalised here).
    theta : float
        Friction cone half angle in radians, ``arctan(mu)``, in (0, pi/2).

    Returns
    -------
    bool
        True: passes (the four cones may positively span R^3). False: a unit
        w has w.n_i > sin(theta) for all four, so the friction cones do not
        positively span R^3 and the grasp is not force closure.
    """
    n = _check_normals(normals, ())
    if not (n * n).sum(axis=-1).all():
        raise _zero_normal_error()
    axes = [_unit(tuple(float(c) for c in row)) for row in n]
    circle, member = _cap_levels(_check_friction_angle(theta))
    gram = [[_dot(a, b) for b in axes] for a in axes]
    # 1. Two disjoint caps have no common point.
    for i, j in _PAIRS:
        if 1.0 + gram[i][j] - 2.0 * circle * circle < 0.0:
            return True
    # 2. A centre n_i inside the other three caps is a witness.
    for i in range(4):
        if all(gram[i][j] >= member for j in range(4) if j != i):
            return False
    # 3. A vertex of two circles inside the other two caps is a witness.
    for i, j in _PAIRS:
        k, l = (m for m in range(4) if m not in (i, j))
        w = _cross(axes[i], axes[j])
        sin_squared = _dot(w, w)
        if not sin_squared > tol_filter.parallel * tol_filter.parallel:
            continue  # (near) parallel pair: vertex too ill-conditioned (lenient)
        a, b = _vertex_parts(gram[i][j], sin_squared, circle)
        centre_k, centre_l = a * (gram[i][k] + gram[j][k]), a * (gram[i][l] + gram[j][l])
        spread_k, spread_l = b * _dot(w, axes[k]), b * _dot(w, axes[l])
        if centre_k + spread_k >= member and centre_l + spread_l >= member:
            return False
        if centre_k - spread_k >= member and centre_l - spread_l >= member:
            return False
    # 4. No common point with a margin: pass.
    return True


# --------------------------------------------------------------------------
# the vectorized test
# --------------------------------------------------------------------------


def force_test(normals, theta: float) -> np.ndarray:
    """The force-space test (§3.1 test 1, Proposition 3.3), vectorized.

    The steps of ``force_test_reference`` as masks, with the same arithmetic,
    so the verdicts are identical. Grasps decided by steps 1 and 2 (the Gram
    matrix alone) leave the working arrays before the vertices are built.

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
    levels = _cap_levels(_check_friction_angle(theta))
    passes = np.ones(n.shape[0], dtype=bool)
    for start in range(0, n.shape[0], _GRASPS_PER_BLOCK):
        block = n[start : start + _GRASPS_PER_BLOCK]
        passes[start : start + block.shape[0]] = _force_test_block(block, *levels)
    return passes


def _unit_components(block: np.ndarray) -> list:
    """Unit normals of a (B, 4, 3) block as 4 component triples of (B,) arrays."""
    comp = np.ascontiguousarray(block.transpose(1, 2, 0))  # [contact, axis, grasp]
    if not (comp * comp).sum(axis=1).all():
        raise _zero_normal_error()
    xyz = (comp[:, 0], comp[:, 1], comp[:, 2])
    comp /= np.sqrt(_dot(xyz, xyz))[:, None, :]  # as ``_unit``
    return [(comp[i, 0], comp[i, 1], comp[i, 2]) for i in range(4)]


def _force_test_block(block: np.ndarray, circle: float, member: float) -> np.ndarray:
    """``force_test`` on one block of normals (B, 4, 3); returns (B,) bool."""
    axes = _unit_components(block)
    gram = {(i, j): _dot(axes[i], axes[j]) for i, j in _PAIRS}
    for i, j in _PAIRS:
        gram[j, i] = gram[i, j]
    # 1. two disjoint caps: pass.  2. a centre in the other three caps: reject.
    disjoint = np.zeros(block.shape[0], dtype=bool)
    for pair in _PAIRS:
        disjoint |= 1.0 + gram[pair] - 2.0 * circle * circle < 0.0
    centre = np.zeros(block.shape[0], dtype=bool)
    for i in range(4):
        inside = [gram[i, j] >= member for j in range(4) if j != i]
        centre |= inside[0] & inside[1] & inside[2]
    passes = disjoint | ~centre
    open_ = np.flatnonzero(~(disjoint | centre))
    if open_.size == 0:
        return passes
    # 3. the vertices, on the grasps still open.
    axes = [tuple(c[open_] for c in axis) for axis in axes]
    for i, j in _PAIRS:
        gram[i, j] = gram[j, i] = gram[i, j][open_]
    found = np.zeros(open_.size, dtype=bool)
    # Unusable (near-parallel) pairs may divide by ~0; their candidates are masked out.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for i, j in _PAIRS:
            k, l = (m for m in range(4) if m not in (i, j))
            w = _cross(axes[i], axes[j])
            sin_squared = _dot(w, w)
            usable = sin_squared > tol_filter.parallel * tol_filter.parallel
            a, b = _vertex_parts(gram[i, j], sin_squared, circle)
            centre_k, centre_l = a * (gram[i, k] + gram[j, k]), a * (gram[i, l] + gram[j, l])
            spread_k, spread_l = b * _dot(w, axes[k]), b * _dot(w, axes[l])
            found |= usable & (
                ((centre_k + spread_k >= member) & (centre_l + spread_l >= member))
                | ((centre_k - spread_k >= member) & (centre_l - spread_l >= member))
            )
    passes[open_[found]] = False
    return passes


# --------------------------------------------------------------------------
# the paper's §4 test (documentation and tests; the filter does not use it)
# --------------------------------------------------------------------------


def paper_force_test(normals, theta: float) -> bool:
    """The paper's relaxed force-space test (§4.1 -> §4.2 -> §4.3, corrected) on one grasp.

    Its verdict depends on which contact is fourth, so the filter uses the
    exact ``force_test_reference`` instead (module docstring).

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
    is less than the sum of their half angles. Lenient: within tol_filter.sign it spans.
    """
    return float(-na @ nb) > cos_sum_of_half_angles - tol_filter.sign


def _in_cone(x: np.ndarray, axis: np.ndarray, cos_half_angle: float) -> bool:
    """x in the interior of the circular cone about the unit ``axis`` (lenient)."""
    return float(x @ axis) > cos_half_angle - tol_filter.sign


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
    if sin_between <= tol_filter.parallel:
        # Paper silent: parallel axes, the hull is F'a itself. Within
        # tol_filter.parallel of parallel (not antipodal: that case spans, above), the
        # tangent planes are ill-conditioned; take the circular cone about
        # na + nb that encloses both cones, a superset of the hull (lenient).
        middle = (na + nb) / np.linalg.norm(na + nb)
        half_between = 0.5 * math.atan2(sin_between, float(na @ nb))
        return _in_cone(x, middle, math.cos(cones.enlarged_half_angle + half_between))
    # §4.2 area 3): the four-sided pyramid between the cones.
    planes = _pair_pyramid_planes(na, nb, axis_normal / sin_between, cones.sin_enlarged)
    return bool((planes @ x > -tol_filter.sign).all())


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
    Lenient: within tol_filter.sign of the radius the axes do not fit (then the three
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
    return best_cos > cos_radius + tol_filter.sign


def _in_axes_pyramid(x, n1, n2, n3) -> bool:
    """x in the pyramid (triangular cone) spanned by the axes n1, n2, n3 (§4.3).

    §4.3 orders the axes so that the facet normal of (n1, n2) has a positive
    dot product with n3, i.e. by the sign of det(n1, n2, n3). When the axes are
    coplanar (|det| <= tol_filter.sign) the pyramid has no interior: it is a planar
    wedge, inside the pair regions that were already tested, so it adds
    nothing. The facet normals need not be unit: the tolerance only matters
    on the facets, which lie inside the pair regions too.
    """
    facet_12, facet_23, facet_31 = np.cross(n1, n2), np.cross(n2, n3), np.cross(n3, n1)
    orientation = float(facet_12 @ n3)
    if abs(orientation) <= tol_filter.sign:
        return False
    sign = 1.0 if orientation > 0.0 else -1.0  # order (n1, n2, n3) or (n2, n1, n3)
    return all(sign * float(facet @ x) > -tol_filter.sign for facet in (facet_12, facet_23, facet_31))


