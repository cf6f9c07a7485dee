r"""The certificate checks of ``certificate``, compiled, for one grasp at a time.

These are the proofs that the compiled exact stage (``kernels``) decides its
verdicts with. Each function is the formula of ``certificate.py``'s docstring
(sections 1 to 4) for ONE grasp, term for term: the same gamma_k factors, the
same rounding margins, the same order of corrections. Only the loops differ:
numpy's vectorised reductions become explicit loops here, and the sums run in
another order. The derivation never relies on an order:

- every sum of k terms is bounded by gamma_k (Higham, Accuracy and Stability,
  eq. 3.5: any order of summation), every dot product of length k by
  gamma_k |a|'|b| (any order), and the Cholesky backward error (Thm 10.3) holds
  for any order of its inner products;
- each elementary operation is one IEEE double operation, correctly rounded:
  no ``fastmath`` (which would allow reassociation, reciprocals and
  contraction), and numba does not contract a*b + c into a fused
  multiply-add without it (``tests/compiled/test_build.py`` reads the compiled
  module's machine code and finds no FMA instruction, and
  ``tests/exact/test_kernels.py`` checks that the compiled exact stage gives,
  bit for bit, the bounds and certificates of this Python source run by the
  interpreter, which performs one IEEE operation per written operation; a
  power is written as products for that reason, as Python's ``**`` rounds
  once where a product rounds at each step). LLVM does not reorder float
  sums or vectorise reductions without fast-math flags either. A fused operation would round once
  where the analysis counts two roundings, which the gamma bounds would still
  cover, but the test keeps the machine code to the arithmetic the docstring
  describes;
- ``math.sqrt`` is correctly rounded (IEEE 754) in numba as in numpy;
- non-finite candidates prove nothing (the numpy stage zeroes them before its
  checks): ``primal_lower_bound`` returns -inf, ``dual_upper_bound`` mu. This
  matters because Python's and numba's ``min``/``max`` may drop a NaN where
  numpy's reductions propagate it. With finite inputs an overflow still
  propagates: an infinite square makes ||f|| (or ||w||), hence rho (or the
  spread of c), infinite, and the bound proves nothing.

What differs on purpose, and why it is still covered:

- The frames, normalised positions and G~ are recomputed here with the same
  formulas as ``grasp_matrix`` (section 1 is stated for whatever float frames
  and positions are used: ``model_errors`` measures the frames' orthogonality
  defect from the frames actually built, and any float centroid c and size
  s > 0 define the exact grasp that is proved about, with the same t*).
- The shift c of section 2 is any float: the bound holds for every c for
  which the Cholesky factorisation of fl(A - c I) runs to completion. Here c
  comes from the interior-point method's QR (sigma_est = 1 / ||R^-1||_F, at
  most sigma_min), less a thousandth and 64 u tr(A), instead of from an
  eigenvalue solver; sigma_lo is then up to sqrt(6) below sigma_min(G~), a
  weaker but equally rigorous bound. The grasps where that matters (sigma_min
  near ``tol_exact.rank``) are the ill-conditioned ones the kernel leaves to the
  numpy stage and Clarabel anyway.
- The norms that only depend on G~ (||G~||_F, the per-contact block norms) are
  computed once per grasp (``grasp_norms``) with the factors of
  ``primal_lower_bounds`` and ``dual_upper_bounds``, instead of once per check.

``certificate.verify_certificates`` stays independent of this module: plain
numpy, it re-derives every bound from the points, normals and forces alone.
"""

from __future__ import annotations

import math

import numpy as np
from ..compiled.marks import kernel

_U = 2.0**-53  # unit roundoff of float64


def gamma(k: float) -> float:
    """Higham's gamma_k = k u / (1 - k u)."""
    return k * _U / (1.0 - k * _U)


# The gamma_k the checks use, as constants: the compiled code then holds
# numbers, not a call of gamma for each k (each a function of its own).
GAMMA_2, GAMMA_3, GAMMA_4, GAMMA_6, GAMMA_7, GAMMA_8 = gamma(2), gamma(3), gamma(4), gamma(6), gamma(7), gamma(8)
GAMMA_9, GAMMA_12, GAMMA_13, GAMMA_20, GAMMA_80 = gamma(9), gamma(12), gamma(13), gamma(20), gamma(80)


