"""Ferrari-Canny grasp quality on the true Coulomb cones, with a certified bracket.

The measures (Ferrari and Canny 1992, the "L1" grasp wrench space):

- the wrench of a force f at contact p is w = (f, (p - o) x f / L): torques
  about a reference point o (``torque_frame``: the mesh's centre of mass for a
  closed mesh, the contacts' centroid otherwise, or one given) divided by a
  characteristic length L, the object's largest distance from o;
- the grasp wrench space W is the convex hull of the four contacts' wrench
  sets with normal forces summing to at most 1: conv({0} and the wrenches of
  the forces n_i + t, t tangent, |t| <= mu, of each contact);
- ``epsilon`` is the radius of the largest origin-centred ball inside W (0
  when the origin is not interior, i.e. the grasp is not force closure);
  ``volume`` is W's 6-D volume.

On circular cones W is the hull of four ellipses and has no closed form, so
epsilon is computed between two bounds:

- lower: the pyramids whose edges n + mu (cos phi u + sin phi v) lie on the
  cone (m_i edge angles phi on contact i) are inside the cones, so the hull of
  their wrenches is inside the true W and its epsilon (its smallest facet
  offset, from Qhull: ``scipy.spatial.ConvexHull``) is a lower bound,
  ``epsilon_lo``;
- upper: for any unit direction u, the ball of radius epsilon lies in the
  half-space {w : u . w <= h(u)}, h the true W's support function, which has
  a closed form (each contact's cone slice reaches g . n + mu |g tangent|,
  g the force direction u stands for at that contact), so h(u) is an upper
  bound, ``epsilon_hi``.

The angles start uniform (``QUALITY_START_EDGES``) and are refined where the
bound is decided: each round takes the inner hull's facet nearest the origin
(normal u), records h(u) (the upper bound is the smallest seen), and adds, on
every contact whose true cone reaches past that facet, an edge at the
contact's true support angle in direction u, which pushes the facet out.
Only the one facet that bounds epsilon is refined, so the hull keeps few
points (Qhull's cost grows with the cube of their number); it grows in
place (Qhull's incremental mode). Rounds stop when (hi - lo) / hi <= the
target width (``QUALITY_WIDTH``), no new edge appears, or a cone has
``QUALITY_MAX_EDGES`` edges.

The volume bracket is computed on request (``volume=True``; NaN otherwise):
the inscribed and the circumscribed pyramids (faces touching the cone along
the edges: edges midway at radius mu / cos(half the gap)) at the final
angles together with ``QUALITY_VOLUME_EDGES`` uniform ones; their hulls'
volumes bound W's (``volume_lo``, ``volume_hi``).

The epsilon bracket is widened by ``tol_quality.hull`` (times the wrenches' size) on
each side for Qhull's rounding and the seeded jitter that keeps Qhull's
points in general position, so it holds in floating point. Grasps whose
wrenches span fewer than six dimensions have epsilon = volume = 0 exactly
(status ``FLAT``). When the inner hull has the origin on its boundary, the
circumscribed pyramids' hull is built too: without the origin inside it,
epsilon is 0 exactly (``NOT_INTERIOR``). Qhull is retried on other seeded
jitters when it fails; a hull it still cannot build (status
``HULL_FAILED``) keeps the bounds that still hold (epsilon_lo = 0 at worst)
and NaN for the others, never an exception. A refined hull that fails stops
the refinement: when the bracket is then wider than the target, the status
is ``HULL_FAILED`` too (with both bounds finite), never ``INTERIOR``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..exact.grasp_matrix import contact_frames
from ..constants import (
    MAX_MESH_COORDINATE, QUALITY_BATCH, QUALITY_MAX_EDGES, QUALITY_START_EDGES, QUALITY_VOLUME_EDGES, QUALITY_WIDTH, tol_exact,
    tol_quality,
)
from ..errors import InvalidInputError
from ..validation import check_grasps, check_mu
from .batch_pool import BatchPool
from .wrench_space import InnerHull, circumscribed, edge_wrenches, hull_epsilon_volume, support, wrench_maps

__all__ = [
    "FLAT",
    "HULL_FAILED",
    "INTERIOR",
    "NOT_INTERIOR",
    "QUALITY_COLUMNS",
    "STATUS_NAMES",
    "GraspQuality",
    "QualityPool",
    "as_columns",
    "grasp_qualities",
    "grasp_quality",
    "torque_frame",
]

#: Status codes of a quality computation.
INTERIOR = 0  # the origin is inside the circumscribed W: a bracket with epsilon_hi > 0
NOT_INTERIOR = 1  # not even the circumscribed W has the origin inside: epsilon is exactly 0
FLAT = 2  # the wrenches span fewer than 6 dimensions: epsilon = volume = 0
HULL_FAILED = 3  # Qhull could not build a hull, so the bracket may be wider than asked: the bounds that held are kept (epsilon_lo >= 0), the rest NaN
STATUS_NAMES = {INTERIOR: "interior", NOT_INTERIOR: "not interior", FLAT: "flat", HULL_FAILED: "hull failed"}

#: The columns ``graspscan quality`` adds, in order.
QUALITY_COLUMNS = (
    "epsilon_lo",
    "epsilon_hi",
    "epsilon_width",
    "volume_lo",
    "volume_hi",
    "quality_edges",
    "quality_status",
)



@dataclass(frozen=True)
class GraspQuality:
    """The Ferrari-Canny bracket of one grasp.

    epsilon_lo <= epsilon (true cones) <= epsilon_hi, likewise the volume;
    ``width`` is (epsilon_hi - epsilon_lo) / epsilon_hi (0 when both are 0);
    ``edges`` the most cone edges any contact ended with; ``status`` one of
    the module's codes.
    """

    epsilon_lo: float
    epsilon_hi: float
    volume_lo: float
    volume_hi: float
    width: float
    edges: int
    status: int

    def __post_init__(self):
        for name in ("epsilon_lo", "epsilon_hi", "volume_lo", "volume_hi", "width"):
            object.__setattr__(self, name, float(getattr(self, name)))


def torque_frame(contact_points, mesh=None, origin=None) -> tuple[np.ndarray, float]:
    """The torque reference point and characteristic length of an object.

    Parameters
    ----------
    contact_points : (n, 3) float
        The run's contacts (their centroid is the reference point when there
        is no closed mesh and no ``origin``).
    mesh : trimesh.Trimesh or None
        The object: its centre of mass when it is closed (watertight).
    origin : (3,) float or None
        A reference point given by the user; takes precedence.

    Returns
    -------
    origin : (3,) float64
    length : float
        The object's largest distance from ``origin``: over the mesh's
        vertices, or over the contacts when there is no mesh.

    Raises
    ------
    InvalidInputError
        ``origin`` is not three finite numbers of magnitude at most
        ``MAX_MESH_COORDINATE`` (as meshes), or the object has no extent
        about it.
    """
    points = np.asarray(contact_points, dtype=np.float64).reshape(-1, 3)
    if origin is not None:
        centre = np.asarray(origin, dtype=np.float64)
        if centre.shape != (3,) or not np.isfinite(centre).all():
            raise InvalidInputError(f"the torque origin must be three finite numbers, got {origin!r}")
        if np.abs(centre).max() > MAX_MESH_COORDINATE:
            shown = ", ".join(f"{x:g}" for x in centre)
            raise InvalidInputError(
                f"--torque-origin {shown}: each coordinate must be at most {MAX_MESH_COORDINATE:g} in magnitude, "
                "as a mesh's are"
            )
    elif mesh is not None and mesh.is_watertight:
        centre = np.asarray(mesh.center_mass, dtype=np.float64)
    else:
        centre = points.mean(axis=0)
    extent = np.asarray(mesh.vertices, dtype=np.float64) if mesh is not None else points
    length = float(np.linalg.norm(extent - centre, axis=1).max())
    if not np.isfinite(length) or length <= 0.0:
        raise InvalidInputError("the object has no extent about the torque origin (all its points coincide)")
    return centre, length


def _uniform(count: int) -> np.ndarray:
    return 2.0 * np.pi * np.arange(count) / count


def _inscribed(maps: np.ndarray, angles: list[np.ndarray], mu: float) -> np.ndarray:
    """Wrenches of the inscribed pyramids' edges at ``angles`` (four arrays)."""
    owner = np.repeat(np.arange(4), [len(a) for a in angles])
    every = np.concatenate(angles)
    return edge_wrenches(maps, owner, every, np.full(len(every), mu))


