"""Normals of a point cloud: the file's, checked and turned inward, or estimated and oriented (``prepare_cloud``).

``estimation`` finds each point's unoriented normal and planarity (PCA of
its K nearest neighbours, Hoppe et al. 1992 §3.2); ``orientation`` makes
their signs agree along the surface and point into the object, and checks
given normals the same way (their docstrings say how). ``prepare_cloud``
runs both on a cloud, in the spatial order that keeps neighbours near in
memory, and hands back the points in the file's order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ...constants import tol_cloud
from ...errors import CloudError
from .estimation import DEFAULT_NEIGHBORS, adaptive_neighbors, knn, pca_normals, spatial_order
from .orientation import orient_given, orient_normals
from .read import Cloud

__all__ = ["DEFAULT_NEIGHBORS", "OrientedCloud", "estimate_normals", "prepare_cloud"]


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
        inward, components, note = orient_given(cloud.source, tree, points, given, indices, spacing)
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
