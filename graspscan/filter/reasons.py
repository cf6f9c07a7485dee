"""The paper's necessary condition: positive span of forces and torques (§3.1).

Five tests in the paper's order: the four friction cones must positively span
the force space (§4, ``force_span``), and about each contact in turn the
other three torque sets must positively span the torque space (§5,
``torque_span``). The first failing test is the grasp's reason:

    0  passed (may be force closure)
    1  rejected by the force-space test
    2  rejected by the torque-space test about contact 1
    3  ... about contact 2,  4  ... about contact 3,  5  ... about contact 4

The condition is necessary, never sufficient: a rejected grasp is certainly
not force closure; a passing one still needs the exact test (``closure``).

Contact order: the pass/reject verdict does not depend on the
order of the four contacts, in either implementation, and both give the same
reason on every grasp. The force test is symmetric in the contacts
(``force_span``), and each torque test sees the other three contacts in a
canonical order (``torque_span``). Only the reason can change with the
order, and only in which failing torque test is named first: the tests run
in the caller's order of contacts.
"""

from __future__ import annotations

import math

import numpy as np

from .force import force_test, force_test_reference
from .torque import torque_test_reference, torque_tests
from ..validation import check_grasps, check_mu

PASSED = 0
REJECTED_BY_FORCE = 1
REJECTED_BY_TORQUE_ABOUT = (2, 3, 4, 5)  # indexed by contact 0..3


def friction_half_angle(mu: float) -> float:
    """theta = arctan(mu), the cone half angle (the paper's "tan(mu)" is a typo)."""
    return math.atan(check_mu(mu))


def reasons_of(points: np.ndarray, normals: np.ndarray, theta: float) -> np.ndarray:
    """Vectorized filter on validated arrays (the pipeline's entry point).

    Each test runs only on the grasps that passed every earlier one.

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Validated; unit inward normals.
    theta : float
        Friction cone half angle in radians.

    Returns
    -------
    (K,) int8
        The reason codes of the module docstring.
    """
    reasons = np.full(points.shape[0], REJECTED_BY_FORCE, dtype=np.int8)
    alive = np.flatnonzero(force_test(normals, theta))
    if alive.size:
        # torque_tests runs the four origins in order, dropping rejected grasps
        # as it goes, and returns 0 or 2 + the first failing origin.
        reasons[alive] = torque_tests(points[alive], normals[alive], theta)
    return reasons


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
    (K,) int8, or 0-d for one grasp
        0 passed, 1 force test, 2 + c torque test about contact c.
    """
    p, n, single = check_grasps(points, normals)
    reasons = reasons_of(p, n, friction_half_angle(mu))
    return reasons[0] if single else reasons


def positive_span_filter(points, normals, mu: float) -> np.ndarray:
    """The necessary condition: True where a grasp passes (may be force closure).

    Parameters and shapes as ``filter_reasons``. False means the grasp is
    certainly not force closure.
    """
    return np.asarray(filter_reasons(points, normals, mu)) == PASSED


def filter_reasons_reference(points, normals, mu: float) -> np.ndarray:
    """The readable reference, one grasp at a time, section by section.

    Same contract as ``filter_reasons``; slow (a Python loop over grasps),
    for tests and for ``graspscan check``.
    """
    p, n, single = check_grasps(points, normals)
    theta = friction_half_angle(mu)
    reasons = np.zeros(p.shape[0], dtype=np.int8)
    for g in range(p.shape[0]):
        reasons[g] = reference_reason(p[g], n[g], theta)
    return reasons[0] if single else reasons


def reference_reason(points: np.ndarray, normals: np.ndarray, theta: float) -> int:
    """Reason code of one validated grasp, points and normals (4, 3), by the reference."""
    if not force_test_reference(normals, theta):
        return REJECTED_BY_FORCE
    for origin, code in enumerate(REJECTED_BY_TORQUE_ABOUT):
        if not torque_test_reference(points, normals, theta, origin):
            return code
    return PASSED


def five_test_outcomes(points: np.ndarray, normals: np.ndarray, theta: float) -> list[bool]:
    """All five test outcomes of one validated grasp (no early exit), for ``graspscan check``."""
    outcomes = [bool(force_test_reference(normals, theta))]
    outcomes += [bool(torque_test_reference(points, normals, theta, origin)) for origin in range(4)]
    return outcomes

