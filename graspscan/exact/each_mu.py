"""The exact stage at a friction coefficient of each grasp's own: ``verdicts_each_mu``.

Perturbed copies of a grasp (``analysis.robust``) each have their own mu,
and ``stage.ExactStage`` takes one. Here the compiled exact stage
(``kernels.decide_grasps``, which takes a friction per grasp, in verdict
mode) decides each grasp at its mu, and the few it leaves go through
``ExactStage(mu_k, want_margin=False)``'s numpy path (rank proofs, Clarabel,
the retry): every verdict is the one a run at that grasp's mu would give,
with the same proofs.
"""

from __future__ import annotations

import numpy as np

from ..codes import Verdict
from ..compiled.loader import compiled_kernels
from ..constants import tol_exact
from .stage import KERNEL_ITERATIONS, KERNEL_STEP_FRACTION, ExactStage

__all__ = ["verdicts_each_mu"]


def verdicts_each_mu(points: np.ndarray, normals: np.ndarray, mus: np.ndarray) -> np.ndarray:
    """Proved verdicts (verdict mode, method ``"auto"``) of K grasps, each at its own friction coefficient.

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Validated (``validation.check_grasps``: unit normals).
    mus : (K,) float64
        Friction coefficients, each > 0.

    Returns
    -------
    (K,) int8
        ``Verdict`` codes (``Verdict.UNDECIDED`` where nothing is proved).
    """
    count = points.shape[0]
    mus = np.ascontiguousarray(mus, dtype=np.float64)
    verdict = np.full(count, Verdict.UNDECIDED, dtype=np.int8)
    if count == 0:
        return verdict
    t_lo, t_hi = np.empty(count), np.empty(count)
    forces, iterations = np.empty((count, 12)), np.empty(count, dtype=np.int64)
    compiled_kernels().decide_grasps(
        np.ascontiguousarray(points), np.ascontiguousarray(normals), mus, mus * tol_exact.margin, tol_exact.rank,
        tol_exact.margin_gap, tol_exact.proposer_condition, KERNEL_ITERATIONS, KERNEL_STEP_FRACTION, False,
        verdict, t_lo, t_hi, forces, iterations,
    )
    for k in np.flatnonzero(verdict == Verdict.UNDECIDED):  # kernels.UNSETTLED: rare, one grasp at a time
        stage = ExactStage(float(mus[k]), want_margin=False)
        verdict[k] = stage._numpy_block(points[k:k + 1], normals[k:k + 1]).verdict[0]
    return verdict
