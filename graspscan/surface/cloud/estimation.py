"""Unoriented normals of a point cloud: PCA of each point's neighbourhood, its K, and the quadric refinement.

Estimation (Hoppe et al. 1992, "Surface reconstruction from unorganized
points", §3.2): the normal at a point is the direction of least variance of
its K nearest neighbours (the point included), found with
``scipy.spatial.cKDTree``. The eigenvalues l0 <= l1 <= l2 of that covariance
give the point's planarity ``1 - 3 l0 / (l0 + l1 + l2)``: 1 on a plane, 0 where
the neighbours spread equally in every direction (a corner). Pauly's
"surface variation" l0 / (l0 + l1 + l2) is (1 - planarity) / 3. K is chosen
per cloud (``adaptive_neighbors``): more on a noisy cloud, fewer on a thin
object.

At the few points chosen as contacts, ``quadric_normals`` refines an
estimated normal with a quadric fit where the surface is curved and clean.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ...constants import tol_cloud

__all__ = ["DEFAULT_NEIGHBORS", "adaptive_neighbors", "knn", "pca_normals", "quadric_normals", "spatial_order"]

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
#: Points per chunk of the vectorised PCA (bounds memory at ~100 MB).
CHUNK = 1 << 16
#: ``quadric_normals``: neighbours of the fit (at least), and how much lower
#: its residual must be than the plane's for its normal to be used.
QUADRIC_MIN_NEIGHBORS = 16
QUADRIC_GAIN = 0.5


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
