"""Normals of a point cloud: estimated, oriented consistently, turned inward.

Estimation (Hoppe et al. 1992, "Surface reconstruction from unorganized
points", §3.2): the normal at a point is the direction of least variance of
its K nearest neighbours (the point included), found with
``scipy.spatial.cKDTree``. The eigenvalues l0 <= l1 <= l2 of that covariance
give the point's planarity ``1 - 3 l0 / (l0 + l1 + l2)``: 1 on a plane, 0 where
the neighbours spread equally in every direction (a corner). Pauly's
"surface variation" l0 / (l0 + l1 + l2) is (1 - planarity) / 3.

Orientation (Hoppe §3.3): a PCA normal has no sign. Signs are propagated over
a minimum spanning tree of the neighbour graph weighted by ``1 - |n_i . n_j|``
(plus how far the edge leaves the two tangent planes, so that the tree runs
along the surface rather than across a thin object), flipping a normal when it
disagrees with its parent in the tree. Edges whose normals differ by more than
``EDGE_MAX_ANGLE_DEG`` or that cross the tangent planes steeply (the two faces
of a thin plate, or a sharp edge) are cut first: across them a sign cannot be
trusted, and each piece of surface they separate is a component of its own.
Points of low planarity (edges, corners) stay out of the tree and later take
the sign of their neighbours along the surface. K is chosen per cloud
(``adaptive_neighbors``): more on a noisy cloud, fewer on a thin object.

Inward, per component, by visibility:

1. The convex hull of the cloud (of a spread-out subsample when large): a
   point on it is seen from outside along the hull's outward normal there, so
   its inward normal must point against it. Each such point votes with
   ``-n . outward``. This holds on thin objects, where the centroid test
   does not: on a plate 100x wider than thick every point of its big faces is
   on the hull.
2. A component with no point on the hull (a concave face) casts rays from a
   few of its points along +n and -n through the cloud and counts the
   surface crossings (runs of steps near cloud points): a ray into a closed
   object leaves it after an odd number, one out of it after an even number
   (none, or two across a slot: into the facing wall and out beyond it).
3. A component neither test decides (a few points, or all rays hit) takes the
   centroid test: most normals point towards the cloud's centre.

Given normals are checked the same way: neighbours that point opposite ways,
or components that point outward when the rest point inward, make the
normals inconsistent (``CloudError``); a cloud whose normals all point outward
is flipped, with a note.

At the few points chosen as contacts, ``quadric_normals`` refines an
estimated normal with a quadric fit where the surface is curved and clean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import ConvexHull, QhullError, cKDTree

from ...constants import tol_cloud
from ...errors import CloudError
from .read import Cloud

__all__ = [
    "DEFAULT_NEIGHBORS",
    "OrientedCloud",
    "estimate_normals",
    "knn",
    "orient_normals",
    "pca_normals",
    "prepare_cloud",
]

#: The default PCA neighbourhood: the point and its 15 nearest neighbours.
#: Measured (README "Point clouds", examples/normals_accuracy.py): on
#: noise-free clouds K = 10 to 30 agree within a degree on curved surfaces,
#: and smaller K loses fewer points near sharp edges (16: >= 97.5% within 10
#: degrees on the bundled meshes, 30: >= 93%); noise needs larger K, which
#: ``adaptive_neighbors`` chooses.
DEFAULT_NEIGHBORS = 16
#: The adaptive choice (``adaptive_neighbors``): a pilot of this many points,
#: the planarity deficit K is raised to reach, and the largest K it takes.
PILOT_POINTS = 2000
THIN_NEIGHBORS = 6
THIN_DROP = 0.25
NOISE_DEFICIT = 0.04
MAX_NEIGHBORS = 60
#: The neighbour graph the signs propagate over: each point and its nearest
#: GRAPH_NEIGHBORS - 1 others (fewer edges make the tree cheap; 6 keeps the
#: graph of a well-sampled surface connected).
GRAPH_NEIGHBORS = 6
#: A graph edge whose two normals differ by more than this (as lines) is cut.
EDGE_MAX_ANGLE_DEG = 30.0
#: A graph edge is cut when it leaves either tangent plane at more than this.
EDGE_MAX_TILT_DEG = 30.0
#: Points per chunk of the vectorised PCA (bounds memory at ~100 MB).
CHUNK = 1 << 16
#: The hull is built on at most this many points (spread over the cloud).
HULL_POINTS = 50_000
#: A hull point votes only if its normal is within this of the hull's normal there.
HULL_MAX_ANGLE_DEG = 30.0
#: A component with fewer hull voters than this casts rays as well.
HULL_MIN_VOTERS = 3
#: Rays cast per undecided component, and steps along each ray at most.
RAY_SAMPLES = 16
RAY_STEPS = 400
#: Given normals are inconsistent when more than this share of the
#: neighbouring pairs (with normals on one line) point opposite ways, or of
#: the points lie in components that point the other way from the rest.
INCONSISTENT_SHARE = 0.02
#: ``quadric_normals``: neighbours of the fit (at least), and how much lower
#: its residual must be than the plane's for its normal to be used.
QUADRIC_MIN_NEIGHBORS = 16
QUADRIC_GAIN = 0.5
#: A point takes part in the spanning tree when its planarity is at least
#: GRAPH_MIN_PLANARITY, or on a noisy cloud 1 - GRAPH_PLANARITY_SPREAD times
#: the median's distance from 1, whichever is lower.
GRAPH_MIN_PLANARITY = 0.9
GRAPH_PLANARITY_SPREAD = 2.0
#: Components this small (points, or share of the cloud) are not tested for
#: inwardness on their own: they agree with their neighbours.
MIN_COMPONENT = 20
MIN_COMPONENT_SHARE = 0.001


@dataclass(frozen=True, eq=False)
class OrientedCloud:
    """A cloud ready to sample contacts on.

    Parameters
    ----------
    points : (N, 3) float64
    normals : (N, 3) float64
        Unit normals pointing into the object.
    planarity : (N,) float64
        ``1 - 3 l0 / (l0 + l1 + l2)`` of each point's PCA neighbourhood, in [0, 1].
    patch_planarity : (N,) float64
        The least planarity over each point's neighbourhood (the point and
        its K - 1 nearest): low near an edge even where the point's own
        neighbourhood barely reaches over it.
    source : str
    normals_source : {"given", "estimated"}
    neighbors : int
        K of the PCA neighbourhoods.
    notes : tuple of str
        One-line notes for the user (e.g. given normals flipped inward).
    components : int
        Pieces of surface oriented separately (see the module docstring).
    """

    points: np.ndarray
    normals: np.ndarray
    planarity: np.ndarray
    patch_planarity: np.ndarray
    source: str
    normals_source: str
    neighbors: int
    notes: tuple = ()
    components: int = 1
    tree: cKDTree | None = field(default=None, repr=False)  # of ``points[tree_order]``, for later queries
    tree_order: np.ndarray | None = field(default=None, repr=False)  # (N,) int64: tree point i is points[tree_order[i]]

    def __len__(self) -> int:
        return self.points.shape[0]

    @property
    def scale(self) -> float:
        return float(np.linalg.norm(np.ptp(self.points, axis=0)))


# --------------------------------------------------------------------------
# neighbours and PCA


def spatial_order(points: np.ndarray) -> np.ndarray:
    """(N,) int64: the points in the leaf order of a k-d tree, so that near points are near in memory.

    Every neighbour gather afterwards touches nearby memory: on a million
    points the queries, the PCA and the graph run 1.5-3x faster in this order
    than in a file's.
    """
    return cKDTree(points, balanced_tree=False, compact_nodes=False).indices.astype(np.int64)


def knn(points: np.ndarray, k: int, tree: cKDTree | None = None) -> tuple[cKDTree, np.ndarray, np.ndarray]:
    """The k nearest neighbours of every point, itself first (for points in ``spatial_order``).

    Returns
    -------
    tree : cKDTree of ``points`` (the one given, or a new one)
    distances : (N, k) float64, ascending
    indices : (N, k) int64
    """
    if tree is None:
        tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    distances, indices = tree.query(points, k=k, workers=1)
    return tree, distances.reshape(-1, k), indices.reshape(-1, k).astype(np.int64)


def _smallest_eigen(xx, yy, zz, xy, yz, xz):
    """Least eigenvalue and its unit eigenvector, and the eigenvalue sum, of symmetric 3x3 matrices.

    Closed form (the trigonometric solution of the characteristic cubic,
    then the largest cross product of two rows of A - l0 I), about ten times
    faster than ``numpy.linalg.eigh`` on a million matrices.

    Returns
    -------
    smallest : (m,) float64
    vectors : (m, 3) float64, unit
    trace : (m,) float64
    """
    q = (xx + yy + zz) / 3.0
    p1 = xy * xy + yz * yz + xz * xz
    axx, ayy, azz = xx - q, yy - q, zz - q
    p = np.sqrt((axx * axx + ayy * ayy + azz * azz + 2.0 * p1) / 6.0)
    safe = np.where(p > 0.0, p, 1.0)
    bxx, byy, bzz, bxy, byz, bxz = axx / safe, ayy / safe, azz / safe, xy / safe, yz / safe, xz / safe
    det = bxx * (byy * bzz - byz * byz) - bxy * (bxy * bzz - byz * bxz) + bxz * (bxy * byz - byy * bxz)
    phi = np.arccos(np.clip(det / 2.0, -1.0, 1.0)) / 3.0
    smallest = q + 2.0 * p * np.cos(phi + 2.0 * math.pi / 3.0)
    rows = np.stack(
        (
            np.stack((xx - smallest, xy, xz), axis=-1),
            np.stack((xy, yy - smallest, yz), axis=-1),
            np.stack((xz, yz, zz - smallest), axis=-1),
        ),
        axis=1,
    )  # (m, 3, 3)
    candidates = np.stack(
        (np.cross(rows[:, 0], rows[:, 1]), np.cross(rows[:, 0], rows[:, 2]), np.cross(rows[:, 1], rows[:, 2])), axis=1
    )
    length = np.linalg.norm(candidates, axis=2)
    best = length.argmax(axis=1)
    take = np.arange(len(best))
    vectors = candidates[take, best]
    norm = length[take, best]
    # an isotropic neighbourhood (p = 0) has no preferred direction: any unit vector
    vectors = np.where(norm[:, None] > 0.0, vectors / np.where(norm > 0.0, norm, 1.0)[:, None], [0.0, 0.0, 1.0])
    return np.maximum(smallest, 0.0), vectors, 3.0 * q


def pca_normals(points: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unoriented PCA normals and planarity over the given neighbourhoods.

    Parameters
    ----------
    points : (N, 3) float
    indices : (m, k) int
        Neighbourhoods (``knn``: each point's, itself included), m <= N.

    Returns
    -------
    normals : (m, 3) float64, unit, sign arbitrary
    planarity : (m,) float64 in [0, 1]
    """
    n = len(indices)
    normals = np.empty((n, 3))
    planarity = np.empty(n)
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        block = points[indices[start:stop]]  # (c, k, 3)
        block -= block.mean(axis=1, keepdims=True)
        moments = np.matmul(block.transpose(0, 2, 1), block)  # (c, 3, 3) scatter matrices
        smallest, vectors, trace = _smallest_eigen(
            moments[:, 0, 0], moments[:, 1, 1], moments[:, 2, 2], moments[:, 0, 1], moments[:, 1, 2], moments[:, 0, 2]
        )
        normals[start:stop] = vectors
        with np.errstate(invalid="ignore", divide="ignore"):
            planarity[start:stop] = np.where(trace > 0.0, 1.0 - 3.0 * smallest / trace, 0.0)
    return normals, np.clip(planarity, 0.0, 1.0)