def _outer(maps: np.ndarray, angles: list[np.ndarray], mu: float) -> np.ndarray:
    """Wrenches of the circumscribed pyramids' edges, faces touching the cone at ``angles``."""
    edge_angles, radii = circumscribed(angles, mu)
    owner = np.repeat(np.arange(4), [len(a) for a in angles])
    return edge_wrenches(maps, owner, np.concatenate(edge_angles), np.concatenate(radii))


def grasp_quality(
    points,
    normals,
    mu: float,
    origin,
    length: float,
    *,
    width: float = QUALITY_WIDTH,
    edges: int = QUALITY_START_EDGES,
    max_edges: int = QUALITY_MAX_EDGES,
    adaptive: bool = True,
    volume: bool = False,
) -> GraspQuality:
    """The Ferrari-Canny bracket of one grasp (module docstring).

    Parameters
    ----------
    points : (4, 3) float
        Contact positions.
    normals : (4, 3) float
        Inward contact normals (normalised here).
    mu : float
        Coulomb friction coefficient, > 0.
    origin : (3,) float
        Torque reference point (``torque_frame``).
    length : float
        Characteristic length: torques are divided by it.
    width : float
        Stop refining once (hi - lo) / hi is at most this.
    edges : int
        Uniform edges per cone to start with (>= 3).
    max_edges : int
        Stop refining once a cone has this many edges.
    adaptive : bool
        False: just the uniform ``edges``-edge pyramids, no refinement (then
        ``epsilon_hi`` is the circumscribed pyramids' epsilon).
    volume : bool
        Also bracket the volume (NaN otherwise, 0 when ``FLAT``).

    Returns
    -------
    GraspQuality
    """
    _, n, _ = check_grasps(points, normals)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 4, 3)  # the given positions: epsilon has units
    mu = check_mu(mu)
    if edges < 3:
        raise InvalidInputError(f"a polyhedral cone needs at least 3 edges, got {edges}")
    maps = wrench_maps(contact_frames(n[0]), (p[0] - np.asarray(origin, dtype=np.float64)) / float(length))
    angles = [_uniform(edges) for _ in range(4)]
    inscribed = _inscribed(maps, angles, mu)
    singular = np.linalg.svd(inscribed, compute_uv=False)
    if singular[-1] <= tol_exact.rank * singular[0]:
        return GraspQuality(0.0, 0.0, 0.0, 0.0, 0.0, edges, FLAT)
    # Qhull's rounding and the jitter, relative to the wrenches' size (the circumscribed ones are the largest)
    slack = tol_quality.hull * float(np.abs(inscribed).max()) / np.cos(np.pi / edges)
    inner = InnerHull(inscribed, slack)
    if not inner.ok:
        return GraspQuality(0.0, np.nan, 0.0, np.nan, 1.0, edges, HULL_FAILED)
    lo, support_bound, cut_short = 0.0, np.inf, False
    while True:
        epsilon, normal, offset = inner.nearest()
        if epsilon == 0.0:
            # The origin is on the inner hull's boundary: perhaps outside the circumscribed pyramids' hull
            # too, and then epsilon is 0 exactly, whatever the refinement.
            outer = hull_epsilon_volume(_outer(maps, angles, mu), slack)
            if outer is not None and outer[0] == 0.0:
                count = max(len(a) for a in angles)
                return GraspQuality(0.0, 0.0, *_volumes(maps, angles, mu, slack, volume, inner), 0.0, count, NOT_INTERIOR)
        lo = max(lo, epsilon - slack)
        unit = normal / np.linalg.norm(normal)
        values, support_angles = support(maps, unit[None, :], mu)
        # W's support value: the contacts' largest, or 0 (the origin is in W) when every one is negative
        support_bound = min(support_bound, max(float(values.max()), 0.0))
        hi = support_bound + slack
        if not adaptive or hi - lo <= width * hi or max(len(a) for a in angles) >= max_edges:
            break
        added = [
            _new_angle(angles[i], support_angles[0, i]) if values[0, i] > offset and len(angles[i]) < max_edges else None
            for i in range(4)
        ]
        fresh = [i for i in range(4) if added[i] is not None]
        if not fresh:
            break  # no new edge: the refinement has converged as far as it can
        for i in fresh:
            angles[i] = np.sort(np.append(angles[i], added[i]))
        wrenches = edge_wrenches(maps, np.array(fresh), np.array([added[i] for i in fresh]), np.full(len(fresh), mu))
        if not inner.add(wrenches):
            cut_short = True
            break  # keep this round's bounds: they hold
    count = max(len(a) for a in angles)
    lo = max(lo, 0.0)
    if not adaptive:  # the uniform pyramids alone: hi is the circumscribed ones' epsilon (nested as edges are added)
        outer = hull_epsilon_volume(_outer(maps, angles, mu), slack)
        hi = np.nan if outer is None else outer[0] + slack if outer[0] > 0.0 else 0.0
    volume_lo, volume_hi = _volumes(maps, angles, mu, slack, volume, inner if inner.ok else None)
    spread = (hi - lo) / hi if hi > 0.0 else 0.0
    if cut_short and spread > width:
        # the bounds hold, but the bracket is wider than asked because Qhull failed: say so
        return GraspQuality(lo, hi, volume_lo, volume_hi, spread, count, HULL_FAILED)
    return GraspQuality(lo, hi, volume_lo, volume_hi, spread, count, INTERIOR if hi > 0.0 else NOT_INTERIOR)


