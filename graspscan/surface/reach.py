"""Which contacts a round fingertip can reach from outside the object.

A fingertip is a sphere of radius R. Resting on contact p, whose unit normal
n points INTO the object (``contacts.Contacts``: the direction a finger
pushes), its centre is c = p + R u with u = -n the outward normal. The finger
comes in along u: the sphere sweeps the capsule of radius R around the
segment c .. c + L u (L the approach length; L = 0 is the sphere alone).
The contact is *reachable* when that capsule does not intersect the object:
every point of the segment is at least R - tol from the object's surface.
The sphere touches the surface at p itself, at distance exactly R in exact
arithmetic; ``tol`` absorbs the rounding of that touch:

    tol = tol_surface.reach_touch * R + tol_surface.reach_rounding * D

with D the object's bounding-box diagonal. A surface feature that cuts less
than ``tol`` into the capsule is ignored; anything deeper makes the contact
unreachable (a slot narrower than 2R, a concave corner tighter than the
sphere, an overhang in the approach path).

The distance to the surface suffices because the normals point into the
object: the sphere's points just off p, on the side of u, are outside the
object, so a capsule that reached into the object would cross its surface,
nearer than R to the segment. (With normals the wrong way round the sphere
may sit wholly inside a thick object and pass.)

On a mesh the sphere rests on the face the contact lies on: its centre is
p + R u with u that face's outward unit normal (on the side of -n). With
face normals u is -n itself. Smooth (interpolated) normals tilt away from
their face: a sphere along -n would cut its own face by R (1 - cos tilt),
and on a tessellated curved surface nothing would be reachable. A contact
that lies on no face keeps -n.

On a mesh (``reachable_on_mesh``) the segment-to-triangle distances are
exact: zero where the segment crosses a triangle, else the least of the two
endpoints' distances to the triangle and the segment's distances to the
three edges (a closest pair of a segment and a triangle that do not meet
always has one of its points on one of these boundary features). The
triangles tested are found with scipy KD-trees over the triangles'
centroids (one tree per band of triangle sizes, so a few large triangles do
not widen the search for the many small ones); the search is a superset, so
the answer does not depend on it. trimesh's own proximity queries need
rtree, which graspscan does not depend on.

On a point cloud (``reachable_on_cloud``) the surface is known only at its
points, and the test is the exact distance from the segment to the points,
at least R - tol. Between points the surface is unknown: a surface that
cuts into the capsule by less than about s^2 / (8 R) (s the cloud's point
spacing) can slip between points unseen, and a noisy cloud (noise sigma)
can see a point of a flat face inside the sphere within about sqrt(2 R sigma)
of the contact. Both are the cloud's resolution, not the predicate's.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..constants import tol_surface
from ..errors import InvalidInputError
from ..validation import float_rows

__all__ = [
    "MeshReach",
    "reach_tolerance",
    "reachable_on_cloud",
    "reachable_on_mesh",
    "segment_point_distances",
    "segment_triangle_distances",
]

# Contacts are tested this many at a time (bounds the candidate pairs in memory).
_CONTACT_CHUNK = 512

# The segment is probed at points this many radii apart to gather candidates.
_PROBE_SPACING = 1.0

# Triangles are banded by size in factors of two, at most this many bands
# (the last band holds all the smaller ones).
_MAX_SIZE_BANDS = 24


def reach_tolerance(radius: float, diagonal: float) -> float:
    """The depth by which a surface may cut into the fingertip's capsule unnoticed (see the module notes)."""
    return tol_surface.reach_touch * radius + tol_surface.reach_rounding * diagonal


