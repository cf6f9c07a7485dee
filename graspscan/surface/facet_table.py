"""The paper's facet sampler (§7.2): a planar facet chosen uniformly, then a point uniform in it.

Each facet (a maximal group of adjacent coplanar faces, ``topology.planar_facet_labels``)
gets a frame in which its minimum-area bounding rectangle is the unit square
(rotating calipers: the smallest rectangle around a point set has a side
along an edge of its convex hull). A point drawn uniformly in the square is
kept when it falls inside one of the facet's triangles, found by one 2x2
product per triangle (its barycentric coordinates); after
``constants.FACET_REJECTION_ROUNDS`` misses the same distribution is drawn
directly. A mesh's table is built once and kept while the mesh lives
(``facet_table``).
"""

from __future__ import annotations

import hashlib
import weakref
from dataclasses import dataclass

import numpy as np

from .. import constants
from .mesh_surface import MeshSurface, uniform_in_triangles
from .topology import planar_facet_labels

__all__ = ["FacetTable", "convex_hull_2d", "facet_table", "rows_rectangle_coordinates", "unit_square_coordinates"]

# Point-in-triangle tests run on at most about this many (candidate point,
# facet triangle) pairs at once, to bound memory on facets of many triangles.
_PAIR_CHUNK = 1 << 20

# A facet of at most this many vertices finds its smallest bounding rectangle
# by trying every pair of vertices as a side direction; a larger one first
# finds its convex hull.
_ALL_PAIRS_MAX_VERTICES = 16

# The facet table of each live mesh, by id, with a digest of the mesh's
# vertices and faces: the facets' geometry is computed once per mesh, and
# again only if the mesh changes. An entry goes when its mesh is collected.
_TABLES: dict[int, tuple[bytes, FacetTable]] = {}


def facet_table(surface: MeshSurface) -> FacetTable:
    """The facet table of the surface's mesh, built once per mesh (see ``_TABLES``)."""
    digest = hashlib.blake2b(surface.vertices.tobytes(), digest_size=16)
    digest.update(surface.faces.tobytes())
    digest = digest.digest()
    key = id(surface.mesh)
    cached = _TABLES.get(key)
    if cached is not None and cached[0] == digest:
        return cached[1]
    table = FacetTable.from_surface(surface)
    if cached is None:
        weakref.finalize(surface.mesh, _TABLES.pop, key, None)
    _TABLES[key] = (digest, table)
    return table