def _new_angle(angles: np.ndarray, angle: float) -> float | None:
    """``angle`` in [0, 2 pi), or None when within ``tol_quality.same_edge_angle`` of one of ``angles``."""
    angle = float(np.mod(angle, 2.0 * np.pi))
    gap = np.abs(np.mod(angles - angle + np.pi, 2.0 * np.pi) - np.pi)
    return angle if gap.min() > tol_quality.same_edge_angle else None


def _volumes(maps, angles, mu, slack, wanted: bool, inner: InnerHull | None) -> tuple[float, float]:
    """(volume_lo, volume_hi): the pyramids at ``angles`` and ``QUALITY_VOLUME_EDGES`` uniform edges; NaN unless wanted.

    The inscribed hull is ``inner`` grown by the uniform edges it lacks (NaN
    when that fails), the circumscribed one is built once (NaN when it fails).
    """
    if not wanted:
        return np.nan, np.nan
    merged = []
    for a in angles:
        extra = [x for x in _uniform(QUALITY_VOLUME_EDGES) if _new_angle(a, x) is not None]
        merged.append(np.sort(np.concatenate([a, extra])) if extra else a)
    volume_lo = np.nan
    if inner is not None:
        owner = np.repeat(np.arange(4), [len(m) - len(a) for m, a in zip(merged, angles)])
        extra = np.concatenate([np.setdiff1d(m, a) for m, a in zip(merged, angles)])
        if not len(extra) or inner.add(edge_wrenches(maps, owner, extra, np.full(len(extra), mu))):
            volume_lo = inner.volume
    outer = hull_epsilon_volume(_outer(maps, merged, mu), slack)
    return volume_lo, (outer[1] if outer is not None else np.nan)


