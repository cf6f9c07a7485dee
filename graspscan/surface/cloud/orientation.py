"""Signs for a cloud's PCA normals: consistent along the surface, then inward; given normals checked the same way.

Orientation (Hoppe §3.3): a PCA normal has no sign. Signs are propagated over
a minimum spanning tree of the neighbour graph weighted by ``1 - |n_i . n_j|``
(plus how far the edge leaves the two tangent planes, so that the tree runs
along the surface rather than across a thin object), flipping a normal when it
disagrees with its parent in the tree. Edges whose normals differ by more than
``EDGE_MAX_ANGLE_DEG`` or that cross the tangent planes steeply (the two faces
of a thin plate, or a sharp edge) are cut first: across them a sign cannot be
trusted, and each piece of surface they separate is a component of its own.
Points of low planarity (edges, corners) stay out of the tree and later take
the sign of their neighbours along the surface.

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

Given normals are checked the same way (``orient_given``): neighbours that
point opposite ways, or components that point outward when the rest point
inward, make the normals inconsistent (``CloudError``); a cloud whose normals
all point outward is flipped, with a note.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import ConvexHull, QhullError

from ...constants import tol_cloud
from ...errors import CloudError

__all__ = ["orient_consistently", "orient_given", "orient_normals"]

#: The neighbour graph the signs propagate over: each point and its nearest
#: GRAPH_NEIGHBORS - 1 others (fewer edges make the tree cheap; 6 keeps the
#: graph of a well-sampled surface connected).
GRAPH_NEIGHBORS = 6
#: A graph edge whose two normals differ by more than this (as lines) is cut.
EDGE_MAX_ANGLE_DEG = 30.0
#: A graph edge is cut when it leaves either tangent plane at more than this.
EDGE_MAX_TILT_DEG = 30.0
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
#: A point takes part in the spanning tree when its planarity is at least
#: GRAPH_MIN_PLANARITY, or on a noisy cloud 1 - GRAPH_PLANARITY_SPREAD times
#: the median's distance from 1, whichever is lower.
GRAPH_MIN_PLANARITY = 0.9
GRAPH_PLANARITY_SPREAD = 2.0
#: Components this small (points, or share of the cloud) are not tested for
#: inwardness on their own: they agree with their neighbours.
MIN_COMPONENT = 20
MIN_COMPONENT_SHARE = 0.001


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


def orient_given(source, tree, points, given, indices, spacing):
    """Given normals, checked for consistency and turned inward (module docstring).

    Returns
    -------
    normals : (N, 3) float64, inward
    components : int
    note : str or None
        The note for the user when the given normals were flipped.
    """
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
