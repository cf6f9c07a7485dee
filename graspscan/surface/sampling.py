"""Sampling contacts on a mesh's surface.

Two samplers:

- ``"facet"`` (the default) is the paper's scheme (§7.2): pick a facet (a
  maximal group of adjacent coplanar faces) uniformly at random, then draw
  points uniformly in the facet's smallest bounding rectangle until one falls
  inside the facet. Every facet gets the same expected number of contacts,
  whatever its area, and the contact is uniform within its facet.
- ``"area"``: uniform over the surface area (faces chosen by area, then a
  uniform barycentric point).

What a seed fixes: the contacts depend on the seed, the sampler, the normals
mode, n, and the mesh's vertex coordinates and triangle order as loaded
(facets are numbered by their first face; the area sampler walks faces in
order), not on the file format or the unit: a uniformly scaled mesh gives the
same contacts scaled, to rounding.

On a mesh of overlapping bodies both samplers keep to the outer surface: a
contact that lies inside another body (``bodies.Bodies.covered``) is drawn
again, facet and all, so the facet sampler is the paper's scheme conditioned
on the contact being reachable.

Normals point INTO the object: ``"face"`` gives the facet's (or face's) inward
normal; ``"smooth"`` interpolates area-weighted vertex normals across the
containing face, for tessellated curved objects.
"""

from __future__ import annotations

import functools
import hashlib
import operator
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from .. import constants
from ..contacts import Contacts
from ..errors import InvalidInputError, SamplingAdvice
from .admissible import Admissibility, Rejections, screen
from .bodies import Bodies
from .mesh import closed_shell_labels, degenerate_faces, planar_facet_labels

__all__ = ["NORMAL_MODES", "SAMPLERS", "SamplingAdvice", "auto_sampler", "facet_areas", "facet_sampler_advice", "sample_contacts"]

#: Names of the contact samplers.
SAMPLERS = ("facet", "area")
#: Names of the normal modes.
NORMAL_MODES = ("face", "smooth")

# Point-in-triangle tests run on at most about this many (candidate point,
# facet triangle) pairs at once, to bound memory on facets of many triangles.
_PAIR_CHUNK = 1 << 20

# Redraws stop early when none of the candidates of this many rounds passed
# the admissibility tests (8 n candidates, all refused: the admissible share of
# the surface is almost surely below 1 / n), instead of running every round.
_HOPELESS_ROUNDS = 8

# A facet of at most this many vertices finds its smallest bounding rectangle
# by trying every pair of vertices as a side direction; a larger one first
# finds its convex hull.
_ALL_PAIRS_MAX_VERTICES = 16

# The facet table of each live mesh, by id, with a digest of the mesh's
# vertices and faces: the facets' geometry is computed once per mesh, and
# again only if the mesh changes. An entry goes when its mesh is collected.
_FACET_TABLES: dict[int, tuple[bytes, _FacetTable]] = {}


