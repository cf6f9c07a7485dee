"""A batched interior-point method for the force-closure SOCP.

The program is design.md's, for a batch of K grasps at once:

    maximize t  subject to  G f = 0,  f_n,i <= 1,  ||(f_u,i, f_v,i)|| <= mu f_n,i - t   (i = 1..4)

with G (6 x 12) the normalised grasp matrix in contact frames
(``closure.grasp_matrices(closure.normalized_positions(p), n)``).

Reduction. A Householder QR of G^T (12 x 6) gives G^T = Q1 R and an
orthonormal basis N = Q2 (12 x 6) of null(G). With f = N y the equality
constraints disappear: 7 unknowns x = (y, t), four linear inequalities and
four SOC(3) cones,

    s = h - A x in K = R_+^4 x SOC(3)^4,
    s_lin,i = 1 - f_n,i,    s_soc,i = (mu f_n,i - t, f_u,i, f_v,i),

minimise c'x with c = -e_t. Its conic dual is  max -h'z  s.t.  A'z + c = 0,
z in K. The start is primal and dual strictly feasible: the cone axes
(f_n = 1, f_t = 0) projected onto null(G) and scaled so that max f_n = 1/2,
t below every cone slack; z_lin = mu/4, z_soc = (1/4, 0, 0) (then the dual
wrench is 0).

Each iteration is a Mehrotra predictor-corrector step with Nesterov-Todd
scaling W (CVXOPT's conventions: lambda = W z = W^-T s; the reduced Newton
matrix H = (W^-1 A)'(W^-1 A) is 7 x 7 and positive definite). All grasps
move together: stacked matmul for H, and a Cholesky factorisation and
triangular solves written out column by column over the batch axis (numpy's
per-matrix LAPACK calls cost more than the whole step on 7 x 7 matrices).
Grasps leave the batch as soon as they are settled.

Bounds (see the certificate notes in the exact stage). At every iterate:

- primal: f = N y is an equilibrium (up to rounding); scaled by
  1/max(1, max_i f_n,i) it is admissible, so
  t_lo = min_i (mu f_n,i - ||f_t,i||) / max(1, max_i f_n,i) <= t*;
- dual: the iterate z gives g_n,i = z_lin,i - mu z0_i, g_t,i = -z_t,i (exactly
  G'w for some w when z is dual feasible); w is its least-squares wrench
  R^-1 Q1' g, g = G'w is recomputed from G, and for any w
  t* <= t_hi = mu + sum_i g_n,i / c(w),  c(w) = sum_i max(||g_t,i||, -g_n,i / mu, 0).

The best bounds seen are kept with their forces and wrench. These are
float64 evaluations, not rigorous ones: the exact stage's certificate module
re-checks them with rounding margins. A grasp is ``settled`` only on these
bounds, never on the method's own convergence measures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A grasp is settled with its margin when (t_hi - t_lo) / mu is at most this:
#: the resolution of the float32 margin column.
MARGIN_GAP = 1e-7

#: Grasps whose grasp matrix has sigma_min(G) below this times ||G||_F (the
#: estimate 1 / ||R^-1||_F, within sqrt(6) of sigma_min) are never settled
#: here: they are near the rank threshold of the exact stage, whose verdict
#: there is a rank test, not the SOCP; Clarabel and the rank test decide them.
CONDITION_GUARD = 1e-6

#: Interior-point iterations before a grasp is given up (sent to Clarabel).
MAX_ITERATIONS = 40

#: Fraction of the step to the cone boundary that an iterate takes.
STEP_FRACTION = 0.99

_J = np.array([1.0, -1.0, -1.0])  # the SOC's hyperbolic reflection diag(1, -1, -1)


@dataclass
class BatchResult:
    """What the batched method found for each of K grasps.

    Attributes
    ----------
    forces : (K, 12) float64
        Equilibrium forces in contact frames (f_n,i, f_u,i, f_v,i), i = 1..4,
        scaled so that every f_n,i <= 1: the primal point behind ``t_lo``.
    wrench : (K, 6) float64
        The dual wrench w behind ``t_hi`` (t_hi = mu + sum_i g_n,i / c(w),
        g = G'w).
    t_lo, t_hi : (K,) float64
        Lower and upper bounds on t* (float64 evaluation, not rigorous).
    settled : (K,) bool
        Margin mode: (t_hi - t_lo) / mu <= ``MARGIN_GAP`` and t_lo > 0, or
        t_hi < 0 (margin exactly 0). Verdict mode: t_lo > 0 or t_hi < 0.
    margin : (K,) float64
        The midpoint of the bracket over mu, clipped to [0, 1] (meaningful where
        settled in margin mode).
    iterations : (K,) int64
        Interior-point iterations spent (0: decided by the projected axes).
    """

    forces: np.ndarray
    wrench: np.ndarray
    t_lo: np.ndarray
    t_hi: np.ndarray
    settled: np.ndarray
    margin: np.ndarray
    iterations: np.ndarray


# ---------------------------------------------------------------- linear algebra over the batch
# The helpers below keep the batch on the LAST axis ("structure of arrays"):
# slicing a column of a (7, 7, K) stack is then one contiguous block.


def _householder_qr(gt: np.ndarray):
    """Householder QR of G' for every grasp.

    Parameters
    ----------
    gt : (12, 6, K) float64
        G' with the batch last.

    Returns
    -------
    q : (12, 12, K) float64
        Orthogonal; columns 0-5 span range(G'), columns 6-11 null(G).
    r : (6, 6, K) float64
        Upper triangular, G' = q[:, :6] r.
    """
    a = gt.copy()
    rows, cols, count = a.shape
    vectors, betas = [], []
    for j in range(cols):
        x = a[j:, j]  # (12 - j, K)
        norm = np.sqrt((x * x).sum(0))
        alpha = -np.where(x[0] >= 0.0, 1.0, -1.0) * norm
        v = x.copy()
        v[0] -= alpha
        vv = (v * v).sum(0)
        beta = np.divide(2.0, vv, out=np.zeros(count), where=vv > 0.0)
        a[j:, j:] -= (beta * v)[:, None] * (v[:, None] * a[j:, j:]).sum(0)[None]
        vectors.append(v)
        betas.append(beta)
    q = np.zeros((rows, rows, count))
    q[np.arange(rows), np.arange(rows)] = 1.0
    for j in range(cols - 1, -1, -1):
        v, beta = vectors[j], betas[j]
        q[j:, j:] -= (beta * v)[:, None] * (v[:, None] * q[j:, j:]).sum(0)[None]
    r = np.triu(a[:cols].transpose(2, 0, 1)).transpose(1, 2, 0)
    return q, r


def _cholesky(h: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of a (n, n, K) stack of positive definite matrices."""
    n = h.shape[0]
    low = np.zeros_like(h)
    for j in range(n):
        row = low[j, :j]
        pivot = h[j, j] - (row * row).sum(0)
        d = np.sqrt(np.maximum(pivot, np.finfo(float).tiny))
        low[j, j] = d
        if j + 1 < n:
            low[j + 1 :, j] = (h[j + 1 :, j] - (low[j + 1 :, :j] * row[None]).sum(1)) / d
    return low


def _cholesky_solve(low: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with (low low') x = b; low (n, n, K), b (n, K)."""
    n = low.shape[0]
    y = np.empty_like(b)
    for j in range(n):
        y[j] = (b[j] - (low[j, :j] * y[:j]).sum(0)) / low[j, j]
    x = np.empty_like(b)
    for j in range(n - 1, -1, -1):
        x[j] = (y[j] - (low[j + 1 :, j] * x[j + 1 :]).sum(0)) / low[j, j]
    return x


def _upper_solve(r: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with r x = b; r (n, n, K) upper triangular, b (n, K)."""
    n = r.shape[0]
    x = np.empty_like(b)
    for j in range(n - 1, -1, -1):
        x[j] = (b[j] - (r[j, j + 1 :] * x[j + 1 :]).sum(0)) / r[j, j]
    return x


# ---------------------------------------------------------------- cone algebra (batch first)
# Cone vectors: linear part (K, 4), SOC part (K, 4, 3).


def _soc_norm(u: np.ndarray) -> np.ndarray:
    """sqrt(u0^2 - ||u1||^2) for (..., 3) vectors inside the cone."""
    tangent = np.sqrt(u[..., 1] ** 2 + u[..., 2] ** 2)
    return np.sqrt(np.maximum((u[..., 0] - tangent) * (u[..., 0] + tangent), 0.0))


def _jordan(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Jordan product u o v = (u'v, u0 v1 + v0 u1) of (..., 3) vectors."""
    out = u[..., 0:1] * v + v[..., 0:1] * u
    out[..., 0] = (u * v).sum(-1)
    return out


def _jordan_divide(lam: np.ndarray, r: np.ndarray) -> np.ndarray:
    """q with lam o q = r, lam inside the cone; (..., 3) vectors."""
    det = lam[..., 0] ** 2 - lam[..., 1] ** 2 - lam[..., 2] ** 2
    q0 = (lam[..., 0] * r[..., 0] - lam[..., 1] * r[..., 1] - lam[..., 2] * r[..., 2]) / det
    q = (r - q0[..., None] * lam) / lam[..., 0:1]
    q[..., 0] = q0
    return q


def _max_step(lam_lin, lam_soc, d_lin, d_soc) -> np.ndarray:
    """Largest alpha with lam + alpha d in the cone, per grasp (inf if unbounded)."""
    with np.errstate(divide="ignore"):
        ratio = np.where(d_lin < 0.0, -d_lin / lam_lin, 0.0).max(-1)  # (K,)
    # SOC: the largest eigenvalue of d relative to lam (ECOS's formula).
    norm = _soc_norm(lam_soc)
    unit = lam_soc / norm[..., None]
    rho0 = (unit[..., 0] * d_soc[..., 0] - unit[..., 1] * d_soc[..., 1] - unit[..., 2] * d_soc[..., 2]) / norm
    factor = (rho0 + d_soc[..., 0] / norm) / (unit[..., 0] + 1.0)
    rho1 = d_soc[..., 1:] / norm[..., None] - factor[..., None] * unit[..., 1:]
    worst = np.sqrt((rho1 * rho1).sum(-1)) - rho0  # (K, 4)
    ratio = np.maximum(ratio, worst.max(-1))
    with np.errstate(divide="ignore"):
        return np.where(ratio > 0.0, 1.0 / ratio, np.inf)


# ---------------------------------------------------------------- bounds


def _primal_bound(f: np.ndarray, mu: float):
    """t_lo of forces f (K, 4, 3) and the admissible scaled forces."""
    slack = mu * f[..., 0] - np.sqrt(f[..., 1] ** 2 + f[..., 2] ** 2)
    scale = np.maximum(1.0, f[..., 0].max(-1))
    return slack.min(-1) / scale, f / scale[:, None, None]


def _dual_bound(g: np.ndarray, mu: float) -> np.ndarray:
    """t_hi = mu + sum g_n / c(w) for g = G'w (K, 4, 3); mu where c(w) = 0."""
    tangent = np.sqrt(g[..., 1] ** 2 + g[..., 2] ** 2)
    c = np.maximum(np.maximum(tangent, -g[..., 0] / mu), 0.0).sum(-1)
    total = g[..., 0].sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = mu + total / c
    return np.where(c > 0.0, np.minimum(bound, mu), mu)


class _Batch:
    """The fixed data of the still-active grasps (batch first unless noted)."""

    def __init__(self, grasp_matrix: np.ndarray, mu: float):
        count = grasp_matrix.shape[0]
        self.mu = mu
        self.g = grasp_matrix
        q, r = _householder_qr(np.ascontiguousarray(grasp_matrix.transpose(2, 1, 0)))
        self.q1 = q[:, :6]  # (12, 6, K)
        self.r = r  # (6, 6, K)
        self.null = np.ascontiguousarray(q[:, 6:].transpose(2, 0, 1))  # (K, 12, 6)
        # sigma_min(G) >= 1 / ||R^-1||_F >= sigma_min / sqrt(6).
        eye = np.broadcast_to(np.eye(6)[:, :, None], (6, 6, count))
        inverse = np.stack([_upper_solve(r, eye[:, k]) for k in range(6)], axis=1)
        inverse_norm = np.sqrt((inverse * inverse).sum((0, 1)))
        g_norm = np.sqrt((grasp_matrix * grasp_matrix).sum((1, 2)))
        with np.errstate(divide="ignore", invalid="ignore"):
            self.conditioned = np.isfinite(inverse_norm) & (1.0 / inverse_norm > CONDITION_GUARD * g_norm)
        # Constraint map in x = (y, t): A (K, 16, 7), s = h - A x.
        nullc = self.null.reshape(count, 4, 3, 6)
        a = np.zeros((count, 16, 7))
        a[:, :4, :6] = nullc[:, :, 0]
        soc = np.zeros((count, 4, 3, 7))
        soc[:, :, 0, :6] = -mu * nullc[:, :, 0]
        soc[:, :, 0, 6] = 1.0
        soc[:, :, 1:, :6] = -nullc[:, :, 1:]
        a[:, 4:] = soc.reshape(count, 12, 7)
        self.a = a

    def take(self, keep: np.ndarray) -> None:
        self.g, self.null, self.a = self.g[keep], self.null[keep], self.a[keep]
        self.q1, self.r = self.q1[..., keep], self.r[..., keep]

    def forces(self, y: np.ndarray) -> np.ndarray:
        """f = N y, (K, 4, 3)."""
        return (self.null @ y[:, :, None]).reshape(-1, 4, 3)

    def dual(self, z_lin: np.ndarray, z_soc: np.ndarray):
        """The least-squares wrench w (K, 6) of a dual iterate and g = G'w (K, 4, 3)."""
        g = np.concatenate([(z_lin - self.mu * z_soc[..., 0])[..., None], -z_soc[..., 1:]], -1)
        g = g.reshape(-1, 12).T  # (12, K)
        w = _upper_solve(self.r, (self.q1 * g[:, None]).sum(0)).T  # (K, 6)
        return w, (w[:, None, :] @ self.g).reshape(-1, 4, 3)


def solve_batch(grasp_matrix: np.ndarray, mu: float, want_margin: bool = True) -> BatchResult:
    """Bracket t* of the force-closure SOCP for a batch of grasps.

    Parameters
    ----------
    grasp_matrix : (K, 6, 12) float64
        Normalised grasp matrices (``closure.grasp_matrices`` of
        ``closure.normalized_positions``).
    mu : float
        Coulomb friction coefficient, > 0.
    want_margin : bool
        True: iterate until the bracket is 1e-7 mu wide (``MARGIN_GAP``).
        False: stop a grasp as soon as its verdict is decided (t_lo > 0 or
        t_hi < 0); the projected cone axes decide most force-closure grasps
        without any iteration.

    Returns
    -------
    BatchResult
        Every field has K rows. Unsettled grasps keep the best bounds found.
    """
    g = np.ascontiguousarray(grasp_matrix, dtype=np.float64)
    count = g.shape[0]
    mu = float(mu)
    batch = _Batch(g, mu)
    forces = np.zeros((count, 4, 3))
    wrench = np.zeros((count, 6))
    t_lo = np.full(count, -np.inf)
    t_hi = np.full(count, mu)
    iterations = np.zeros(count, dtype=np.int64)
    conditioned = batch.conditioned

    # The cone axes projected onto null(G).
    axes = np.zeros((count, 12))
    axes[:, 0::3] = 1.0
    y = (axes[:, None, :] @ batch.null)[:, 0]  # (K, 6) = N' axes
    f = batch.forces(y)
    t_lo, forces = _primal_bound(f, mu)

    def is_settled(lo, hi, ok):
        if want_margin:
            return ok & (((hi - lo) <= MARGIN_GAP * mu) & (lo > 0.0) | (hi < 0.0))
        return ok & ((lo > 0.0) | (hi < 0.0))

    settled = is_settled(t_lo, t_hi, conditioned)
    active = np.flatnonzero(~settled & conditioned)
    if active.size == 0:
        return _result(forces, wrench, t_lo, t_hi, settled, iterations, mu)
    batch.take(active)

    # Strictly feasible start: max f_n = 1/2, every cone slack >= mu / 4.
    top = f[active, :, 0].max(-1)
    scale = 0.5 / np.where(top > 0.0, top, 1.0)
    x = np.zeros((active.size, 7))
    x[:, :6] = y[active] * scale[:, None]
    x[:, 6] = _primal_bound(batch.forces(x[:, :6]), mu)[0] - 0.25 * mu
    s = _slacks(batch, x)
    z = np.zeros((active.size, 16))
    z[:, :4] = mu / 4
    z[:, 4::3] = 0.25
    c = np.zeros(7)
    c[6] = -1.0
    h = np.zeros(16)
    h[:4] = 1.0

    for iteration in range(1, MAX_ITERATIONS + 1):
        a = batch.a
        s_lin, s_soc = s[:, :4], s[:, 4:].reshape(-1, 4, 3)
        z_lin, z_soc = z[:, :4], z[:, 4:].reshape(-1, 4, 3)
        # Nesterov-Todd scaling (CVXOPT): W = eta (2 v v' - J), lambda = W z.
        w_lin = np.sqrt(s_lin / z_lin)
        lam_lin = np.sqrt(s_lin * z_lin)
        s_norm, z_norm = _soc_norm(s_soc), _soc_norm(z_soc)
        s_bar = s_soc / s_norm[..., None]
        z_bar = z_soc / z_norm[..., None]
        gamma = np.sqrt(0.5 * (1.0 + (s_bar * z_bar).sum(-1)))
        w_bar = (s_bar + _J * z_bar) / (2.0 * gamma[..., None])
        w_bar[..., 0] += 1.0  # the hyperbolic Householder vector (wbar + e) / sqrt(2 (wbar0 + 1))
        w_bar /= np.sqrt(2.0 * w_bar[..., 0:1])
        eta = np.sqrt(s_norm / z_norm)
        lam_soc = eta[..., None] * (2.0 * (w_bar * z_soc).sum(-1)[..., None] * w_bar - _J * z_soc)
        jw = _J * w_bar  # W^-1 = (2 J v v' J - J) / eta

        def unscale_inv(u_lin, u_soc):
            """W^-1 applied to a cone vector (K, 4), (K, 4, 3) -> (K, 16)."""
            out_soc = (2.0 * (jw * u_soc).sum(-1)[..., None] * jw - _J * u_soc) / eta[..., None]
            return np.concatenate([u_lin / w_lin, out_soc.reshape(-1, 12)], -1)

        # B = W^-1 A, H = B'B.
        a_soc = a[:, 4:].reshape(-1, 4, 3, 7)
        b_soc = (2.0 * (jw[..., None] * a_soc).sum(-2)[:, :, None, :] * jw[..., None] - _J[:, None] * a_soc) / eta[
            ..., None, None
        ]
        b = np.concatenate([a[:, :4] / w_lin[..., None], b_soc.reshape(-1, 12, 7)], 1)  # (K, 16, 7)
        bt = b.transpose(0, 2, 1).copy()
        hess = bt @ b
        low = _cholesky(np.ascontiguousarray(hess.transpose(1, 2, 0)))

        r_d = (z[:, None, :] @ a)[:, 0] + c  # A'z + c, (K, 7)
        r_p = (a @ x[:, :, None])[..., 0] + s - h  # A x + s - h, (K, 16)
        scaled_rp = unscale_inv(r_p[:, :4], r_p[:, 4:].reshape(-1, 4, 3))

        lam = np.concatenate([lam_lin, lam_soc.reshape(-1, 12)], -1)
        gap = (lam * lam).sum(-1) / 8.0

        def newton(q):
            """Scaled directions (ds~, dz~) and dx for complementarity rhs q (K, 16)."""
            u = q + scaled_rp
            rhs = -r_d - (bt @ u[:, :, None])[..., 0]
            dx = _cholesky_solve(low, np.ascontiguousarray(rhs.T)).T
            dz = (b @ dx[:, :, None])[..., 0] + u
            return dx, q - dz, dz

        # Predictor.
        _, ds_a, dz_a = newton(-lam)
        alpha = np.minimum(
            1.0,
            np.minimum(
                _max_step(lam_lin, lam_soc, ds_a[:, :4], ds_a[:, 4:].reshape(-1, 4, 3)),
                _max_step(lam_lin, lam_soc, dz_a[:, :4], dz_a[:, 4:].reshape(-1, 4, 3)),
            ),
        )
        sigma = (1.0 - alpha) ** 3
        # Corrector: lam o (ds~ + dz~) = -lam o lam - ds_a o dz_a + sigma gap e.
        target = (sigma * gap)[:, None]
        cross_lin = target - ds_a[:, :4] * dz_a[:, :4]
        cross_soc = -_jordan(ds_a[:, 4:].reshape(-1, 4, 3), dz_a[:, 4:].reshape(-1, 4, 3))
        cross_soc[..., 0] += target
        q = -lam + np.concatenate([cross_lin / lam_lin, _jordan_divide(lam_soc, cross_soc).reshape(-1, 12)], -1)
        dx, ds_t, dz_t = newton(q)
        alpha = np.minimum(
            1.0,
            STEP_FRACTION
            * np.minimum(
                _max_step(lam_lin, lam_soc, ds_t[:, :4], ds_t[:, 4:].reshape(-1, 4, 3)),
                _max_step(lam_lin, lam_soc, dz_t[:, :4], dz_t[:, 4:].reshape(-1, 4, 3)),
            ),
        )
        # Back to unscaled: ds = W ds~, dz = W^-1 dz~.
        ds_soc = ds_t[:, 4:].reshape(-1, 4, 3)
        ds_soc = eta[..., None] * (2.0 * (w_bar * ds_soc).sum(-1)[..., None] * w_bar - _J * ds_soc)
        ds = np.concatenate([ds_t[:, :4] * w_lin, ds_soc.reshape(-1, 12)], -1)
        dz = unscale_inv(dz_t[:, :4], dz_t[:, 4:].reshape(-1, 4, 3))
        x = x + alpha[:, None] * dx
        s = s + alpha[:, None] * ds
        z = z + alpha[:, None] * dz

        # Bounds from the new iterate; keep the best.
        lo, f_scaled = _primal_bound(batch.forces(x[:, :6]), mu)
        w, g_w = batch.dual(z[:, :4], z[:, 4:].reshape(-1, 4, 3))
        hi = _dual_bound(g_w, mu)
        better = lo > t_lo[active]
        t_lo[active[better]] = lo[better]
        forces[active[better]] = f_scaled[better]
        better = hi < t_hi[active]
        t_hi[active[better]] = hi[better]
        wrench[active[better]] = w[better]
        iterations[active] = iteration

        done = is_settled(t_lo[active], t_hi[active], True)
        settled[active] = done
        stuck = ~np.isfinite(alpha) | ~np.isfinite(x).all(-1) | ~np.isfinite(z).all(-1) | (gap < 1e-300)
        keep = ~done & ~stuck
        if not keep.any():
            break
        if not keep.all():
            active = active[keep]
            batch.take(keep)
            x, s, z = x[keep], s[keep], z[keep]

    return _result(forces, wrench, t_lo, t_hi, settled, iterations, mu)


def _slacks(batch: _Batch, x: np.ndarray) -> np.ndarray:
    """s = h - A x, (K, 16)."""
    s = -(batch.a @ x[:, :, None])[..., 0]
    s[:, :4] += 1.0
    return s


def _result(forces, wrench, t_lo, t_hi, settled, iterations, mu) -> BatchResult:
    margin = np.clip(0.5 * (t_lo + t_hi) / mu, 0.0, 1.0)
    margin = np.where(t_hi < 0.0, 0.0, margin)
    return BatchResult(forces.reshape(-1, 12), wrench, t_lo, t_hi, settled, margin, iterations)
