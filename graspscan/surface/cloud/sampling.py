"""Picking n contacts among a cloud's points.

Only points whose neighbourhood is planar are candidates: the point and its
K - 1 nearest neighbours must all have planarity >= ``min_planarity``
(``OrientedCloud.patch_planarity``). On an edge or a corner the neighbourhood
has no single tangent plane, so the normal there is not the one a finger
would meet, and a point whose neighbourhood just reaches over an edge has a
tilted normal while its own planarity is still high. The default threshold
follows the cloud's noise (``default_min_planarity``). Two seeded samplers:

- ``"fps"`` (the default for clouds): farthest-point sampling, a first point
  drawn at random, then each next one the candidate farthest from those
  already taken: even coverage of the surface, whatever the scan's density;
- ``"uniform"``: n distinct candidates drawn uniformly.

Estimated normals at the contacts are refined by a quadric fit
(``estimation.quadric_normals``) where the surface is curved and clean. The
contacts keep the id of the cloud point each one is (``Contacts.point_ids``,
the ``point`` column of the contacts Parquet).
"""

from __future__ import annotations

import numpy as np

from ...contacts import Contacts
from ...errors import CloudError, InvalidInputError
from ..admissible import Rejections, count_refusals, first_refusal
from .estimation import quadric_normals
from .normals import OrientedCloud

__all__ = ["CLOUD_SAMPLERS", "DEFAULT_MIN_PLANARITY", "default_min_planarity", "farthest_points", "sample_cloud_contacts"]

#: Names of the cloud samplers.
CLOUD_SAMPLERS = ("fps", "uniform")
#: The default threshold: min(DEFAULT_MIN_PLANARITY, 1 - NOISE_FACTOR times
#: the median planarity deficit). Measured on 20,000-point clouds of the
#: bundled meshes (K = 16): with 0.99 no noise-free candidate is more than
#: 0.01 degree off its face's normal (0.95: up to 1.9 degrees, 0.9: up to 14);
#: with 0.5% noise the median deficit is about 0.04 and 3 times it keeps
#: 15-40% of the points.
DEFAULT_MIN_PLANARITY = 0.99
NOISE_FACTOR = 3.0
#: Farthest-point sampling runs over at most this many candidates (a seeded
#: random subset of more): n passes over them cost n x this.
FPS_POOL = 200_000