@dataclass(frozen=True)
class FacetTable:
    """Facets of a mesh laid out for vectorized rejection sampling.

    Each facet has a frame in which its minimum-area bounding rectangle is the
    unit square; its triangles are stored, facet by facet, as rows in that
    frame, so that a point of the square is tested against a triangle by one
    2x2 product (its barycentric coordinates).
    """

    normals: np.ndarray  # (m, 3) outward unit normal of each facet
    row_start: np.ndarray  # (m,) first triangle row of each facet
    row_count: np.ndarray  # (m,) triangle rows of each facet
    row_face: np.ndarray  # (t,) mesh face of each row
    row_origin: np.ndarray  # (t, 2) the row's vertex 0 in its facet's unit square
    row_inverse: np.ndarray  # (t, 2, 2) maps (q - origin) to barycentric (w1, w2)
    row_cumulative_area: np.ndarray  # (t,) running sum of twice the rows' areas

    @classmethod
    def from_surface(cls, surface: MeshSurface) -> FacetTable:
        # planar facets of >= 2 adjacent coplanar faces, and single faces,
        # numbered by their first face (so the order, and the contacts a seed
        # gives, depend on the mesh alone); degenerate faces are in none
        labels = planar_facet_labels(surface.mesh)
        faces = np.flatnonzero(labels >= 0)
        row_face = faces[np.argsort(labels[faces], kind="stable")]
        row_facet = labels[row_face]
        count = int(row_facet.max()) + 1
        row_count = np.bincount(row_facet, minlength=count)
        row_start = np.concatenate(([0], np.cumsum(row_count)[:-1]))

        # facet normal: the area-weighted mean of its faces' normals
        normals = np.zeros((count, 3))
        area_normals = surface.unit_normals * surface.twice_area[:, None]
        np.add.at(normals, row_facet, area_normals[row_face])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)

        coords = rows_rectangle_coordinates(
            surface.vertices, surface.faces[row_face], row_start, row_count, normals
        )
        origin = coords[:, 0]
        basis = np.stack((coords[:, 1] - origin, coords[:, 2] - origin), axis=2)  # columns
        determinant = basis[:, 0, 0] * basis[:, 1, 1] - basis[:, 0, 1] * basis[:, 1, 0]
        inverse = np.empty_like(basis)
        inverse[:, 0, 0] = basis[:, 1, 1]
        inverse[:, 1, 1] = basis[:, 0, 0]
        inverse[:, 0, 1] = -basis[:, 0, 1]
        inverse[:, 1, 0] = -basis[:, 1, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            inverse /= determinant[:, None, None]
        # a row flat in its frame covers no area there: never hit (NaN compares false)
        inverse[determinant == 0.0] = np.nan
        return cls(
            normals=normals,
            row_start=row_start,
            row_count=row_count,
            row_face=row_face,
            row_origin=origin,
            row_inverse=inverse,
            row_cumulative_area=np.cumsum(surface.twice_area[row_face]),
        )

    def sample(self, n: int, rng: np.random.Generator):
        """Draw ``n`` contacts: a facet uniformly, then a uniform point in it.

        Returns
        -------
        facet : (n,) int64, the facet of each contact
        face : (n,) int64, the mesh face the point lies in
        weights : (n, 3) float64, its barycentric coordinates in that face
        """
        facet = rng.integers(0, len(self.row_count), size=n)
        row = np.full(n, -1, dtype=np.int64)
        weights = np.zeros((n, 3))
        pending = np.arange(n)
        # paper §7.2: redraw in the bounding rectangle until the point is inside
        for _ in range(constants.FACET_REJECTION_ROUNDS):
            if pending.size == 0:
                break
            square = rng.random((pending.size, 2))
            hit, hit_weights = self._locate(facet[pending], square)
            inside = hit >= 0
            row[pending[inside]] = hit[inside]
            weights[pending[inside]] = hit_weights[inside]
            pending = pending[~inside]
        if pending.size:
            # the same distribution, drawn directly: a row of the facet by
            # area, then a uniform point in it
            start = self.row_start[facet[pending]]
            rows, pending_weights = uniform_in_triangles(
                rng, pending.size, self.row_cumulative_area, start,
                start + self.row_count[facet[pending]],
            )
            row[pending], weights[pending] = rows, pending_weights
        return facet, self.row_face[row], weights

    def _locate(self, facet: np.ndarray, square: np.ndarray):
        """Find the triangle row of each facet that holds each point.

        Parameters
        ----------
        facet : (k,) int, the facet of each point
        square : (k, 2) float, the point in that facet's unit square

        Returns
        -------
        row : (k,) int64, -1 where the point is in no triangle of its facet
        weights : (k, 3) float64, barycentric coordinates in that row
        """
        k = len(facet)
        row_of = np.full(k, -1, dtype=np.int64)
        weights_of = np.zeros((k, 3))
        counts = self.row_count[facet]
        ends = np.cumsum(counts)
        begin = 0
        while begin < k:
            # the largest run of points whose pairs fit in one chunk (at least one point)
            base = ends[begin - 1] if begin else 0
            end = max(int(np.searchsorted(ends, base + _PAIR_CHUNK, side="right")), begin + 1)
            span = slice(begin, end)
            point = np.repeat(np.arange(begin, end), counts[span])
            first_pair = ends[span] - counts[span] - base  # of each point, in this chunk
            offset = np.arange(len(point)) - np.repeat(first_pair, counts[span])
            row = np.repeat(self.row_start[facet[span]], counts[span]) + offset
            local = square[point] - self.row_origin[row]
            w12 = np.einsum("tij,tj->ti", self.row_inverse[row], local)
            w0 = 1.0 - w12[:, 0] - w12[:, 1]
            inside = np.flatnonzero((w0 >= 0.0) & (w12[:, 0] >= 0.0) & (w12[:, 1] >= 0.0))
            # a point on an edge shared by two rows goes to the first of them
            found, first = np.unique(point[inside], return_index=True)
            pick = inside[first]
            row_of[found] = row[pick]
            weights_of[found, 0] = w0[pick]
            weights_of[found, 1:] = w12[pick]
            begin = end
        return row_of, weights_of


def rows_rectangle_coordinates(vertices, row_faces, row_start, row_count, normals):
    """Each facet's triangles in the unit square of its minimum-area bounding rectangle.

    The smallest rectangle around a point set has a side along an edge of its
    convex hull (rotating calipers). A facet of few vertices, the common case,
    tries every pair of its vertices as a side direction (a superset of the
    hull's edges, so the same minimum); facets are batched by their number of
    faces and of vertices. A larger facet finds its hull first.

    Parameters
    ----------
    vertices : (v, 3) float
    row_faces : (t, 3) int, the faces of all facets, facet after facet
    row_start, row_count : (m,) int, where each facet's faces are in row_faces
    normals : (m, 3) float, unit normal of each facet's plane

    Returns
    -------
    coordinates : (t, 3, 2) float64 in [0, 1], each face corner in its
        facet's unit square
    """
    coords = np.empty((len(row_faces), 3, 2))
    e1, e2 = _plane_frames(normals)
    for size in np.unique(row_count).tolist():
        facets = np.flatnonzero(row_count == size)
        rows = row_start[facets][:, None] + np.arange(size)  # (G, size)
        corners = row_faces[rows].reshape(len(facets), 3 * size)  # vertex of each corner
        # each facet's distinct vertices, and each corner's index among them
        order = np.argsort(corners, axis=1, kind="stable")
        ordered = np.take_along_axis(corners, order, axis=1)
        first = np.ones(ordered.shape, dtype=bool)
        first[:, 1:] = ordered[:, 1:] != ordered[:, :-1]
        local = np.empty_like(ordered)
        np.put_along_axis(local, order, np.cumsum(first, axis=1) - 1, axis=1)
        distinct = first.sum(axis=1)
        for k in np.unique(distinct).tolist():
            which = np.flatnonzero(distinct == k)
            points = vertices[ordered[which][first[which]].reshape(len(which), k)]  # (W, k, 3)
            planar = np.stack(
                (
                    np.einsum("wkd,wd->wk", points, e1[facets[which]]),
                    np.einsum("wkd,wd->wk", points, e2[facets[which]]),
                ),
                axis=2,
            )  # (W, k, 2)
            if k <= _ALL_PAIRS_MAX_VERTICES:
                i, j = np.triu_indices(k, k=1)
                square = unit_square_coordinates(planar, planar[:, j] - planar[:, i])
            else:
                square = np.empty_like(planar)
                for row, xy in enumerate(planar):
                    hull = xy[convex_hull_2d(xy)]
                    hull_edges = np.roll(hull, -1, axis=0) - hull
                    square[row] = unit_square_coordinates(xy[None], hull_edges[None])[0]
            at_corners = np.take_along_axis(square, local[which][..., None], axis=1)
            coords[rows[which]] = at_corners.reshape(len(which), size, 3, 2)
    return coords


def _plane_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning each plane: (m, 3) unit normals -> (m, 3), (m, 3)."""
    helper = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    e1 = np.cross(normals, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(normals, e1)


def unit_square_coordinates(planar: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Points in the unit square of their smallest rectangle with a side along a direction.

    Parameters
    ----------
    planar : (G, K, 2) float, the points of each set
    directions : (G, P, 2) float, candidate side directions (any length, zero skipped)

    Returns
    -------
    coordinates : (G, K, 2) float64 in [0, 1]
    """
    length = np.linalg.norm(directions, axis=2, keepdims=True)
    along = np.divide(directions, length, out=np.zeros_like(directions), where=length > 0.0)
    across = np.stack((-along[..., 1], along[..., 0]), axis=2)
    u = np.einsum("gpd,gkd->gpk", along, planar)  # (G, P, K)
    v = np.einsum("gpd,gkd->gpk", across, planar)
    area = np.where(length[..., 0] > 0.0, np.ptp(u, axis=2) * np.ptp(v, axis=2), np.inf)
    best = np.argmin(area, axis=1)
    pick = np.arange(len(planar))
    u, v = u[pick, best], v[pick, best]  # (G, K)
    u = (u - u.min(axis=1, keepdims=True)) / np.ptp(u, axis=1, keepdims=True)
    v = (v - v.min(axis=1, keepdims=True)) / np.ptp(v, axis=1, keepdims=True)
    return np.stack((u, v), axis=2)


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Indices of the convex hull of 2D points, counter-clockwise (monotone chain).

    Parameters
    ----------
    points : (p, 2) float

    Returns
    -------
    hull : (h,) int64, no three consecutive hull points collinear
    """
    points = np.asarray(points, dtype=np.float64)
    order = np.lexsort((points[:, 1], points[:, 0])).tolist()
    xy = points.tolist()

    def turn(o, a, b):
        return (xy[a][0] - xy[o][0]) * (xy[b][1] - xy[o][1]) - (xy[a][1] - xy[o][1]) * (
            xy[b][0] - xy[o][0]
        )

    def chain(indices):
        out = []
        for i in indices:
            while len(out) >= 2 and turn(out[-2], out[-1], i) <= 0.0:
                out.pop()
            out.append(i)
        return out

    lower, upper = chain(order), chain(order[::-1])
    hull = lower[:-1] + upper[:-1]
    return np.array(hull if hull else order[:1], dtype=np.int64)
