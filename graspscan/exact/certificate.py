r"""Proofs of force-closure verdicts, checked in floating point with explicit rounding margins.

Notation (``grasp_matrix``): q_i the normalised contact positions, F_i = [n_i u_i v_i]
the contact frames, G = [G_1 .. G_4] (6 x 12) with G_i = [F_i ; [q_i]x F_i], forces
f = (f_1 .. f_4), f_i = (f_n,i, f_u,i, f_v,i) in contact frames, and

    t* = max t  s.t.  G f = 0,  f_n,i <= 1,  s_i(f) = mu f_n,i - ||f_t,i|| >= t   (i = 1..4)

the design.md program (margin t*/mu, 0 <= t* <= mu).

What is proved about what
-------------------------
Everything is proved about the EXACT grasp: the float64 positions as given, the exact unit
normals n_i/|n_i| of the float64 normals as given, mu as the float64 given, positions centred
on c and scaled by s, where c and s are the float64 centroid and size that
``normalized_positions`` computes (any c and s > 0 give the same t* and the same force
closure: the similarity multiplies G on the left by an invertible matrix), and exact
orthonormal frames F*_i whose first column is the exact normal. Call its matrix G*. What is
computed is G~ = fl(G*) (``grasp_matrices`` in float64). u = 2^-53 is the unit roundoff,
gamma_k = k u / (1 - k u). Underflow and overflow are assumed absent (O(1) normalised data).

graspscan's definition (tolerances in ``constants.tol_exact``): a grasp is force closure iff
sigma_min(G*) > tol_exact.rank and t* > tau = fl(mu tol_exact.margin). (sigma_max(G*) lies in [2, 4.5] for
every normalised grasp, since G G' = sum_i [[I, Q_i'], [Q_i, Q_i Q_i']] with Q_i = [q_i]x,
|q_i| <= 1: an absolute threshold on sigma_min is a relative one up to a factor 2.25.)
A verdict is written only with a proof; with neither proof the grasp is undecided.

1. Model error ||G~ - G*||_2 <= eps_G (``model_error``)
   Frames: with M_i = F~_i'F~_i - I, F~_i = Q H its polar decomposition has
   ||F~_i - Q|| = ||H - I|| <= ||H^2 - I|| = ||M_i||; the minimal rotation R taking Q e_1
   to the exact normal n*_i has ||R - I|| = ||Q e_1 - n*_i|| <= ||M_i|| + ||n~_i - n*_i||, so
   F*_i = R Q satisfies ||F~_i - F*_i|| <= e_F,i = 2 ||M_i|| + ||n~_i - n*_i||. Here ||M_i|| <=
   ||fl(M_i)||_F + 3 gamma_4 (each entry a 3-term dot product minus 1), and ||n~_i - n*_i|| <=
   3.5 u per normalisation n / |n| (a sum of 3 squares, a square root, a division;
   ``validation.check_grasps``), <= 10.5 u if a caller normalised once more; 12 u is used.
   Positions: q~ = fl(fl(p - c) / s) is within gamma_2 |q| of q, componentwise.
   Torques: fl(a x b) is within gamma_2 |a||b| per component (each is ab - cd), so
   ||fl([q~]x F~) - [q~]x F~||_2 <= 3 gamma_2 |q~| ||F~||, and
   [q~]x F~ - [q]x F* = [q~ - q]x F~ + [q]x (F~ - F*).
   Hence ||G~_i - G*_i|| <= e_F,i + |q| e_F,i + gamma_2 |q| ||F~_i|| + 3 gamma_2 |q| ||F~_i||,
   ||F~_i|| <= 1 + ||M_i||, and eps_G = sqrt(sum_i ||G~_i - G*_i||^2). The bound is doubled
   to cover the O(u^2) terms and the rounding in evaluating it (it is ~1e-14 either way).

2. sigma_min(G*) from below (``sigma_bounds``)
   A = fl(G~ G~') is within gamma_12 |G~||G~|' of G~G~', whose 2-norm is <= gamma_12 ||G~||_F^2.
   For a float c, if the float Cholesky factorisation of B = fl(A - c I) (6 x 6, any order
   of the inner products) runs to completion, then R'R = B + dB with ||dB||_2 <=
   gamma_7/(1 - gamma_7) tr(B) (Demmel; Higham, Accuracy and Stability, Thm 10.3), so
   lambda_min(B) >= -||dB||; fl(A - cI) moves each diagonal entry by <= u |B_ii|/(1-u).
   Together:
       lambda_min(G~G~') >= c - gamma_7/(1-gamma_7) tr(B) - u/(1-u) max|B_ii| - gamma_12 ||G~||_F^2,
   sigma_lo = sqrt of that (times 1 - 2u), and by Weyl sigma_min(G*) >= sigma_lo - eps_G.
   c is the computed lambda_min(A) less a thousandth of it and less 64 u tr(A): the
   factorisation then completes unless lambda_min is within rounding of zero.
   From above (to PROVE rank deficiency, sigma_min(G*) <= tol_exact.rank): sigma_min(G~) <=
   ||G~' y|| / ||y|| for any y (y: the computed eigenvector of lambda_min(A)), with
   ||G~' y|| <= ||fl(G~' y)|| + gamma_6 ||G~||_F ||y||, and sigma_min(G*) <= that + eps_G.

3. The primal proof: forces f (12 float64), proves t* >= t_lo (``primal_lower_bounds``)
   r* = G* f satisfies ||r*|| <= R = ||fl(G~ f)|| + gamma_12 ||G~||_F ||f|| + eps_G ||f||.
   With sigma = sigma_min(G*) >= sigma_lo* > 0, f* = f - G*^+ r* is an exact equilibrium
   (G* f* = 0) with ||f* - f|| <= rho = R / sigma_lo*. The slack s_i is Lipschitz:
   |s_i(f*) - s_i(f)| <= mu |d_n,i| + ||d_t,i|| <= sqrt(1 + mu^2) ||d_i|| <= sqrt(1 + mu^2) rho.
   The slack computed in float is within 4 u (mu |f_n,i| + ||f_t,i||) of s_i(f). And
   f_n,i* <= f_n,i + rho; slacks are positively homogeneous, so f*/S with
   S = max(1, max_i f_n,i + rho) is feasible for the program, and
       t* >= t_lo = (min_i [fl(s_i) - 4u(mu |f_n,i| + ||f_t,i||)] - sqrt(1 + mu^2) rho) / S,
   rounded down by 4 u |t_lo|. t_lo > 0 means f* lies strictly inside all four cones.
   FORCE CLOSURE is proved iff sigma_lo* > tol_exact.rank and t_lo > tau: then rank(G*) = 6 and the
   grasp has a strictly internal equilibrium, so every wrench is resisted.

4. The dual proof: a wrench w (6 float64), proves t* <= t_hi (``dual_upper_bounds``)
   The Lagrangian of the program with multipliers w (G f = 0), lambda_i >= 0 (f_n,i <= 1) and
   z_i = (z0_i, z_t,i) in the (self-dual) second-order cone (the cone rows) is
       t + w'G f + sum_i lambda_i (1 - f_n,i) + sum_i [z0_i (mu f_n,i - t) + z_t,i . f_t,i].
   Its supremum over (f, t) is finite iff sum_i z0_i = 1, lambda_i = g_n,i + mu z0_i and
   z_t,i = -g_t,i, where g = G*'w; its value is then sum_i lambda_i = mu + sum_i g_n,i.
   Such z0 exist iff c(w) = sum_i max(||g_t,i||, -g_n,i / mu) <= 1, and c is positively
   homogeneous, so for any w with c(w) > 0 weak duality gives (w/c(w) is dual feasible)
       t* <= t_hi = mu + (sum_i g_n,i) / c(w),
   and t* <= mu always (w = 0). Rank plays no part. With g~ = fl(G~'w), each contact's
   3-vector is within d_i = (||G~_i - G*_i|| + gamma_6 ||G~_i||_F) ||w|| of g*_i, c's terms
   are max(1, 1/mu)-Lipschitz, so c(w) and sum g_n,i are bracketed, and the bracket's worst
   end of mu + N / C (plus 4 u of rounding) is t_hi.
   NOT FORCE CLOSURE is proved iff t_hi <= tau, or sigma_min(G*) <= tol_exact.rank is proved
   (section 2), or the filter rejected the grasp (its reasons are proofs of t* <= 0).

A margin written by graspscan is t_lo / mu: a proved lower bound, with the true margin in
[t_lo/mu, t_hi/mu] (the gap is Clarabel's duality gap, about 1e-8 at its default tolerances).
"""

