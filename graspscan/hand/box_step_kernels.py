"""The bounded step's active-set method on box bounds and a few two-sided rows, as a kernel (``compiled``).

``box_step`` is ``step_kernels.active_set_step`` for the constraints of a
step of ``ik_kernels.solve_pose``, in the rows that run lays out (k = 2n + 2C):

    row i           x_i <= d[i]                 (i < n)
    row n + i      -x_i <= d[n + i]
    row 2n + r      A_r x <= d[2n + r]          (r < C)
    row 2n + C + r -A_r x <= d[2n + C + r]

The same method, working sets and tolerances, and the same floating-point
operations in the same order except products with an exact zero, which
change no sum: so the same step to the last bit. A bound row's rate is
+-p_i, its entries of S = C H^-1 C^T are +-z_b[i], its right-hand side
+-towards_i, its slack d - (+-x_i) (its row of C x is +-x, summed in the
same order), its row of Z = H^-1 C^T a column of H^-1 whose forward
substitution starts at row i; a two-sided row's negative half is its
positive half negated (exact), so its rate and its row of C x are made
once. Only a coupling row's products cost O(n). The rows of Z made in one
iteration are back-substituted four side by side (independent chains of
the same subtractions). The arrays the method works in are made once per
run (``box_step_space``), none per call or iteration.

A guessed working set is dependent, and started afresh, exactly when
``active_set_step`` finds it so (``step_kernels._dependent_rows``: S_ww's
factorisation meets a pivot that is not positive, or one whose square is at
most ``dependent`` times S_ww's largest diagonal entry). Plain Python at run
time (the readable reference the tests run), compiled when the package is
built.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled.marks import inlined
from .step_kernels import _at_minimum, _cholesky, _cholesky_solve, _list_working, _restart, _towards_working_solution

__all__ = ["box_step", "box_step_space"]


@inlined
def box_step_space(n, c):
    """The arrays ``box_step`` works in, for n unknowns and c two-sided rows (made once per run).

    Returns
    -------
    space : tuple
        low (n, n), z (2n + 2c, n), sub and sub_low (n, n), vectors (5, n)
        (the unconstrained minimiser, towards, p, the right-hand side, the
        multipliers), made (2n + 2c,) bool, w (2n + 2c,) and pending (n,)
        int64, row_values (3, c) (each row's A_r x, |A_r|_1, its rate).
    """
    k = 2 * n + 2 * c
    return (
        np.zeros((n, n)), np.zeros((k, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros((5, n)),
        np.zeros(k, dtype=np.bool_), np.zeros(k, dtype=np.int64), np.zeros(n, dtype=np.int64), np.zeros((3, c)),
    )


@inlined
def _forward(low, n, first, x) -> None:
    """x <- L^-1 x, x zero before entry ``first`` (``_cholesky_solve``'s first half without its products with zeros)."""
    for j in range(first, n):
        total = x[j]
        for q in range(first, j):
            total -= low[j, q] * x[q]
        x[j] = total / low[j, j]


@inlined
def _backward(low, n, x) -> None:
    """x <- L^-T x (``_cholesky_solve``'s second half)."""
    for j in range(n - 1, -1, -1):
        total = x[j]
        for q in range(j + 1, n):
            total -= low[q, j] * x[q]
        x[j] = total / low[j, j]


@inlined
def _backward_four(low, n, z, r0, r1, r2, r3) -> None:
    """``_backward`` on rows r0..r3 of z side by side: four independent chains of the same subtractions, where one
    chain alone waits on each subtraction in turn."""
    for j in range(n - 1, -1, -1):
        t0, t1, t2, t3 = z[r0, j], z[r1, j], z[r2, j], z[r3, j]
        for q in range(j + 1, n):
            entry = low[q, j]
            t0 -= entry * z[r0, q]
            t1 -= entry * z[r1, q]
            t2 -= entry * z[r2, q]
            t3 -= entry * z[r3, q]
        pivot = low[j, j]
        z[r0, j], z[r1, j], z[r2, j], z[r3, j] = t0 / pivot, t1 / pivot, t2 / pivot, t3 / pivot


@inlined
def _make_rows(low, n, rows, z, made, w, m, pending) -> None:
    """The rows of Z = H^-1 C^T of the working rows ``w[:m]`` not made yet, as ``_cholesky_solve`` makes them:
    +-H^-1 e_i for a bound row (its forward substitution from entry i), +-H^-1 A_r^T for a two-sided row."""
    count = 0
    for a in range(m):
        j = w[a]
        if made[j]:
            continue
        index, sign = _row_sign(j, n, rows.shape[0])
        if j < 2 * n:
            for i in range(n):
                z[j, i] = 0.0
            z[j, index] = 1.0
            _forward(low, n, index, z[j])
        else:
            for i in range(n):
                z[j, i] = rows[index, i]
            _forward(low, n, 0, z[j])
        pending[count] = j
        count += 1
        made[j] = True
    blocks = count // 4
    for b in range(blocks):
        _backward_four(low, n, z, pending[4 * b], pending[4 * b + 1], pending[4 * b + 2], pending[4 * b + 3])
    for t in range(4 * blocks, count):
        _backward(low, n, z[pending[t]])
    for t in range(count):
        if _row_sign(pending[t], n, rows.shape[0])[1] < 0.0:  # the solve of -c: the same operations negated
            for i in range(n):
                z[pending[t], i] = -z[pending[t], i]


@inlined
def _row_sign(j, n, c):
    """Row j's unknown (a bound row) or two-sided row (a coupling row), and its sign."""
    if j < n:
        return j, 1.0
    if j < 2 * n:
        return j - n, -1.0
    if j < 2 * n + c:
        return j - 2 * n, 1.0
    return j - 2 * n - c, -1.0


@inlined
def box_step(h, g, rows, d, working, x, tolerance, dependent, space) -> int:
    """``active_set_step`` on box bounds and the two-sided rows ``rows`` (module docstring), from x = 0.

    Parameters
    ----------
    h : (n, n) float64
        Positive definite.
    g : (n,) float64
    rows : (C, n) float64
        A: the two-sided rows.
    d : (2n + 2C,) float64
        >= 0: the rows' bounds in the module docstring's order.
    working : (2n + 2C,) bool
        In: the first guess of the working set (rows with d = 0); out: the final one.
    x : (n,) float64
        Out: the minimiser.
    tolerance : float
        ``tol_hand.active_set``.
    dependent : float
        ``tol_hand.dependent_rows`` (``active_set_step``).
    space : tuple
        ``box_step_space(n, C)``.

    Returns
    -------
    steps : int
        The method's iterations; -1 if ``h`` is not positive definite (x is then 0).
    """
    low, z, sub, sub_low, vectors, made, w, pending, row_values = space
    unconstrained, towards, p, rhs, multipliers = vectors[0], vectors[1], vectors[2], vectors[3], vectors[4]
    row_cx, row_size, row_rate = row_values[0], row_values[1], row_values[2]
    n, n_rows = g.shape[0], rows.shape[0]
    k = 2 * n + 2 * n_rows
    for i in range(n):
        x[i] = 0.0
    for j in range(k):
        made[j] = False
    if not _cholesky(h, n, low):
        return -1
    _cholesky_solve(low, n, g, unconstrained)
    for r in range(n_rows):
        row_cx[r] = 0.0
        total = 0.0
        for i in range(n):
            total += abs(rows[r, i])
        row_size[r] = total
    scale, size = 1.0, 1.0
    for i in range(n):
        scale = max(scale, abs(g[i]))
        size = max(size, abs(unconstrained[i]))
    most = n  # independent rows of n unknowns: at most n of them (k > n)
    at_minimum = False
    for steps in range(4 * (k + n) + 8):
        m = _list_working(working, k, w)
        for i in range(n):
            towards[i] = unconstrained[i] - x[i]
            p[i] = towards[i]
        if m > most:  # more rows than unknowns: dependent, start afresh
            _restart(working, k)
            at_minimum = False
            continue
        if m > 0:
            _make_rows(low, n, rows, z, made, w, m, pending)
            largest_diagonal = 0.0
            for a in range(m):
                index, sign = _row_sign(w[a], n, n_rows)
                if w[a] < 2 * n:
                    for b in range(a, m):
                        total = sign * z[w[b], index]
                        sub[a, b] = total
                        sub[b, a] = total
                    rhs[a] = sign * towards[index]
                else:
                    for b in range(a, m):
                        total = 0.0
                        for i in range(n):
                            total += rows[index, i] * z[w[b], i]
                        if sign < 0.0:
                            total = -total
                        sub[a, b] = total
                        sub[b, a] = total
                    total = 0.0
                    for i in range(n):
                        total += rows[index, i] * towards[i]
                    rhs[a] = -total if sign < 0.0 else total
                largest_diagonal = max(largest_diagonal, sub[a, a])
            if not _towards_working_solution(sub, m, sub_low, largest_diagonal, dependent, rhs, multipliers, p, z, w, n):
                _restart(working, k)  # a guessed working set with dependent rows: start it afresh
                at_minimum = False
                continue
        outcome, largest = _at_minimum(p, n, size, tolerance, at_minimum, multipliers, w, m, scale, working)
        if outcome > 0:
            return steps + 1
        if outcome == 0:
            at_minimum = False
            continue
        step, hit = 1.0, -1
        blocking = tolerance * largest  # a bound row's |row|_1 is 1
        for j in range(2 * n):
            i = j if j < n else j - n
            rate = p[i] if j < n else -p[i]
            if not working[j] and rate > blocking:
                slack = d[j] - x[i] if j < n else d[j] + x[i]
                ratio = max(slack, 0.0) / rate
                if ratio < step:
                    step, hit = ratio, j
        for r in range(n_rows):
            total = 0.0
            for i in range(n):
                total += rows[r, i] * p[i]
            row_rate[r] = total
        for j in range(2 * n, k):
            r, sign = _row_sign(j, n, n_rows)
            rate = sign * row_rate[r]
            if not working[j] and rate > tolerance * row_size[r] * largest:
                ratio = max(d[j] - sign * row_cx[r], 0.0) / rate
                if ratio < step:
                    step, hit = ratio, j
        for i in range(n):
            x[i] += step * p[i]
        for r in range(n_rows):
            row_cx[r] += step * row_rate[r]
        if hit >= 0:
            working[hit] = True
        at_minimum = hit < 0
    return 4 * (k + n) + 8
