"""The bounded step's active-set method as a kernel (``compiled``): loops over small dense arrays.

``active_set_step`` is the primal active-set method of ``bounded_step``'s
docstring on constraints already written as rows of C x <= d: with
H = L L^T factored once, x* = H^-1 g, Z = H^-1 C^T and S = C Z, a working
set w's equality problem is the small system S_ww mu = C_w (x* - x) in its
multipliers, and p = x* - x - Z_w mu the step towards its solution (a row
of Z is made when its constraint first enters the working set, S_ww from
those rows: most constraints never enter). S_ww is
factored by Cholesky; a guessed working set whose rows are dependent (a
pivot at rounding level, or more rows than unknowns) is started afresh from
the empty set. Plain Python
at run time (the readable reference the tests run), compiled when the
package is built.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled.marks import inlined, kernel

__all__ = ["active_set_step"]

@inlined
def _cholesky(a, n, low) -> bool:
    """The lower Cholesky factor of a's leading n x n block into low; False at a pivot <= 0."""
    for j in range(n):
        pivot = a[j, j]
        for k in range(j):
            pivot -= low[j, k] * low[j, k]
        if not pivot > 0.0:
            return False
        d = math.sqrt(pivot)
        low[j, j] = d
        for i in range(j + 1, n):
            total = a[i, j]
            for k in range(j):
                total -= low[i, k] * low[j, k]
            low[i, j] = total / d
    return True


@inlined
def _cholesky_solve(low, n, b, x) -> None:
    """x with (low low^T) x = b (its leading n entries; x may be b)."""
    for j in range(n):
        total = b[j]
        for k in range(j):
            total -= low[j, k] * x[k]
        x[j] = total / low[j, j]
    for j in range(n - 1, -1, -1):
        total = x[j]
        for k in range(j + 1, n):
            total -= low[k, j] * x[k]
        x[j] = total / low[j, j]


@inlined
def _subtract_rows(p, z, w, m, multipliers, n) -> None:
    """p -= Z_w mu: the working rows' rows of Z (``w[:m]``) times their multipliers, row by row."""
    for a in range(m):
        for i in range(n):
            p[i] -= z[w[a], i] * multipliers[a]


@inlined
def _row_to_drop(multipliers, w, m, bound) -> int:
    """The working row (of ``w[:m]``) whose multiplier is most negative below ``bound`` (< 0); -1 if none."""
    most_negative, drop = bound, -1
    for a in range(m):
        if multipliers[a] < most_negative:
            most_negative, drop = multipliers[a], w[a]
    return drop


@inlined
def _dependent_rows(sub, m, sub_low, largest_diagonal, dependent) -> bool:
    """Whether the working set's rows are dependent: S_ww (its leading m x m block) is not positive definite,
    or a pivot of its factor (into ``sub_low``), squared, is at most ``dependent`` times its largest diagonal entry."""
    if not _cholesky(sub, m, sub_low):
        return True
    for a in range(m):
        if sub_low[a, a] * sub_low[a, a] <= dependent * largest_diagonal:
            return True
    return False


@inlined
def _list_working(working, k, w) -> int:
    """The working set's rows into w, ascending; how many."""
    m = 0
    for j in range(k):
        if working[j]:
            w[m] = j
            m += 1
    return m


@inlined
def _restart(working, k) -> None:
    """Empty the working set: a guessed one with dependent rows starts afresh."""
    for j in range(k):
        working[j] = False


@inlined
def _towards_working_solution(sub, m, sub_low, largest_diagonal, dependent, rhs, multipliers, p, z, w, n) -> bool:
    """p (x* - x on entry) becomes the step towards the working set's equality solution, x* - x - Z_w mu, with S_ww
    (``sub``) mu = rhs; False, p untouched, when the working set's rows are dependent (``_dependent_rows``)."""
    if _dependent_rows(sub, m, sub_low, largest_diagonal, dependent):
        return False
    _cholesky_solve(sub_low, m, rhs, multipliers)
    _subtract_rows(p, z, w, m, multipliers, n)
    return True