from __future__ import annotations

import numpy as np

from .grasp_matrix import contact_frames, grasp_matrices, normalized_positions

U = np.finfo(np.float64).eps / 2  # unit roundoff 2^-53


def gamma(k: int) -> float:
    """Higham's gamma_k = k u / (1 - k u)."""
    return k * U / (1.0 - k * U)


def model_error(positions: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Per-contact bounds on ||G~_i - G*_i||_2 (section 1 of the module docstring).

    Parameters
    ----------
    positions : (K, 4, 3) float64
        Normalised positions (``normalized_positions``).
    frames : (K, 4, 3, 3) float64
        ``contact_frames`` of the unit normals.

    Returns
    -------
    (K, 4) float64
    """
    defect = np.swapaxes(frames, -1, -2) @ frames - np.eye(3)  # (K, 4, 3, 3)
    orth = np.sqrt(np.sum(defect * defect, axis=(-1, -2))) * (1 + gamma(9)) + 3 * gamma(4)
    frame_error = 2.0 * orth + 12.0 * U
    size = np.linalg.norm(positions, axis=-1) * (1 + gamma(8))  # bounds |q~| and |q|
    error = frame_error * (1.0 + size) + 4.0 * gamma(2) * size * (1.0 + orth)
    return 2.0 * error


def _cholesky_completes(b: np.ndarray) -> np.ndarray:
    """Whether the float Cholesky factorisation of each symmetric 6 x 6 ``b`` runs to completion.

    The textbook column algorithm (Higham, Algorithm 10.2), vectorised over
    the batch: plain numpy, so the rounding analysis of Thm 10.3 applies.

    Parameters
    ----------
    b : (K, 6, 6) float64

    Returns
    -------
    (K,) bool
    """
    count, size = b.shape[0], b.shape[1]
    factor = np.zeros_like(b)
    completes = np.ones(count, dtype=bool)
    for j in range(size):
        pivot = b[:, j, j] - np.sum(factor[:, j, :j] ** 2, axis=-1)
        completes &= pivot > 0.0
        root = np.sqrt(np.where(pivot > 0.0, pivot, 1.0))
        factor[:, j, j] = root
        if j + 1 < size:
            below = b[:, j + 1 :, j] - np.sum(factor[:, j + 1 :, :j] * factor[:, j : j + 1, :j], axis=-1)
            factor[:, j + 1 :, j] = below / root[:, None]
    return completes


def sigma_lower_bounds(grasp_matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigorous lower bounds on sigma_min of float grasp matrices (section 2).

    Parameters
    ----------
    grasp_matrix : (K, 6, 12) float64
        G~, as computed.

    Returns
    -------
    sigma_lo : (K,) float64
        sigma_min(G~) >= sigma_lo >= 0.
    gram : (K, 6, 6) float64
        fl(G~ G~'), for reuse.
    """
    gram = grasp_matrix @ np.swapaxes(grasp_matrix, -1, -2)
    frobenius2 = np.sum(grasp_matrix * grasp_matrix, axis=(-1, -2)) * (1 + gamma(80))
    trace = np.trace(gram, axis1=-2, axis2=-1)
    smallest = np.linalg.eigvalsh(gram)[:, 0]
    shift = smallest - 1e-3 * np.abs(smallest) - 64 * U * trace
    shifted = gram - shift[:, None, None] * np.eye(6)
    diagonal = np.diagonal(shifted, axis1=-2, axis2=-1)
    bound = (
        shift
        - gamma(7) / (1 - gamma(7)) * np.abs(np.sum(diagonal, axis=-1)) * (1 + gamma(6))
        - U / (1 - U) * np.abs(diagonal).max(axis=-1)
        - gamma(12) * frobenius2
    )
    lambda_lo = np.where(_cholesky_completes(shifted), bound, 0.0)
    # shift can be below the true lambda_min by design; a negative bound proves nothing
    return np.sqrt(np.maximum(lambda_lo, 0.0)) * (1 - 2 * U), gram


def sigma_upper_bounds(grasp_matrix: np.ndarray, gram: np.ndarray) -> np.ndarray:
    """Rigorous upper bounds on sigma_min of float grasp matrices (section 2).

    Parameters
    ----------
    grasp_matrix : (K, 6, 12) float64
    gram : (K, 6, 6) float64
        ``fl(G~ G~')`` (only used to find a good test vector).

    Returns
    -------
    (K,) float64
    """
    _, vectors = np.linalg.eigh(gram)
    y = vectors[:, :, 0]  # (K, 6)
    image = (np.swapaxes(grasp_matrix, -1, -2) @ y[:, :, None])[:, :, 0]  # G~'y, (K, 12)
    frobenius = np.sqrt(np.sum(grasp_matrix * grasp_matrix, axis=(-1, -2))) * (1 + gamma(80))
    length = np.linalg.norm(y, axis=-1)
    upper = np.linalg.norm(image, axis=-1) * (1 + gamma(8)) + gamma(6) * frobenius * length * (1 + gamma(8))
    return upper / (length * (1 - gamma(8)))


def polished_forces(grasp_matrix: np.ndarray, gram: np.ndarray, forces: np.ndarray, steps: int = 1) -> np.ndarray:
    """Forces moved onto the null space of G~ (steps of f <- f - G'(GG')^-1 G f; one is enough).

    Cheap, and it takes a solver's equilibrium residual (~1e-9) down to
    rounding, so the primal proof loses almost nothing to ``rho``.

    Parameters
    ----------
    grasp_matrix : (K, 6, 12) float64
    gram : (K, 6, 6) float64
        fl(G~ G~'), nonsingular.
    forces : (K, 12) float64

    Returns
    -------
    (K, 12) float64
    """
    for _ in range(steps):
        residual = (grasp_matrix @ forces[:, :, None])[:, :, 0]
        step = np.linalg.solve(gram, residual[:, :, None])
        forces = forces - (np.swapaxes(grasp_matrix, -1, -2) @ step)[:, :, 0]
    return forces


def primal_lower_bounds(
    grasp_matrix: np.ndarray, errors: np.ndarray, sigma_lo: np.ndarray, forces: np.ndarray, mu: float
) -> np.ndarray:
    """t_lo <= t* proved by the forces (section 3).

    Parameters
    ----------
    grasp_matrix : (K, 6, 12) float64
        G~.
    errors : (K, 4) float64
        ``model_error``.
    sigma_lo : (K,) float64
        Lower bounds on sigma_min(G~) (``sigma_lower_bounds``).
    forces : (K, 12) float64
        Candidate equilibrium forces in contact frames.
    mu : float

    Returns
    -------
    (K,) float64
        -inf where nothing is proved (sigma_min(G*) not bounded away from 0,
        or non-finite forces).
    """
    eps_g = np.sqrt(np.sum(errors * errors, axis=-1)) * (1 + gamma(4))
    sigma = sigma_lo - eps_g
    frobenius = np.sqrt(np.sum(grasp_matrix * grasp_matrix, axis=(-1, -2))) * (1 + gamma(80))
    size = np.linalg.norm(forces, axis=-1) * (1 + gamma(13))
    residual = np.linalg.norm((grasp_matrix @ forces[:, :, None])[:, :, 0], axis=-1) * (1 + gamma(4))
    reach = residual + gamma(12) * frobenius * size * (1 + gamma(4)) + eps_g * size * (1 + gamma(4))
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(sigma > 0.0, reach / sigma * (1 + gamma(2)), np.inf)
    per_contact = forces.reshape(-1, 4, 3)
    normal, tangent = per_contact[..., 0], np.linalg.norm(per_contact[..., 1:], axis=-1)
    slack = mu * normal - tangent - 4 * U * (mu * np.abs(normal) + tangent) * (1 + gamma(2))
    lipschitz = np.sqrt(1.0 + mu * mu) * (1 + gamma(4))
    with np.errstate(invalid="ignore"):
        lowest = slack.min(axis=-1) - lipschitz * rho * (1 + U)
        scale = np.maximum(1.0, (normal.max(axis=-1) + rho) * (1 + U))
        t_lo = lowest / scale
        t_lo = t_lo - 4 * U * np.abs(t_lo)
    return np.where(np.isfinite(t_lo), t_lo, -np.inf)


def dual_upper_bounds(grasp_matrix: np.ndarray, errors: np.ndarray, wrenches: np.ndarray, mu: float) -> np.ndarray:
    """t* <= t_hi proved by the wrenches (section 4).

    Parameters
    ----------
    grasp_matrix : (K, 6, 12) float64
        G~.
    errors : (K, 4) float64
        ``model_error``.
    wrenches : (K, 6) float64
        Candidate dual wrenches (any scale).
    mu : float

    Returns
    -------
    (K,) float64
        In (-inf, mu]; mu where the wrench proves nothing better.
    """
    g = (np.swapaxes(grasp_matrix, -1, -2) @ wrenches[:, :, None])[:, :, 0].reshape(-1, 4, 3)
    blocks = grasp_matrix.reshape(-1, 6, 4, 3)
    block_norm = np.sqrt(np.sum(blocks * blocks, axis=(1, 3))) * (1 + gamma(20))  # (K, 4)
    length = np.linalg.norm(wrenches, axis=-1) * (1 + gamma(8))
    moved = (errors + gamma(6) * block_norm) * length[:, None] * (1 + gamma(4))  # (K, 4)
    g_n, g_t = g[..., 0], np.linalg.norm(g[..., 1:], axis=-1)
    lipschitz = max(1.0, 1.0 / mu) * (1 + gamma(2))
    terms = np.maximum(g_t, -g_n / mu)
    rounding = 4 * U * (np.abs(g_t) + np.abs(g_n / mu))
    spread = np.sum(lipschitz * moved + rounding, axis=-1) * (1 + gamma(4))
    c = np.sum(terms, axis=-1)
    c_lo, c_hi = c - gamma(3) * np.abs(c) - spread, c + gamma(3) * np.abs(c) + spread
    n = np.sum(g_n, axis=-1)
    n_hi = n + gamma(3) * np.sum(np.abs(g_n), axis=-1) + np.sum(moved, axis=-1) * (1 + gamma(4))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(n_hi > 0.0, n_hi / c_lo, n_hi / c_hi)
        t_hi = mu + ratio
        t_hi = t_hi + 4 * U * (mu + np.abs(ratio))
        usable = (c_lo > 0.0) & np.isfinite(t_hi)
    return np.where(usable, np.minimum(t_hi, mu), mu)


def verify_certificates(points, normals, mu: float, forces) -> np.ndarray:
    """Check force-closure proofs, independently of how the forces were found.

    Plain numpy: builds G~ of each grasp, bounds its distance to the exact
    grasp's matrix, bounds sigma_min from below, and checks that the forces
    prove sigma_min(G*) > tol_exact.rank and t* > fl(mu tol_exact.margin) (module
    docstring, sections 1 to 3).

    Parameters
    ----------
    points : (K, 4, 3) or (4, 3) float
        Contact positions.
    normals : (K, 4, 3) or (4, 3) float
        Inward contact normals (any positive length).
    mu : float
        Coulomb friction coefficient, > 0.
    forces : (K, 12) or (12,) float
        Forces in contact frames (``contact_frames``), normal component
        first, contact by contact.

    Returns
    -------
    (K,) bool, or 0-d for one grasp
        True where the forces prove force closure.
    """
    from ..constants import tol_exact
    from ..validation import check_mu

    mu = check_mu(mu)
    ranked, t_lo = proved_bounds(points, normals, mu, forces)
    ok = ranked & (t_lo > mu * tol_exact.margin)
    return ok[0] if np.ndim(points) == 2 else ok


def proved_bounds(points, normals, mu: float, forces) -> tuple[np.ndarray, np.ndarray]:
    """What each proof proves (sections 1 to 3): whether sigma_min(G*) > tol_exact.rank, and t_lo <= t*.

    ``verify_certificates`` is true where both hold and t_lo > fl(mu
    tol_exact.margin); t_lo / mu is then a proved lower bound on the margin,
    the most a file may record for the row.

    Parameters
    ----------
    points, normals : (K, 4, 3) or (4, 3) float
    mu : float
    forces : (K, 12) or (12,) float

    Returns
    -------
    ranked : (K,) bool
        Rank 6 is proved.
    t_lo : (K,) float64
        The proved lower bound on t* (-inf where the forces are not finite
        or nothing is proved).
    """
    from ..constants import tol_exact
    from ..errors import InvalidInputError
    from ..validation import check_grasps, check_mu

    mu = check_mu(mu)
    p, n, single = check_grasps(points, normals)
    f = np.asarray(forces, dtype=np.float64).reshape(-1, 12) if np.ndim(forces) >= 1 else None
    if f is None or f.shape != (p.shape[0], 12) or (single and np.ndim(forces) != 1):
        raise InvalidInputError(f"forces must have shape ({p.shape[0]}, 12), got {np.shape(forces)}")
    ranked = np.zeros(p.shape[0], dtype=bool)
    t_lo = np.full(p.shape[0], -np.inf)
    finite = np.isfinite(f).all(axis=-1)
    if finite.any():
        positions = normalized_positions(p[finite])
        frames = contact_frames(n[finite])
        g = grasp_matrices(positions, n[finite], frames)
        errors = model_error(positions, frames)
        sigma_lo, _ = sigma_lower_bounds(g)
        eps_g = np.sqrt(np.sum(errors * errors, axis=-1)) * (1 + gamma(4))
        t_lo[finite] = primal_lower_bounds(g, errors, sigma_lo, f[finite], mu)
        ranked[finite] = sigma_lo - eps_g > tol_exact.rank
    return ranked, t_lo