# --------------------------------------------------------------------------
# orientation


def _graph_edges(points, normals, indices, signed: bool):
    """Edges (a, b) of the neighbour graph that signs may cross, their tree weights and normals' dots.

    Returns
    -------
    a, b : (e,) int64
    weight : (e,) float64
        Hoppe's ``1 - |n_a . n_b|``, plus the edge's tilt out of the tangent
        planes, plus a floor (csgraph drops zero weights).
    dot : (e,) float64, ``n_a . n_b``
    """
    k = min(GRAPH_NEIGHBORS, indices.shape[1])
    near = indices[:, 1:k]  # (N, k - 1)
    other = normals[near]  # (N, k - 1, 3)
    dot = np.einsum("nj,nkj->nk", normals, other)
    edge = points[near] - points[:, None, :]
    length = np.sqrt(np.einsum("nkj,nkj->nk", edge, edge))
    length[length == 0.0] = 1.0
    tilt = np.maximum(np.abs(np.einsum("nj,nkj->nk", normals, edge)), np.abs(np.einsum("nkj,nkj->nk", other, edge)))
    tilt /= length
    agree = dot if signed else np.abs(dot)
    keep = (agree >= math.cos(math.radians(EDGE_MAX_ANGLE_DEG))) & (tilt <= math.sin(math.radians(EDGE_MAX_TILT_DEG)))
    rows, columns = np.nonzero(keep)
    weight = (1.0 - np.abs(dot[rows, columns])) + tilt[rows, columns] + tol_cloud.edge_weight_floor
    return rows.astype(np.int64), near[rows, columns], weight, dot[rows, columns]


