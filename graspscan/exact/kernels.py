r"""The compiled exact stage: an interior-point method and its proofs, one grasp at a time.

``decide_grasps`` takes a chunk of grasps (points and unit normals) and, for
each, builds the normalised grasp matrix G~ (6 x 12), bounds its distance to
the exact grasp's matrix and its sigma_min, solves design.md's program

    maximize t  subject to  G f = 0,  f_n,i <= 1,  ||(f_u,i, f_v,i)|| <= mu f_n,i - t   (i = 1..4)

by a primal-dual interior-point method, and checks the iterates' proofs with
``certificate_kernels`` (the compiled formulas of ``certificate``'s sections
1 to 4). A grasp is settled only by those rigorous bounds -- a primal lower
bound t_lo (forces), a dual upper bound t_hi (a wrench) -- never by the
method's own convergence measures; what the kernel cannot settle it leaves
to the numpy stage and Clarabel (``stage``).

The method, per grasp:

Reduction. A Householder QR of G~' gives G~' = Q1 R and an orthonormal basis
N (12 x 6) of null(G~). With f = N y: 7 unknowns x = (y, t), four linear and
four SOC(3) cones, s = h - A x in K = R_+^4 x SOC(3)^4 with
s_lin,i = 1 - f_n,i and s_soc,i = (mu f_n,i - t, f_u,i, f_v,i); minimise -t.
Its dual: g = (z_lin,i - mu z0_i, -z_t,i)_i in range(G~') and sum_i z0_i = 1.

Start: the cone axes (f_n = 1, f_t = 0) projected onto null(G~) -- often a
force-closure proof by themselves -- scaled so that max f_n = 1/2, t a
quarter of mu below every cone slack; z_lin = mu/4, z_soc = (1/4, 0, 0). The
iterates then stay primal and dual feasible up to rounding, and the Newton
system drops the residuals.

Iterations: Mehrotra predictor-corrector steps with Nesterov-Todd scaling W
(CVXOPT's conventions, lambda = W z = W^-1 s): (B'B) dx = -B'q,
dz~ = B dx + q, ds~ = q - dz~ with B = W^-1 A; B'B = N' D N (plus the t
row and column) assembled contact by contact, factorised by a 7 x 7
Cholesky. Step: the largest alpha keeping lambda + alpha d in the cone
(ECOS's formula for the SOC), times ``step_fraction``.

Proofs, evaluated at the iterates (``certificate_kernels``):

- primal: f = N y, scaled to max f_n <= 1, gives t_lo (section 3);
- dual: the least-squares wrench w of z's g (R'R w = G~ g) gives t_hi
  (section 4); with z_lin dropped from g it is a separating wrench
  (g_n,i + mu ||g_t,i|| < 0 for every i) whenever one exists, and then
  t_hi is 0 up to rounding, which proves not force closure.

Margin mode: primal and dual proofs are evaluated once the iterate's own t
and its dual estimate are within the margin gap; settled when
t_hi <= tau or (t_lo > tau and t_hi - t_lo <= margin_gap mu).
Verdict mode: the primal proof at the projected axes and at every iterate
whose forces' float slacks clear tau (the proof can only be lower), settled
at the first t_lo > tau or t_hi <= tau.

Plain functions of scalars and arrays: tolerances come in as arguments, the
workspace is allocated once per chunk. The small helpers of the iteration are
inlined into their callers (the ``inlined`` mark: a call that passes arrays
costs reference counting, more than a 16-number loop). The compiled module
divides as numpy does (``compiled.marks``): a float division by zero gives
inf or NaN (a degenerate grasp then fails the health check and is left
unsettled). Run in the interpreter, these functions are the same code.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled.marks import inlined, kernel
from ..grasp_arrays import check_grasp_batch
from .certificate_kernels import (
    dual_upper_bound,
    gram_of,
    grasp_matrix_of,
    grasp_norms,
    model_errors,
    primal_lower_bound,
    sigma_lower_bound,
)

#: ``decide_grasps``' verdict codes (``stage`` uses the same).
NOT_FORCE_CLOSURE, FORCE_CLOSURE, UNSETTLED = 0, 1, 2

# Rows of the cone-vector workspace (16 numbers each: rows 0-3 the linear
# cones, 4-7 the SOCs' axis components, 8-11 and 12-15 their tangent ones).
_S, _Z, _LAM, _Q, _TMP, _DS_A, _DZ_A, _DS_T, _DZ_T, _AX = range(10)
_CONE_ROWS = 10
# Rows of the 7-vector workspace (``iterate_rows``): the iterate, a direction, a right-hand side, the forward solve,
# 1 / the diagonal of the Newton matrix's Cholesky factor.
_X, _DX, _RHS, _Y, _INV = range(5)
# Rows of the 12-vector workspace (``force_rows``): forces, a dual g.
_F, _G = range(2)


# ---------------------------------------------------------------- null space of G~


@inlined
def _dots(vector, rows, start, dots) -> None:
    """dots[c] = sum_{i >= start} vector[i] rows[c, i] for the six rows, as six independent sums (i ascending)."""
    d0 = d1 = d2 = d3 = d4 = d5 = 0.0
    for i in range(start, 12):
        v = vector[i]
        d0 += v * rows[0, i]
        d1 += v * rows[1, i]
        d2 += v * rows[2, i]
        d3 += v * rows[3, i]
        d4 += v * rows[4, i]
        d5 += v * rows[5, i]
    dots[0], dots[1], dots[2], dots[3], dots[4], dots[5] = d0, d1, d2, d3, d4, d5


@kernel
def null_space(g, at, nt, vectors, betas, null, r) -> float:
    """Householder QR of G~' (12 x 6): an orthonormal basis of null(G~) and R.

    Parameters
    ----------
    g : (6, 12) float64
    at, nt : (6, 12) float64, workspace
        The columns of G~' (being reduced) and of N, as rows: each
        reflection's six dot products then run in one pass.
    vectors : (6, 12) float64, workspace (the Householder vectors)
    betas : (12,) float64, workspace (the Householder scalars, six dot products)
    null : (12, 6) float64, out
        Columns 6-11 of the orthogonal factor.
    r : (6, 6) float64, out
        Upper triangular, G~' = Q1 r, so G~ G~' = r'r.

    Returns
    -------
    sigma_est : float
        1 / ||r^-1||_F (0 if r is singular): at most sigma_min(r), at least
        sigma_min / sqrt(6).
    """
    dots = betas[6:]
    for c in range(6):
        for i in range(12):
            at[c, i] = g[c, i]
    for j in range(6):
        norm = 0.0
        for i in range(j, 12):
            norm += at[j, i] * at[j, i]
        norm = math.sqrt(norm)
        alpha = -norm if at[j, j] >= 0.0 else norm
        for i in range(j, 12):
            vectors[j, i] = at[j, i]
        vectors[j, j] -= alpha
        vv = 0.0
        for i in range(j, 12):
            vv += vectors[j, i] * vectors[j, i]
        beta = 2.0 / vv if vv > 0.0 else 0.0
        betas[j] = beta
        _dots(vectors[j], at, j, dots)  # the rows c < j are finished: their dots go unused
        for c in range(j, 6):
            dot = dots[c] * beta
            for i in range(j, 12):
                at[c, i] -= dot * vectors[j, i]
    for i in range(6):
        for c in range(6):
            r[i, c] = at[c, i] if c >= i else 0.0
    for c in range(6):
        for i in range(12):
            nt[c, i] = 1.0 if i == c + 6 else 0.0
    for j in range(5, -1, -1):  # Q e_k = H_0 ... H_5 e_k
        _dots(vectors[j], nt, j, dots)
        for c in range(6):
            dot = dots[c] * betas[j]
            for i in range(j, 12):
                nt[c, i] -= dot * vectors[j, i]
    for i in range(12):
        for c in range(6):
            null[i, c] = nt[c, i]
    # ||r^-1||_F column by column (an estimate: it only chooses the shift of section 2)
    squares = 0.0
    column = betas  # reused: the Householder scalars are no longer needed
    for i in range(6):
        dots[i] = 1.0 / r[i, i]
    for k in range(6):
        for i in range(5, -1, -1):
            total = 1.0 if i == k else 0.0
            for m in range(i + 1, 6):
                total -= r[i, m] * column[m]
            column[i] = total * dots[i]
            squares += column[i] * column[i]
    if math.isfinite(squares) and squares > 0.0:
        return 1.0 / math.sqrt(squares)
    return 0.0


@inlined
def _forces_of(null, y, f) -> None:
    """f = N y."""
    for i in range(12):
        total = 0.0
        for k in range(6):
            total += null[i, k] * y[k]
        f[i] = total


@kernel
def _least_squares_wrench(g, r, dual, w, work) -> None:
    """The wrench w with G~'w closest to ``dual`` (12,): R'R w = G~ dual (semi-normal equations)."""
    for j in range(6):
        total = 0.0
        for k in range(12):
            total += g[j, k] * dual[k]
        for k in range(j):
            total -= r[k, j] * work[k]
        work[j] = total / r[j, j]
    for j in range(5, -1, -1):
        total = work[j]
        for k in range(j + 1, 6):
            total -= r[j, k] * w[k]
        w[j] = total / r[j, j]


# ---------------------------------------------------------------- cone algebra


@inlined
def _soc_norm(u, i) -> float:
    """sqrt(u0^2 - ||u1||^2) of SOC i of a cone vector."""
    tangent = math.sqrt(u[8 + i] * u[8 + i] + u[12 + i] * u[12 + i])
    return math.sqrt(max((u[4 + i] - tangent) * (u[4 + i] + tangent), 0.0))


@kernel
def nesterov_todd(s, z, scaling) -> None:
    """NT scaling of (s, z) into ``scaling`` (7, 4): row 0 the linear cones' sqrt(s/z),
    rows 1-3 each SOC's hyperbolic Householder vector v, row 4 its eta, rows 5
    and 6 the reciprocals of rows 0 and 4.

    Each SOC: W = eta (2 v v' - J), J = diag(1, -1, -1), v = (wbar + e) / sqrt(2 (wbar0 + 1)).
    """
    for i in range(4):
        scaling[0, i] = math.sqrt(s[i] / z[i])
        s_norm, z_norm = _soc_norm(s, i), _soc_norm(z, i)
        s0, s1, s2 = s[4 + i] / s_norm, s[8 + i] / s_norm, s[12 + i] / s_norm
        z0, z1, z2 = z[4 + i] / z_norm, z[8 + i] / z_norm, z[12 + i] / z_norm
        two_gamma = math.sqrt(2.0 * (1.0 + s0 * z0 + s1 * z1 + s2 * z2))
        v0 = (s0 + z0) / two_gamma + 1.0
        v1, v2 = (s1 - z1) / two_gamma, (s2 - z2) / two_gamma
        norm = math.sqrt(2.0 * v0)
        scaling[1, i], scaling[2, i], scaling[3, i] = v0 / norm, v1 / norm, v2 / norm
        scaling[4, i] = math.sqrt(s_norm / z_norm)
        scaling[5, i] = 1.0 / scaling[0, i]
        scaling[6, i] = 1.0 / scaling[4, i]


@inlined
def scale(scaling, u, out) -> None:
    """out = W u."""
    for i in range(4):
        out[i] = scaling[0, i] * u[i]
        v0, v1, v2, eta = scaling[1, i], scaling[2, i], scaling[3, i], scaling[4, i]
        u0, u1, u2 = u[4 + i], u[8 + i], u[12 + i]
        p = 2.0 * (v0 * u0 + v1 * u1 + v2 * u2)
        out[4 + i] = eta * (p * v0 - u0)
        out[8 + i] = eta * (p * v1 + u1)
        out[12 + i] = eta * (p * v2 + u2)


@inlined
def unscale(scaling, u, out) -> None:
    """out = W^-1 u."""
    for i in range(4):
        out[i] = u[i] * scaling[5, i]
        v0, v1, v2, inverse_eta = scaling[1, i], scaling[2, i], scaling[3, i], scaling[6, i]
        u0, u1, u2 = u[4 + i], u[8 + i], u[12 + i]
        p = 2.0 * (v0 * u0 - v1 * u1 - v2 * u2)  # (J v)'u
        out[4 + i] = (p * v0 - u0) * inverse_eta
        out[8 + i] = (u1 - p * v1) * inverse_eta
        out[12 + i] = (u2 - p * v2) * inverse_eta


@inlined
def step_geometry(lam, geometry) -> None:
    """What ``max_step`` needs of lam, (6, 4): -1 / lam_lin, 1 / ||lam_soc||_J, lam_soc / ||lam_soc||_J, 1 / (u0 + 1)."""
    for i in range(4):
        geometry[0, i] = -1.0 / lam[i]
        inverse_norm = 1.0 / _soc_norm(lam, i)
        geometry[1, i] = inverse_norm
        u0 = lam[4 + i] * inverse_norm
        geometry[2, i], geometry[3, i], geometry[4, i] = u0, lam[8 + i] * inverse_norm, lam[12 + i] * inverse_norm
        geometry[5, i] = 1.0 / (u0 + 1.0)


@inlined
def max_step(geometry, first, second) -> float:
    """Largest alpha with lam + alpha d in the cone for d = first and second (inf if unbounded).

    ``geometry``: ``step_geometry(lam)``. The SOC part is the largest
    eigenvalue of d relative to lam (ECOS's formula).
    """
    ratio = 0.0
    for i in range(4):
        ratio = max(ratio, first[i] * geometry[0, i], second[i] * geometry[0, i])
        inverse_norm, u0, u1, u2, inverse_u0 = geometry[1, i], geometry[2, i], geometry[3, i], geometry[4, i], geometry[5, i]
        for d in (first, second):
            d0, d1, d2 = d[4 + i] * inverse_norm, d[8 + i] * inverse_norm, d[12 + i] * inverse_norm
            rho0 = u0 * d0 - u1 * d1 - u2 * d2
            factor = (rho0 + d0) * inverse_u0
            rho1, rho2 = d1 - factor * u1, d2 - factor * u2
            ratio = max(ratio, math.sqrt(rho1 * rho1 + rho2 * rho2) - rho0)
    if ratio > 0.0:
        return 1.0 / ratio
    if ratio == 0.0:
        return np.inf
    return np.nan  # a NaN direction


@kernel
def newton_matrix(null, scaling, mu, h) -> None:
    """The lower triangle of H = A' W^-2 A (7 x 7), contact by contact.

    Contact i adds d_i N_n,i' N_n,i (d = z / s of its linear cone) and the
    quadratic form of M_i = W_i^-2 in (P f_i - t e1), P = diag(mu, 1, 1).
    """
    for a in range(7):
        for b in range(a + 1):
            h[a, b] = 0.0
    for i in range(4):
        v0, v1, v2, inverse_eta = scaling[1, i], scaling[2, i], scaling[3, i], scaling[6, i]
        inv_eta2 = inverse_eta * inverse_eta
        four_vv = 4.0 * (v0 * v0 + v1 * v1 + v2 * v2)
        m00 = (v0 * v0 * (four_vv - 4.0) + 1.0) * inv_eta2
        m11 = (v1 * v1 * (four_vv + 4.0) + 1.0) * inv_eta2
        m22 = (v2 * v2 * (four_vv + 4.0) + 1.0) * inv_eta2
        m01 = -four_vv * v0 * v1 * inv_eta2
        m02 = -four_vv * v0 * v2 * inv_eta2
        m12 = (four_vv + 4.0) * v1 * v2 * inv_eta2
        b00 = mu * mu * m00 + scaling[5, i] * scaling[5, i]
        b01, b02 = mu * m01, mu * m02
        c0, c1, c2 = mu * m00, m01, m02
        for a in range(6):
            x0, x1, x2 = null[3 * i, a], null[3 * i + 1, a], null[3 * i + 2, a]
            p0 = b00 * x0 + b01 * x1 + b02 * x2
            p1 = b01 * x0 + m11 * x1 + m12 * x2
            p2 = b02 * x0 + m12 * x1 + m22 * x2
            for b in range(a, 6):
                h[b, a] += null[3 * i, b] * p0 + null[3 * i + 1, b] * p1 + null[3 * i + 2, b] * p2
            h[6, a] -= c0 * x0 + c1 * x1 + c2 * x2
        h[6, 6] += m00


@kernel
def cholesky(h, low, inverse_diagonal) -> None:
    """Lower Cholesky factor of the 7 x 7 positive definite h (lower triangle read), and 1 / its diagonal."""
    for j in range(7):
        pivot = h[j, j]
        for k in range(j):
            pivot -= low[j, k] * low[j, k]
        d = math.sqrt(max(pivot, 2.2250738585072014e-308))  # the smallest normal float
        low[j, j] = d
        inverse = 1.0 / d
        inverse_diagonal[j] = inverse
        for i in range(j + 1, 7):
            total = h[i, j]
            for k in range(j):
                total -= low[i, k] * low[j, k]
            low[i, j] = total * inverse


@inlined
def cholesky_solve(low, inverse_diagonal, b, y, x) -> None:
    """x with (low low') x = b (y: workspace)."""
    for j in range(7):
        total = b[j]
        for k in range(j):
            total -= low[j, k] * y[k]
        y[j] = total * inverse_diagonal[j]
    for j in range(6, -1, -1):
        total = y[j]
        for k in range(j + 1, 7):
            total -= low[k, j] * x[k]
        x[j] = total * inverse_diagonal[j]


@inlined
def constraint_map(null, x, mu, f, out) -> None:
    """out = A x (16,) for x (7,): minus the cone slacks' linear part (f: workspace)."""
    _forces_of(null, x, f)
    for i in range(4):
        out[i] = f[3 * i]
        out[4 + i] = x[6] - mu * f[3 * i]
        out[8 + i] = -f[3 * i + 1]
        out[12 + i] = -f[3 * i + 2]


@inlined
def constraint_map_transposed(null, u, mu, g, out) -> None:
    """out = A'u (7,) for a cone vector u: (N' g(u), sum_i u_C0,i) (g: workspace)."""
    for i in range(4):
        g[3 * i] = u[i] - mu * u[4 + i]
        g[3 * i + 1] = -u[8 + i]
        g[3 * i + 2] = -u[12 + i]
    for k in range(6):
        total = 0.0
        for i in range(12):
            total += null[i, k] * g[i]
        out[k] = total
    out[6] = u[4] + u[5] + u[6] + u[7]


@inlined
def _newton(null, scaling, low, inverse_diagonal, mu, q, tmp, ax, rhs, y, dx, f, ds, dz) -> None:
    """The scaled directions (ds~, dz~) and dx for the right-hand side q (tmp, ax, rhs, y, f: workspace).

    The iterates stay feasible (up to rounding), so A dx + ds = 0, A'dz = 0,
    ds~ + dz~ = q:  (B'B) dx = -B'q, dz~ = B dx + q, ds~ = q - dz~, B = W^-1 A.
    """
    unscale(scaling, q, tmp)
    constraint_map_transposed(null, tmp, mu, f, rhs)
    for k in range(7):
        rhs[k] = -rhs[k]
    cholesky_solve(low, inverse_diagonal, rhs, y, dx)
    constraint_map(null, dx, mu, f, tmp)
    unscale(scaling, tmp, ax)
    for k in range(16):
        dz[k] = ax[k] + q[k]
        ds[k] = q[k] - dz[k]


@kernel
def _dual_estimate(z, mu) -> float:
    """The float t_hi of z's own g (exactly G'w only for an exactly feasible z): a cheap guide."""
    c = 0.0
    total = 0.0
    for i in range(4):
        g_n = z[i] - mu * z[4 + i]
        tangent = math.sqrt(z[8 + i] * z[8 + i] + z[12 + i] * z[12 + i])
        c += max(max(tangent, -g_n / mu), 0.0)
        total += g_n
    if c > 0.0:
        return min(mu + total / c, mu)
    return mu


@inlined
def _wrench_bound(g, r, errors, block_norms, z, mu, separating, dual, w, work) -> float:
    """t_hi (rigorous) of the least-squares wrench of z's g; ``separating``: with z_lin dropped.

    Without z_lin, g_n,i + mu ||g_t,i|| = -mu (z0_i - ||z_t,i||) < 0 before the
    projection onto range(G~'): a not-force-closure grasp, whose multipliers
    z_lin tend to 0, gets its separating wrench iterations earlier. Inlined:
    its callers pass ``separating`` as a constant.
    """
    for i in range(4):
        dual[3 * i] = (0.0 if separating else z[i]) - mu * z[4 + i]
        dual[3 * i + 1] = -z[8 + i]
        dual[3 * i + 2] = -z[12 + i]
    _least_squares_wrench(g, r, dual, w, work)
    return dual_upper_bound(g, errors, block_norms, w, mu)


@kernel
def _primal_bound(g, null, eps_g, frobenius, sigma_lo, y, mu, f) -> float:
    """t_lo (rigorous) of f = N y scaled to max f_n <= 1 (left in f)."""
    _forces_of(null, y, f)
    top = max(max(f[0], f[3]), max(f[6], f[9]))
    if top > 1.0:
        for k in range(12):
            f[k] = f[k] / top
    return primal_lower_bound(g, eps_g, frobenius, sigma_lo, f, mu)


@inlined
def _slack_estimate(null, y, mu, f) -> float:
    """min_i (mu f_n,i - ||f_t,i||) of f = N y scaled to max f_n <= 1 (left in f), in plain float:
    ``primal_lower_bound`` of these forces is below it up to its rounding."""
    _forces_of(null, y, f)
    top = max(max(f[0], f[3]), max(f[6], f[9]))
    if top > 1.0:
        for k in range(12):
            f[k] = f[k] / top
    lowest = np.inf
    for i in range(4):
        lowest = min(lowest, mu * f[3 * i] - math.sqrt(f[3 * i + 1] * f[3 * i + 1] + f[3 * i + 2] * f[3 * i + 2]))
    return lowest


@inlined
def _copy_forces(source, target) -> None:
    """target[:] = source for 12 forces, element by element (an array assignment compiles a shape check and its message)."""
    for k in range(12):
        target[k] = source[k]


@inlined
def _is_settled(t_lo, t_hi, tau, gap, want_margin) -> bool:
    closure, not_closure = t_lo > tau, t_hi <= tau
    if closure and not_closure:  # a wrong proof: leave it to the next solver
        return False
    if want_margin:
        return not_closure or (closure and t_hi - t_lo <= gap)
    return closure or not_closure


@kernel
def solve_grasp(
    g, null, r, errors, block_norms, eps_g, frobenius, sigma_lo, mu, tau, margin_gap, max_iterations, step_fraction,
    want_margin, solving,
):
    """Bracket t* of one grasp with proofs: the interior-point method of the module docstring.

    Parameters
    ----------
    g, null, r : G~ (6, 12), N (12, 6), R (6, 6) (``null_space``).
    errors, block_norms : (4,); eps_g, frobenius, sigma_lo : float
        ``certificate_kernels.model_errors``, ``grasp_norms``, ``sigma_lower_bound``.
    mu, tau, margin_gap : float
        Friction, the force-closure threshold fl(mu tol_exact.margin), tol_exact.margin_gap.
    max_iterations : int; step_fraction : float; want_margin : bool
    solving : tuple
        ``solve_workspace()``; its last array, best (12,), gets the forces
        behind t_lo (NaN if none was proved).

    Returns
    -------
    t_lo, t_hi : float
        Proved t_lo <= t* <= t_hi (-inf, mu where nothing is proved).
    iterations : int
        Interior-point iterations spent (0: settled by the projected cone axes).
    """
    cones, iterate_rows, force_rows, scaling, geometry, h, low, w, best = solving
    gap_width = margin_gap * mu
    x, dx, rhs, y7, inverse_diagonal = iterate_rows[_X], iterate_rows[_DX], iterate_rows[_RHS], iterate_rows[_Y], iterate_rows[_INV]
    f, dual = force_rows[_F], force_rows[_G]
    s, z, lam, q, tmp, ax = cones[_S], cones[_Z], cones[_LAM], cones[_Q], cones[_TMP], cones[_AX]
    ds_a, dz_a, ds_t, dz_t = cones[_DS_A], cones[_DZ_A], cones[_DS_T], cones[_DZ_T]
    for k in range(12):
        best[k] = np.nan
    t_lo, t_hi = -np.inf, mu

    # The cone axes (f_n = 1, f_t = 0) projected onto null(G~): y = N' axes.
    for k in range(6):
        x[k] = null[0, k] + null[3, k] + null[6, k] + null[9, k]
    x[6] = 0.0
    # A proof of force closure for verdicts; a margin (t_hi - t_lo <= gap) needs the iterations anyway.
    if not want_margin and _slack_estimate(null, x, mu, f) > tau:
        t_lo = primal_lower_bound(g, eps_g, frobenius, sigma_lo, f, mu)
        _copy_forces(f, best)
        if _is_settled(t_lo, t_hi, tau, gap_width, want_margin):
            return t_lo, t_hi, 0

    # Strictly feasible start: max f_n = 1/2, every cone slack mu / 4 above t or more.
    _forces_of(null, x, f)
    top = max(max(f[0], f[3]), max(f[6], f[9]))
    factor = 0.5 / top if top > 0.0 else 0.5
    for k in range(6):
        x[k] = x[k] * factor
    _forces_of(null, x, f)
    lowest = np.inf
    for i in range(4):
        lowest = min(lowest, mu * f[3 * i] - math.sqrt(f[3 * i + 1] * f[3 * i + 1] + f[3 * i + 2] * f[3 * i + 2]))
    x[6] = lowest - 0.25 * mu
    for i in range(4):
        s[i] = 1.0 - f[3 * i]
        s[4 + i] = mu * f[3 * i] - x[6]
        s[8 + i] = f[3 * i + 1]
        s[12 + i] = f[3 * i + 2]
        z[i] = mu / 4
        z[4 + i] = 0.25
        z[8 + i] = 0.0
        z[12 + i] = 0.0

    iterations = 0
    for iteration in range(1, max_iterations + 1):
        iterations = iteration
        nesterov_todd(s, z, scaling)
        scale(scaling, z, lam)
        gap = 0.0
        for k in range(16):
            gap += lam[k] * lam[k]
        gap /= 8.0
        newton_matrix(null, scaling, mu, h)
        cholesky(h, low, inverse_diagonal)
        step_geometry(lam, geometry)

        # Predictor (affine scaling): lam o (ds~ + dz~) = -lam o lam.
        for k in range(16):
            q[k] = -lam[k]
        _newton(null, scaling, low, inverse_diagonal, mu, q, tmp, ax, rhs, y7, dx, f, ds_a, dz_a)
        alpha = min(1.0, max_step(geometry, ds_a, dz_a))
        remaining = 1.0 - alpha
        centring = remaining * remaining * remaining  # not ** 3: Python's pow rounds once, the compiled product twice
        # Corrector: lam o (ds~ + dz~) = -lam o lam - ds_a o dz_a + sigma gap e.
        for i in range(4):
            tmp[i] = -ds_a[i] * dz_a[i] + centring * gap
            tmp[4 + i] = -(ds_a[4 + i] * dz_a[4 + i] + ds_a[8 + i] * dz_a[8 + i] + ds_a[12 + i] * dz_a[12 + i]) + centring * gap
            tmp[8 + i] = -(ds_a[4 + i] * dz_a[8 + i] + dz_a[4 + i] * ds_a[8 + i])
            tmp[12 + i] = -(ds_a[4 + i] * dz_a[12 + i] + dz_a[4 + i] * ds_a[12 + i])
        for i in range(4):  # q = lam \ target - lam (Jordan division)
            q[i] = tmp[i] / lam[i] - lam[i]
            l0, l1, l2 = lam[4 + i], lam[8 + i], lam[12 + i]
            det = l0 * l0 - l1 * l1 - l2 * l2
            q0 = (l0 * tmp[4 + i] - l1 * tmp[8 + i] - l2 * tmp[12 + i]) / det
            q[4 + i] = q0 - l0
            q[8 + i] = (tmp[8 + i] - q0 * l1) / l0 - l1
            q[12 + i] = (tmp[12 + i] - q0 * l2) / l0 - l2
        _newton(null, scaling, low, inverse_diagonal, mu, q, tmp, ax, rhs, y7, dx, f, ds_t, dz_t)
        alpha = min(1.0, step_fraction * max_step(geometry, ds_t, dz_t))
        scale(scaling, ds_t, tmp)
        for k in range(16):
            s[k] += alpha * tmp[k]
        unscale(scaling, dz_t, tmp)
        for k in range(16):
            z[k] += alpha * tmp[k]
        for k in range(7):
            x[k] += alpha * dx[k]

        # Proofs at the new iterate, evaluated where they may settle the grasp.
        t_now = x[6]
        if want_margin:
            hi = min(_dual_estimate(z, mu), t_hi)
            if t_now > 0.0 and hi - t_now <= gap_width:
                t = _primal_bound(g, null, eps_g, frobenius, sigma_lo, x, mu, f)
                if t > t_lo:
                    t_lo = t
                    _copy_forces(f, best)
            if t_lo > 0.0 and hi - t_lo <= gap_width:
                t_hi = min(t_hi, _wrench_bound(g, r, errors, block_norms, z, mu, False, dual, w, y7))
        else:  # the forces' own slacks often clear tau an iteration before t does
            if _slack_estimate(null, x, mu, f) > tau:  # the proof can only be lower: try it
                t = primal_lower_bound(g, eps_g, frobenius, sigma_lo, f, mu)
                if t > t_lo:
                    t_lo = t
                    _copy_forces(f, best)
            if t_now <= tau and _dual_estimate(z, mu) <= tau:
                t_hi = min(t_hi, _wrench_bound(g, r, errors, block_norms, z, mu, False, dual, w, y7))
        # A separating wrench is worth trying while t is negative, from the
        # second iterate on or once the multipliers of f_n <= 1 (which perturb
        # it) are small against the cones'.
        if t_now <= 0.0 and not t_hi <= tau:
            small = True
            if iteration == 1:
                largest_lin = max(max(z[0], z[1]), max(z[2], z[3]))
                for i in range(4):
                    inside = z[4 + i] - math.sqrt(z[8 + i] * z[8 + i] + z[12 + i] * z[12 + i])
                    small = small and largest_lin < mu * inside
            if small:
                t_hi = min(t_hi, _wrench_bound(g, r, errors, block_norms, z, mu, True, dual, w, y7))
        if _is_settled(t_lo, t_hi, tau, gap_width, want_margin):
            break
        healthy = math.isfinite(alpha) and gap > 0.0
        for k in range(16):
            healthy = healthy and math.isfinite(z[k]) and math.isfinite(s[k])
        for k in range(7):
            healthy = healthy and math.isfinite(x[k])
        if not healthy:
            break
    return t_lo, t_hi, iterations


@kernel
def set_up_workspace():
    """The arrays ``grasp_set_up`` writes: q, frames, G~, errors, block norms, the Gram matrix, a Cholesky
    factor, the QR's three (6, 12) work arrays and its scalars, N and R; allocated once per chunk."""
    return (
        np.empty((4, 3)), np.empty((4, 3, 3)), np.empty((6, 12)), np.empty(4), np.empty(4), np.empty((6, 6)),
        np.empty((6, 6)), np.empty((6, 12)), np.empty((6, 12)), np.empty((6, 12)), np.empty(12), np.empty((12, 6)),
        np.empty((6, 6)),
    )


@kernel
def solve_workspace():
    """The arrays ``solve_grasp`` writes: the cone vectors, 7- and 12-vectors, the NT scaling, the step
    geometry, the Newton matrix and its factor, a wrench and the best forces; allocated once per chunk."""
    return (
        np.empty((_CONE_ROWS, 16)), np.empty((5, 7)), np.empty((2, 12)), np.empty((7, 4)), np.empty((6, 4)),
        np.empty((7, 7)), np.empty((7, 7)), np.empty(6), np.empty(12),
    )


@kernel
def chunk_workspace(points, normals, forces, lengths):
    """Check a chunk's arrays and allocate its workspace: (``set_up_workspace()``, ``solve_workspace()``).

    Raises ValueError unless points, normals are (K, 4, 3), forces (K, 12)
    and every per-grasp array has K entries (``lengths``: their lengths).
    """
    check_grasp_batch(points, normals)
    count = points.shape[0]
    if forces.shape[0] != count or forces.shape[1] != 12:
        raise ValueError("forces must have shape (K, 12)")
    for length in lengths:
        if length != count:
            raise ValueError("every per-grasp array must have K entries")
    return set_up_workspace(), solve_workspace()


@kernel
def grasp_set_up(points, normals, condition_guard, rank, setup):
    """One grasp's G~, its model error and norms, N and R, and the proof that rank(G*) = 6.

    Parameters
    ----------
    points, normals : (4, 3) float64
        Positions and unit inward normals.
    condition_guard, rank : float
        As ``decide_grasps``.
    setup : tuple
        ``set_up_workspace()``, written.

    Returns
    -------
    proved : bool
        rank(G*) = 6 is proved and the grasp is conditioned well enough for
        the interior-point method (else the grasp is left to the next solver).
    eps_g, frobenius, sigma_lo : float
        ``model_errors``, ``grasp_norms``, ``sigma_lower_bound`` (0 when not proved).
    """
    q, frames, g, errors, block_norms, gram, factor, columns, basis, vectors, betas, null, r = setup
    grasp_matrix_of(points, normals, q, frames, g)
    eps_g = model_errors(q, frames, errors)
    frobenius = grasp_norms(g, block_norms)
    sigma_est = null_space(g, columns, basis, vectors, betas, null, r)
    if not sigma_est > condition_guard * frobenius:
        return False, eps_g, frobenius, 0.0
    trace = gram_of(g, gram)
    # any shift proves a bound (certificate, section 2); this one lies below lambda_min(G~ G~')
    shift = sigma_est * sigma_est * (1.0 - 1e-3) - 64 * 2.0**-53 * trace
    sigma_lo = sigma_lower_bound(g, gram, shift, factor)
    return sigma_lo - eps_g > rank, eps_g, frobenius, sigma_lo


@kernel
def decide_grasps(
    points, normals, mus, taus, rank, margin_gap, condition_guard, max_iterations, step_fraction, want_margin,
    verdict, t_lo, t_hi, forces, iterations,
):
    """Proved verdicts of a chunk of grasps, each at its own friction, or UNSETTLED for the next solver.

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Positions and unit inward normals (``validation.check_grasps``).
    mus : (K,) float64
        Each grasp's friction coefficient (a run's: all the same).
    taus : (K,) float64
        Force closure iff t* > tau_k (the stage's fl(mu_k tol_exact.margin)).
    rank : float
        tol_exact.rank: rank(G*) = 6 must be proved, sigma_lo - eps_G > rank.
    margin_gap : float
        tol_exact.margin_gap (margin mode: the proved bracket's width over mu).
    condition_guard : float
        Grasps with 1 / ||R^-1||_F at most this times ||G~||_F are left
        unsettled (near the rank threshold the verdict is a rank test).
    max_iterations : int
    step_fraction : float
    want_margin : bool
        False: settle at the first proof of a verdict.
    verdict : (K,) int8, out
        FORCE_CLOSURE (1), NOT_FORCE_CLOSURE (0) or UNSETTLED (2).
    t_lo, t_hi : (K,) float64, out
        Proved bounds on t* (-inf, mu_k where nothing was proved).
    forces : (K, 12) float64, out
        The primal certificate where force closure is proved, NaN elsewhere.
    iterations : (K,) int64, out
        Interior-point iterations (0 where the projected axes settled it or it was not tried).
    """
    lengths = (mus.shape[0], taus.shape[0], verdict.shape[0], t_lo.shape[0], t_hi.shape[0], iterations.shape[0])
    setup, solving = chunk_workspace(points, normals, forces, lengths)
    g, errors, block_norms, null, r = setup[2], setup[3], setup[4], setup[11], setup[12]
    best = solving[8]
    for k in range(points.shape[0]):
        mu, tau = mus[k], taus[k]
        verdict[k] = UNSETTLED
        t_lo[k], t_hi[k] = -np.inf, mu
        iterations[k] = 0
        for j in range(12):
            forces[k, j] = np.nan
        proved, eps_g, frobenius, sigma_lo = grasp_set_up(points[k], normals[k], condition_guard, rank, setup)
        if not proved:
            continue
        low_k, high_k, spent = solve_grasp(
            g, null, r, errors, block_norms, eps_g, frobenius, sigma_lo, mu, tau, margin_gap,
            max_iterations, step_fraction, want_margin, solving,
        )
        iterations[k] = spent
        t_lo[k], t_hi[k] = low_k, high_k
        if not _is_settled(low_k, high_k, tau, margin_gap * mu, want_margin):
            continue
        if low_k > tau:
            verdict[k] = FORCE_CLOSURE
            _copy_forces(best, forces[k])
        else:
            verdict[k] = NOT_FORCE_CLOSURE
