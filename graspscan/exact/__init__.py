"""The exact stage: proved force-closure verdicts and margins of four-finger grasps.

Modules, in the order they depend on each other:

- ``grasp_matrix``: contact frames, normalised positions, the grasp matrix G;
- ``clarabel_socp``: the design.md cone program solved by Clarabel (forces and dual wrench);
- ``certificate``: the proofs (derivation in its docstring) and ``verify_certificates`` (plain numpy);
- ``certificate_kernels``: the same proofs' formulas for the compiled module, one grasp at a time;
- ``kernels``: the compiled exact stage: per grasp, an interior-point method whose iterates
  ``certificate_kernels`` turns into proved verdicts;
- ``stage``: ``decide``, the entry point the pipeline calls.
"""

from __future__ import annotations

import numpy as np

from ..validation import prepared_grasps
from .certificate import verify_certificates
from .grasp_matrix import contact_frames, grasp_matrices, normalized_positions
from .stage import (
    EXACT_BLOCK,
    METHODS,
    ExactResult,
    ExactStage,
    decide,
)
from ..codes import Verdict

__all__ = [
    "EXACT_BLOCK",
    "METHODS",
    "ExactResult",
    "ExactStage",
    "contact_frames",
    "decide",
    "force_closure_margin",
    "grasp_matrices",
    "is_force_closure",
    "normalized_positions",
    "verify_certificates",
]


def _decided(points, normals, mu: float) -> tuple[ExactResult, bool]:
    p, n, single = prepared_grasps(points, normals)
    return ExactStage(mu).decide(p, n), single


def force_closure_margin(points, normals, mu: float) -> np.ndarray:
    """Exact force-closure margin of four-finger grasps.

    Parameters
    ----------
    points : (K, 4, 3) or (4, 3) float
        Contact positions.
    normals : (K, 4, 3) or (4, 3) float
        Inward contact normals (normalised here).
    mu : float
        Coulomb friction coefficient, > 0.

    Returns
    -------
    margin : (K,) float64, or a 0-d array for one (4, 3) grasp
        A proved lower bound on t*/mu of the design.md SOCP, in [0, 1] (within
        ``tol_exact.margin_gap`` = 1e-7 of it where force closure is proved); 0 where
        rank(G) = 6 is not proved.
        Above ``tol_exact.margin`` exactly where force closure is proved.
        Invariant to rigid motion, uniform scaling and contact order.
        Memory is bounded: grasps go through in blocks of ``EXACT_BLOCK``.
    """
    result, single = _decided(points, normals, mu)
    return result.margin[0] if single else result.margin


def is_force_closure(points, normals, mu: float) -> np.ndarray:
    """Whether four-finger grasps are PROVED force closure (``certificate``).

    Parameters
    ----------
    points : (K, 4, 3) or (4, 3) float
    normals : (K, 4, 3) or (4, 3) float
    mu : float

    Returns
    -------
    (K,) bool, or 0-d for one grasp
        Undecided grasps are False.
    """
    result, single = _decided(points, normals, mu)
    closure = result.verdict == Verdict.FORCE_CLOSURE
    return closure[0] if single else closure