def sample_contacts(
    mesh: trimesh.Trimesh,
    n: int,
    rng: np.random.Generator | int | None = None,
    sampler: str = "facet",
    normals: str = "face",
    admissible: Sequence[Admissibility] = (),
    rejections: Rejections | None = None,
) -> Contacts:
    """Sample ``n`` contacts on the surface of ``mesh``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        An outward-oriented mesh, as ``load_mesh`` returns it.
    n : int
        How many contacts, >= 1.
    rng : numpy.random.Generator, int or None
        Source of randomness; an int seeds a new Generator, so the same seed
        gives the same contacts. None draws fresh entropy.
    sampler : {"facet", "area"}
        ``"facet"``: the paper's scheme, a facet chosen uniformly, then
        rejection sampling in its minimum-area bounding rectangle.
        ``"area"``: uniform over the surface area.
    normals : {"face", "smooth"}
        ``"face"``: minus the outward normal of the facet (facet sampler) or
        face (area sampler). ``"smooth"``: minus the barycentric interpolation
        of the area-weighted vertex normals of the containing face, normalised.
    admissible : sequence of Admissibility
        Tests every contact must pass (``admissible.py``: edge clearance,
        reachability): a candidate one refuses is drawn again, facet and
        all, so the contacts follow the sampler's distribution restricted to
        the admissible surface. The tests see the contacts' final normals.
    rejections : Rejections or None
        Filled with the candidates each test refused.

    Returns
    -------
    contacts : Contacts
        ``points`` on the surface, unit inward ``normals``, and ``faces``, the
        index of the triangle each point lies in.

    Raises
    ------
    InvalidInputError
        ``n`` is not an integer >= 1, ``rng``, ``sampler`` or ``normals`` is
        not one of the accepted values, the mesh has no face of positive area,
        or (almost) none of its surface passes the ``admissible`` tests
        (not n contacts in ``constants.ADMISSIBLE_REDRAW_ROUNDS`` rounds).
    """
    if sampler not in SAMPLERS:
        raise InvalidInputError(f"sampler must be one of {', '.join(SAMPLERS)}; got {sampler!r}")
    if normals not in NORMAL_MODES:
        raise InvalidInputError(
            f"normals must be one of {', '.join(NORMAL_MODES)}; got {normals!r}"
        )
    count = _check_count(n)
    generator = _as_generator(rng)
    surface = _Surface.from_mesh(mesh)

    if sampler == "facet":
        table = _facet_table(surface)

        def draw(k: int):
            facet, faces, weights = table.sample(k, generator)
            return faces, weights, -table.normals[facet]
    else:
        cumulative_area = np.cumsum(surface.twice_area)

        def draw(k: int):
            faces, weights = _uniform_in_triangles(
                generator, k, cumulative_area, np.zeros(k, dtype=np.int64), np.full(k, len(surface.faces), dtype=np.int64)
            )
            return faces, weights, -surface.unit_normals[faces]

    faces, weights, inward = draw(count)
    points = np.einsum("ni,nij->nj", weights, surface.triangles[faces])
    bodies = Bodies.from_arrays(surface.vertices, surface.faces, closed_shell_labels(surface.faces))
    if bodies.may_overlap:
        # only the outer surface: a contact inside another body is drawn again, facet and all
        for _ in range(constants.COVERED_REDRAW_ROUNDS):
            again = np.flatnonzero(bodies.covered(points, faces))
            if again.size == 0:
                break
            faces[again], weights[again], inward[again] = draw(again.size)
            points[again] = np.einsum("ni,nij->nj", weights[again], surface.triangles[faces[again]])
        else:
            if bodies.covered(points, faces).any():
                raise InvalidInputError(
                    f"could not place {count} contacts on the outer surface in {constants.COVERED_REDRAW_ROUNDS} "
                    "rounds: almost all of the mesh's surface lies inside its other bodies"
                )
    if admissible:
        _redraw_inadmissible(
            count, draw, surface, bodies, normals, (faces, weights, inward, points), admissible, rejections
        )
    if normals == "smooth":
        inward = -surface.smooth_normals(faces, weights, -inward)
    return Contacts(points, inward, faces)


def _redraw_inadmissible(count, draw, surface, bodies, normals, arrays, admissible, rejections) -> None:
    """Draw again, in place, every candidate an admissibility test refuses (or another body covers)."""
    faces, weights, inward, points = arrays
    tally = rejections if rejections is not None else Rejections()

    def final_normals(rows):
        if normals == "smooth":
            return -surface.smooth_normals(faces[rows], weights[rows], -inward[rows])
        return inward[rows]

    pending = np.arange(count)
    tally.drawn += count
    admitted = 0
    for round_ in range(constants.ADMISSIBLE_REDRAW_ROUNDS):
        covered = bodies.covered(points[pending], faces[pending]) if bodies.may_overlap else np.zeros(pending.size, bool)
        tested = pending[~covered]
        keep = screen(admissible, points[tested], final_normals(tested), tally)
        admitted += int(keep.sum())
        pending = np.concatenate((pending[covered], tested[~keep]))
        if pending.size == 0:
            return
        if round_ == constants.ADMISSIBLE_REDRAW_ROUNDS - 1 or (round_ + 1 >= _HOPELESS_ROUNDS and not admitted):
            break
        pending.sort()
        faces[pending], weights[pending], inward[pending] = draw(pending.size)
        points[pending] = np.einsum("ni,nij->nj", weights[pending], surface.triangles[faces[pending]])
        tally.drawn += pending.size
    raise InvalidInputError(
        f"could not place {count:,} contacts: of {tally.drawn:,} candidates drawn, {tally.total:,} were rejected ({tally.breakdown()}), so (almost) none of the surface is admissible; "
        "give a smaller --edge-clearance, --finger-radius or --approach-length"
    )


