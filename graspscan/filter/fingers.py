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

__all__ = ["close_pairs", "fingertip_centres"]


def fingertip_centres(points: np.ndarray, normals: np.ndarray, radius: float) -> np.ndarray:
    """(n, 3) float64: the centres ``p - R n`` of fingertips of radius R resting on contacts p with inward normals n."""
    return np.asarray(points, dtype=np.float64) - float(radius) * np.asarray(normals, dtype=np.float64)


def close_pairs(points: np.ndarray, normals: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of contacts whose fingertips of radius ``radius`` overlap, as neighbour lists.

    Parameters
    ----------
    points : (n, 3) float
        Contact positions, in the units of ``radius``.
    normals : (n, 3) float
        Their unit inward normals.
    radius : float
        The fingertip radius R > 0.

    Returns
    -------
    offsets : (n + 1,) int64
    neighbours : (E,) int64
        Contact a's neighbours b > a (fingertip centres ``p - R n`` closer
        than 2R, strictly) are ``neighbours[offsets[a]:offsets[a + 1]]``,
        ascending.
    """
    from scipy.spatial import cKDTree  # scipy only for runs with a finger radius

    centres = fingertip_centres(points, normals, radius)
    pairs = cKDTree(centres).query_pairs(2.0 * radius, output_type="ndarray").astype(np.int64).reshape(-1, 2)
    pairs = np.sort(pairs, axis=1)
    # query_pairs keeps distances <= 2R; fingertips exactly 2R apart touch and fit
    pairs = pairs[np.linalg.norm(centres[pairs[:, 0]] - centres[pairs[:, 1]], axis=1) < 2.0 * radius]
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    offsets = np.zeros(len(centres) + 1, dtype=np.int64)
    np.cumsum(np.bincount(pairs[:, 0], minlength=len(centres)), out=offsets[1:])
    return offsets, np.ascontiguousarray(pairs[:, 1])