# --------------------------------------------------------------------------
# many grasps, in worker processes

def _rows(points: np.ndarray, normals: np.ndarray, mu, origin, length, options) -> np.ndarray:
    """(K, 7) float64 rows of ``QUALITY_COLUMNS`` for (K, 4, 3) grasps."""
    out = np.empty((len(points), len(QUALITY_COLUMNS)))
    for k in range(len(points)):
        q = grasp_quality(points[k], normals[k], mu, origin, length, **options)
        out[k] = (q.epsilon_lo, q.epsilon_hi, q.width, q.volume_lo, q.volume_hi, q.edges, q.status)
    return out


def _quality_worker(args: tuple) -> Callable:
    """A worker's function: (points, normals) batch -> its (K, 7) rows (``BatchPool``)."""
    return lambda batch: _rows(*batch, *args)


def as_columns(table: np.ndarray) -> dict[str, np.ndarray]:
    """(K, 7) rows -> dict of (K,) arrays keyed by ``QUALITY_COLUMNS`` (int16 edges, int8 status)."""
    columns = {name: table[:, c] for c, name in enumerate(QUALITY_COLUMNS)}
    columns["quality_edges"] = columns["quality_edges"].astype(np.int16)
    columns["quality_status"] = columns["quality_status"].astype(np.int8)
    return columns


class QualityPool(BatchPool):
    """``grasp_quality`` of batches of grasps, in this process (1 worker) or a pool of ``workers`` processes.

    ``rate(batches)`` yields each batch's (K, 7) rows of ``QUALITY_COLUMNS``
    per (points (K, 4, 3), normals (K, 4, 3)) batch, in order
    (``batch_pool.BatchPool``). The results do not depend on the number of
    workers (each grasp's computation is seeded by itself).
    """

    def __init__(self, mu: float, origin, length: float, *, workers: int = 1, **options):
        args = (check_mu(mu), np.asarray(origin, dtype=np.float64), float(length), options)
        super().__init__(_quality_worker, (args,), workers=workers)


def grasp_qualities(
    points,
    normals,
    mu: float,
    origin,
    length: float,
    *,
    workers: int = 1,
    batch_size: int = QUALITY_BATCH,
    on_progress: Callable[[int], None] | None = None,
    **options,
) -> dict[str, np.ndarray]:
    """``grasp_quality`` of K grasps, in ``workers`` processes.

    Parameters
    ----------
    points, normals : (K, 4, 3) float
    mu, origin, length, options
        As for ``grasp_quality``.
    workers : int
        Worker processes; 1 computes in this process.
    on_progress : callable, optional
        Called with the number of grasps finished so far after each batch.

    Returns
    -------
    dict of (K,) arrays, keyed by ``QUALITY_COLUMNS``: float64 bounds and
    width, int16 edges, int8 status.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 4, 3)
    q = np.asarray(normals, dtype=np.float64).reshape(-1, 4, 3)
    batches = [(p[a : a + batch_size], q[a : a + batch_size]) for a in range(0, len(p), batch_size)]
    parts, done = [], 0
    with QualityPool(mu, origin, length, workers=min(workers, max(len(batches), 1)), **options) as pool:
        for rows in pool.rate(batches):
            parts.append(rows)
            done += len(rows)
            if on_progress:
                on_progress(done)
    return as_columns(np.concatenate(parts) if parts else np.empty((0, len(QUALITY_COLUMNS))))