def _components(count: int, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(count, count)).tocsr()
    return connected_components(graph, directed=False)


def orient_consistently(points, normals, indices, core=None) -> tuple[np.ndarray, np.ndarray]:
    """Flip PCA normals to agree along a minimum spanning tree of the neighbour graph (Hoppe §3.3).

    One breadth-first walk from a virtual root joined to one point of every
    component orders the whole forest; each point's flip relative to its
    component's root is the parity of the flips on its path, found by
    pointer jumping (log2 of the tree's depth vectorised rounds).

    Parameters
    ----------
    points, normals : (N, 3) float
    indices : (N, k) int, the neighbourhoods of ``knn``
    core : (N,) bool or None
        Points that take part; the others are components by themselves.

    Returns
    -------
    normals : (N, 3) float64, consistent within each component
    labels : (N,) int64, the component of each point
    """
    count = len(points)
    a, b, weight, _ = _graph_edges(points, normals, indices, signed=False)
    if core is not None:  # edges only between points with a well-defined normal
        both = core[a] & core[b]
        a, b, weight = a[both], b[both], weight[both]
    forest = minimum_spanning_tree(coo_matrix((weight, (a, b)), shape=(count, count)).tocsr())
    _, labels = connected_components(forest, directed=False)
    _, roots = np.unique(labels, return_index=True)
    # a virtual root joined to one point of every component: one walk orders the forest
    forest = forest.tocoo()
    rows = np.concatenate((forest.row, np.full(len(roots), count)))
    cols = np.concatenate((forest.col, roots))
    weights = np.concatenate((forest.data, np.ones(len(roots))))
    tree = coo_matrix((weights, (rows, cols)), shape=(count + 1, count + 1)).tocsr()
    _, parent = breadth_first_order(tree, count, directed=False, return_predecessors=True)
    parent = parent[:count].astype(np.int64)
    parent[roots] = roots  # component roots hang under themselves
    # flip[i]: the parity of the flips on the path from i up to parent[i];
    # each round doubles the path (roots are their own parents, flip False)
    flip = np.einsum("ij,ij->i", normals, normals[parent]) < 0.0
    while not np.array_equal(parent[parent], parent):
        flip = flip ^ flip[parent]
        parent = parent[parent]
    signs = np.where(flip, -1.0, 1.0)
    return normals * signs[:, None], labels.astype(np.int64)