def default_min_planarity(cloud: OrientedCloud) -> float:
    """The planarity threshold for contacts when none is given (see ``DEFAULT_MIN_PLANARITY``), in [0, 1].

    On a very noisy or a small cloud (or with neighbourhoods of most of the
    cloud) the median deficit passes 1 / NOISE_FACTOR and the formula goes
    below 0; planarity is never below 0, so 0 takes the same points (all of
    them) and is a valid threshold.
    """
    deficit = 1.0 - float(np.median(cloud.planarity))
    return max(0.0, min(DEFAULT_MIN_PLANARITY, 1.0 - NOISE_FACTOR * deficit))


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
    min_planarity: float | None = None,
    admissible=(),
    rejections=None,
) -> Contacts:
    """n contacts at points of ``cloud`` whose neighbourhood has planarity >= ``min_planarity``.

    ``min_planarity`` None is ``default_min_planarity(cloud)``. ``admissible``
    (``surface.admissible``: reachability) are tests each contact must pass,
    seen with the points' normals: a refused candidate is skipped, the next
    one taken in the sampler's order (the next farthest for fps, the next of
    a seeded shuffle for uniform), and counted in ``rejections``.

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
    given = min_planarity is not None
    if not given:
        min_planarity = default_min_planarity(cloud)
    elif not 0.0 <= min_planarity <= 1.0:
        raise InvalidInputError(f"--min-planarity must be in [0, 1], got {min_planarity}")
    candidates = np.flatnonzero(cloud.patch_planarity >= min_planarity)
    if len(candidates) < n:
        threshold, advice = (
            (f"{min_planarity:g}", "lower --min-planarity or -n") if given
            else (f"{min_planarity:g} (the default for this cloud's noise)", "give a lower --min-planarity or -n")
        )
        raise CloudError(
            f"cloud {cloud.source}: only {len(candidates)} of its {len(cloud)} points have planar neighbourhoods >= "
            f"{threshold}, fewer than the {n} contacts asked for ({advice})"
        )
    if admissible:
        ids = _admissible_ids(cloud, candidates, n, rng, sampler, admissible, rejections)
    elif sampler == "uniform":
        ids = np.sort(rng.choice(candidates, size=n, replace=False))
    else:
        pool = candidates
        if len(pool) > FPS_POOL:
            pool = np.sort(rng.choice(pool, size=FPS_POOL, replace=False))
        ids = pool[farthest_points(cloud.points[pool], n, rng)]
    normals = cloud.normals[ids]
    if cloud.normals_source == "estimated" and cloud.tree is not None:
        normals = quadric_normals(cloud.points, cloud.tree, ids, cloud.normals, cloud.neighbors, cloud.tree_order)
    return Contacts(cloud.points[ids], normals, point_ids=ids)



# Candidates whose admissibility is tested at once while sampling (the tests
# are properties of each point alone, so testing ahead changes no choice).
_TEST_AHEAD = 64


def _admissible_ids(cloud, candidates, n, rng, sampler, admissible, rejections) -> np.ndarray:
    """n candidate ids that pass the ``admissible`` tests, in the sampler's order (see ``sample_cloud_contacts``)."""
    tally = rejections if rejections is not None else Rejections()
    points, normals = cloud.points, cloud.normals
    if sampler == "uniform":
        order = rng.permutation(candidates)
        taken: list[np.ndarray] = []
        have, start = 0, 0
        while have < n and start < len(order):
            batch = order[start : start + max(2 * (n - have), _TEST_AHEAD)]
            start += len(batch)
            refusal = first_refusal(admissible, points[batch], normals[batch])
            admitted = np.flatnonzero(refusal < 0)[: n - have]
            # only the candidates up to the last one taken were offered
            offered = len(batch) if len(admitted) < n - have else int(admitted[-1]) + 1
            count_refusals(admissible, refusal[:offered], tally)
            tally.drawn += offered
            taken.append(batch[admitted])
            have += len(admitted)
        ids = np.sort(np.concatenate(taken)) if taken else np.zeros(0, dtype=np.int64)
    else:
        pool = candidates
        if len(pool) > FPS_POOL:
            pool = np.sort(rng.choice(pool, size=FPS_POOL, replace=False))
        ids = pool[_farthest_admissible(points[pool], normals[pool], n, rng, admissible, tally)]
    if len(ids) < n:
        raise CloudError(
            f"cloud {cloud.source}: only {len(ids):,} of its {len(candidates):,} candidate points pass "
            f"({tally.breakdown()} rejected), fewer than the {n} contacts asked for; give a smaller --finger-radius or "
            "--approach-length, or a smaller -n"
        )
    return ids


def _farthest_admissible(points, normals, n, rng, admissible, tally) -> np.ndarray:
    """Farthest-point sampling that skips the points a test refuses (fewer than n indices if too few pass).

    Each point offered (the random first one, then the farthest from those
    taken) is taken if it passes, else dropped and counted; the tests run
    ahead on the next farthest points in batches, their answers kept.
    """
    alive = np.ones(len(points), dtype=bool)
    refusal = np.full(len(points), -2, dtype=np.int64)  # -2 untested, -1 admitted, k refused by rule k
    chosen: list[int] = []

    def offer(index: int, ahead: np.ndarray) -> bool:
        if refusal[index] == -2:
            batch = ahead[refusal[ahead] == -2]
            refusal[batch] = first_refusal(admissible, points[batch], normals[batch])
        alive[index] = False  # taken or refused: never offered again
        tally.drawn += 1
        if refusal[index] >= 0:
            count_refusals(admissible, refusal[index : index + 1], tally)
            return False
        return True

    while alive.any():  # the first point: drawn at random among those not yet refused
        index = int(np.flatnonzero(alive)[rng.integers(alive.sum())])
        if offer(index, np.array([index])):
            chosen.append(index)
            break
    distance = np.full(len(points), np.inf)
    while chosen and len(chosen) < n and alive.any():
        offset = points - points[chosen[-1]]
        np.minimum(distance, np.einsum("ij,ij->i", offset, offset), out=distance)
        while alive.any():
            score = np.where(alive, distance, -np.inf)
            index = int(np.argmax(score))
            ahead = np.argpartition(-score, min(_TEST_AHEAD, len(score) - 1))[:_TEST_AHEAD] if refusal[index] == -2 else None
            if ahead is not None:
                ahead = np.union1d(ahead[alive[ahead]], [index])
            if offer(index, ahead if ahead is not None else np.array([index])):
                chosen.append(index)
                break
    return np.array(chosen, dtype=np.int64)