@kernel
def grasp_matrix_of(points, normals, q, frames, g) -> None:
    """G~ of one grasp, as ``grasp_matrix`` builds it.

    Parameters
    ----------
    points, normals : (4, 3) float64
        Positions and unit inward normals.
    q : (4, 3) float64, out
        Positions centred on their centroid and scaled to unit size.
    frames : (4, 3, 3) float64, out
        ``frames[i, :, 0]`` the normal, columns 1, 2 the tangents u, v
        (u = n x e_a, e_a the axis least aligned with n, v = n x u).
    g : (6, 12) float64, out
        Column 3 i + j: (frame axis j of contact i; q_i x that axis).
    """
    c0 = (((points[0, 0] + points[1, 0]) + points[2, 0]) + points[3, 0]) / 4.0
    c1 = (((points[0, 1] + points[1, 1]) + points[2, 1]) + points[3, 1]) / 4.0
    c2 = (((points[0, 2] + points[1, 2]) + points[2, 2]) + points[3, 2]) / 4.0
    size = 0.0
    for i in range(4):
        q[i, 0], q[i, 1], q[i, 2] = points[i, 0] - c0, points[i, 1] - c1, points[i, 2] - c2
        size = max(size, math.sqrt(q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2]))
    if not size > 0.0:
        size = 1.0
    for i in range(4):
        for d in range(3):
            q[i, d] = q[i, d] / size
    for i in range(4):
        n0, n1, n2 = normals[i, 0], normals[i, 1], normals[i, 2]
        a0, a1, a2 = abs(n0), abs(n1), abs(n2)
        axis = 0
        if a1 < a0:
            axis = 1
        if a2 < (a1 if axis == 1 else a0):
            axis = 2
        e0, e1, e2 = (1.0 if axis == 0 else 0.0), (1.0 if axis == 1 else 0.0), (1.0 if axis == 2 else 0.0)
        u0, u1, u2 = n1 * e2 - n2 * e1, n2 * e0 - n0 * e2, n0 * e1 - n1 * e0
        length = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        u0, u1, u2 = u0 / length, u1 / length, u2 / length
        frames[i, 0, 0], frames[i, 1, 0], frames[i, 2, 0] = n0, n1, n2
        frames[i, 0, 1], frames[i, 1, 1], frames[i, 2, 1] = u0, u1, u2
        frames[i, 0, 2], frames[i, 1, 2], frames[i, 2, 2] = n1 * u2 - n2 * u1, n2 * u0 - n0 * u2, n0 * u1 - n1 * u0
        for j in range(3):
            c = 3 * i + j
            f0, f1, f2 = frames[i, 0, j], frames[i, 1, j], frames[i, 2, j]
            g[0, c], g[1, c], g[2, c] = f0, f1, f2
            g[3, c] = q[i, 1] * f2 - q[i, 2] * f1
            g[4, c] = q[i, 2] * f0 - q[i, 0] * f2
            g[5, c] = q[i, 0] * f1 - q[i, 1] * f0


@kernel
def model_errors(q, frames, errors) -> float:
    """Per-contact bounds on ||G~_i - G*_i||_2 (section 1; ``certificate.model_error``).

    Parameters
    ----------
    q : (4, 3) float64
    frames : (4, 3, 3) float64
    errors : (4,) float64, out

    Returns
    -------
    eps_g : float
        sqrt(sum_i errors_i^2) (1 + gamma_4), the bound on ||G~ - G*||_2.
    """
    total = 0.0
    for i in range(4):
        defect = 0.0
        for a in range(3):
            for b in range(3):
                entry = frames[i, 0, a] * frames[i, 0, b] + frames[i, 1, a] * frames[i, 1, b] + frames[i, 2, a] * frames[i, 2, b]
                if a == b:
                    entry -= 1.0
                defect += entry * entry
        orth = math.sqrt(defect) * (1 + GAMMA_9) + 3 * GAMMA_4
        frame_error = 2.0 * orth + 12.0 * _U
        size = math.sqrt(q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2]) * (1 + GAMMA_8)
        error = frame_error * (1.0 + size) + 4.0 * GAMMA_2 * size * (1.0 + orth)
        errors[i] = 2.0 * error
        total += errors[i] * errors[i]
    return math.sqrt(total) * (1 + GAMMA_4)


