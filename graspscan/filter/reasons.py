"""The positive-span filter for Python callers: validated arrays in, ``Reason`` codes out (paper §3.1).

``filter_reasons`` names, for each grasp, the first of the paper's five tests
that rejects it (``codes.Reason``): the force-space test (§4, ``force``),
then the torque-space test about each contact in the grasp's order (§5,
``torque``). The work is done by the compiled module
(``chunks.filter_grasps``: each grasp checked, scaled and tested in one
pass); ``filter_reasons_reference`` runs the very same Python source in the
interpreter, for readers and tests. The chunk functions below
(``reasons_of_ranks``, ``survivors_of_ranks``, ...) call the compiled chunk
kernel (``chunks.filter_chunk``) on arrays the caller has validated.

Contact order: the pass/reject verdict does not depend on the order of the
four contacts (the force test is symmetric in them, each torque test sees
the other three in a canonical order). Only the reason can change with the
order, and only in which failing torque test is named first.
"""

from __future__ import annotations

import math

import numpy as np

from ..codes import Reason
from ..compiled.loader import compiled_kernels
from ..constants import MAX_MESH_COORDINATE
from ..validation import check_grasps, check_mu, grasp_arrays, raise_grasp_problem
from . import chunks
from .grasp import filter_tolerances

__all__ = ["filter_reasons", "filter_reasons_reference", "five_test_outcomes", "friction_half_angle",
           "positive_span_filter", "reasons_of_grasps", "reasons_of_rank_array", "reasons_of_ranks",
           "survivors_of_rank_array", "survivors_of_ranks"]

_NO_RANKS = np.empty(0, dtype=np.int64)
_NO_PAIRS = np.empty(0, dtype=np.int64)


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
    return _gathered(compiled_kernels().filter_grasps, points, normals, mu)


def positive_span_filter(points, normals, mu: float) -> np.ndarray:
    """The necessary condition: True where a grasp passes (may be force closure).

    Parameters and shapes as ``filter_reasons``. False means the grasp is
    certainly not force closure.
    """
    return np.asarray(filter_reasons(points, normals, mu)) == Reason.PASSED


def filter_reasons_reference(points, normals, mu: float) -> np.ndarray:
    """``filter_reasons`` computed by the same Python source run in the interpreter (``chunks.filter_grasps``).

    The readable reference: the per-grasp code as written, executed by the
    Python interpreter (slow, ~10^4 grasps/s), for tests and readers. It
    gives the compiled codes on every grasp (tests/filter/test_uncompiled.py).
    """
    with np.errstate(all="ignore"):  # numpy scalars warn where the compiled code silently gives inf or NaN
        return _gathered(chunks.filter_grasps, points, normals, mu)


def five_test_outcomes(points, normals, mu: float) -> list[bool]:
    """All five test outcomes of one grasp, (4, 3) points and normals, no early exit (``graspscan check``).

    The force test, then the torque tests about contacts 0..3; True is "passes".
    """
    p, n, single = check_grasps(points, normals)
    if not single:
        raise ValueError("five_test_outcomes takes one grasp: points and normals of shape (4, 3)")
    outcomes = compiled_kernels().outcomes_of_grasp(p[0], n[0], friction_half_angle(mu), *filter_tolerances())
    return [bool(outcome) for outcome in outcomes]


def _gathered(kernel, points, normals, mu: float):
    p, n, single = grasp_arrays(points, normals)
    status, index, magnitude, reasons = kernel(p, n, MAX_MESH_COORDINATE, friction_half_angle(mu), *filter_tolerances())
    raise_grasp_problem(status, index, magnitude)
    return reasons[0] if single else reasons


# --------------------------------------------------------------------------
# the chunk kernel on validated contact arrays (points, normals (n, 3) float64, C-contiguous)
# --------------------------------------------------------------------------


def reasons_of_grasps(points, normals, theta, sign, parallel, coincident) -> np.ndarray:
    """(K,) int8 reason codes of K gathered grasps (K, 4, 3), each checked and scaled first; ValueError on a bad grasp."""
    status, index, magnitude, reasons = compiled_kernels().filter_grasps(
        points, normals, MAX_MESH_COORDINATE, theta, sign, parallel, coincident)
    raise_grasp_problem(status, index, magnitude)
    return reasons


def reasons_of_ranks(points, normals, start, stop, theta, sign, parallel, coincident) -> np.ndarray:
    """(stop - start,) int8 reason codes of the grasps of ranks [start, stop) (``chunks.filter_chunk``)."""
    return compiled_kernels().filter_chunk(
        points, normals, _NO_RANKS, start, stop - start, _NO_PAIRS, _NO_PAIRS, theta, sign, parallel, coincident, True)[0]


def reasons_of_rank_array(points, normals, ranks, theta, sign, parallel, coincident) -> np.ndarray:
    """(K,) int8 reason codes of the grasps of the given ranks (K,) int64, each in [0, C(n, 4))."""
    return compiled_kernels().filter_chunk(
        points, normals, ranks, 0, len(ranks), _NO_PAIRS, _NO_PAIRS, theta, sign, parallel, coincident, True)[0]


def survivors_of_ranks(points, normals, start, stop, theta, sign, parallel, coincident):
    """The grasps of ranks [start, stop) that pass: (combinations (m, 4), ranks (m,), rejected_force, rejected_torque)."""
    _, combinations, ranks, rejected = compiled_kernels().filter_chunk(
        points, normals, _NO_RANKS, start, stop - start, _NO_PAIRS, _NO_PAIRS, theta, sign, parallel, coincident, True)
    return combinations, ranks, int(rejected[1]), int(rejected[2])


def survivors_of_rank_array(points, normals, ranks, theta, sign, parallel, coincident):
    """``survivors_of_ranks`` over the given ranks (K,) int64: (combinations, ranks, rejected_force, rejected_torque)."""
    _, combinations, kept, rejected = compiled_kernels().filter_chunk(
        points, normals, ranks, 0, len(ranks), _NO_PAIRS, _NO_PAIRS, theta, sign, parallel, coincident, True)
    return combinations, kept, int(rejected[1]), int(rejected[2])
