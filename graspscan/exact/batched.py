"""A batched interior-point method for the force-closure SOCP.

The program is design.md's, for a batch of K grasps at once:

    maximize t  subject to  G f = 0,  f_n,i <= 1,  ||(f_u,i, f_v,i)|| <= mu f_n,i - t   (i = 1..4)

with G (6 x 12) the normalised grasp matrix in contact frames
(``grasp_matrix.grasp_matrices(grasp_matrix.normalized_positions(p), n)``).

Reduction. A Householder QR of G' (12 x 6) gives G' = Q1 R and an
orthonormal basis N = Q2 (12 x 6) of null(G). With f = N y the equality
constraints disappear: 7 unknowns x = (y, t), four linear inequalities and
four SOC(3) cones,

    s = h - A x in K = R_+^4 x SOC(3)^4,
    s_lin,i = 1 - f_n,i,    s_soc,i = (mu f_n,i - t, f_u,i, f_v,i),

minimise c'x with c = -e_t. Its conic dual is  max -h'z  s.t.  A'z + c = 0,
z in K, i.e. g = (z_lin,i - mu z0_i, -z_t,i)_i lies in range(G') and
sum_i z0_i = 1. The start is primal and dual strictly feasible: the cone axes
(f_n = 1, f_t = 0) projected onto null(G), scaled so that max f_n = 1/2, t a
quarter of mu below every cone slack; z_lin = mu/4, z_soc = (1/4, 0, 0) (g = 0).
The iterates then stay feasible up to rounding, and the Newton system drops
the residuals.

Each iteration is a Mehrotra predictor-corrector step with Nesterov-Todd
scaling W (CVXOPT's conventions: lambda = W z = W^-1 s, W symmetric): with
B = W^-1 A, solve (B'B) dx = -B'q, dz~ = B dx + q, ds~ = q - dz~ for the
scaled complementarity right-hand side q. H = B'B = N' D N (+ the t row) is
assembled contact by contact, D block diagonal with 3 x 3 blocks, by stacked
matmul; its Cholesky factorisation and the triangular solves are written out
column by column over the batch axis (numpy's per-matrix LAPACK calls cost
more than the whole step on 7 x 7 matrices). Grasps leave the batch as soon
as they are settled.

Bounds: those of ``certificate``, evaluated at the iterates:

- primal, proves force closure: f = N y is an equilibrium up to rounding;
  the residual r = G f moves the exact equilibrium f - G^+ r by
  rho = ||r|| / sigma (sigma = 1 / ||R^-1||_F <= sigma_min(G)), so
  t_lo = (min_i (mu f_n,i - ||f_t,i||) - sqrt(1 + mu^2) rho) / max(1, max_i f_n,i + rho) <= t*;
- dual, bounds the margin: the least-squares wrench w of z's g (R'R w = G g,
  the semi-normal equations, since G G' = R'R), g = G'w recomputed from G;
  for any w, t* <= t_hi = mu + sum_i g_n,i / c(w) with
  c(w) = sum_i max(||g_t,i||, -g_n,i / mu, 0);
- separation, proves NOT force closure. t* >= 0 always (f = 0, t = 0 is
  admissible), so no t_hi can be negative and t_hi <= 0 proves nothing in
  floating point. Instead: if some w has g_n,i + mu ||g_t,i|| < 0 for every i
  (G_i'w strictly inside minus the dual cone), then for any f inside the cones
  w'G f = sum_i g_i'f_i <= sum_i f_n,i (g_n,i + mu ||g_t,i||) < 0, so G f != 0:
  no equilibrium lies inside the cones. ``separation`` is
  max_i (g_n,i + mu ||g_t,i||) / c(w); at t* = 0 the dual optimum is such a
  wrench whenever one exists strictly. It is sought with z_lin dropped from g
  (then every term is -mu (z0_i - ||z_t,i||) < 0 before the projection).

The best bounds seen are kept with their forces and wrench. They are float64
evaluations, not rigorous ones: the exact stage's certificate module re-checks
them with rounding margins. A grasp is ``settled`` only on these bounds (by
``ROUNDING_GUARD``), never on the method's own convergence measures; grasps at
t* = 0 without a strict separating wrench (contacts on the boundary of force
closure) stay unsettled, and so do ill-conditioned ones (``CONDITION_GUARD``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import tol_exact

# The tolerances live in ``constants.tol_exact`` (each explained there); short names here.
MARGIN_GAP = tol_exact.margin_gap  # a margin is settled when (t_hi - t_lo) / mu is at most this
CONDITION_GUARD = tol_exact.proposer_condition  # sigma_min below this times ||G||_F: left to Clarabel
ROUNDING_GUARD = tol_exact.proposer_rounding  # a bound decides a verdict only when it clears this

#: Interior-point iterations before a grasp is given up (sent to Clarabel).
MAX_ITERATIONS = 40

#: Grasps solved together: the working set of one block (a few dozen arrays of
#: 16 x 7 numbers per grasp) stays in a core's L2 cache.
BLOCK = 2048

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
        The dual wrench w: where ``separation`` < 0 the separating wrench,
        elsewhere the one behind ``t_hi`` (t_hi = mu + sum_i g_n,i / c(w),
        g = G'w); zeros where none was evaluated.
    t_lo, t_hi : (K,) float64
        Lower and upper bounds on t* (float64 evaluation, not rigorous).
        t* >= 0 always (f = 0 is admissible), so t_hi <= 0 never proves
        anything in floating point; ``separation`` does.
    separation : (K,) float64
        max_i (g_n,i + mu ||g_t,i||) / c(w) of ``wrench`` (inf if none was
        found): negative proves not force closure (t* = 0).
    settled : (K,) bool
        Margin mode: t_lo > 0 and (t_hi - t_lo) / mu <= ``MARGIN_GAP``, or
        separation < 0 (margin exactly 0). Verdict mode: t_lo > 0 or
        separation < 0. Both by at least ``ROUNDING_GUARD``.
    margin : (K,) float64
        The midpoint of the bracket over mu, clipped to [0, 1]; 0 where
        separation < 0 (meaningful where settled in margin mode).
    iterations : (K,) int64
        Interior-point iterations spent (0: decided by the projected axes).
    """

    forces: np.ndarray
    wrench: np.ndarray
    t_lo: np.ndarray
    t_hi: np.ndarray
    separation: np.ndarray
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
    null : (12, 6, K) float64
        Columns 6-11 of the orthogonal factor: an orthonormal basis of null(G).
    r : (6, 6, K) float64
        Upper triangular, G' = Q1 r, so G G' = r' r.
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
    null = np.zeros((rows, rows - cols, count))
    null[np.arange(cols, rows), np.arange(rows - cols)] = 1.0
    for j in range(cols - 1, -1, -1):  # Q e_k = H_0 ... H_5 e_k
        v, beta = vectors[j], betas[j]
        null[j:] -= (beta * v)[:, None] * (v[:, None] * null[j:]).sum(0)[None]
    r = np.triu(a[:cols].transpose(2, 0, 1)).transpose(1, 2, 0)
    return null, r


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