class MeshReach:
    """A mesh prepared for reachability tests (its triangles and KD-trees, built once).

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object; its faces' winding does not matter (distances are unsigned).
    """

    def __init__(self, mesh: trimesh.Trimesh) -> None:
        triangles = np.asarray(mesh.triangles, dtype=np.float64)
        if triangles.ndim != 3 or triangles.shape[1:] != (3, 3) or len(triangles) == 0:
            raise InvalidInputError("a reachability test needs a mesh with at least one triangle")
        self.triangles = triangles
        self.diagonal = float(np.linalg.norm(np.ptp(triangles.reshape(-1, 3), axis=0)))
        centroids = triangles.mean(axis=1)
        sizes = np.linalg.norm(triangles - centroids[:, None, :], axis=2).max(axis=1)
        self._centroids, self._sizes = centroids, sizes
        normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        length = np.linalg.norm(normals, axis=1)
        self._face_normals = np.divide(normals, length[:, None], out=np.zeros_like(normals), where=length[:, None] > 0)
        # band k holds the triangles of size in (top / 2^(k+1), top / 2^k]; the last band all below
        top = float(sizes.max())
        with np.errstate(divide="ignore"):
            band = np.floor(np.log2(top / np.maximum(sizes, np.finfo(float).tiny))).astype(np.int64)
        band = np.clip(band, 0, _MAX_SIZE_BANDS - 1)
        self._bands = []
        for k in np.unique(band):
            faces = np.flatnonzero(band == k)
            self._bands.append((faces, float(sizes[faces].max()), cKDTree(centroids[faces])))

    def reachable(self, points, normals, radius: float, approach_length: float) -> np.ndarray:
        """(m,) bool: which contacts (points, inward normals) a sphere of ``radius`` reaches along ``approach_length``."""
        points, normals, radius, length = _check_inputs(points, normals, radius, approach_length)
        length = _within_reach(length, self.diagonal)
        limit = radius - reach_tolerance(radius, self.diagonal)
        reachable = np.ones(len(points), dtype=bool)
        for start in range(0, len(points), _CONTACT_CHUNK):
            stop = min(start + _CONTACT_CHUNK, len(points))
            inward = self.resting_normals(points[start:stop], normals[start:stop])
            s0, s1 = _segments(points[start:stop], inward, radius, length)
            probes, owner, spacing = _probes(s0, s1, radius)
            probe_tree = cKDTree(probes)
            pairs = []
            for faces, size, tree in self._bands:
                # a triangle within R of the segment has its centroid within
                # R + spacing/2 + its size of some probe
                found = probe_tree.sparse_distance_matrix(
                    tree, radius + 0.5 * spacing + size, output_type="ndarray"
                )
                if not len(found):
                    continue
                contact, face = owner[found["i"]], faces[found["j"]]
                # a triangle is no nearer the segment than its centroid less its size
                bound = segment_point_distances(s0[contact], s1[contact], self._centroids[face])
                close = bound - self._sizes[face] < limit
                pairs.append(contact[close] * len(self.triangles) + face[close])
            if not pairs:
                continue
            keys = np.unique(np.concatenate(pairs))
            contact, face = np.divmod(keys, len(self.triangles))
            near = segment_triangle_distances(s0[contact], s1[contact], self.triangles[face]) < limit
            reachable[start + np.unique(contact[near])] = False
        return reachable

    def resting_normals(self, points, normals) -> np.ndarray:
        """(m, 3) the inward normal of the face each contact lies on, on the side of its given normal.

        A contact within ``tol_surface.reach_on_face`` times the mesh's
        bounding-box diagonal of a triangle lies on it (the nearest such
        triangle, of non-zero area); one that lies on none keeps its normal.
        """
        points, normals = np.asarray(points, dtype=np.float64), np.asarray(normals, dtype=np.float64)
        on_face = tol_surface.reach_on_face * self.diagonal
        found_contacts, found_faces, found_distances = [], [], []
        contact_tree = cKDTree(points)
        for faces, size, tree in self._bands:
            # a triangle holding p has its centroid within its size of p
            found = contact_tree.sparse_distance_matrix(tree, size + on_face, output_type="ndarray")
            if not len(found):
                continue
            contact, face = found["i"].astype(np.int64), faces[found["j"]]
            t = self.triangles[face]
            face_normals = self._face_normals[face]
            distance = _point_triangle(points[contact], t[:, 0], t[:, 1], t[:, 2], face_normals)
            keep = (distance <= on_face) & (np.einsum("ij,ij->i", face_normals, face_normals) > 0)
            found_contacts.append(contact[keep])
            found_faces.append(face[keep])
            found_distances.append(distance[keep])
        resting = normals.copy()
        if found_contacts:
            contact, face, distance = (np.concatenate(v) for v in (found_contacts, found_faces, found_distances))
            order = np.lexsort((distance, contact))
            contact, face = contact[order], face[order]
            first = np.ones(len(contact), dtype=bool)
            first[1:] = contact[1:] != contact[:-1]
            contact, face = contact[first], face[first]
            unit = self._face_normals[face]
            side = np.sign(np.einsum("ij,ij->i", unit, normals[contact]))
            resting[contact] = unit * np.where(side == 0, 1.0, side)[:, None]
        return resting


