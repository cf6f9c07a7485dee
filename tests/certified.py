"""The test oracle for "proved force closure": the exact stage's own proof.

Soundness of the filter is relative to the exact stage: a grasp
counts as force closure only where ``graspscan.exact`` proves it, with the
primal certificate of ``exact/certificate.py`` (forces whose cone slacks
exceed what the residual can move, given a rigorous bound on sigma_min).
Clarabel, the solver of record, proposes the proofs here. Grasps with
sigma_min / sigma_max ~ 1e-9, on which Clarabel alone reports a
margin of 1, get no proof.
"""

from __future__ import annotations

import numpy as np

from graspscan.exact import decide
from graspscan.validation import check_grasps
from graspscan.codes import Verdict


def certified_margins(points, normals, mu: float) -> np.ndarray:
    """(K,) the proved margin t_lo / mu where force closure is proved, -1 elsewhere (> 0 proves force closure)."""
    p, n, single = check_grasps(points, normals)
    decided = decide(p, n, mu, method="clarabel")
    out = np.where(decided.verdict == Verdict.FORCE_CLOSURE, decided.margin, -1.0)
    return out[0] if single else out
