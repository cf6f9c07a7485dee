"""Where the fingertips of a grasp are: each contact's fingertip centre and approach direction, and the grasp's span.

A fingertip is a sphere of radius R resting on its contact from outside: on
contact p with inward unit normal n its centre is ``p - R n``, and it moves
in, and pushes, along n (its approach direction). Without a fingertip radius
(R = 0) the centre is the contact itself. A grasp's span is the largest
distance between two of its four fingertip centres: how wide a hand must
open to place them. Every output that shows a grasp's fingertips (``export``,
``check``, ``show``) takes them from ``grasp_fingertips``, and a run's
``--max-span`` skips a grasp exactly when ``grasp_fingertips`` gives it a
span above the bound (the chunk kernel's ``filter.chunks.span_exceeds``
computes the same squared distances, in the same order of operations, and
compares them with ``span_limit``, which gives the same verdict).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["GraspFingertips", "closest_of_centres", "fingertip_centres", "grasp_fingertips", "span_limit", "span_of_centres", "span_text"]


def fingertip_centres(points, normals, radius: float | None) -> np.ndarray:
    """(..., 3) float64: the centres ``p - R n`` of fingertips of radius R on contacts p with inward normals n.

    Parameters
    ----------
    points, normals : (..., 3) float
        Contact positions and their unit inward normals, of one shape:
        ``(n, 3)`` for an object's contacts, ``(K, 4, 3)`` for K grasps.
    radius : float or None
        The fingertip radius R, in the points' units; None (no fingertips)
        is 0: the centres are the contacts.
    """
    points = np.asarray(points, dtype=np.float64)
    if radius is None:
        return points.copy()
    return points - float(radius) * np.asarray(normals, dtype=np.float64)


def span_of_centres(centres) -> np.ndarray:
    """(K,) float64: the largest distance between two of each grasp's four fingertip centres ``centres`` (K, 4, 3).

    Each distance is ``sqrt(dx*dx + dy*dy + dz*dz)``, summed in that order,
    as the chunk kernel sums it (``span_limit``: both say alike which grasps
    are wider than a bound).
    """
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 4, 3)
    span = np.zeros(len(centres))
    for a in range(4):
        for b in range(a + 1, 4):
            d = centres[:, a] - centres[:, b]
            span = np.maximum(span, np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]))
    return span


def closest_of_centres(centres) -> np.ndarray:
    """(K,) float64: the least distance between two of each grasp's four fingertip centres ``centres`` (K, 4, 3).

    Each distance is ``np.linalg.norm`` over the last axis, as the chunk
    worker's close pairs measure it (``filter.fingers.close_pairs``: a grasp
    is skipped when it is below the least spacing).
    """
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 4, 3)
    first, second = np.triu_indices(4, k=1)
    return np.linalg.norm(centres[:, first] - centres[:, second], axis=2).min(axis=1)


def span_limit(max_span: float) -> float:
    """The largest float s whose correctly rounded square root is at most ``max_span`` (a finite float > 0).

    A distance ``sqrt(s)`` (``span_of_centres``) exceeds ``max_span`` exactly
    when ``s > span_limit(max_span)``: the rounded square root is monotone,
    so the chunk kernel compares squared distances and takes no square root.
    """
    limit = max_span * max_span
    while math.sqrt(limit) > max_span:
        limit = math.nextafter(limit, 0.0)
    while math.sqrt(math.nextafter(limit, math.inf)) <= max_span:
        limit = math.nextafter(limit, math.inf)
    return limit


@dataclass(frozen=True)
class GraspFingertips:
    """The fingertips of K grasps.

    centres : (K, 4, 3) float64
        Finger f's fingertip centre ``p - R n`` (the contact itself without a radius).
    directions : (K, 4, 3) float64
        Finger f's approach direction: the contact's unit inward normal n.
    span : (K,) float64
        The largest distance between two of the grasp's fingertip centres.
    """

    centres: np.ndarray
    directions: np.ndarray
    span: np.ndarray


def grasp_fingertips(points, normals, radius: float | None) -> GraspFingertips:
    """The fingertip centres, approach directions and span of K grasps.

    Parameters
    ----------
    points : (K, 4, 3) float
        The grasps' contact positions (finger f at ``points[:, f]``).
    normals : (K, 4, 3) float
        Their unit inward normals.
    radius : float or None
        The run's fingertip radius R (``--finger-radius``, in the points'
        units); None: no fingertips, the centres are the contacts.

    Returns
    -------
    GraspFingertips
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 4, 3)
    directions = np.array(normals, dtype=np.float64).reshape(-1, 4, 3)
    centres = fingertip_centres(points, directions, radius)
    return GraspFingertips(centres, directions, span_of_centres(centres))


def span_text(span: float, radius: float | None) -> str:
    """``span 0.123 between the fingertip centres (radius 0.012, each p - R n)``: how ``check`` and ``show`` say a grasp's span."""
    where = "the contacts (no fingertip radius)" if radius is None else f"the fingertip centres p - R n (R = {radius:.6g})"
    return f"span {span:.6g} between {where}"