def reachable_on_mesh(
    mesh: trimesh.Trimesh, points, normals, radius: float, approach_length: float
) -> np.ndarray:
    """Which contacts on a mesh a fingertip of ``radius`` reaches from outside (module notes).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    points : (m, 3) float
        Contact positions on the mesh's surface.
    normals : (m, 3) float
        Unit normals pointing INTO the object (graspscan's convention); the
        fingertip sits on the side of -normal, along the outward normal of
        the face the contact lies on (``MeshReach.resting_normals``).
    radius : float
        The fingertip's radius R > 0, in the mesh's units.
    approach_length : float
        How far L >= 0 the sphere travels in along the normal before it
        touches; 0 tests the sphere alone.

    Returns
    -------
    reachable : (m,) bool

    Raises
    ------
    InvalidInputError
        A shape is wrong, a value is not finite, R <= 0 or L < 0.

    Notes
    -----
    For many calls on one mesh build a ``MeshReach`` once and call its
    ``reachable``.
    """
    return MeshReach(mesh).reachable(points, normals, radius, approach_length)


def reachable_on_cloud(cloud_points, points, normals, radius: float, approach_length: float) -> np.ndarray:
    """Which contacts on a point cloud a fingertip of ``radius`` reaches from outside (module notes).

    Parameters
    ----------
    cloud_points : (N, 3) float
        The cloud.
    points : (m, 3) float
        Contact positions (usually cloud points themselves).
    normals : (m, 3) float
        Unit normals pointing INTO the object.
    radius, approach_length : float
        As ``reachable_on_mesh``, in the cloud's units.

    Returns
    -------
    reachable : (m,) bool
        True when no cloud point is closer than R - tol to the segment
        c .. c + L u.
    """
    cloud = float_rows("cloud_points", cloud_points)
    if len(cloud) == 0:
        raise InvalidInputError("a reachability test needs a cloud with at least one point")
    points, normals, radius, length = _check_inputs(points, normals, radius, approach_length)
    diagonal = float(np.linalg.norm(np.ptp(cloud, axis=0)))
    length = _within_reach(length, diagonal)
    limit = radius - reach_tolerance(radius, diagonal)
    tree = cKDTree(cloud)
    reachable = np.ones(len(points), dtype=bool)
    for start in range(0, len(points), _CONTACT_CHUNK):
        stop = min(start + _CONTACT_CHUNK, len(points))
        s0, s1 = _segments(points[start:stop], normals[start:stop], radius, length)
        probes, owner, spacing = _probes(s0, s1, radius)
        # a point within R of the segment is within hypot(R, spacing/2) of a probe
        found = cKDTree(probes).sparse_distance_matrix(tree, np.hypot(radius, 0.5 * spacing), output_type="ndarray")
        if not len(found):
            continue
        keys = np.unique(owner[found["i"]] * len(cloud) + found["j"])
        contact, point = np.divmod(keys, len(cloud))
        near = segment_point_distances(s0[contact], s1[contact], cloud[point]) < limit
        reachable[start + np.unique(contact[near])] = False
    return reachable


def segment_point_distances(s0: np.ndarray, s1: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(k,) distances from points q (k, 3) to segments s0 .. s1 (k, 3) each (a point when s0 = s1)."""
    d = s1 - s0
    dd = np.einsum("ij,ij->i", d, d)
    t = np.divide(np.einsum("ij,ij->i", q - s0, d), dd, out=np.zeros(len(d)), where=dd > 0)
    closest = s0 + np.clip(t, 0.0, 1.0)[:, None] * d
    return np.linalg.norm(q - closest, axis=1)


def segment_triangle_distances(s0: np.ndarray, s1: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(k,) exact distances between segments s0 .. s1 (k, 3) and triangles (k, 3, 3), pair by pair.

    Zero where a segment crosses its triangle; else the least of its
    endpoints' distances to the triangle and its distances to the
    triangle's three edges. Degenerate triangles (zero area) are their edges.
    """
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    normal = np.cross(b - a, c - a)
    distance = np.minimum(_point_triangle(s0, a, b, c, normal), _point_triangle(s1, a, b, c, normal))
    for p, q in ((a, b), (b, c), (c, a)):
        distance = np.minimum(distance, _segment_segment(s0, s1, p, q))
    # a segment crossing the triangle's plane inside the triangle touches it
    h0 = np.einsum("ij,ij->i", s0 - a, normal)
    h1 = np.einsum("ij,ij->i", s1 - a, normal)
    crosses = (h0 * h1 <= 0) & (h0 != h1)
    t = np.divide(h0, h0 - h1, out=np.zeros(len(h0)), where=crosses)
    hit = s0 + t[:, None] * (s1 - s0)
    crosses &= _inside(hit, a, b, c, normal)
    distance[crosses] = 0.0
    return distance


def _inside(x, a, b, c, normal) -> np.ndarray:
    """Whether x's projection on the triangle's plane lies in the triangle (edges included)."""
    inside = np.einsum("ij,ij->i", normal, normal) > 0
    for p, q in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(q - p, x - p), normal) >= 0
    return inside


