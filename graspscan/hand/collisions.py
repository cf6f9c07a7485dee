"""Signed distances between the hand's collision geoms and the object's pieces, and among the hand's own.

Every distance is MuJoCo's ``mj_geomDistance``: the smallest signed
distance between two geoms (negative when they overlap: the depth) and the
segment between their nearest (deepest) points, whatever the model's
collision flags say (a model may leave hand-hand pairs out of its collision
pipeline altogether). A pair is measured only when its bounding spheres
(``geom_rbound`` about ``geom_xpos``) come within ``margin``; the others are
at least that far apart. A caller that needs only to know whether the
deepest overlap reaches some measure (``deep_enough``) has the measuring
stop at the first pair that does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["PairDistances", "checked_pairs", "pair_distances"]


@dataclass(frozen=True)
class PairDistances:
    """The measured pairs: (p, 2) geom ids, (p,) signed distances, (p, 6) from-to segments (geom 1 to geom 2)."""

    pairs: np.ndarray
    distances: np.ndarray
    segments: np.ndarray

    @property
    def depth(self) -> float:
        """The deepest overlap, >= 0 (0 when nothing overlaps)."""
        return float(max(0.0, -self.distances.min(initial=0.0)))


def checked_pairs(hand_model) -> np.ndarray:
    """(p, 2) int: every hand collision geom against every object piece, then the hand's non-adjacent pairs."""
    structure = hand_model.structure
    hand, pieces = structure.hand_geoms, hand_model.object_geoms
    against_object = np.column_stack((np.repeat(pieces, len(hand)), np.tile(hand, len(pieces)))).reshape(-1, 2)
    return np.concatenate((against_object, structure.hand_pairs)).astype(np.int64)


def pair_distances(
    mujoco, model, data, pairs: np.ndarray, margin: float, deep_enough: Callable[[float], bool] | None = None
) -> PairDistances:
    """``mj_geomDistance`` of the ``pairs`` whose bounding spheres come within ``margin`` (module docstring).

    Parameters
    ----------
    pairs : (p, 2) int
        Geom ids; the poses in ``data`` (after ``mj_kinematics``).
    margin : float
        Model units, > 0: distances above it are not measured.
    deep_enough : callable, optional
        Of an overlap's depth (> 0, model units): True stops the measuring there; the pairs measured so far are
        returned, and their depth is then at least that overlap, not necessarily the deepest.
    """
    positions = np.asarray(data.geom_xpos)
    radii = np.asarray(model.geom_rbound)
    first, second = pairs[:, 0], pairs[:, 1]
    gaps = np.linalg.norm(positions[first] - positions[second], axis=1) - radii[first] - radii[second]
    near = pairs[gaps < margin]
    distances = np.empty(len(near))
    segments = np.zeros((len(near), 6))
    for index, (a, b) in enumerate(near.tolist()):  # Python ints: a numpy row per pair costs more than the distance
        distance = mujoco.mj_geomDistance(model, data, a, b, margin, segments[index])
        distances[index] = distance
        if deep_enough is not None and distance < 0.0 and deep_enough(-distance):
            return PairDistances(near[:index + 1], distances[:index + 1], segments[:index + 1])
    return PairDistances(near, distances, segments)
