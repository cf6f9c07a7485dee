"""The one place for graspscan's numerical tolerances and defaults.

Every comparison against a small number in the package goes through ``tol``;
no other module writes a literal like ``1e-9``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The paper's friction cone half angle (§7.2): 10 degrees, so mu = tan(10°).
DEFAULT_FRICTION_ANGLE_DEG = 10.0
DEFAULT_MU = math.tan(math.radians(DEFAULT_FRICTION_ANGLE_DEG))

#: The paper's facet sampler (§7.2) redraws a point in a facet's bounding
#: rectangle until it falls inside the facet. After this many rounds the few
#: contacts still pending are drawn by the equivalent direct method (a triangle
#: of the facet chosen by area, then a uniform barycentric point): the same
#: distribution, but a bounded loop even for a facet that fills a tiny part of
#: its rectangle. In a facet that fills a quarter of its rectangle a contact is
#: still pending after 64 rounds with probability 1e-8.
FACET_REJECTION_ROUNDS = 64


@dataclass(frozen=True)
class Tolerances:
    """Tolerances, each with what it means."""

    #: A grasp is force closure iff rank(G) = 6 and its margin exceeds this
    #: (design.md). The margin is t*/mu of the exact SOCP, in [0, 1].
    margin: float = 1e-6

    #: rank(G) = 6 iff the smallest singular value of the normalised grasp
    #: matrix exceeds this times the largest one.
    rank: float = 1e-9

    #: In the positive-span filter, a dot or triple product of unit vectors
    #: whose magnitude is at most this is treated as exactly zero (the vector
    #: lies on the plane). Decisions at such ties lean towards "passes".
    sign: float = 1e-9

    #: Two contacts closer than this, relative to the grasp's size, are the
    #: same point: the relative position is zero and its torque set is {0}.
    #: Zero: only an exactly repeated contact (or a lever arm whose square
    #: underflows). A lever arm of 1e-10 is computed exactly (Sterbenz) and
    #: its torque set is a true fan or plane; taking it as {0} rejected
    #: grasps that a certificate proves force closure (issue 9).
    coincident: float = 0.0

    #: In the force-space test, two unit normals whose cross product has
    #: magnitude at most this are parallel (or antipodal). The tangent planes
    #: and circle intersections between their cones are then too
    #: ill-conditioned to use (a 1e-16 rounding of a normal moves them by about
    #: 1e-16 / this, which must stay well below ``sign``); the test falls back
    #: to a lenient bound for that pair.
    parallel: float = 1e-6

    #: A mesh triangle whose height (twice its area over its longest edge) is at
    #: most this times the mesh's bounding-box diagonal is degenerate: it is
    #: dropped when the mesh is loaded, and never sampled.
    degenerate_face: float = 1e-10

    #: A contact normal is unit length iff | |n| - 1 | is at most this.
    unit_normal: float = 1e-9

    #: Two adjacent mesh faces lie in one planar facet when the far vertex of
    #: each is within this times the mesh's bounding-box diagonal of the other's
    #: plane, and a facet keeps its faces together only if all its vertices are
    #: that close to its plane. Loose enough for float32 (STL) coordinates, tight
    #: enough that a finely tessellated curved surface has no multi-face facets.
    coplanar: float = 1e-6


tol = Tolerances()
