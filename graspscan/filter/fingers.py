"""Fingertips that would overlap: grasps with two fingertip spheres closer than twice the finger radius.

A fingertip is a sphere of radius R resting on its contact from outside: on
contact p with inward unit normal n its centre is p - R n. Two fingertips
overlap when their centres are closer than 2R, so such a grasp is no grasp,
whatever its forces. The contacts themselves may be closer than 2R and the
fingertips still fit (a pinch across a plate thinner than 2R: the centres
are on either side of it), and contacts farther apart than 2R may need
fingertips in one place (a concave corner, where the two centres move
towards each other). ``close_pairs`` lists the pairs of contacts whose
fingertip centres are closer than 2R once per contact set (a KD-tree over
the centres; stored as sorted neighbour lists, so the memory is that of the
pairs, not n^2); the chunk kernel (``chunks.filter_chunk``) skips, before
the five tests, every grasp with such a pair: the tests and the exact stage
never see them.
"""

from __future__ import annotations

import numpy as np

from ..fingertips import fingertip_centres

__all__ = ["close_pairs"]


def close_pairs(points: np.ndarray, normals: np.ndarray, radius: float | None,
                closest: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of contacts whose fingertips of radius ``radius`` overlap (or are closer than ``closest``), as neighbour lists.

    Parameters
    ----------
    points : (n, 3) float
        Contact positions, in the units of ``radius``.
    normals : (n, 3) float
        Their unit inward normals.
    radius : float or None
        The fingertip radius R > 0 (None: the centres are the contacts).
    closest : float, optional
        The least distance two fingertip centres may be apart, > 0
        (default 2R: the fingertips touch and fit).

    Returns
    -------
    offsets : (n + 1,) int64
    neighbours : (E,) int64
        Contact a's neighbours b > a (fingertip centres ``p - R n`` closer
        than ``closest``, strictly) are ``neighbours[offsets[a]:offsets[a + 1]]``,
        ascending.
    """
    from scipy.spatial import cKDTree  # scipy only for runs with a finger radius

    closest = 2.0 * radius if closest is None else float(closest)
    centres = fingertip_centres(points, normals, radius)
    pairs = cKDTree(centres).query_pairs(closest, output_type="ndarray").astype(np.int64).reshape(-1, 2)
    pairs = np.sort(pairs, axis=1)
    # query_pairs keeps distances <= closest; fingertips exactly 2R apart touch and fit
    pairs = pairs[np.linalg.norm(centres[pairs[:, 0]] - centres[pairs[:, 1]], axis=1) < closest]
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    offsets = np.zeros(len(centres) + 1, dtype=np.int64)
    np.cumsum(np.bincount(pairs[:, 0], minlength=len(centres)), out=offsets[1:])
    return offsets, np.ascontiguousarray(pairs[:, 1])
