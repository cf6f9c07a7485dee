"""A primal certificate for test oracles: is a grasp *proved* force closure?

/work/notes/certificates.md, in plain numpy on top of a Clarabel solve: the
forces f of a fresh solve (iterative refinement on), the residual r = G f
with its rounding bound, sigma_lo from the SVD less its backward error, rho
= ||r|| / sigma_lo, and

    t_lo = (min_i s_i - sqrt(1 + mu^2) rho - rounding) / max(1, max_i f_n,i + rho)

with s_i = mu f_n,i - ||f_t,i||. t_lo > 0 proves force closure. Tests use it
to tell a filter rejection of a force-closure grasp from a wrong exact
verdict (issue 9: Clarabel reports margin 1 on grasps with sigma_min /
sigma_max ~ 1e-9, whose residual can move every slack).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import sparse

from graspscan.closure import MarginSolver, grasp_matrices, normalized_positions
from graspscan.validation import check_grasps

EPS = np.finfo(np.float64).eps


def certified_margins(points, normals, mu: float) -> np.ndarray:
    """(K,) t_lo / mu of the primal certificate of each grasp; > 0 proves force closure."""
    p, n, single = check_grasps(points, normals)
    g = grasp_matrices(normalized_positions(p), n)
    solver = MarginSolver(mu)
    out = np.empty(len(g))
    gamma = 12 * EPS / (1 - 12 * EPS)
    for k, gk in enumerate(g):
        singular = np.linalg.svd(gk, compute_uv=False)
        sigma_lo = singular[-1] - 16 * EPS * singular[0]
        if sigma_lo <= 0.0:
            out[k] = -1.0
            continue
        solution = solver._new_solver(sparse.csc_matrix(solver._constraint_matrix(gk)), fast=False).solve()
        f = np.array(solution.x[:12])
        residual = np.linalg.norm(gk @ f) + gamma * np.linalg.norm(np.abs(gk) @ np.abs(f))
        rho = residual / sigma_lo
        forces = f.reshape(4, 3)
        slack = mu * forces[:, 0] - np.linalg.norm(forces[:, 1:], axis=1)
        rounding = 8 * EPS * (1 + mu) * np.abs(forces).max()
        t_lo = (slack.min() - math.sqrt(1 + mu * mu) * rho - rounding) / max(1.0, forces[:, 0].max() + rho)
        out[k] = t_lo / mu
    return out[0] if single else out
