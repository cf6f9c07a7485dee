"""How far a point is from the collision shape, and the shape's normal there.

The collision shape is a union of convex pieces (``collision``). For a point
p and one piece with outward face planes n_j . x = b_j:

- inside the piece (every n_j . p - b_j <= 0) its distance to the piece's
  boundary is min_j (b_j - n_j . p), exactly, at the face of that plane;
- outside, its distance is the distance to the closest point q of the
  piece's triangles, with normal (p - q) / |p - q| (the face's own normal
  when q is within ``ON_SHAPE_RELATIVE`` of p).

For the union: outside every piece, the nearest piece's distance (exact);
inside some, minus the largest depth among them (a lower bound on the
union's depth, which is what a point inside the shape needs to be told
apart). ``shape_contacts`` applies the rule of a contact off the collision
shape (``OFF_SHAPE_*`` in ``constants``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import OFF_SHAPE_ANGLE_DEG, OFF_SHAPE_DISTANCE_M, OFF_SHAPE_DISTANCE_RADII, ON_SHAPE_RELATIVE

__all__ = ["ShapeContacts", "closest_points_on_triangles", "shape_contacts", "surface_distance"]

#: At most this many (point, triangle) pairs are held at once.
_PAIR_CHUNK = 1 << 16


def closest_points_on_triangles(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The closest point of each triangle to each point (Ericson, *Real-Time Collision Detection*, 5.1.5).

    Parameters
    ----------
    points : (P, 3) float
    triangles : (T, 3, 3) float

    Returns
    -------
    (P, T, 3) float
    """
    p = np.asarray(points, dtype=np.float64)[:, None, :]
    a, b, c = (np.asarray(triangles, dtype=np.float64)[None, :, k, :] for k in range(3))
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        total = va + vb + vc
        v_face, w_face = vb / total, vc / total
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    shape = np.broadcast_shapes(d1.shape, a.shape[:-1])
    # the regions, latest taking precedence in the order Ericson tests them (vertex A first)
    result = a + v_face[..., None] * ab + w_face[..., None] * ac
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + t_bc[..., None] * (c - b)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + t_ac[..., None] * ac),
        ((d6 >= 0) & (d5 <= d6), np.broadcast_to(c, shape + (3,))),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + t_ab[..., None] * ab),
        ((d3 >= 0) & (d4 <= d3), np.broadcast_to(b, shape + (3,))),
        ((d1 <= 0) & (d2 <= 0), np.broadcast_to(a, shape + (3,))),
    ]
    for where, value in regions:
        result = np.where(where[..., None], value, result)
    return result


def _piece_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, on_shape: float):
    """Signed distances (P,) of points to one convex piece and its outward normals there (P, 3)."""
    triangles = vertices[faces]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = (normals * triangles[:, 0]).sum(-1)
    heights = points @ normals.T - offsets  # (P, T): > 0 outside that face's plane
    highest = heights.argmax(axis=1)
    inside = heights[np.arange(len(points)), highest] <= 0
    distance = np.empty(len(points))
    normal = normals[highest].copy()
    distance[inside] = heights[np.arange(len(points)), highest][inside]
    outside = np.flatnonzero(~inside)
    step = max(1, _PAIR_CHUNK // max(len(triangles), 1))
    for start in range(0, len(outside), step):
        which = outside[start : start + step]
        closest = closest_points_on_triangles(points[which], triangles)  # (w, T, 3)
        gaps = np.linalg.norm(points[which, None, :] - closest, axis=-1)
        nearest = gaps.argmin(axis=1)
        gap = gaps[np.arange(len(which)), nearest]
        towards = points[which] - closest[np.arange(len(which)), nearest]
        far = gap > on_shape
        normal[which] = np.where(far[:, None], towards / np.where(far, gap, 1.0)[:, None], normals[nearest])
        distance[which] = gap
    return distance, normal


def surface_distance(vertices, faces, points) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances of points to a union of convex pieces, and the outward surface normal there.

    Parameters
    ----------
    vertices, faces : sequences of (v_i, 3) float and (f_i, 3) int
        The pieces (``CollisionShape.vertices``, ``.faces``, or scaled ones).
    points : (P, 3) float
        In the pieces' units.

    Returns
    -------
    distance : (P,) float
        Negative inside the shape (module docstring), in the pieces' units.
    normal : (P, 3) float
        Unit outward normal of the shape's surface nearest each point.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    corners = np.concatenate([np.asarray(v, dtype=np.float64) for v in vertices])
    on_shape = ON_SHAPE_RELATIVE * float(np.linalg.norm(np.ptp(corners, axis=0)))
    best = np.full(len(points), np.inf)
    normal = np.zeros((len(points), 3))
    for piece, piece_faces in zip(vertices, faces):
        d, n = _piece_distance(points, np.asarray(piece, dtype=np.float64), np.asarray(piece_faces, dtype=np.int64), on_shape)
        # inside pieces win over outside ones; among inside ones the deepest, among outside ones the nearest
        better = np.where(d <= 0, (best > 0) | (d < best), (best > 0) & (d < best))
        best = np.where(better, d, best)
        normal[better] = n[better]
    return best, normal


@dataclass(frozen=True)
class ShapeContacts:
    """Contacts against the collision shape.

    distance : (P,) float
        Signed distance of each contact point to the shape, metres.
    angle_deg : (P,) float
        Angle between the shape's outward normal there and the contact's outward normal.
    off : (P,) bool
        Off the collision shape: farther than ``limit`` or more than ``OFF_SHAPE_ANGLE_DEG`` off.
    limit : float
        The distance limit, metres: max(``OFF_SHAPE_DISTANCE_M``, ``OFF_SHAPE_DISTANCE_RADII`` R).
    """

    distance: np.ndarray
    angle_deg: np.ndarray
    off: np.ndarray
    limit: float


def shape_contacts(vertices, faces, points, normals, finger_radius: float) -> ShapeContacts:
    """Which contacts lie off the collision shape (module docstring).

    Parameters
    ----------
    vertices, faces : sequences of (v_i, 3) float and (f_i, 3) int
        The pieces, in metres.
    points : (P, 3) float
        Contact points, metres.
    normals : (P, 3) float
        Their unit inward normals.
    finger_radius : float
        The fingertip radius R, metres.
    """
    distance, outward = surface_distance(vertices, faces, points)
    inward = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    cosine = np.clip(-(outward * inward).sum(-1), -1.0, 1.0)
    angle = np.degrees(np.arccos(cosine))
    limit = max(OFF_SHAPE_DISTANCE_M, OFF_SHAPE_DISTANCE_RADII * float(finger_radius))
    return ShapeContacts(distance, angle, (np.abs(distance) > limit) | (angle > OFF_SHAPE_ANGLE_DEG), limit)
