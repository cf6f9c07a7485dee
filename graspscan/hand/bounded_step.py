"""One bounded damped least-squares step: a small convex QP solved inside its limits.

Each inverse-kinematics step solves

    minimise  1/2 x^T H x - g^T x
    subject to  lower <= x <= upper            (joint limits, the step's size)
                row_lower <= A x <= row_upper  (coupling tendons' ranges)

with H positive definite (J^T J plus damping) and x = 0 feasible (the pose
the step starts from is inside every limit). The primal active-set method
(Nocedal and Wright, Numerical Optimization, 2nd ed., algorithm 16.3) starts
at x = 0 and keeps every iterate feasible: it solves the equality-constrained
problem on its working set, moves towards that solution as far as the first
constraint it would cross allows and adds that constraint, or, at the
working set's solution, drops the constraint whose multiplier is most
negative, until every multiplier is non-negative (the KKT conditions: the
minimiser). So a step never leaves the limits and nothing is clamped after
it. The working set of the previous step is a good first guess for the next
(``active``): its constraints that still hold with equality start active.
The method itself is the compiled kernel ``step_kernels.active_set_step``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..compiled.loader import compiled_kernels
from ..constants import tol_hand

__all__ = ["bounded_least_squares"]


@lru_cache(maxsize=8)
def _signed_identity(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, n) the identity and its negative, made once per size (read only)."""
    eye = np.eye(n)
    eye.flags.writeable = False
    negative = -eye
    negative.flags.writeable = False
    return eye, negative


def _constraints(lower, upper, rows, row_lower, row_upper) -> tuple[np.ndarray, np.ndarray]:
    """Every finite bound as a row of C x <= d: +-e_j for the bounds, +-A_i for the rows."""
    n = len(lower)
    eye, negative = _signed_identity(n)
    pieces, rhs = [], []
    finite_up, finite_low = np.isfinite(upper), np.isfinite(lower)
    pieces += [eye[finite_up], negative[finite_low]]
    rhs += [upper[finite_up], -lower[finite_low]]
    if rows is not None and len(rows):
        up, low = np.isfinite(row_upper), np.isfinite(row_lower)
        pieces += [rows[up], -rows[low]]
        rhs += [row_upper[up], -row_lower[low]]
    return np.concatenate(pieces).reshape(-1, n), np.concatenate(rhs)


def bounded_least_squares(h, g, lower, upper, rows=None, row_lower=None, row_upper=None, active=None):
    """The minimiser of 1/2 x^T h x - g^T x inside the bounds (module docstring).

    Parameters
    ----------
    h : (n, n) float
        Positive definite.
    g : (n,) float
    lower, upper : (n,) float
        Bounds on x (+-inf for none); lower <= 0 <= upper.
    rows : (m, n) float, optional
    row_lower, row_upper : (m,) float, optional
        Bounds on rows @ x; row_lower <= 0 <= row_upper.
    active : (k,) bool or None
        A first guess of the working set, as returned by an earlier call on
        constraints of the same layout.

    Returns
    -------
    x : (n,) float64
        Feasible: every bound holds (up to the rounding of its own row).
    active : (k,) bool
        The final working set, for the next call.
    """
    h = np.asarray(h, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    n = len(g)
    lower = np.minimum(np.asarray(lower, dtype=np.float64), 0.0)  # rounding may put 0 a hair outside
    upper = np.maximum(np.asarray(upper, dtype=np.float64), 0.0)
    if rows is not None and len(rows):
        row_lower = np.minimum(np.asarray(row_lower, dtype=np.float64), 0.0)
        row_upper = np.maximum(np.asarray(row_upper, dtype=np.float64), 0.0)
    c, d = _constraints(lower, upper, rows, row_lower, row_upper)
    working = np.zeros(len(d), dtype=bool) if active is None or len(active) != len(d) else active & (d <= tol_hand.active_set)
    x = np.empty(n)
    steps = compiled_kernels().active_set_step(
        np.ascontiguousarray(h), np.ascontiguousarray(g), c, d, working, x, tol_hand.active_set, tol_hand.dependent_rows
    )
    if steps < 0:
        raise np.linalg.LinAlgError("the step's matrix is not positive definite")
    return x, working
