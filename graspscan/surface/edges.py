"""Sharp edges of a mesh, the distance of points to them, and an object's size.

An edge is sharp when its two faces' normals differ by more than an angle
(``--edge-angle``, ``constants.DEFAULT_EDGE_ANGLE_DEG``): there the normal a
finger meets is uncertain, so ``--edge-clearance D`` keeps contacts at least
D from every sharp edge. The faces of one planar facet are coplanar (0
degrees), so a facet's inner edges never count; neither do the edges of a
finely tessellated curve, whose faces meet at small angles. An edge of one
face only (an open border) is sharp. Edges of degenerate faces (no normal)
are left out.

Distances are exact point-to-segment distances, found through a KD-tree over
pieces of the sharp edges no longer than a fixed fraction of the object's size
(or than the clearance, if larger), so a query looks only at nearby pieces.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..constants import SHARP_EDGE_PIECE_SHARE
from ..errors import InvalidInputError

__all__ = ["SharpEdges", "object_size", "sharp_edges"]

# Points per batch of KD-tree queries (bounds the neighbour lists' memory).
_QUERY_BATCH = 1 << 14


def object_size(points: np.ndarray) -> float:
    """The largest distance between two of ``points`` (an object's size, what ``D%`` lengths are of).

    Exact: the farthest pair lies on the convex hull, whose vertices are
    compared pairwise in batches. Points on one plane or line (no 3D hull)
    are compared through their bounding extremes instead.
    """
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return 0.0
    try:
        from scipy.spatial import ConvexHull

        extreme = points[ConvexHull(points).vertices]
    except Exception:  # flat or collinear: every point may be extreme in its plane
        extreme = np.unique(points, axis=0)
        if len(extreme) > 4096:
            # the farthest pair of a flat set lies on its 2D hull; take the points extreme along many directions
            directions = np.random.default_rng(0).normal(size=(512, 3))
            projections = extreme @ directions.T
            keep = np.unique(np.concatenate((projections.argmin(axis=0), projections.argmax(axis=0))))
            extreme = extreme[keep]
    best = 0.0
    for start in range(0, len(extreme), 1024):
        block = extreme[start : start + 1024]
        distance = np.einsum("ijk,ijk->ij", block[:, None] - extreme[None], block[:, None] - extreme[None])
        best = max(best, float(distance.max()))
    return math.sqrt(best)


class SharpEdges:
    """The sharp edges of a mesh as segments, with a test of points' distance to them.

    Parameters
    ----------
    starts, ends : (e, 3) float, each sharp edge's two vertices
    size : float, the object's size (sets the pieces' length)
    """

    def __init__(self, starts: np.ndarray, ends: np.ndarray, size: float):
        self.starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
        self.ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
        self.size = float(size)
        self._trees: dict[float, tuple] = {}

    def __len__(self) -> int:
        return len(self.starts)

    def near(self, points: np.ndarray, clearance: float) -> np.ndarray:
        """(m,) bool: the points within ``clearance`` of a sharp edge."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        near = np.zeros(len(points), dtype=bool)
        if len(self) == 0 or clearance <= 0.0 or len(points) == 0:
            return near
        tree, piece_start, piece_end, half = self._pieces(clearance)
        for begin in range(0, len(points), _QUERY_BATCH):
            batch = points[begin : begin + _QUERY_BATCH]
            found = tree.query_ball_point(batch, clearance + half)
            counts = np.fromiter((len(f) for f in found), dtype=np.int64, count=len(found))
            if not counts.any():
                continue
            which = np.repeat(np.arange(len(batch)), counts)
            pieces = np.fromiter((p for f in found for p in f), dtype=np.int64, count=int(counts.sum()))
            distance = _segment_distance(batch[which], piece_start[pieces], piece_end[pieces])
            close = np.zeros(len(batch), dtype=bool)
            close[which[distance < clearance]] = True
            near[begin : begin + len(batch)] = close
        return near

    def _pieces(self, clearance: float):
        """A KD-tree over the midpoints of the edges cut into pieces, the pieces, and half their longest length."""
        length_limit = max(clearance, SHARP_EDGE_PIECE_SHARE * self.size)
        cached = self._trees.get(length_limit)
        if cached is not None:
            return cached
        lengths = np.linalg.norm(self.ends - self.starts, axis=1)
        cuts = np.maximum(1, np.ceil(lengths / length_limit).astype(np.int64))
        edge = np.repeat(np.arange(len(self)), cuts)
        first = np.repeat(np.cumsum(cuts) - cuts, cuts)
        step = (np.arange(len(edge)) - first).astype(np.float64)
        fraction = cuts[edge].astype(np.float64)
        direction = self.ends[edge] - self.starts[edge]
        piece_start = self.starts[edge] + direction * (step / fraction)[:, None]
        piece_end = self.starts[edge] + direction * ((step + 1.0) / fraction)[:, None]
        half = 0.5 * float(np.linalg.norm(piece_end - piece_start, axis=1).max())
        entry = (cKDTree(0.5 * (piece_start + piece_end)), piece_start, piece_end, half)
        self._trees[length_limit] = entry
        return entry


def sharp_edges(mesh: trimesh.Trimesh, angle_deg: float, size: float | None = None) -> SharpEdges:
    """The edges of ``mesh`` whose faces meet at more than ``angle_deg`` degrees, and its open borders.

    Raises
    ------
    InvalidInputError
        ``angle_deg`` is not in [0, 180).
    """
    if not (math.isfinite(angle_deg) and 0.0 <= angle_deg < 180.0):
        raise InvalidInputError(f"--edge-angle must be in [0, 180) degrees, got {angle_deg!r}")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    triangles = vertices[faces]
    cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    twice_area = np.linalg.norm(cross, axis=1)
    usable = twice_area > 0.0
    normals = np.divide(cross, twice_area[:, None], out=np.zeros_like(cross), where=usable[:, None])
    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    shared = np.asarray(mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2)
    both = usable[pairs[:, 0]] & usable[pairs[:, 1]]
    cosine = np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]])
    sharp = both & (cosine < math.cos(math.radians(angle_deg)))
    edges = [shared[sharp]]
    # an edge of one face only (an open border): counted once per face side
    sorted_edges = np.sort(mesh.edges, axis=1)
    unique, counts = np.unique(sorted_edges, axis=0, return_counts=True)
    edges.append(unique[counts == 1])
    segments = np.concatenate(edges) if edges else np.zeros((0, 2), dtype=np.int64)
    if size is None:
        size = object_size(vertices)
    return SharpEdges(vertices[segments[:, 0]], vertices[segments[:, 1]], size)


def _segment_distance(points: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(k,) distance from each point to its segment [start, end] (a point for a zero-length segment)."""
    direction = ends - starts
    length2 = np.einsum("ij,ij->i", direction, direction)
    t = np.einsum("ij,ij->i", points - starts, direction)
    t = np.clip(np.divide(t, length2, out=np.zeros_like(t), where=length2 > 0.0), 0.0, 1.0)
    closest = starts + direction * t[:, None]
    return np.linalg.norm(points - closest, axis=1)
