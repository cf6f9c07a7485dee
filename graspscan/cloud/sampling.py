"""Picking n contacts among a cloud's points.

Only points whose planarity is at least ``min_planarity`` are candidates: on
an edge or a corner the neighbourhood has no single tangent plane, so the
normal there is not the one a finger would meet. Two seeded samplers:

- ``"fps"`` (the default for clouds): farthest-point sampling, a first point
  drawn at random, then each next one the candidate farthest from those
  already taken: even coverage of the surface, whatever the scan's density;
- ``"uniform"``: n distinct candidates drawn uniformly.

The contacts keep the id of the cloud point each one is (``Contacts.point_ids``,
the ``point`` column of the contacts Parquet).
"""

from __future__ import annotations

import numpy as np

from ..contacts import Contacts
from ..errors import CloudError, InvalidInputError
from .normals import OrientedCloud

__all__ = ["CLOUD_SAMPLERS", "DEFAULT_MIN_PLANARITY", "farthest_points", "sample_cloud_contacts"]

#: Names of the cloud samplers.
CLOUD_SAMPLERS = ("fps", "uniform")
#: Candidates need at least this planarity (1 - 3 l0 / (l0 + l1 + l2)). On
#: the bundled meshes' noise-free clouds (K = 16) every point further than
#: the neighbourhood's radius from an edge is above 0.95, and most points on
#: an edge are below 0.9.
DEFAULT_MIN_PLANARITY = 0.9
#: Farthest-point sampling runs over at most this many candidates (a seeded
#: random subset of more): n passes over them cost n x this.
FPS_POOL = 200_000


def farthest_points(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of n points by farthest-point sampling, the first one drawn by ``rng``.

    Parameters
    ----------
    points : (m, 3) float, m >= n
    n : int

    Returns
    -------
    chosen : (n,) int64, distinct, in the order taken
    """
    chosen = np.empty(n, dtype=np.int64)
    chosen[0] = rng.integers(len(points))
    distance = np.full(len(points), np.inf)
    for step in range(1, n):
        offset = points - points[chosen[step - 1]]
        np.minimum(distance, np.einsum("ij,ij->i", offset, offset), out=distance)
        chosen[step] = int(np.argmax(distance))
    return chosen


def sample_cloud_contacts(
    cloud: OrientedCloud,
    n: int,
    rng: np.random.Generator,
    sampler: str = "fps",
    min_planarity: float = DEFAULT_MIN_PLANARITY,
) -> Contacts:
    """n contacts at points of ``cloud`` with planarity >= ``min_planarity``.

    Returns
    -------
    contacts : Contacts
        Points and inward normals of the chosen cloud points, ``point_ids``
        their ids in the cloud; ascending ids for ``"uniform"``, the order
        taken for ``"fps"``.

    Raises
    ------
    InvalidInputError
        ``sampler`` is not a cloud sampler, or ``min_planarity`` not in [0, 1].
    CloudError
        Fewer than n points are candidates.
    """
    if sampler not in CLOUD_SAMPLERS:
        raise InvalidInputError(
            f"--sampler {sampler} samples meshes, not point clouds: use {' or '.join(CLOUD_SAMPLERS)}"
        )
    if not 0.0 <= min_planarity <= 1.0:
        raise InvalidInputError(f"--min-planarity must be in [0, 1], got {min_planarity}")
    candidates = np.flatnonzero(cloud.planarity >= min_planarity)
    if len(candidates) < n:
        raise CloudError(
            f"cloud {cloud.source}: only {len(candidates)} of its {len(cloud)} points have planarity >= "
            f"{min_planarity:g}, fewer than the {n} contacts asked for (lower --min-planarity or -n)"
        )
    if sampler == "uniform":
        ids = np.sort(rng.choice(candidates, size=n, replace=False))
    else:
        pool = candidates
        if len(pool) > FPS_POOL:
            pool = np.sort(rng.choice(pool, size=FPS_POOL, replace=False))
        ids = pool[farthest_points(cloud.points[pool], n, rng)]
    return Contacts(cloud.points[ids], cloud.normals[ids], point_ids=ids)
