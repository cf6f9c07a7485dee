"""One grasp through the paper's five tests, in the paper's order (§3.1).

A four-finger grasp can be force closure only if its friction cones
positively span the force space (test 1, §4, ``force``) and, with the origin
at each contact in turn, the torque sets of the other three positively span
the torque space (tests 2 to 5, §5, ``torque``). The grasp's reason
(``codes.Reason``) is the first test it fails:

    Reason.PASSED (0)             passed (may be force closure)
    Reason.FORCE (1)              rejected by the force test
    Reason.TORQUE_ABOUT_1 + c     rejected by the torque test about contact c (c = 0..3)

The condition is necessary, never sufficient: a rejected grasp is certainly
not force closure; a passing one still needs the exact stage.

The filter's tolerances come in as floats (``filter_tolerances``), the
friction as the cone half angle theta; ``filter_constants`` turns them into
what the tests take, once per chunk.
"""

from __future__ import annotations

import math

import numpy as np

from ..codes import Reason
from ..constants import tol_filter
from .force import force_test_passes
from .torque import torque_test_about, torque_tests_code
from ..compiled.marks import inlined, kernel
from .vectors import FINGERS, dot, row, unit

__all__ = ["check_grasp_arrays", "filter_constants", "filter_tolerances", "grasp_from_arrays", "outcomes_of_grasp",
           "reason_of_contacts"]


def filter_tolerances(tolerances=tol_filter) -> tuple[float, float, float]:
    """The filter's tolerances as the kernels take them: (sign, parallel, coincident).

    sign : a product of unit vectors within it of zero is a tie (``tol_filter.sign``);
    parallel : two unit normals whose cross product is at most it are parallel
        for the force test (``tol_filter.parallel``);
    coincident : two contacts within it (relative to the grasp size) are one
        point, a ZERO torque set (``tol_filter.coincident``).
    """
    return float(tolerances.sign), float(tolerances.parallel), float(tolerances.coincident)


@kernel
def filter_constants(theta, sign, parallel, coincident):
    """What the tests need of theta and the tolerances, computed once per chunk.

    Returns (circle, member, parallel_squared, cos_theta, sin_theta, sign,
    coincident): the force test's cap levels sin(theta) + sign and
    sin(theta) + sign / 2 and parallel^2 (``force_test_passes``), then what
    the torque tests take (``torque_test_passes``).
    """
    sin_theta = math.sin(theta)
    return sin_theta + sign, sin_theta + 0.5 * sign, parallel * parallel, math.cos(theta), sin_theta, sign, coincident


@inlined
def reason_of_contacts(p, n, constants):
    """The reason code of one grasp (module docstring); the first failing test decides.

    p, n : 4-tuples of vectors (positions, unit normals); constants : ``filter_constants``.
    """
    circle, member, parallel_squared, cos_theta, sin_theta, sign, coincident = constants
    if not force_test_passes(n[0], n[1], n[2], n[3], circle, member, parallel_squared):
        return Reason.FORCE
    return torque_tests_code(p, n, cos_theta, sin_theta, sign, coincident)


@inlined
def grasp_from_arrays(points, normals):
    """One grasp's (4, 3) arrays as 4-tuples of vectors, normals made unit (n / sqrt(n . n))."""
    p = (row(points, 0), row(points, 1), row(points, 2), row(points, 3))
    n = (unit(row(normals, 0)), unit(row(normals, 1)), unit(row(normals, 2)), unit(row(normals, 3)))
    return p, n


@kernel
def check_grasp_arrays(points, normals):
    """Raise ValueError unless points, normals are (4, 3) with non-zero normals."""
    if points.shape[0] != FINGERS or points.shape[1] != 3 or normals.shape[0] != FINGERS or normals.shape[1] != 3:
        raise ValueError("points and normals must have shape (4, 3)")
    for i in range(FINGERS):
        if dot(row(normals, i), row(normals, i)) == 0.0:
            raise ValueError("normals must be non-zero vectors (found a zero normal)")


@kernel
def outcomes_of_grasp(points, normals, theta, sign, parallel, coincident):
    """All five outcomes of one grasp, no early exit (for ``graspscan check``).

    Parameters
    ----------
    points : (4, 3) float64
        Contact positions.
    normals : (4, 3) float64
        Inward normals, any positive length (normalised here).
    theta : float
        Friction cone half angle, radians, in (0, pi/2).
    sign, parallel, coincident : float
        ``filter_tolerances()``.

    Returns
    -------
    (5,) bool
        The force test, then the torque tests about contacts 0..3; True is "passes".
    """
    check_grasp_arrays(points, normals)
    p, n = grasp_from_arrays(points, normals)
    circle, member, parallel_squared, cos_theta, sin_theta, _, _ = filter_constants(theta, sign, parallel, coincident)
    outcomes = np.empty(FINGERS + 1, dtype=np.bool_)
    outcomes[0] = force_test_passes(n[0], n[1], n[2], n[3], circle, member, parallel_squared)
    for k in range(FINGERS):
        outcomes[1 + k] = torque_test_about(k, p, n, cos_theta, sin_theta, sign, coincident)
    return outcomes