def _hull_votes(points, normals, labels, components) -> tuple[np.ndarray, np.ndarray]:
    """Per component: the sum of ``-n . outward`` over its points on the convex hull, and how many voted."""
    count = len(points)
    step = max(1, count // HULL_POINTS)
    subset = np.arange(0, count, step)
    score = np.zeros(components)
    voters = np.zeros(components, dtype=np.int64)
    if len(subset) < 4:  # no hull (none at all when no component is big enough to be tested)
        return score, voters
    try:
        hull = ConvexHull(points[subset], qhull_options="Qc")
    except (QhullError, ValueError):
        return score, voters
    facet_normals = hull.equations[:, :3]
    outward = np.zeros((len(subset), 3))
    np.add.at(outward, hull.simplices, facet_normals[:, None, :])
    on_hull = np.zeros(len(subset), dtype=bool)
    on_hull[hull.vertices] = True
    if len(hull.coplanar):
        coplanar = hull.coplanar[:, 0]
        outward[coplanar] += facet_normals[hull.coplanar[:, 1]]
        on_hull[coplanar] = True
    length = np.linalg.norm(outward, axis=1)
    on_hull &= length > 0.0
    who = subset[on_hull]
    vote = -np.einsum("ij,ij->i", normals[who], outward[on_hull] / length[on_hull, None])
    # only where the surface is tangent to the hull: at a hull vertex on an
    # edge or a tip the normal is not the hull's, and may point either way
    aligned = np.abs(vote) >= math.cos(math.radians(HULL_MAX_ANGLE_DEG))
    who, vote = who[aligned], vote[aligned]
    np.add.at(score, labels[who], vote)
    np.add.at(voters, labels[who], 1)
    return score, voters


def _ray_votes(tree, points, normals, members, spacing: float, scale: float) -> float:
    """+1 per sample whose ray along +n crosses the surface an odd number of times and along -n an even one.

    A ray from a point of a closed surface into the object leaves it for good
    after an odd number of crossings, one out of it after an even number
    (none where it escapes at once, two where it crosses a slot into the
    facing wall and out through the far side). -1 the other way round; a
    sample whose two parities agree (a ray grazing an edge) casts no vote.
    """
    radius = max(2.0 * spacing, scale / RAY_STEPS)
    steps = np.arange(2.0 * radius, scale, radius)
    picks = members[np.linspace(0, len(members) - 1, min(RAY_SAMPLES, len(members))).astype(np.int64)]
    odd = []
    for direction in (1.0, -1.0):
        where = points[picks, None, :] + direction * steps[None, :, None] * normals[picks, None, :]
        distance, _ = tree.query(where.reshape(-1, 3), k=1, distance_upper_bound=radius, workers=1)
        hits = np.isfinite(distance).reshape(len(picks), -1)
        # a crossing is a run of steps near the cloud
        crossings = hits[:, 0] + np.count_nonzero(hits[:, 1:] & ~hits[:, :-1], axis=1)
        odd.append(crossings % 2 == 1)
    return float(np.sum(odd[0] & ~odd[1]) - np.sum(odd[1] & ~odd[0]))


def inward_signs(tree, points, normals, labels, components: int, spacing: float, all_points=None) -> np.ndarray:
    """+1 or -1 per component: the sign that makes its normals point inward (module docstring, 1-3).

    Parameters
    ----------
    tree : cKDTree of ``all_points`` (the whole cloud; default ``points``)
    points, normals : (m, 3) float, the points of the components
    labels : (m,) int in 0..components-1
    """
    all_points = points if all_points is None else all_points
    scale = float(np.linalg.norm(np.ptp(all_points, axis=0)))
    score, voters = _hull_votes(points, normals, labels, components)
    signs = np.where(score > 0.0, 1.0, -1.0)
    undecided = np.flatnonzero((voters < HULL_MIN_VOTERS) | (score == 0.0))
    if undecided.size:
        centre = points.mean(axis=0)
        towards = np.einsum("ij,ij->i", centre - points, normals)
        centroid_score = np.bincount(labels, weights=towards, minlength=components)
        order = np.argsort(labels, kind="stable")
        starts = np.searchsorted(labels[order], np.arange(components + 1))
        for c in undecided:
            members = order[starts[c] : starts[c + 1]]
            rays = _ray_votes(tree, points, normals, members, spacing, scale) if len(members) >= 3 else 0.0

            for decided in (rays, score[c], centroid_score[c]):
                if decided != 0.0:
                    signs[c] = 1.0 if decided > 0.0 else -1.0
                    break
    return signs


def _attach(normals, indices, decided, groups, group_count, points):
    """Sign per group of undecided points: agree with their decided neighbours (then the centroid test).

    Rounds of: each undecided group takes the sign that makes its points'
    normals agree with those of their decided neighbours (sum of n_i . n_j
    over the neighbours along the surface, not across it), until no group is
    left or none gains a decided neighbour.

    Returns
    -------
    signs : (group_count,) float64, +1 or -1
    """
    signs = np.zeros(group_count)
    decided = decided.copy()
    pending = ~decided
    neighbours = indices[:, 1:]
    while pending.any():
        who = np.flatnonzero(pending)
        near = neighbours[who]
        # only neighbours along the surface: not across a thin object (the tilt of _graph_edges)
        edge = points[near] - points[who][:, None, :]
        length = np.sqrt(np.einsum("ikj,ikj->ik", edge, edge))
        tilt = np.abs(np.einsum("ij,ikj->ik", normals[who], edge)) / np.where(length > 0.0, length, 1.0)
        along = tilt <= math.sin(math.radians(EDGE_MAX_TILT_DEG))
        agree = np.einsum("ij,ikj->ik", normals[who], normals[near]) * (decided[near] & along)
        votes = np.bincount(groups[who], weights=agree.sum(axis=1), minlength=group_count)
        fresh = (votes != 0.0) & (signs == 0.0)
        if not fresh.any():
            break
        signs[fresh] = np.where(votes[fresh] > 0.0, 1.0, -1.0)
        settled = who[fresh[groups[who]]]
        normals[settled] *= signs[groups[settled], None]
        decided[settled] = True
        pending[settled] = False
    left = np.flatnonzero(pending)
    if left.size:  # no decided neighbour at all: most normals towards the centre
        towards = np.einsum("ij,ij->i", points.mean(axis=0) - points[left], normals[left])
        votes = np.bincount(groups[left], weights=towards, minlength=group_count)
        lost = signs == 0.0
        signs[lost] = np.where(votes[lost] >= 0.0, 1.0, -1.0)
        normals[left] *= signs[groups[left], None]
    return signs


def orient_normals(points, normals, planarity, indices, tree, spacing: float) -> tuple[np.ndarray, int]:
    """PCA normals made consistent (``orient_consistently``) and inward (``inward_signs``).

    Points of low planarity (an edge, a corner, a noisy patch) take no part
    in the tree: across them a sign is not to be trusted. Components of at
    least ``MIN_COMPONENT`` points are turned inward by ``inward_signs``; the
    rest, and the points left out, then agree with their neighbours
    (``_attach``).

    Returns
    -------
    normals : (N, 3) float64, unit, inward
    components : int
        Components oriented by the inward test.
    """
    count = len(points)
    threshold = min(GRAPH_MIN_PLANARITY, 1.0 - GRAPH_PLANARITY_SPREAD * (1.0 - float(np.median(planarity))))
    core = planarity >= threshold
    consistent, labels = orient_consistently(points, normals, indices, core)
    sizes = np.bincount(labels)
    big = core & (sizes[labels] >= max(MIN_COMPONENT, MIN_COMPONENT_SHARE * count))
    # number the big components 0..C-1; every other point is one group of the rest
    big_ids, big_labels = np.unique(labels[big], return_inverse=True)
    components = len(big_ids)
    signs = inward_signs(tree, points[big], consistent[big], big_labels, components, spacing, all_points=points)
    consistent[big] *= signs[big_labels][:, None]
    _, groups = np.unique(labels, return_inverse=True)
    _attach(consistent, indices, big, groups.reshape(-1), int(groups.max()) + 1, points)
    return consistent, components


def quadric_normals(points, tree, ids, normals, neighbors: int, tree_order=None) -> np.ndarray:
    """Normals at points ``ids`` from a quadric fitted to each one's neighbourhood, where it fits better.

    A plane through the neighbours' centroid (PCA) is tilted wherever the
    neighbourhood is lopsided on a curved surface: about 0.15 degrees on a
    sphere of 20,000 points, enough to move a grasp's margin by 0.01. The
    height of the neighbours over the PCA tangent plane is fitted with
    z = a x^2 + b xy + c y^2 + d x + e y + f (least squares, centred at the
    point); the normal is that surface's at the point, (-d, -e, 1) in the
    frame. It replaces the PCA normal where its residual is below
    ``QUADRIC_GAIN`` times the plane's (a curved, clean surface); on a plane or
    a noisy patch, where a quadric explains no more than a plane, the PCA
    normal stays.

    Parameters
    ----------
    points : (N, 3) float
    tree : cKDTree of ``points``, or of ``points[tree_order]``
    ids : (m,) int
    normals : (N, 3) float, the oriented PCA normals
    neighbors : int, K

    Returns
    -------
    normals : (m, 3) float64, unit, on the side of the given ones
    """
    ids = np.asarray(ids, dtype=np.int64)
    n = normals[ids]
    k = max(int(neighbors), QUADRIC_MIN_NEIGHBORS)
    k = min(k, len(points))
    if k < QUADRIC_MIN_NEIGHBORS:  # a cloud too small for the fit: the PCA normals stay
        return n.copy()
    _, near = tree.query(points[ids], k=k, workers=1)
    near = near.reshape(len(ids), k)
    if tree_order is not None:
        near = tree_order[near]
    local = points[near] - points[ids][:, None, :]  # (m, k, 3)
    # a tangent frame (u, v, n) at each point
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(n, u)
    radius = np.linalg.norm(local, axis=2).max(axis=1)
    radius = np.where(radius > 0.0, radius, 1.0)[:, None]
    x = np.einsum("mkj,mj->mk", local, u) / radius
    y = np.einsum("mkj,mj->mk", local, v) / radius
    z = np.einsum("mkj,mj->mk", local, n) / radius
    one = np.ones_like(x)
    fits = []
    for design in (np.stack((x * x, x * y, y * y, x, y, one), axis=2), np.stack((x, y, one), axis=2)):
        gram = np.einsum("mki,mkj->mij", design, design)
        ridge = tol_cloud.fit_ridge * np.trace(gram, axis1=1, axis2=2)[:, None, None] * np.eye(gram.shape[1])
        coefficients = np.linalg.solve(gram + ridge, np.einsum("mki,mk->mi", design, z)[..., None])[..., 0]
        residual = np.sqrt(np.mean((z - np.einsum("mki,mi->mk", design, coefficients)) ** 2, axis=1))
        fits.append((coefficients, residual))
    (quadric, quadric_residual), (_, plane_residual) = fits
    normal = n - quadric[:, 3:4] * u - quadric[:, 4:5] * v
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    better = quadric_residual < QUADRIC_GAIN * plane_residual
    return np.where(better[:, None], normal, n)


def estimate_normals(points, neighbors: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Inward unit normals and planarity of a cloud's points (module docstring).

    Parameters
    ----------
    points : (N, 3) float
    neighbors : int or None
        K of the PCA neighbourhoods (the point included), >= 3; None chooses
        it (``adaptive_neighbors``).

    Returns
    -------
    normals : (N, 3) float64
    planarity : (N,) float64
    """
    oriented = prepare_cloud(Cloud(np.asarray(points, dtype=np.float64)), "estimate", neighbors)
    return oriented.normals, oriented.planarity


# --------------------------------------------------------------------------
# the whole preparation


def adaptive_neighbors(points: np.ndarray, tree: cKDTree | None = None) -> int:
    """K for the PCA neighbourhoods: ``DEFAULT_NEIGHBORS``, fewer on a thin object, more on a noisy one.

    A pilot on up to ``PILOT_POINTS`` spread-out points measures the
    planarity deficit ``1 - planarity`` with K = ``DEFAULT_NEIGHBORS``.

    - Thin object: the neighbourhoods reach the far side (two sheets a
      thickness apart look like a thick, non-planar patch). Then the mean
      deficit (not the median: the crossing neighbourhoods may be a
      minority) collapses with fewer neighbours; of K / 2 and
      ``THIN_NEIGHBORS``, the one with the smaller mean deficit is taken when
      it is at most ``THIN_DROP`` times that of K. Near a sharp edge the
      deficit only falls with the neighbourhood's radius (about half, from
      16 to 8 on the bundled meshes), so edges do not count as thin.
    - Noise of size s in a neighbourhood of radius r gives a deficit of
      about 6 s^2 / r^2 everywhere (so the median) and a normal error of about
      s / r, and r^2 grows like K: so K grows with the median deficit until
      it is back at ``NOISE_DEFICIT``, at most ``MAX_NEIGHBORS``.
    """
    count = len(points)
    k = min(DEFAULT_NEIGHBORS, count)
    pilot = np.arange(0, count, max(1, count // PILOT_POINTS))
    if tree is None:
        tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    _, indices = tree.query(points[pilot], k=k, workers=1)
    indices = indices.reshape(-1, k)
    planarity = pca_normals(points, indices)[1]
    mean_deficit = 1.0 - float(np.mean(planarity))
    if mean_deficit > NOISE_DEFICIT:
        thin = {few: 1.0 - float(np.mean(pca_normals(points, indices[:, :few])[1]))
                for few in sorted({max(THIN_NEIGHBORS, k // 2), THIN_NEIGHBORS}) if few < k}
        if thin and min(thin.values()) <= THIN_DROP * mean_deficit:
            return min(thin, key=lambda few: (thin[few], -few))
    deficit = 1.0 - float(np.median(planarity))
    if deficit <= NOISE_DEFICIT:
        return k
    return int(min(count, MAX_NEIGHBORS, math.ceil(k * deficit / NOISE_DEFICIT)))


def _check_neighbors(neighbors, count: int) -> int:
    if isinstance(neighbors, bool) or not isinstance(neighbors, (int, np.integer)):
        raise CloudError(f"--neighbors must be an integer >= 3, got {neighbors!r}")
    if neighbors < 3:
        raise CloudError(f"--neighbors must be at least 3 (a plane needs 3 points), got {neighbors}")
    return int(min(neighbors, count))


def prepare_cloud(cloud: Cloud, normals: str = "auto", neighbors: int | None = None) -> OrientedCloud:
    """Inward normals and planarity for every point of ``cloud``.

    Parameters
    ----------
    cloud : Cloud
    normals : {"auto", "given", "estimate"}
        ``"auto"``: the file's normals when it has them, else estimated;
        ``"given"``: the file's (an error when it has none); ``"estimate"``:
        estimated even when the file has normals.
    neighbors : int or None
        K of the PCA neighbourhoods; None for ``DEFAULT_NEIGHBORS``.

    Raises
    ------
    CloudError
        Two points coincide, given normals are inconsistent, or ``normals``
        is ``"given"`` for a cloud without them.
    """
    if normals not in ("auto", "given", "estimate"):
        raise CloudError(f"cloud normals must be auto, given or estimate; got {normals!r}")
    if normals == "given" and cloud.normals is None:
        raise CloudError(f"cloud {cloud.source} has no normals to use")
    order = spatial_order(cloud.points)
    points = cloud.points[order]
    count = len(points)
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    k = adaptive_neighbors(points, tree) if neighbors is None else _check_neighbors(neighbors, count)
    _, distances, indices = knn(points, k, tree)
    scale = cloud.scale
    nearest = distances[:, 1]
    same = np.flatnonzero(nearest <= tol_cloud.duplicate_point * scale)
    if same.size:
        i = int(same[0])
        j = int(indices[i, 1] if indices[i, 1] != i else indices[i, 0])
        i, j = sorted((int(order[i]), int(order[j])))
        raise CloudError(f"cloud {cloud.source}: points {i} and {j} are the same point (duplicated points)")
    spacing = float(np.median(nearest))
    estimated, planarity = pca_normals(points, indices)
    notes = []
    if cloud.normals is not None and normals != "estimate":
        given = cloud.normals[order]
        inward, components, note = _check_given(cloud.source, tree, points, given, indices, spacing)
        if note:
            notes.append(note)
        source = "given"
    else:
        inward, components = orient_normals(points, estimated, planarity, indices, tree, spacing)
        source = "estimated"
    # back to the cloud's order
    normals_out = np.empty_like(inward)
    normals_out[order] = inward
    planarity_out = np.empty_like(planarity)
    planarity_out[order] = planarity
    patch_out = np.empty_like(planarity)
    patch_out[order] = planarity[indices].min(axis=1)
    for array in (normals_out, planarity_out, patch_out):
        array.flags.writeable = False
    return OrientedCloud(
        cloud.points, normals_out, planarity_out, patch_out, cloud.source, source, k, tuple(notes), components,
        tree, order,
    )


def _check_given(source, tree, points, given, indices, spacing):
    """Given normals, checked for consistency and turned inward (module docstring)."""
    count = len(points)
    k = min(GRAPH_NEIGHBORS, indices.shape[1])
    a = np.repeat(np.arange(count), k - 1)
    b = indices[:, 1:k].reshape(-1)
    dot = np.einsum("ij,ij->i", given[a], given[b])
    aligned = np.abs(dot) >= math.cos(math.radians(EDGE_MAX_ANGLE_DEG))
    opposite = float(np.mean(dot[aligned] < 0.0)) if aligned.any() else 0.0
    if opposite > INCONSISTENT_SHARE:
        raise CloudError(
            f"cloud {source}: the given normals are inconsistent ({100 * opposite:.1f}% of neighbouring points "
            "have opposite normals); use --normals estimate"
        )
    a, b, _, _ = _graph_edges(points, given, indices, signed=True)
    components, labels = _components(count, a, b)
    signs = inward_signs(tree, points, given, labels, components, spacing)
    outward_share = float(np.mean(signs[labels] < 0.0))
    if min(outward_share, 1.0 - outward_share) > INCONSISTENT_SHARE:
        raise CloudError(
            f"cloud {source}: the given normals are inconsistent ({100 * min(outward_share, 1 - outward_share):.1f}% "
            "of the points have normals pointing the other way from the rest); use --normals estimate"
        )
    if outward_share > 0.5:
        return -given, components, f"cloud {source}: the given normals point outward; flipped them to point inward"
    return given, components, None