def _upper_transposed_solve(r: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with r' x = b; r (n, n, K) upper triangular, b (n, K)."""
    n = r.shape[0]
    x = np.empty_like(b)
    for j in range(n):
        x[j] = (b[j] - (r[:j, j] * x[:j]).sum(0)) / r[j, j]
    return x


def _upper_solve(r: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with r x = b; r (n, n, K) upper triangular, b (n, K)."""
    n = r.shape[0]
    x = np.empty_like(b)
    for j in range(n - 1, -1, -1):
        x[j] = (b[j] - (r[j, j + 1 :] * x[j + 1 :]).sum(0)) / r[j, j]
    return x
# ---------------------------------------------------------------- cone algebra (batch last)
# A cone vector is a (16, K) array: rows 0-3 the linear cones (1 - f_n,i), then
# the four SOC(3) cones by component: rows 4-7 their axis component, rows 8-11
# and 12-15 their two tangent components. Extra middle axes broadcast.

_LIN, _C0, _C1, _C2 = slice(0, 4), slice(4, 8), slice(8, 12), slice(12, 16)


def _soc_norm(u: np.ndarray) -> np.ndarray:
    """sqrt(u0^2 - ||u1||^2) of the four SOC parts of a cone vector, (4, K)."""
    tangent = np.sqrt(u[_C1] ** 2 + u[_C2] ** 2)
    return np.sqrt(np.maximum((u[_C0] - tangent) * (u[_C0] + tangent), 0.0))


def _jordan(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Jordan product u o v: u_i v_i on the linear cones, (u'v, u0 v1 + v0 u1) on each SOC."""
    out = np.empty_like(u)
    out[_LIN] = u[_LIN] * v[_LIN]
    out[_C0] = u[_C0] * v[_C0] + u[_C1] * v[_C1] + u[_C2] * v[_C2]
    out[_C1] = u[_C0] * v[_C1] + v[_C0] * u[_C1]
    out[_C2] = u[_C0] * v[_C2] + v[_C0] * u[_C2]
    return out


def _jordan_divide(lam: np.ndarray, r: np.ndarray) -> np.ndarray:
    """q with lam o q = r, lam inside the cone."""
    out = np.empty_like(r)
    out[_LIN] = r[_LIN] / lam[_LIN]
    det = lam[_C0] ** 2 - lam[_C1] ** 2 - lam[_C2] ** 2
    q0 = (lam[_C0] * r[_C0] - lam[_C1] * r[_C1] - lam[_C2] * r[_C2]) / det
    out[_C0] = q0
    out[_C1] = (r[_C1] - q0 * lam[_C1]) / lam[_C0]
    out[_C2] = (r[_C2] - q0 * lam[_C2]) / lam[_C0]
    return out


def _max_step(lam: np.ndarray, *directions: np.ndarray) -> np.ndarray:
    """Largest alpha with lam + alpha d in the cone for every d, per grasp, (K,) (inf if unbounded)."""
    inverse_lin = -1.0 / lam[_LIN]
    # SOC: the largest eigenvalue of d relative to lam (ECOS's formula).
    inverse_norm = 1.0 / _soc_norm(lam)
    u0, u1, u2 = lam[_C0] * inverse_norm, lam[_C1] * inverse_norm, lam[_C2] * inverse_norm
    inverse_u0 = 1.0 / (u0 + 1.0)
    ratio = 0.0
    for d in directions:
        d0, d1, d2 = d[_C0] * inverse_norm, d[_C1] * inverse_norm, d[_C2] * inverse_norm
        rho0 = u0 * d0 - u1 * d1 - u2 * d2
        factor = (rho0 + d0) * inverse_u0
        rho1, rho2 = d1 - factor * u1, d2 - factor * u2
        ratio = np.maximum(ratio, np.maximum((d[_LIN] * inverse_lin).max(0), (np.sqrt(rho1 * rho1 + rho2 * rho2) - rho0).max(0)))
    return np.where(ratio > 0.0, 1.0 / np.where(ratio > 0.0, ratio, 1.0), np.inf)


class _Scaling:
    """Nesterov-Todd scaling W of (s, z) (CVXOPT's conventions): lambda = W z = W^-1 s.

    Linear cones: W = diag(sqrt(s / z)). Each SOC: W = eta (2 v v' - J) with
    J = diag(1, -1, -1), v the hyperbolic Householder vector (wbar + e) /
    sqrt(2 (wbar0 + 1)); W^-1 = (2 J v v' J - J) / eta.
    """

    def __init__(self, s: np.ndarray, z: np.ndarray):
        self.w_lin = np.sqrt(s[_LIN] / z[_LIN])
        s_norm, z_norm = _soc_norm(s), _soc_norm(z)
        s0, s1, s2 = s[_C0] / s_norm, s[_C1] / s_norm, s[_C2] / s_norm
        z0, z1, z2 = z[_C0] / z_norm, z[_C1] / z_norm, z[_C2] / z_norm
        two_gamma = np.sqrt(2.0 * (1.0 + s0 * z0 + s1 * z1 + s2 * z2))
        v0 = (s0 + z0) / two_gamma + 1.0  # wbar + e
        v1, v2 = (s1 - z1) / two_gamma, (s2 - z2) / two_gamma
        norm = np.sqrt(2.0 * v0)
        self.v = (v0 / norm, v1 / norm, v2 / norm)
        self.eta = np.sqrt(s_norm / z_norm)

    def _expand(self, u: np.ndarray):
        """The scaling arrays shaped to broadcast against u (16, ..., K)."""
        shape = (4,) + (1,) * (u.ndim - 2) + (u.shape[-1],)
        return (self.w_lin.reshape(shape), *(c.reshape(shape) for c in self.v), self.eta.reshape(shape))

    def apply(self, u: np.ndarray) -> np.ndarray:
        """W u."""
        w, v0, v1, v2, eta = self._expand(u)
        out = np.empty_like(u)
        out[_LIN] = w * u[_LIN]
        p = 2.0 * (v0 * u[_C0] + v1 * u[_C1] + v2 * u[_C2])
        out[_C0] = eta * (p * v0 - u[_C0])
        out[_C1] = eta * (p * v1 + u[_C1])
        out[_C2] = eta * (p * v2 + u[_C2])
        return out

    def apply_inverse(self, u: np.ndarray) -> np.ndarray:
        """W^-1 u."""
        w, v0, v1, v2, eta = self._expand(u)
        out = np.empty_like(u)
        out[_LIN] = u[_LIN] / w
        p = 2.0 * (v0 * u[_C0] - v1 * u[_C1] - v2 * u[_C2])  # (J v)'u
        out[_C0] = (p * v0 - u[_C0]) / eta
        out[_C1] = (u[_C1] - p * v1) / eta
        out[_C2] = (u[_C2] - p * v2) / eta
        return out


# ---------------------------------------------------------------- the grasps' fixed data


class _Batch:
    """Null-space data of the still-active grasps, batch last.

    Attributes: ``r`` (6, 6, K) with G' = Q1 r (Householder), ``null``
    (12, 6, K) an orthonormal basis N of null(G), ``sigma`` (K,) a lower
    estimate of sigma_min(G); batch first for stacked matmul: ``g_rows``
    (K, 6, 12) = G, ``null_rows`` (K, 12, 6) = N, ``null_cols`` (K, 6, 12) = N'.
    """

    def __init__(self, grasp_matrix: np.ndarray, mu: float):
        count = grasp_matrix.shape[0]
        self.mu = mu
        self.null, r = _householder_qr(np.ascontiguousarray(grasp_matrix.transpose(2, 1, 0)))
        self.r = r
        # sigma_min(G) >= 1 / ||R^-1||_F >= sigma_min / sqrt(6).
        eye = np.zeros((6, count))
        squares = np.zeros(count)
        for k in range(6):
            eye[:] = 0.0
            eye[k] = 1.0
            column = _upper_solve(r, eye)
            squares += (column * column).sum(0)
        with np.errstate(divide="ignore", invalid="ignore"):
            self.sigma = np.where(np.isfinite(squares), 1.0 / np.sqrt(squares), 0.0)
        g_norm = np.sqrt((grasp_matrix * grasp_matrix).sum((1, 2)))
        self.conditioned = self.sigma > CONDITION_GUARD * g_norm
        self.g_rows = np.ascontiguousarray(grasp_matrix)
        self.null_rows = np.ascontiguousarray(self.null.transpose(2, 0, 1))
        self.null_cols = np.ascontiguousarray(self.null.transpose(2, 1, 0))

    def take(self, keep: np.ndarray) -> None:
        for name in ("r", "null"):
            setattr(self, name, getattr(self, name)[..., keep])
        for name in ("sigma", "g_rows", "null_rows", "null_cols"):
            setattr(self, name, getattr(self, name)[keep])

    def forces(self, y: np.ndarray) -> np.ndarray:
        """f = N y, (12, K) for y (6, K)."""
        return (self.null_rows @ np.ascontiguousarray(y.T)[:, :, None])[..., 0].T

    def constraint_map(self, x: np.ndarray) -> np.ndarray:
        """A x (16, K) for x (7, K): minus the cone slacks' linear part.

        s = h - A x with s_lin,i = 1 - f_n,i and s_soc,i = (mu f_n,i - t, f_u,i, f_v,i).
        """
        f = self.forces(x[:6])
        out = np.empty((16, x.shape[-1]))
        out[_LIN] = f[0::3]
        out[_C0] = x[6] - self.mu * f[0::3]
        out[_C1] = -f[1::3]
        out[_C2] = -f[2::3]
        return out

    def constraint_map_transposed(self, u: np.ndarray) -> np.ndarray:
        """A'u (7, K) for a cone vector u (16, K): (N' g(u), sum_i u_C0,i)."""
        g = np.ascontiguousarray(_dual_forces(u, self.mu).T)[:, :, None]
        out = np.empty((7, u.shape[-1]))
        out[:6] = (self.null_cols @ g)[..., 0].T
        out[6] = u[_C0].sum(0)
        return out

    def newton_matrix(self, scaling: "_Scaling") -> np.ndarray:
        """H = A' W^-2 A, (7, 7, K), assembled contact by contact.

        Contact i adds d_i N_n,i' N_n,i (d = z / s of its linear cone) and the
        quadratic form of M_i = W_i^-2 in (P f_i - t e1), P = diag(mu, 1, 1).
        """
        mu = self.mu
        v0, v1, v2 = scaling.v
        inv_eta2 = 1.0 / scaling.eta**2
        four_vv = 4.0 * (v0 * v0 + v1 * v1 + v2 * v2)
        # M = W^-2 = (2 J v v' J - J)^2 / eta^2, entry by entry.
        m00 = (v0 * v0 * (four_vv - 4.0) + 1.0) * inv_eta2
        m11 = (v1 * v1 * (four_vv + 4.0) + 1.0) * inv_eta2
        m22 = (v2 * v2 * (four_vv + 4.0) + 1.0) * inv_eta2
        m01 = -four_vv * v0 * v1 * inv_eta2
        m02 = -four_vv * v0 * v2 * inv_eta2
        m12 = (four_vv + 4.0) * v1 * v2 * inv_eta2
        count = v0.shape[-1]
        blocks = np.empty((count, 4, 3, 3))  # P M P + d e1 e1', per contact
        blocks[:, :, 0, 0] = (mu * mu * m00 + 1.0 / scaling.w_lin**2).T
        blocks[:, :, 0, 1] = blocks[:, :, 1, 0] = (mu * m01).T
        blocks[:, :, 0, 2] = blocks[:, :, 2, 0] = (mu * m02).T
        blocks[:, :, 1, 1] = m11.T
        blocks[:, :, 1, 2] = blocks[:, :, 2, 1] = m12.T
        blocks[:, :, 2, 2] = m22.T
        weighted = (blocks @ self.null_rows.reshape(count, 4, 3, 6)).reshape(count, 12, 6)
        coupling = np.empty((count, 12, 1))  # P M e1, per contact
        coupling[:, 0::3, 0] = (mu * m00).T
        coupling[:, 1::3, 0] = m01.T
        coupling[:, 2::3, 0] = m02.T
        h = np.empty((7, 7, count))
        h[:6, :6] = (self.null_cols @ weighted).transpose(1, 2, 0)
        h[:6, 6] = h[6, :6] = -(self.null_cols @ coupling)[..., 0].T
        h[6, 6] = m00.sum(0)
        return h

    def primal_bound(self, y: np.ndarray, rows: np.ndarray | None = None):
        """t_lo of the forces f = N y (y (k, 6)) and f scaled to be admissible (k, 12),
        for the grasps ``rows`` (default all).

        The residual r = G f of a null-space combination is rounding only; it
        moves each cone slack by at most sqrt(1 + mu^2) ||r|| / sigma_min(G).
        """
        mu = self.mu
        rows = slice(None) if rows is None else rows
        f = (self.null_rows[rows] @ y[:, :, None])[..., 0]
        slack = (mu * f[:, 0::3] - np.sqrt(f[:, 1::3] ** 2 + f[:, 2::3] ** 2)).min(1)
        residual = (self.g_rows[rows] @ f[:, :, None])[..., 0]
        rho = np.sqrt((residual * residual).sum(1)) / self.sigma[rows]
        scale = np.maximum(1.0, f[:, 0::3].max(1) + rho)
        return (slack - np.sqrt(1.0 + mu * mu) * rho) / scale, f / scale[:, None]

    def dual(self, z: np.ndarray, rows: np.ndarray, separating: bool = False):
        """For the grasps ``rows``: the least-squares wrench w (k, 6) of the dual
        iterates z (16, k) (G'w = g: R'R w = G g), its t_hi and separation (k,).

        ``separating``: drop z_lin from g. Then g_n,i + mu ||g_t,i|| =
        -mu (z0_i - ||z_t,i||) < 0 before the projection onto range(G'), which
        moves g by about ||z_lin||: a not-force-closure grasp, whose
        multipliers z_lin tend to 0 (t* = 0 at f = 0, no f_n,i <= 1 active),
        gets its separating wrench iterations earlier than from the full g.
        """
        g = _dual_forces(z, self.mu)
        if separating:
            g[0::3] = -self.mu * z[_C0]
        r = self.r[..., rows]
        gg = (self.g_rows[rows] @ np.ascontiguousarray(g.T)[:, :, None])[..., 0].T
        w = _upper_solve(r, _upper_transposed_solve(r, gg)).T
        g = (w[:, None, :] @ self.g_rows[rows])[:, 0].T  # G'w, (12, k)
        return (np.ascontiguousarray(w), *_dual_bound(g, self.mu))


def _dual_forces(z: np.ndarray, mu: float) -> np.ndarray:
    """g of a dual iterate z (16, K): g_n,i = z_lin,i - mu z0_i, g_t,i = -z_t,i, (12, K).

    A'z + c = 0 says exactly that g lies in range(G') and sum_i z0_i = 1.
    """
    g = np.empty((12, z.shape[-1]))
    g[0::3] = z[_LIN] - mu * z[_C0]
    g[1::3] = -z[_C1]
    g[2::3] = -z[_C2]
    return g


def _dual_bound(g: np.ndarray, mu: float):
    """t_hi and the separation of a wrench, from g = G'w (12, K).

    t_hi = mu + sum_i g_n,i / c(w) (mu where c(w) = 0). The separation is
    max_i (g_n,i + mu ||g_t,i||) / c(w): negative iff w pulls against every
    friction cone (G_i'w in minus the dual cone, strictly), which proves
    that no equilibrium lies inside the cones (not force closure).
    """
    tangent = np.sqrt(g[1::3] ** 2 + g[2::3] ** 2)
    c = np.maximum(np.maximum(tangent, -g[0::3] / mu), 0.0).sum(0)
    positive = c > 0.0
    c = np.where(positive, c, 1.0)
    bound = np.where(positive, np.minimum(mu + g[0::3].sum(0) / c, mu), mu)
    separation = np.where(positive, (g[0::3] + mu * tangent).max(0) / c, np.inf)
    return bound, separation


# ---------------------------------------------------------------- the method


def solve_batch(grasp_matrix: np.ndarray, mu: float, want_margin: bool = True, block: int | None = None) -> BatchResult:
    """Bracket t* of the force-closure SOCP for a batch of grasps.

    Parameters
    ----------
    grasp_matrix : (K, 6, 12) float64
        Normalised grasp matrices (``grasp_matrix.grasp_matrices`` of
        ``grasp_matrix.normalized_positions``).
    mu : float
        Coulomb friction coefficient, > 0.
    want_margin : bool
        True: iterate until the bracket is ``MARGIN_GAP`` mu wide. False: stop
        a grasp as soon as its verdict is decided (t_lo > 0 or t_hi < 0); the
        projected cone axes decide most force-closure grasps without iterating.
    block : int, optional
        Grasps solved together (default ``BLOCK``).

    Returns
    -------
    BatchResult
        Every field has K rows. Unsettled grasps keep the best bounds found.
    """
    g = np.asarray(grasp_matrix, dtype=np.float64)
    block = BLOCK if block is None else block
    with np.errstate(all="ignore"):  # a degenerate grasp's iterates may overflow; it is then not settled
        parts = [_solve_block(g[start : start + block], float(mu), want_margin) for start in range(0, max(g.shape[0], 1), block)]
    if len(parts) == 1:
        return parts[0]
    return BatchResult(*(np.concatenate(column) for column in zip(*(vars(part).values() for part in parts))))


def _solve_block(grasp_matrix: np.ndarray, mu: float, want_margin: bool) -> BatchResult:
    """solve_batch on one block of grasps (small enough for the cache)."""
    count = grasp_matrix.shape[0]
    batch = _Batch(grasp_matrix, mu)
    conditioned = batch.conditioned
    wrench = np.zeros((count, 6))
    t_hi = np.full(count, mu)
    separation = np.full(count, np.inf)
    iterations = np.zeros(count, dtype=np.int64)

    # The cone axes (f_n = 1, f_t = 0) projected onto null(G): y = N' axes.
    y = batch.null[0::3].sum(0)  # (6, K)
    t_lo, forces = batch.primal_bound(np.ascontiguousarray(y.T))
    t_lo = np.where(np.isfinite(t_lo), t_lo, -np.inf)

    def is_settled(lo, hi, apart):
        if want_margin:
            return (apart < -ROUNDING_GUARD) | ((lo > ROUNDING_GUARD) & (hi - lo <= MARGIN_GAP * mu))
        # force closure is t* > mu tol_exact.margin (the stage's threshold), not t* > 0
        return (apart < -ROUNDING_GUARD) | (lo > mu * tol_exact.margin + ROUNDING_GUARD)

    settled = conditioned & is_settled(t_lo, t_hi, separation)
    active = np.flatnonzero(~settled & conditioned)
    if active.size == 0:
        return _result(forces, wrench, t_lo, t_hi, separation, settled, iterations, mu)
    batch.take(active)
    y = y[:, active]

    # Strictly feasible start: max f_n = 1/2, every cone slack >= mu / 4 above t.
    f = batch.forces(y)
    top = f[0::3].max(0)
    x = np.empty((7, active.size))
    x[:6] = y * (0.5 / np.where(top > 0.0, top, 1.0))
    f = batch.forces(x[:6])
    x[6] = (mu * f[0::3] - np.sqrt(f[1::3] ** 2 + f[2::3] ** 2)).min(0) - 0.25 * mu
    s = _slacks(batch, x)
    # Dual start: z_lin = mu / 4, z_soc = (1/4, 0, 0): A'z + c = 0 with wrench 0.
    z = np.zeros((16, active.size))
    z[_LIN] = mu / 4
    z[_C0] = 0.25

    for iteration in range(1, MAX_ITERATIONS + 1):
        scaling = _Scaling(s, z)
        lam = scaling.apply(z)
        gap = (lam * lam).sum(0) / 8.0
        low = _cholesky(batch.newton_matrix(scaling))

        def newton(q):
            """dx and the scaled directions (ds~, dz~) for the complementarity right-hand side q.

            The iterates stay primal and dual feasible (up to rounding), so
            A dx + ds = 0, A'dz = 0, ds~ + dz~ = q:  (B'B) dx = -B'q,
            dz~ = B dx + q, ds~ = q - dz~ with B = W^-1 A (W symmetric).
            """
            dx = _cholesky_solve(low, -batch.constraint_map_transposed(scaling.apply_inverse(q)))
            dz = scaling.apply_inverse(batch.constraint_map(dx)) + q
            return dx, q - dz, dz

        # Predictor (affine scaling): lam o (ds~ + dz~) = -lam o lam.
        _, ds_a, dz_a = newton(-lam)
        alpha = np.minimum(1.0, _max_step(lam, ds_a, dz_a))
        sigma = (1.0 - alpha) ** 3
        # Corrector: lam o (ds~ + dz~) = -lam o lam - ds_a o dz_a + sigma gap e.
        target = -_jordan(ds_a, dz_a)
        target[_LIN] += sigma * gap
        target[_C0] += sigma * gap
        dx, ds_t, dz_t = newton(_jordan_divide(lam, target) - lam)
        alpha = np.minimum(1.0, STEP_FRACTION * _max_step(lam, ds_t, dz_t))
        x = x + alpha * dx
        s = s + alpha * scaling.apply(ds_t)
        z = z + alpha * scaling.apply_inverse(dz_t)

        # Bounds of the new iterate; keep the best. Both are first estimated
        # (the iterate's own t, which stays below every cone slack while the
        # iterate is feasible; t_hi on z's own g, exactly G'w only for an
        # exactly feasible z) and evaluated properly only where they may
        # settle the grasp. Grasps settled but not yet compacted away keep
        # their results, so that a grasp's result does not depend on its block.
        pending = ~settled[active]
        t_now = x[6]
        if want_margin:
            hi = np.minimum(_dual_bound(_dual_forces(z, mu), mu)[0], t_hi[active])
            rows = np.flatnonzero(pending & (t_now > ROUNDING_GUARD) & (hi - t_now <= MARGIN_GAP * mu))
        else:  # the forces' own slacks often clear 0 an iteration before t does
            rows = np.flatnonzero(pending)
        if rows.size:
            lo, f_scaled = batch.primal_bound(np.ascontiguousarray(x[:6, rows].T), rows)
            where = active[rows]
            better = lo > t_lo[where]
            t_lo[where[better]] = lo[better]
            forces[where[better]] = f_scaled[better]
        if want_margin:
            lo = t_lo[active]
            rows = np.flatnonzero(pending & (lo > ROUNDING_GUARD) & (hi - lo <= MARGIN_GAP * mu))
            if rows.size:
                w, hi, _ = batch.dual(z[:, rows], rows)
                where = active[rows]
                better = hi < t_hi[where]
                t_hi[where[better]] = hi[better]
                wrench[where[better]] = w[better]
        # A separating wrench is worth trying while t is negative, from the
        # second iterate on or once the multipliers of f_n <= 1 (which perturb
        # it) are small against the cones'.
        tangent = np.sqrt(z[_C1] ** 2 + z[_C2] ** 2)
        small = z[_LIN].max(0) < mu * (z[_C0] - tangent).min(0)
        rows = np.flatnonzero(pending & (t_now <= 0.0) & (small | (iteration > 1)))
        if rows.size:
            w, hi, apart = batch.dual(z[:, rows], rows, separating=True)
            where = active[rows]
            better = apart < np.minimum(separation[where], -ROUNDING_GUARD)  # a proof: its wrench is kept
            separation[where[better]] = apart[better]
            wrench[where[better]] = w[better]
            t_hi[where[better]] = np.maximum(hi[better], 0.0)
        iterations[active[pending]] = iteration

        done = is_settled(t_lo[active], t_hi[active], separation[active])
        settled[active] = done
        healthy = np.isfinite(alpha) & np.isfinite(x).all(0) & np.isfinite(z).all(0) & (gap > 0.0)
        keep = ~done & healthy
        if not keep.any():
            break
        if np.count_nonzero(keep) < 0.9 * keep.size or iteration % 4 == 0:  # compact when it pays
            active = active[keep]
            batch.take(keep)
            x, s, z = x[:, keep], s[:, keep], z[:, keep]

    return _result(forces, wrench, t_lo, t_hi, separation, settled, iterations, mu)


def _slacks(batch: _Batch, x: np.ndarray) -> np.ndarray:
    """s = h - A x, (16, K)."""
    s = -batch.constraint_map(x)
    s[_LIN] += 1.0
    return s


def _result(forces, wrench, t_lo, t_hi, separation, settled, iterations, mu) -> BatchResult:
    margin = np.where(separation < 0.0, 0.0, np.clip(0.5 * (t_lo + t_hi) / mu, 0.0, 1.0))
    return BatchResult(
        forces, wrench, t_lo, t_hi, separation, settled, margin, iterations
    )
