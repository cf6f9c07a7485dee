"""Test 1 of the positive-span filter: the force space (paper §3.1, §4; Proposition 3.3).

Do the four friction cones ``F_i = {f : f . n_i >= |f| cos(theta)}`` positively
span the force space R^3? ``n_i`` are unit inward normals, ``theta =
arctan(mu)`` (§4 writes "theta = tan(mu)": a typo).

The test decided here: Proposition 3.3, exactly
-------------------------------------------------
By cone duality the four cones fail to span R^3 iff some unit ``w`` has
``w . f >= 0`` on all of them, i.e. ``w . n_i >= sin(theta)`` for i = 1..4:
``w`` lies in all four caps ``C_i`` of angular radius ``90 deg - theta`` about
the normals. Such a ``w`` also proves the grasp is not force closure: forces
strictly inside the cones have ``w . f_i > 0``, so they cannot sum to zero.

    REJECT <=> the four caps C_1..C_4 have a common point (with a margin)

The predicate is symmetric in the four contacts, so the verdict does not
depend on their order. Where the caps meet, their intersection is a convex
spherical polygon; it has a vertex (a point on two circles ``dC_i, dC_j``
inside the other two caps) or it is a whole cap ``C_i``, and then the centre
``n_i`` is in every cap. So these 4 + 12 candidates decide:

1. two caps are disjoint (``angle(n_i, n_j) > 180 deg - 2 theta``): PASS;
2. a centre ``n_i`` lies in the other three caps: REJECT;
3. a vertex of two circles lies in the other two caps: REJECT;
4. otherwise PASS.

Reordering the contacts permutes the candidates without changing how any of
them is rounded (``n_j x n_i`` is exactly ``-(n_i x n_j)``, and both signs of
a vertex are tried), so the verdict is exactly order independent.

Why not the paper's §4 test
---------------------------
§4.1-4.3 decide a relaxation, ``-n4 in int Psi(F'1 u F'2 u F'3)`` with the
cones ``F'_i`` of half angle ``2 theta``; in dual form "REJECT iff some unit v
has v . n_i >= sin(2 theta) (i = 1, 2, 3) and v . n4 >= 0". It is sound (such
a ``v`` turned towards ``n4`` by ``theta`` is a ``w`` above) but it singles out
the fourth contact: on random grasps about 10% of the verdicts change when
another contact is fourth, and its primal (hull) and dual forms tie on
different quantities (a 5-degree grasp whose normals lie within 1e-9 of one
plane: the sliver axes pyramid of §4.3). The exact predicate rejects every
grasp the relaxation rejects (in any order) and more, at about the same cost.

The paper's §4 as printed also has errata, for the record: §4.2's tangent
vectors (neither "rotate n1 about r1 by -+theta" nor Figure 6's "by -+2
theta" gives the generators where the common tangent planes touch ``F'1``:
those are ``n1 - sin(2 theta) m`` for the tangent planes' normals ``m``), the
§4.2 and §4.3 pyramids exist only when the enlarged cones' hull is pointed,
and "int(-F3) meets int Psi(F1 u F2)" is strictly smaller than "-n3 in int
Psi(F'1 u F'2)", not the same.

Tie policy
----------
design.md: "where floating point makes a sign uncertain, it passes". The
candidates are built on the circles ``w . n_i = sin(theta) + sign`` and are a
witness only if they lie in every cap ``w . n_i >= sin(theta) + sign / 2``: a
rejected grasp has a direction ``w`` in all four caps by ``sign / 2``, far
above the rounding of the candidates (at most about ``3e-16 / parallel``); a
grasp whose caps only touch passes. Vertices of two normals whose cross
product is at most ``parallel`` are too ill-conditioned to build and are
skipped (a lenient loss only: if the caps' common part has no other vertex it
holds the centre of one of the two). ``sign`` and ``parallel`` are
``tol_filter.sign`` and ``tol_filter.parallel``, passed in as floats.
"""

from __future__ import annotations

import math

from ..compiled.marks import kernel
from .vectors import cross, dot

__all__ = ["force_test_passes"]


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