def facet_areas(mesh: trimesh.Trimesh) -> np.ndarray:
    """The area of each planar facet the facet sampler draws from: (m,) float64."""
    table = _facet_table(_Surface.from_mesh(mesh))
    cumulative = table.row_cumulative_area
    end = cumulative[table.row_start + table.row_count - 1]
    before = np.where(table.row_start > 0, cumulative[np.maximum(table.row_start - 1, 0)], 0.0)
    return 0.5 * (end - before)


def facet_sampler_advice(mesh: trimesh.Trimesh) -> str | None:
    """One line of advice when the facet sampler would crowd contacts onto a small part of the surface.

    The facet sampler gives every facet the same expected number of contacts
    (paper §7.2), so on a mesh whose facet areas vary widely (a scan, a fine
    or uneven triangulation) half the contacts land on the small facets.
    Returns None when the largest facet is at most
    ``constants.FACET_AREA_SPREAD_ADVICE`` times the smallest.
    """
    areas = facet_areas(mesh)
    spread = areas.max() / areas.min()
    if spread <= constants.FACET_AREA_SPREAD_ADVICE:
        return None
    smallest_half = np.sort(areas)[: len(areas) // 2].sum() / areas.sum()
    return (
        f"facet areas vary {spread:,.0f}-fold: the facet sampler puts the same share of contacts on every facet, "
        f"so half of them land on {smallest_half:.1%} of the surface; --sampler area samples uniformly by area "
        "(better for scanned or finely triangulated meshes)"
    )


def auto_sampler(mesh: trimesh.Trimesh) -> tuple[str, float]:
    """``--sampler auto``'s choice for ``mesh``, and why: ("facet" or "area", largest facet area / smallest).

    The paper's facet sampler when the largest planar facet is at most
    ``constants.AUTO_SAMPLER_FACET_SPREAD`` times the smallest, else
    area-uniform sampling (the facet sampler would crowd the contacts onto
    the small facets).
    """
    areas = facet_areas(mesh)
    spread = float(areas.max() / areas.min())
    return ("facet" if spread <= constants.AUTO_SAMPLER_FACET_SPREAD else "area"), spread


def _facet_table(surface: _Surface) -> _FacetTable:
    """The facet table of the surface's mesh, built once per mesh (see _FACET_TABLES)."""
    digest = hashlib.blake2b(surface.vertices.tobytes(), digest_size=16)
    digest.update(surface.faces.tobytes())
    digest = digest.digest()
    key = id(surface.mesh)
    cached = _FACET_TABLES.get(key)
    if cached is not None and cached[0] == digest:
        return cached[1]
    table = _FacetTable.from_surface(surface)
    if cached is None:
        weakref.finalize(surface.mesh, _FACET_TABLES.pop, key, None)
    _FACET_TABLES[key] = (digest, table)
    return table


# --------------------------------------------------------------------------
# arguments


def _check_count(n) -> int:
    """``n`` as a Python int >= 1."""
    if isinstance(n, (bool, np.bool_)):
        raise InvalidInputError(f"n (number of contacts) must be an integer >= 1, got {n!r}")
    try:
        count = operator.index(n)
    except TypeError:
        raise InvalidInputError(
            f"n (number of contacts) must be an integer >= 1, got {n!r}"
        ) from None
    if count < 1:
        raise InvalidInputError(f"n (number of contacts) must be an integer >= 1, got {count}")
    return count


def _as_generator(rng) -> np.random.Generator:
    """A numpy Generator from a Generator, an int seed or None (never the global state)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng()
    if isinstance(rng, (bool, np.bool_)) or not isinstance(rng, (int, np.integer)):
        raise InvalidInputError(
            f"rng must be a numpy.random.Generator, an int seed or None, got {type(rng).__name__}"
        )
    if rng < 0:
        raise InvalidInputError(f"rng seed must be >= 0, got {rng}")
    return np.random.default_rng(int(rng))


# --------------------------------------------------------------------------
# the mesh's geometry, as the samplers use it


@dataclass(frozen=True)
class _Surface:
    """The triangles of a mesh and the per-face quantities the samplers use."""

    vertices: np.ndarray  # (v, 3) float64
    faces: np.ndarray  # (f, 3) int64
    triangles: np.ndarray  # (f, 3, 3) float64
    twice_area: np.ndarray  # (f,) float64, zero for degenerate faces
    unit_normals: np.ndarray  # (f, 3) float64, outward by the winding
    mesh: trimesh.Trimesh

    @classmethod
    def from_mesh(cls, mesh) -> _Surface:
        if not isinstance(mesh, trimesh.Trimesh):
            raise InvalidInputError(f"mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
            raise InvalidInputError("mesh has no triangles to sample")
        if not np.isfinite(vertices).all():
            raise InvalidInputError("mesh has a non-finite vertex coordinate (NaN or inf)")
        triangles = vertices[faces]
        cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        twice_area = np.linalg.norm(cross, axis=1)
        scale = float(np.linalg.norm(np.ptp(triangles.reshape(-1, 3), axis=0)))
        # a degenerate face has no normal and (almost) no area: never sample it
        usable = ~degenerate_faces(triangles, scale)
        if not usable.any():
            raise InvalidInputError("mesh has no face of positive area to sample")
        twice_area = np.where(usable, twice_area, 0.0)
        unit = np.zeros_like(cross)
        unit[usable] = cross[usable] / twice_area[usable, None]
        return cls(vertices, faces, triangles, twice_area, unit, mesh)

    @functools.cached_property
    def vertex_normals(self) -> np.ndarray:
        """(v, 3) float64: unit outward vertex normals, area-weighted (zero where they cancel out)."""
        # each face adds its cross product (twice its area times its normal)
        # to its three vertices: an area-weighted sum
        area_normals = self.unit_normals * self.twice_area[:, None]
        vertex = np.zeros_like(self.vertices)
        np.add.at(vertex, self.faces, area_normals[:, None, :])
        length = np.linalg.norm(vertex, axis=1, keepdims=True)
        return np.divide(vertex, length, out=np.zeros_like(vertex), where=length > 0.0)

    def smooth_normals(self, faces: np.ndarray, weights: np.ndarray, fallback: np.ndarray):
        """Outward normals interpolated from area-weighted vertex normals.

        Parameters
        ----------
        faces : (n,) int
        weights : (n, 3) float, barycentric coordinates in those faces
        fallback : (n, 3) float, unit outward normals used where the
            interpolation cancels out

        Returns
        -------
        normals : (n, 3) float64, unit
        """
        blended = np.einsum("ni,nij->nj", weights, self.vertex_normals[self.faces[faces]])
        length = np.linalg.norm(blended, axis=1, keepdims=True)
        return np.where(length > 0.0, blended / np.where(length > 0.0, length, 1.0), fallback)


@dataclass(frozen=True)
class _FacetTable:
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
    def from_surface(cls, surface: _Surface) -> _FacetTable:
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

        coords = _rows_rectangle_coordinates(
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
            rows, pending_weights = _uniform_in_triangles(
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


def _uniform_in_triangles(rng, n, cumulative_area, start, stop):
    """Uniform points in triangles: a row in [start, stop) by area, then barycentric.

    Parameters
    ----------
    cumulative_area : (t,) float, running sum of the rows' (twice) areas
    start, stop : (n,) int, the range of rows each point chooses from

    Returns
    -------
    row : (n,) int64
    weights : (n, 3) float64, uniform barycentric coordinates
    """
    before = np.where(start > 0, cumulative_area[np.maximum(start - 1, 0)], 0.0)
    total = cumulative_area[stop - 1] - before
    target = before + rng.random(n) * total
    row = np.searchsorted(cumulative_area, target, side="right")
    row = np.clip(row, start, stop - 1)
    # sqrt trick: (1 - sqrt(r1), sqrt(r1)(1 - r2), sqrt(r1) r2) is uniform on a triangle
    r = rng.random((n, 2))
    root = np.sqrt(r[:, 0])
    weights = np.column_stack((1.0 - root, root * (1.0 - r[:, 1]), root * r[:, 1]))
    return row.astype(np.int64), weights


def _rows_rectangle_coordinates(vertices, row_faces, row_start, row_count, normals):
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
                square = _unit_square_coordinates(planar, planar[:, j] - planar[:, i])
            else:
                square = np.empty_like(planar)
                for row, xy in enumerate(planar):
                    hull = xy[convex_hull_2d(xy)]
                    hull_edges = np.roll(hull, -1, axis=0) - hull
                    square[row] = _unit_square_coordinates(xy[None], hull_edges[None])[0]
            at_corners = np.take_along_axis(square, local[which][..., None], axis=1)
            coords[rows[which]] = at_corners.reshape(len(which), size, 3, 2)
    return coords


def _plane_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning each plane: (m, 3) unit normals -> (m, 3), (m, 3)."""
    helper = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    e1 = np.cross(normals, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(normals, e1)


def _unit_square_coordinates(planar: np.ndarray, directions: np.ndarray) -> np.ndarray:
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
