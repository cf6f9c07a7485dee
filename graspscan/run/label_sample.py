"""Which of the filter's rejections a labelled run keeps: a seeded hash of each grasp's rank.

The same grasps are drawn whatever the chunks, workers or resumption
(``RowOptions.labelled``, ``--sample-rejected F``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["in_label_sample"]

#: splitmix64's increment, the odd integer nearest 2^64 / golden ratio.
_GOLDEN_GAMMA = np.uint64(0x9E3779B97F4A7C15)


def in_label_sample(ranks: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """Whether each grasp is in the seeded sample of ``fraction`` of all grasps.

    A hash of (rank, seed) compared with the fraction. The hash is
    splitmix64's: the mix of the seed starts a sequence and rank r's hash is
    the mix of its step r + 1, so rank 0 under seed 0 is drawn as rarely as
    any other (the mix of 0 is 0). It is read as u in (0, 1), an odd
    multiple of 2^-53: a fraction below 2^-53 draws no grasp, 1 draws all.

    Parameters
    ----------
    ranks : (K,) int64

    Returns
    -------
    (K,) bool
    """
    with np.errstate(over="ignore"):
        start = _splitmix64(np.array([seed % 2**64], dtype=np.uint64) + _GOLDEN_GAMMA)
        x = _splitmix64(start + (ranks.astype(np.uint64) + np.uint64(1)) * _GOLDEN_GAMMA)
    return ((x >> np.uint64(11)) | np.uint64(1)).astype(np.float64) * 2.0**-53 < fraction


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """splitmix64's output mix of each uint64 (a bijection; wraps around, so call under ``errstate(over="ignore")``)."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))
