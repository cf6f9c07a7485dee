"""The exact stage at a friction coefficient of each grasp's own: ``verdicts_each_mu``.

Perturbed copies of a grasp (``analysis.robust``) each have their own mu,
and ``stage.ExactStage`` takes one. Here the compiled kernel
(``kernels.decide_grasps``, verdict mode) decides each grasp at its mu, and
the few it leaves go through ``ExactStage(mu_k, want_margin=False)``'s numpy
path (rank proofs, Clarabel, the retry): every verdict is the one a run at
that grasp's mu would give, with the same proofs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..codes import Verdict
from ..constants import tol_exact
from .kernels import decide_grasps
from .stage import KERNEL_ITERATIONS, KERNEL_STEP_FRACTION, ExactStage

__all__ = ["decide_grasps_each_mu", "verdicts_each_mu"]

_kernel = njit(cache=True, nogil=True, error_model="numpy")  # as ``kernels``' functions


@_kernel
def decide_grasps_each_mu(
    points, normals, mus, taus, rank, margin_gap, condition_guard, max_iterations, step_fraction,
    verdict, t_lo, t_hi, forces, iterations,
) -> None:
    """``decide_grasps`` in verdict mode with a friction coefficient of each grasp's own.

    ``mus`` (K,) and ``taus`` (K,) (each fl(mu_k tol_exact.margin)) take the
    place of ``mu`` and ``tau``; the other arguments are ``decide_grasps``'.
    Each grasp goes through ``decide_grasps`` alone, so its proofs are those
    of a one-grasp chunk at its own mu.
    """
    for k in range(points.shape[0]):
        decide_grasps(
            points[k:k + 1], normals[k:k + 1], mus[k], taus[k], rank, margin_gap, condition_guard, max_iterations,
            step_fraction, False, verdict[k:k + 1], t_lo[k:k + 1], t_hi[k:k + 1], forces[k:k + 1], iterations[k:k + 1],
        )


def verdicts_each_mu(points: np.ndarray, normals: np.ndarray, mus: np.ndarray) -> np.ndarray:
    """Proved verdicts (verdict mode, method ``"auto"``) of K grasps, each at its own friction coefficient.

    The compiled kernel decides each grasp at its mu
    (``kernels.decide_grasps_each_mu``); those it leaves go, each alone,
    through ``ExactStage(mu_k, want_margin=False)``'s numpy path (rank
    proofs, Clarabel, the retry), exactly as they would in a run at that mu.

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
    decide_grasps_each_mu(
        np.ascontiguousarray(points), np.ascontiguousarray(normals), mus, mus * tol_exact.margin, tol_exact.rank,
        tol_exact.margin_gap, tol_exact.proposer_condition, KERNEL_ITERATIONS, KERNEL_STEP_FRACTION,
        verdict, t_lo, t_hi, forces, iterations,
    )
    for k in np.flatnonzero(verdict == Verdict.UNDECIDED):  # kernels.UNSETTLED: rare, one grasp at a time
        stage = ExactStage(float(mus[k]), want_margin=False)
        verdict[k] = stage._numpy_block(points[k:k + 1], normals[k:k + 1]).verdict[0]
    return verdict