@kernel
def grasp_norms(g, block_norms) -> float:
    """||G~||_F (1 + gamma_80) and the per-contact ||G~_i||_F (1 + gamma_20) in ``block_norms`` (4,).

    The factors of ``certificate.primal_lower_bounds`` and ``dual_upper_bounds``.
    """
    total = 0.0
    for i in range(4):
        block = 0.0
        for r in range(6):
            for j in range(3):
                block += g[r, 3 * i + j] * g[r, 3 * i + j]
        block_norms[i] = math.sqrt(block) * (1 + GAMMA_20)
        total += block
    return math.sqrt(total) * (1 + GAMMA_80)


@kernel
def gram_of(g, a) -> float:
    """a = fl(G~ G~') (6, 6); returns its trace."""
    for r in range(6):
        for c in range(r + 1):
            total = 0.0
            for k in range(12):
                total += g[r, k] * g[c, k]
            a[r, c] = total
            a[c, r] = total
    trace = 0.0
    for r in range(6):
        trace += a[r, r]
    return trace


@kernel
def sigma_lower_bound(g, a, shift, factor) -> float:
    """sigma_min(G~) >= the returned value >= 0 (section 2; ``certificate.sigma_lower_bounds``).

    Parameters
    ----------
    g : (6, 12) float64
        G~.
    a : (6, 6) float64
        fl(G~ G~') (``gram_of``).
    shift : float
        Any float c; the bound is useful when c is just below lambda_min(a).
    factor : (6, 6) float64
        Workspace for the Cholesky factor of fl(a - c I).
    """
    frobenius2 = 0.0
    for r in range(6):
        for k in range(12):
            frobenius2 += g[r, k] * g[r, k]
    frobenius2 = frobenius2 * (1 + GAMMA_80)
    trace = 0.0
    largest = 0.0
    for j in range(6):
        diagonal = a[j, j] - shift
        trace += diagonal
        largest = max(largest, abs(diagonal))
    # the textbook column Cholesky of B = fl(a - cI) (Higham, Algorithm 10.2): does it complete?
    for j in range(6):
        pivot = a[j, j] - shift
        for k in range(j):
            pivot -= factor[j, k] * factor[j, k]
        if not pivot > 0.0:
            return 0.0
        root = math.sqrt(pivot)
        factor[j, j] = root
        for i in range(j + 1, 6):
            below = a[i, j]
            for k in range(j):
                below -= factor[i, k] * factor[j, k]
            factor[i, j] = below / root
    bound = (
        shift
        - GAMMA_7 / (1 - GAMMA_7) * abs(trace) * (1 + GAMMA_6)
        - _U / (1 - _U) * largest
        - GAMMA_12 * frobenius2
    )
    if not bound > 0.0:  # the shift may be below lambda_min by design; a negative bound proves nothing
        return 0.0
    return math.sqrt(bound) * (1 - 2 * _U)


