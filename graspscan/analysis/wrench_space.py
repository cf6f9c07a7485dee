"""The grasp wrench space's pieces for the Ferrari-Canny bracket: wrench maps, the cones' support function, hulls.

A force f = F_i c in contact i's frame F_i = (n, u, v) (c = (1, r cos phi,
r sin phi) for a cone edge at angle phi and radius r) has the wrench
w = (f, arm_i x f) = A_i^T c, with A_i = F_i^T [I, -S(arm_i)] (3 x 6) and
S(a) the cross-product matrix: u . w = f . (u_f + u_t x arm_i) for a wrench
direction u = (u_f, u_t). So one (4, 3, 6) array gives every edge's wrench
and, with (A_i u) = (g . n, g . u, g . v), every contact's true-cone support
value g . n + mu |(g . u, g . v)| in a direction u (``support``), for many
edges or directions in one product.

``InnerHull`` is the hull of conv({0}, wrenches) that grows as edges are
added: Qhull's incremental mode adds the new points to the hull it has
(``ConvexHull.add_points``) instead of building it again, and a hull Qhull
cannot extend is rebuilt from all its points on the next seeded jitter.
``hull_epsilon_volume`` builds a hull once.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

__all__ = ["InnerHull", "circumscribed", "edge_wrenches", "hull_epsilon_volume", "support", "wrench_maps"]

#: Seeded jitters tried per hull before it counts as failed (Qhull's facet
#: merges fail on some jitters of a point set and not on others).
HULL_ATTEMPTS = 4


def wrench_maps(frames: np.ndarray, arms: np.ndarray) -> np.ndarray:
    """(4, 3, 6) A_i = F_i^T [I, -S(arm_i)]: the wrench of F_i c is A_i^T c (module docstring).

    frames : (4, 3, 3), columns normal, u, v; arms : (4, 3) (p - o) / L.
    """
    maps = np.empty((4, 3, 6))
    maps[:, :, :3] = np.transpose(frames, (0, 2, 1))
    # row k of -F^T S(a) is -(S(a)^T F_k)^T = (a x F_k)^T, F_k the frame's column k
    maps[:, :, 3:] = np.cross(arms[:, None, :], np.transpose(frames, (0, 2, 1)))
    return maps


def edge_wrenches(maps: np.ndarray, owner: np.ndarray, angles: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(k, 6) wrenches of k cone edges: contact ``owner``, angle, radius (each (k,))."""
    coefficients = np.stack([np.ones_like(angles), radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    return np.einsum("kj,kjl->kl", coefficients, maps[owner])


def support(maps: np.ndarray, directions: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Each contact's true-cone support value and support angle in unit wrench directions.

    directions : (k, 6). Returns (k, 4) values h_i(u) = g.n + mu |g tangent|
    (the largest u . w over the wrenches of contact i's cone slice, normal
    force 1) and (k, 4) the tangent angles where they are reached.
    """
    along = np.einsum("ijl,kl->kij", maps, directions)  # (k, 4, 3): g . n, g . u, g . v
    values = along[..., 0] + mu * np.hypot(along[..., 1], along[..., 2])
    return values, np.arctan2(along[..., 2], along[..., 1])


def circumscribed(angles: list[np.ndarray], mu: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Edge angles and radii of the pyramids whose faces touch the cone at ``angles`` (sorted, in [0, 2 pi))."""
    edge_angles, radii = [], []
    for a in angles:
        following = np.append(a[1:], a[0] + 2.0 * np.pi)
        half_gap = 0.5 * (following - a)
        edge_angles.append(a + half_gap)
        radii.append(mu / np.cos(half_gap))
    return edge_angles, radii


def _jittered(wrenches: np.ndarray, rng: np.random.Generator, slack: float) -> np.ndarray:
    """The wrenches moved by a seeded amount of at most ``slack / 10`` per coordinate (less than ``slack / 4``)."""
    return wrenches + rng.uniform(-0.1 * slack, 0.1 * slack, size=wrenches.shape)


def _epsilon(hull: ConvexHull) -> tuple[float, int]:
    """(the smallest facet offset, at least 0; 0 when the origin, point 0, is a vertex) and that facet's index."""
    offsets = -hull.equations[:, -1]
    nearest = int(np.argmin(offsets))
    if (hull.simplices == 0).any():  # ``hull.vertices`` sorts them all again on every access
        return 0.0, nearest
    return max(float(offsets[nearest]), 0.0), nearest


class InnerHull:
    """conv({0}, wrenches), each moved by a seeded jitter below ``slack / 4``, grown by ``add``.

    A move of every point by at most r changes the hull's support function,
    hence its epsilon, by at most r: the caller's ``slack`` covers it and
    Qhull's rounding. ``ok`` is False when Qhull failed on every jitter tried.
    """

    def __init__(self, wrenches: np.ndarray, slack: float):
        self.slack = slack
        self.points = np.asarray(wrenches, dtype=np.float64)
        self.hull: ConvexHull | None = None
        self.seed = -1
        self._build()

    @property
    def ok(self) -> bool:
        return self.hull is not None

    def _build(self) -> None:
        """A fresh hull of all the points on the next seeds' jitters, until one works (or all fail)."""
        self.hull = None
        while self.seed + 1 < HULL_ATTEMPTS:
            self.seed += 1
            self.rng = np.random.default_rng(self.seed)
            try:
                self.hull = ConvexHull(np.vstack([np.zeros((1, 6)), _jittered(self.points, self.rng, self.slack)]),
                                       incremental=True)
                return
            except (QhullError, ValueError):
                continue

    def add(self, wrenches: np.ndarray) -> bool:
        """Add points; False when no hull of them all could be built (then ``ok`` is False)."""
        self.points = np.vstack([self.points, wrenches])
        if self.hull is not None:
            try:
                self.hull.add_points(_jittered(wrenches, self.rng, self.slack))
                return True
            except (QhullError, ValueError):
                pass
        self._build()
        return self.ok

    def nearest(self) -> tuple[float, np.ndarray, float]:
        """(epsilon of the hull, the unit normal and the offset of its facet nearest the origin)."""
        epsilon, facet = _epsilon(self.hull)
        equation = self.hull.equations[facet]
        return epsilon, equation[:6], float(-equation[6])

    @property
    def volume(self) -> float:
        return float(self.hull.volume)


def hull_epsilon_volume(wrenches: np.ndarray, slack: float) -> tuple[float, float] | None:
    """(epsilon, volume) of conv({0}, jittered wrenches), or None when Qhull fails on every jitter tried."""
    for seed in range(HULL_ATTEMPTS):
        points = np.vstack([np.zeros((1, 6)), _jittered(wrenches, np.random.default_rng(seed), slack)])
        try:
            hull = ConvexHull(points)
        except (QhullError, ValueError):
            continue
        return _epsilon(hull)[0], float(hull.volume)
    return None