def _point_triangle(x, a, b, c, normal) -> np.ndarray:
    """Distances from points x to triangles: to the plane when x projects inside, else to the nearest edge."""
    nn = np.einsum("ij,ij->i", normal, normal)
    plane = np.abs(np.einsum("ij,ij->i", x - a, normal)) / np.sqrt(np.where(nn > 0, nn, 1.0))
    edges = np.minimum(
        np.minimum(segment_point_distances(a, b, x), segment_point_distances(b, c, x)),
        segment_point_distances(c, a, x),
    )
    return np.where(_inside(x, a, b, c, normal), plane, edges)


def _segment_segment(p1, q1, p2, q2) -> np.ndarray:
    """Distances between segments p1 .. q1 and p2 .. q2, pair by pair (either may be a point).

    The closest points of the two lines, clamped to the segments in turn
    (Ericson, Real-Time Collision Detection, 5.1.9).
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    zeros = np.zeros(len(a))
    denom = a * e - b * b
    s = np.clip(np.divide(b * f - c * e, denom, out=zeros.copy(), where=denom > 0), 0.0, 1.0)
    s = np.where(e > 0, s, np.clip(np.divide(-c, a, out=zeros.copy(), where=a > 0), 0.0, 1.0))
    t = np.divide(b * s + f, e, out=zeros.copy(), where=e > 0)
    # t outside [0, 1]: clamp it and recompute s for the clamped t
    low, high = t < 0, t > 1
    t = np.clip(t, 0.0, 1.0)
    s = np.where(low, np.clip(np.divide(-c, a, out=zeros.copy(), where=a > 0), 0.0, 1.0), s)
    s = np.where(high, np.clip(np.divide(b - c, a, out=zeros.copy(), where=a > 0), 0.0, 1.0), s)
    return np.linalg.norm((p1 + s[:, None] * d1) - (p2 + t[:, None] * d2), axis=1)


def _within_reach(length: float, diagonal: float) -> float:
    """The approach length past which the capsule can meet nothing: the object's diagonal.

    The contact p lies on the object, so every point of the object is within
    ``diagonal`` of it; a centre R + t out along the normal, t >= diagonal, is
    then at least R from all of it. Cutting the path there changes no answer
    and keeps the probes along it bounded however long the approach.
    """
    return min(length, diagonal)


def _segments(points, normals, radius, length):
    """The fingertip centre's path: from p - R n to p - (R + L) n (n inward)."""
    s0 = points - radius * normals
    return s0, s0 - length * normals


def _probes(s0, s1, radius):
    """Points along each segment at most ``_PROBE_SPACING * radius`` apart, their segment, and that spacing."""
    length = float(np.linalg.norm(s1[0] - s0[0])) if len(s0) else 0.0
    steps = max(1, int(np.ceil(length / (_PROBE_SPACING * radius))))
    spacing = length / steps
    t = np.linspace(0.0, 1.0, steps + 1)
    probes = s0[:, None, :] + t[None, :, None] * (s1 - s0)[:, None, :]
    owner = np.repeat(np.arange(len(s0), dtype=np.int64), steps + 1)
    return probes.reshape(-1, 3), owner, spacing


def _check_inputs(points, normals, radius, approach_length):
    points = float_rows("points", points)
    normals = float_rows("normals", normals)
    if normals.shape != points.shape:
        raise InvalidInputError(f"normals must have the shape of points {points.shape}, got {normals.shape}")
    radius, length = float(radius), float(approach_length)
    if not (np.isfinite(radius) and radius > 0):
        raise InvalidInputError(f"the finger radius must be a positive number, got {radius}")
    if not (np.isfinite(length) and length >= 0):
        raise InvalidInputError(f"the approach length must be a number >= 0, got {length}")
    return points, normals, radius, length
