"""The positive-span filter for Python callers: validated arrays in, ``Reason`` codes out (paper §3.1).

``filter_reasons`` names, for each grasp, the first of the paper's five tests
that rejects it (``codes.Reason``): the force-space test (§4, ``force``),
then the torque-space test about each contact in the grasp's order (§5,
``torque``). The work is done by the compiled per-grasp code
(``chunks.reasons_of_grasps``); ``filter_reasons_reference`` runs the very
same functions uncompiled, by the Python interpreter, for readers and tests.

Contact order: the pass/reject verdict does not depend on the order of the
four contacts (the force test is symmetric in them, each torque test sees
the other three in a canonical order). Only the reason can change with the
order, and only in which failing torque test is named first.
"""

from __future__ import annotations

import math

import numpy as np

from ..codes import Reason
from ..validation import check_grasps, check_mu
from .chunks import reasons_of_grasps
from .grasp import filter_tolerances, outcomes_of_grasp
from .vectors import uncompiled

__all__ = ["filter_reasons", "filter_reasons_reference", "five_test_outcomes", "friction_half_angle",
           "positive_span_filter"]


def friction_half_angle(mu: float) -> float:
    """theta = arctan(mu), the cone half angle (the paper's "tan(mu)" is a typo)."""
    return math.atan(check_mu(mu))


def filter_reasons(points, normals, mu: float) -> np.ndarray:
    """Which of the paper's five tests rejects each grasp first.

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
    (K,) int8, or an int8 scalar for one grasp
        ``Reason`` codes: PASSED, FORCE, TORQUE_ABOUT_1 + c (torque test about contact c).
    """
    return _reasons(reasons_of_grasps, points, normals, mu)


def positive_span_filter(points, normals, mu: float) -> np.ndarray:
    """The necessary condition: True where a grasp passes (may be force closure).

    Parameters and shapes as ``filter_reasons``. False means the grasp is
    certainly not force closure.
    """
    return np.asarray(filter_reasons(points, normals, mu)) == Reason.PASSED


def filter_reasons_reference(points, normals, mu: float) -> np.ndarray:
    """``filter_reasons`` computed by the same functions run uncompiled (``vectors.uncompiled``).

    The readable reference: the per-grasp code as written, executed by the
    Python interpreter (slow, ~10^4 grasps/s), for tests and readers. It
    gives the compiled codes on every grasp (tests/filter/test_uncompiled.py).
    """
    return _reasons(_uncompiled_reasons_of_grasps(), points, normals, mu)


def five_test_outcomes(points, normals, mu: float) -> list[bool]:
    """All five test outcomes of one grasp, (4, 3) points and normals, no early exit (``graspscan check``).

    The force test, then the torque tests about contacts 0..3; True is "passes".
    """
    p, n, single = check_grasps(points, normals)
    if not single:
        raise ValueError("five_test_outcomes takes one grasp: points and normals of shape (4, 3)")
    outcomes = outcomes_of_grasp(p[0], n[0], friction_half_angle(mu), *filter_tolerances())
    return [bool(outcome) for outcome in outcomes]


def _reasons(kernel, points, normals, mu: float):
    p, n, single = check_grasps(points, normals)
    reasons = kernel(np.ascontiguousarray(p), np.ascontiguousarray(n), friction_half_angle(mu), *filter_tolerances())
    return reasons[0] if single else reasons


_UNCOMPILED = {}


def _uncompiled_reasons_of_grasps():
    if not _UNCOMPILED:
        _UNCOMPILED["reasons_of_grasps"] = uncompiled(reasons_of_grasps)
    return _UNCOMPILED["reasons_of_grasps"]
