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
both are computed between two polyhedral approximations of every cone, with
the same m_i edge angles phi_1 .. phi_m on contact i:

- inscribed: the pyramid whose edges n + mu (cos phi u + sin phi v) lie on
  the cone; its W is inside the true W, so its epsilon and volume are lower
  bounds (``epsilon_lo``, ``volume_lo``);
- circumscribed: the pyramid whose faces touch the cone along those edges
  (the edges at the angles midway, at radius mu / cos(half the gap)); its W
  contains the true W: upper bounds (``epsilon_hi``, ``volume_hi``).

Qhull (``scipy.spatial.ConvexHull``) gives each hull's facets; epsilon is the
smallest facet offset. The angles start uniform (``QUALITY_START_EDGES``)
and are refined where it matters: each round adds, on every contact whose
true cone reaches past one of the inscribed hull's facets nearest the origin,
an edge at that contact's true support point in the facet's normal
direction (adding edges only grows the inscribed hull and only shrinks the
circumscribed one). The true cones' support value h(u) in those facet
directions u is a second upper bound (the ball of radius epsilon lies in
{w : u . w <= h(u)}); ``epsilon_hi`` is the smaller of the two. Rounds stop
when (hi - lo) / hi <= the target width (2% by default) or a cone has
``QUALITY_MAX_EDGES`` edges; the circumscribed hull is built once, on the
final angles.