@kernel
def primal_lower_bound(g, eps_g, frobenius, sigma_lo, f, mu) -> float:
    """t_lo <= t* proved by the forces f (12,) (section 3; ``certificate.primal_lower_bounds``).

    Parameters
    ----------
    g : (6, 12) float64
        G~.
    eps_g : float
        ``model_errors``' bound on ||G~ - G*||_2.
    frobenius : float
        ``grasp_norms``: ||G~||_F (1 + gamma_80).
    sigma_lo : float
        ``sigma_lower_bound``.
    f : (12,) float64
        Candidate forces in contact frames.
    mu : float

    Returns
    -------
    float
        -inf where nothing is proved.
    """
    for k in range(12):  # non-finite forces prove nothing (and NaN must not slip through min/max)
        if not math.isfinite(f[k]):
            return -np.inf
    sigma = sigma_lo - eps_g
    size = 0.0
    for k in range(12):
        size += f[k] * f[k]
    size = math.sqrt(size) * (1 + GAMMA_13)
    residual = 0.0
    for r in range(6):
        row = 0.0
        for k in range(12):
            row += g[r, k] * f[k]
        residual += row * row
    residual = math.sqrt(residual) * (1 + GAMMA_4)
    reach = residual + GAMMA_12 * frobenius * size * (1 + GAMMA_4) + eps_g * size * (1 + GAMMA_4)
    rho = reach / sigma * (1 + GAMMA_2) if sigma > 0.0 else np.inf
    lowest_slack = np.inf
    highest_normal = -np.inf
    for i in range(4):
        normal = f[3 * i]
        tangent = math.sqrt(f[3 * i + 1] * f[3 * i + 1] + f[3 * i + 2] * f[3 * i + 2])
        slack = mu * normal - tangent - 4 * _U * (mu * abs(normal) + tangent) * (1 + GAMMA_2)
        lowest_slack = min(lowest_slack, slack)
        highest_normal = max(highest_normal, normal)
    lipschitz = math.sqrt(1.0 + mu * mu) * (1 + GAMMA_4)
    lowest = lowest_slack - lipschitz * rho * (1 + _U)
    scale = max(1.0, (highest_normal + rho) * (1 + _U))
    t_lo = lowest / scale
    t_lo = t_lo - 4 * _U * abs(t_lo)
    return t_lo if math.isfinite(t_lo) else -np.inf


@kernel
def dual_upper_bound(g, errors, block_norms, w, mu) -> float:
    """t* <= t_hi proved by the wrench w (6,) (section 4; ``certificate.dual_upper_bounds``).

    Parameters
    ----------
    g : (6, 12) float64
        G~.
    errors : (4,) float64
        ``model_errors``.
    block_norms : (4,) float64
        ``grasp_norms``: ||G~_i||_F (1 + gamma_20).
    w : (6,) float64
        Candidate dual wrench (any scale).
    mu : float

    Returns
    -------
    float
        In (-inf, mu]; mu where the wrench proves nothing better.
    """
    for r in range(6):  # a non-finite wrench proves nothing (the numpy stage zeroes it: t_hi = mu)
        if not math.isfinite(w[r]):
            return mu
    length = 0.0
    for r in range(6):
        length += w[r] * w[r]
    length = math.sqrt(length) * (1 + GAMMA_8)
    lipschitz = max(1.0, 1.0 / mu) * (1 + GAMMA_2)
    c = 0.0
    c_abs_spread = 0.0  # sum of lipschitz * moved + rounding, per contact
    n = 0.0
    n_abs = 0.0
    moved_total = 0.0
    for i in range(4):
        gw0 = 0.0
        gw1 = 0.0
        gw2 = 0.0
        for r in range(6):
            gw0 += g[r, 3 * i] * w[r]
            gw1 += g[r, 3 * i + 1] * w[r]
            gw2 += g[r, 3 * i + 2] * w[r]
        g_n, g_t = gw0, math.sqrt(gw1 * gw1 + gw2 * gw2)
        moved = (errors[i] + GAMMA_6 * block_norms[i]) * length * (1 + GAMMA_4)
        term = max(g_t, -g_n / mu)
        rounding = 4 * _U * (abs(g_t) + abs(g_n / mu))
        c += term
        c_abs_spread += lipschitz * moved + rounding
        n += g_n
        n_abs += abs(g_n)
        moved_total += moved
    spread = c_abs_spread * (1 + GAMMA_4)
    c_lo, c_hi = c - GAMMA_3 * abs(c) - spread, c + GAMMA_3 * abs(c) + spread
    n_hi = n + GAMMA_3 * n_abs + moved_total * (1 + GAMMA_4)
    if not c_lo > 0.0:
        return mu
    ratio = n_hi / c_lo if n_hi > 0.0 else n_hi / c_hi
    t_hi = mu + ratio
    t_hi = t_hi + 4 * _U * (mu + abs(ratio))
    if not math.isfinite(t_hi):
        return mu
    return min(t_hi, mu)