@inlined
def _at_minimum(p, n, size, tolerance, at_minimum, multipliers, w, m, scale, working):
    """At the working set's solution (``at_minimum``, or a step p negligible against ``size``): 1 when every
    multiplier is non-negative (the minimiser), 0 when the most negative one's row was dropped from the working set;
    -1 when not there (the step is to be taken). And the largest |p_i|."""
    largest = 0.0
    for i in range(n):
        largest = max(largest, abs(p[i]))
    if at_minimum or largest <= tolerance * size:
        drop = _row_to_drop(multipliers, w, m, -tolerance * scale)
        if drop < 0:
            return 1, largest
        working[drop] = False
        return 0, largest
    return -1, largest


@kernel
def active_set_step(h, g, c, d, working, x, tolerance, dependent) -> int:
    """The minimiser of 1/2 x^T h x - g^T x subject to c x <= d, from x = 0 (feasible: d >= 0).

    Parameters
    ----------
    h : (n, n) float64
        Positive definite.
    g : (n,) float64
    c : (k, n) float64
    d : (k,) float64
        >= 0.
    working : (k,) bool
        In: the first guess of the working set (rows with d = 0); out: the final one.
    x : (n,) float64
        Out: the minimiser (inside every row, up to its rounding).
    tolerance : float
        ``tol_hand.active_set``: a zero step, a non-negative multiplier, a blocking rate.
    dependent : float
        ``tol_hand.dependent_rows``: a pivot of S_ww, squared, at most this times its largest diagonal entry
        means the working set's rows are dependent.

    Returns
    -------
    steps : int
        The method's iterations; -1 if ``h`` is not positive definite (x is then 0).
    """
    n, k = g.shape[0], d.shape[0]
    for i in range(n):
        x[i] = 0.0
    low = np.zeros((n, n))
    if not _cholesky(h, n, low):
        return -1
    unconstrained = np.empty(n)
    _cholesky_solve(low, n, g, unconstrained)
    z = np.empty((k, n))  # row j: H^-1 c_j, made when row j first enters the working set
    made = np.zeros(k, dtype=np.bool_)
    cx = np.zeros(k)
    row_size = np.zeros(k)
    for j in range(k):
        for i in range(n):
            row_size[j] += abs(c[j, i])
    scale, size = 1.0, 1.0
    for i in range(n):
        scale = max(scale, abs(g[i]))
        size = max(size, abs(unconstrained[i]))
    w = np.empty(k, dtype=np.int64)
    most = min(k, n)  # independent rows of n unknowns: at most n of them
    sub = np.empty((most, most))
    sub_low = np.zeros((most, most))
    rhs = np.empty(most)
    multipliers = np.empty(most)
    towards = np.empty(n)
    p = np.empty(n)
    rates = np.empty(k)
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
            for a in range(m):
                if not made[w[a]]:
                    _cholesky_solve(low, n, c[w[a]], z[w[a]])
                    made[w[a]] = True
            largest_diagonal = 0.0
            for a in range(m):
                for b in range(a, m):
                    total = 0.0
                    for i in range(n):
                        total += c[w[a], i] * z[w[b], i]
                    sub[a, b] = total
                    sub[b, a] = total
                largest_diagonal = max(largest_diagonal, sub[a, a])
                total = 0.0
                for i in range(n):
                    total += c[w[a], i] * towards[i]
                rhs[a] = total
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
        for j in range(k):
            total = 0.0
            for i in range(n):
                total += c[j, i] * p[i]
            rates[j] = total
            if not working[j] and total > tolerance * row_size[j] * largest:
                ratio = max(d[j] - cx[j], 0.0) / total
                if ratio < step:
                    step, hit = ratio, j
        for i in range(n):
            x[i] += step * p[i]
        for j in range(k):
            cx[j] += step * rates[j]
        if hit >= 0:
            working[hit] = True
        at_minimum = hit < 0
    return 4 * (k + n) + 8