The epsilon bracket is widened by ``tol_quality.hull`` (times the wrenches' size) on
each side for Qhull's rounding, so it holds in floating point. Grasps whose
wrenches span fewer than six dimensions have epsilon = volume = 0 exactly
(status ``FLAT``). Qhull is retried on other seeded jitters when it fails;
a hull it still cannot build (status ``HULL_FAILED``) keeps the bounds that
still hold (epsilon_lo = 0 at worst) and NaN for the others, never an
exception. A refined hull that fails stops the refinement: when the bracket
is then wider than the target, the status is ``HULL_FAILED`` too (with both
bounds finite), never ``INTERIOR``.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..exact.grasp_matrix import contact_frames
from ..constants import MAX_MESH_COORDINATE, QUALITY_MAX_EDGES, QUALITY_START_EDGES, QUALITY_WIDTH, tol_exact, tol_quality
from ..errors import InvalidInputError
from ..validation import check_grasps, check_mu

__all__ = [
    "FLAT",
    "HULL_FAILED",
    "INTERIOR",
    "NOT_INTERIOR",
    "QUALITY_COLUMNS",
    "STATUS_NAMES",
    "GraspQuality",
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

#: Facets refined per hull and round: the ones nearest the origin.
_REFINED_FACETS = 4
#: Seeded jitters tried per hull before it counts as failed (Qhull's facet
#: merges fail on some jitters of a point set and not on others).
_HULL_ATTEMPTS = 4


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


def _wrench_sets(frames, arms, angles, radii):
    """Wrenches of the edges of one polyhedral cone per contact.

    frames : (4, 3, 3), columns normal, u, v; arms : (4, 3) (p - o) / L;
    angles, radii : four (m_i,) arrays. Returns (sum m_i, 6) and the (sum m_i,)
    contact index of each row.
    """
    rows, owner = [], []
    for i in range(4):
        a, r = angles[i], radii[i]
        forces = frames[i, :, 0] + (r * np.cos(a))[:, None] * frames[i, :, 1] + (r * np.sin(a))[:, None] * frames[i, :, 2]
        rows.append(np.concatenate([forces, np.cross(arms[i], forces)], axis=1))
        owner.append(np.full(len(a), i))
    return np.concatenate(rows), np.concatenate(owner)


def _circumscribed(angles: list[np.ndarray], mu: float):
    """Edge angles and radii of the pyramids whose faces touch the cone at ``angles``."""
    edge_angles, radii = [], []
    for a in angles:
        following = np.append(a[1:], a[0] + 2.0 * np.pi)
        half_gap = 0.5 * (following - a)
        edge_angles.append(a + half_gap)
        radii.append(mu / np.cos(half_gap))
    return edge_angles, radii


def _hull(wrenches: np.ndarray, slack: float):
    """Hull of conv({0}, wrenches), or None when Qhull fails on every jitter tried.

    The wrenches are first moved by a seeded pseudo-random amount of at
    most ``slack / 10`` per coordinate (so by less than ``slack / 4``):
    points in general position keep Qhull clear of the facet merges that
    make it fail on the many coplanar edges of these cones. A move of
    every point by at most r changes the hull's support function, hence
    epsilon, by at most r, which the caller's ``slack`` covers. When Qhull
    still fails, the next seed's jitter is tried, up to ``_HULL_ATTEMPTS``.

    Returns
    -------
    (epsilon, volume, normals (f, 6), offsets (f,)) for the f facets nearest the origin.
    """
    hull = None
    for seed in range(_HULL_ATTEMPTS):
        jitter = np.random.default_rng(seed).uniform(-0.1 * slack, 0.1 * slack, size=wrenches.shape)
        points = np.vstack([np.zeros((1, 6)), wrenches + jitter])
        try:
            hull = ConvexHull(points)
            break
        except (QhullError, ValueError):
            continue
    if hull is None:
        return None
    offsets = -hull.equations[:, -1]  # distance of each facet's plane from the origin
    order = np.argsort(offsets)
    # The origin is point 0: a hull vertex means it is on the boundary.
    epsilon = 0.0 if 0 in hull.vertices else max(float(offsets[order[0]]), 0.0)
    nearest = order[np.unique(np.round(offsets[order], 12), return_index=True)[1][:_REFINED_FACETS]]
    return epsilon, float(hull.volume), hull.equations[nearest, :6], offsets[nearest]


def _support(frames, arms, direction, mu):
    """Each contact's true-cone support value and support angle in a wrench direction.

    The wrench of force f at contact i dotted with u = (u_f, u_t) is f . g_i,
    g_i = u_f + u_t x arm_i; over the cone's slice n + t (|t| <= mu) its
    maximum is g.n + mu |g tangent|, at the tangent angle of g.
    """
    g = direction[:3][None, :] + np.cross(direction[3:][None, :], arms)  # (4, 3)
    along = np.einsum("ij,ijk->ik", g, frames)  # (4, 3): g . n, g . u, g . v
    values = along[:, 0] + mu * np.hypot(along[:, 1], along[:, 2])
    return values, np.arctan2(along[:, 2], along[:, 1])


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
        False: just the uniform ``edges``-edge pyramids, no refinement.

    Returns
    -------
    GraspQuality
    """
    _, n, _ = check_grasps(points, normals)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 4, 3)  # the given positions: epsilon has units
    mu = check_mu(mu)
    if edges < 3:
        raise InvalidInputError(f"a polyhedral cone needs at least 3 edges, got {edges}")
    frames = contact_frames(n[0])
    arms = (p[0] - np.asarray(origin, dtype=np.float64)) / float(length)
    angles = [2.0 * np.pi * np.arange(edges) / edges for _ in range(4)]
    inscribed, _ = _wrench_sets(frames, arms, angles, [np.full(edges, mu)] * 4)
    singular = np.linalg.svd(inscribed, compute_uv=False)
    if singular[-1] <= tol_exact.rank * singular[0]:
        return GraspQuality(0.0, 0.0, 0.0, 0.0, 0.0, edges, FLAT)
    support_bound = np.inf  # min over explored unit directions u of the true W's support h(u) >= epsilon
    scale = _wrench_sets(frames, arms, *_circumscribed(angles, mu))[0]
    slack = tol_quality.hull * float(np.abs(scale).max())  # Qhull's rounding and the jitter, relative to the wrenches' size
    lo, inner = 0.0, None
    cut_short = False  # refinement stopped by a hull Qhull could not build, not by the width or the edges
    while True:
        # Rounds refine the inscribed pyramids: lo from their hull, hi from the true
        # support function in its critical facets' directions.
        inscribed, _ = _wrench_sets(frames, arms, angles, [np.full(len(a), mu) for a in angles])
        hull = _hull(inscribed, slack)
        if hull is None:
            cut_short = True
            break  # keep the last round's bound: it holds
        if inner is None and hull[0] == 0.0:
            # The origin is not inside the inscribed W: perhaps not even inside the circumscribed one,
            # and then epsilon is 0 exactly, whatever the refinement.
            outer = _hull(_wrench_sets(frames, arms, *_circumscribed(angles, mu))[0], slack)
            if outer is not None and outer[0] == 0.0:
                return GraspQuality(0.0, 0.0, hull[1], outer[1], 0.0, len(angles[0]), NOT_INTERIOR)
        inner = hull
        lo = max(lo, inner[0] - slack)
        if not adaptive:
            break
        added, bound = _refinement(frames, arms, mu, inner)
        support_bound = min(support_bound, bound)
        hi = support_bound + slack
        if hi - lo <= width * hi or max(len(a) for a in angles) >= max_edges:
            break
        merged = [_merge_angles(a, extra, max_edges) for a, extra in zip(angles, added)]
        if all(len(m) == len(a) for m, a in zip(merged, angles)):
            break  # no new edge: the refinement has converged as far as it can
        angles = merged
    # The circumscribed pyramids with faces at the final angles: hi and the volume's upper bound.
    circumscribed, _ = _wrench_sets(frames, arms, *_circumscribed(angles, mu))
    outer = _hull(circumscribed, slack)
    count = max(len(a) for a in angles)
    if inner is None:
        return GraspQuality(0.0, np.nan, 0.0, np.nan, 1.0, count, HULL_FAILED)
    lo = max(lo, 0.0)
    if outer is None:  # lo and the support bound still hold
        hi = support_bound + slack if np.isfinite(support_bound) else np.nan
        return GraspQuality(lo, hi, inner[1], np.nan, (hi - lo) / hi if hi > 0 else 1.0, count, HULL_FAILED)
    hi = min(outer[0] + slack, support_bound + slack) if outer[0] > 0.0 else 0.0
    spread = (hi - lo) / hi if hi > 0.0 else 0.0
    if hi > 0.0 and cut_short and spread > width:
        # the bounds hold, but the bracket is wider than asked because Qhull failed: say so
        return GraspQuality(lo, hi, inner[1], outer[1], spread, count, HULL_FAILED)
    return GraspQuality(lo, hi, inner[1], outer[1], spread, count, INTERIOR if hi > 0.0 else NOT_INTERIOR)


def _refinement(frames, arms, mu, inner):
    """New edge angles per contact from the inscribed hull's facets nearest the origin.

    For each such facet (unit normal u, offset d), a contact whose true cone
    reaches past it (support value h_i(u) > d) gets an edge at its true
    support angle in direction u, which pushes the facet out. Returns four
    (a_i,) arrays and min over those u of max_i h_i(u), the true W's support
    value h(u): an upper bound on epsilon (the ball of radius epsilon fits
    in the half-space {w : u . w <= h(u)}).
    """
    added = [[] for _ in range(4)]
    bound = np.inf
    for direction, offset in zip(inner[2], inner[3]):
        values, support = _support(frames, arms, direction, mu)
        bound = min(bound, float(values.max()))
        for i in np.flatnonzero(values > offset):
            added[i].append(support[i])
    return [np.asarray(a) for a in added], bound


def _merge_angles(angles: np.ndarray, extra: np.ndarray, max_edges: int) -> np.ndarray:
    """Sorted ``angles`` in [0, 2 pi) with up to ``max_edges - len(angles)`` of ``extra`` added.

    A new angle within ``tol_quality.same_edge_angle`` of one already there (around
    the circle) is dropped.
    """
    fresh: list[float] = []
    for angle in np.mod(extra, 2.0 * np.pi):
        if len(angles) + len(fresh) >= max_edges:
            break
        present = np.concatenate([angles, fresh])
        gap = np.abs(np.mod(present - angle + np.pi, 2.0 * np.pi) - np.pi)
        if gap.min() > tol_quality.same_edge_angle:
            fresh.append(float(angle))
    return np.sort(np.concatenate([angles, fresh])) if fresh else angles


# --------------------------------------------------------------------------
# many grasps, in worker processes

_worker_args: tuple | None = None


def _init_worker(args: tuple) -> None:
    global _worker_args
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C and terminates the pool
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker_args = args


def _rows(points: np.ndarray, normals: np.ndarray, mu, origin, length, options) -> np.ndarray:
    """(K, 7) float64 rows of ``QUALITY_COLUMNS`` for (K, 4, 3) grasps."""
    out = np.empty((len(points), len(QUALITY_COLUMNS)))
    for k in range(len(points)):
        q = grasp_quality(points[k], normals[k], mu, origin, length, **options)
        out[k] = (q.epsilon_lo, q.epsilon_hi, q.width, q.volume_lo, q.volume_hi, q.edges, q.status)
    return out


def _worker_rows(batch: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    assert _worker_args is not None, "worker not initialised"
    return _rows(*batch, *_worker_args)


def grasp_qualities(
    points,
    normals,
    mu: float,
    origin,
    length: float,
    *,
    workers: int = 1,
    batch_size: int = 32,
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
    mu = check_mu(mu)
    if workers < 1:
        raise InvalidInputError(f"workers must be >= 1, got {workers}")
    batches = [(p[a : a + batch_size], q[a : a + batch_size]) for a in range(0, len(p), batch_size)]
    args = (mu, np.asarray(origin, dtype=np.float64), float(length), options)
    parts, done = [], 0
    if workers == 1 or len(batches) <= 1:
        for batch in batches:
            parts.append(_rows(*batch, *args))
            done += len(batch[0])
            if on_progress:
                on_progress(done)
    else:
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        pool = context.Pool(min(workers, len(batches)), initializer=_init_worker, initargs=(args,))
        try:
            for rows in pool.imap(_worker_rows, batches):
                parts.append(rows)
                done += len(rows)
                if on_progress:
                    on_progress(done)
        finally:
            pool.terminate()
            pool.join()
    table = np.concatenate(parts) if parts else np.empty((0, len(QUALITY_COLUMNS)))
    columns = {name: table[:, c] for c, name in enumerate(QUALITY_COLUMNS)}
    columns["quality_edges"] = columns["quality_edges"].astype(np.int16)
    columns["quality_status"] = columns["quality_status"].astype(np.int8)
    return columns
