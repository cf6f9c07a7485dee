"""The exact force-closure test: a second-order cone program solved by Clarabel.

For a grasp with contacts p_i and inward unit normals n_i, forces are written
in each contact's frame (n_i, u_i, v_i): f_i = f_n,i n_i + f_u,i u_i + f_v,i v_i.
With positions centred on the contacts' centroid and scaled to unit size, the
grasp matrix G (6 x 12) maps the twelve force components to the net wrench.
design.md defines the margin as t*/mu of

    maximize t  subject to  G f = 0,  f_n,i <= 1,  ||(f_u,i, f_v,i)|| <= mu f_n,i - t

on the true quadratic Coulomb cone (no linearization). The grasp is force
closure iff rank(G) = 6 and the margin exceeds ``tol.margin``: a positive t
means an equilibrium with every force strictly inside its cone (a non-marginal
equilibrium, the same criterion as Han et al.'s LMI test in paper §7.1).

Clarabel's standard form is  min q'x  s.t.  b - A x in K.  With x = (f, t):

    rows 0-5    zero cone        G f = 0
    rows 6-9    nonnegative      1 - f_n,i >= 0
    rows 10-21  four SOC(3)      (mu f_n,i - t, f_u,i, f_v,i) in SOC

Only the G block changes from grasp to grasp, so one solver is built per batch
and updated in place (Clarabel's data-update API); the per-grasp cost is the
solve itself.
"""

from __future__ import annotations

import clarabel
import numpy as np
from scipy import sparse

from .constants import tol
from .errors import SolverError
from .validation import check_grasps, check_mu

_N_EQ, _N_BOUND, _N_SOC_ROWS = 6, 4, 12
_N_VARS = 13  # 12 force components and t
_T = 12  # index of t in x

_ACCEPTED = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}


def contact_frames(normals: np.ndarray) -> np.ndarray:
    """Orthonormal contact frames.

    Parameters
    ----------
    normals : (..., 3) float
        Unit inward normals.

    Returns
    -------
    frames : (..., 3, 3) float
        ``frames[..., :, 0]`` is the normal, columns 1 and 2 two unit
        tangents, right-handed.
    """
    # Cross with the coordinate axis least aligned with the normal.
    helper = np.zeros_like(normals)
    axis = np.argmin(np.abs(normals), axis=-1)
    np.put_along_axis(helper, axis[..., None], 1.0, axis=-1)
    u = np.cross(normals, helper)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(normals, u)
    return np.stack([normals, u, v], axis=-1)


def normalized_positions(points: np.ndarray) -> np.ndarray:
    """Contacts centred on their centroid and scaled to unit size.

    Parameters
    ----------
    points : (K, 4, 3) float

    Returns
    -------
    (K, 4, 3) float
        The largest distance from the centroid is 1 (0 when all four
        contacts coincide).
    """
    centred = points - points.mean(axis=1, keepdims=True)
    size = np.linalg.norm(centred, axis=-1).max(axis=1)
    size = np.where(size > 0.0, size, 1.0)
    return centred / size[:, None, None]


def grasp_matrices(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Grasp matrices with forces in contact frames.

    Parameters
    ----------
    points : (K, 4, 3) float
        Contact positions (normalised by ``normalized_positions``).
    normals : (K, 4, 3) float
        Unit inward normals.

    Returns
    -------
    G : (K, 6, 12) float
        Column 3 i + j is the wrench (force; torque p_i x force) of a unit
        force along frame axis j (normal, tangent u, tangent v) of contact i.
    """
    frames = contact_frames(normals)  # (K, 4, 3 xyz, 3 axes)
    directions = np.swapaxes(frames, -1, -2)  # (K, 4, 3 axes, 3 xyz)
    torques = np.cross(points[:, :, None, :], directions)  # (K, 4, 3 axes, 3 xyz)
    count = points.shape[0]
    forces = directions.reshape(count, 12, 3)
    return np.concatenate([forces, torques.reshape(count, 12, 3)], axis=-1).transpose(0, 2, 1)


def full_rank(grasp_matrix: np.ndarray) -> np.ndarray:
    """rank(G) = 6 for each grasp.

    Parameters
    ----------
    grasp_matrix : (K, 6, 12) float

    Returns
    -------
    (K,) bool
    """
    singular = np.linalg.svd(grasp_matrix, compute_uv=False)  # (K, 6), descending
    return singular[:, -1] > tol.rank * singular[:, 0]


class MarginSolver:
    """One Clarabel solver for the design.md SOCP, reused across grasps.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient, > 0.
    """

    def __init__(self, mu: float):
        self.mu = check_mu(mu)
        pattern = self._constraint_matrix(np.ones((6, 12)))
        self._csc = sparse.csc_matrix(pattern)
        # Where each G entry lands in the CSC value array: CSC stores the
        # pattern column by column, rows ascending, so number the nonzeros
        # of the dense pattern in that order.
        order = np.zeros(pattern.shape, dtype=np.int64)
        order.T[pattern.T != 0] = np.arange(np.count_nonzero(pattern))
        self._g_slots = order[:_N_EQ, :12]
        self._values = self._csc.data.copy()
        self._b = np.zeros(_N_EQ + _N_BOUND + _N_SOC_ROWS)
        self._b[_N_EQ : _N_EQ + _N_BOUND] = 1.0
        self._q = np.zeros(_N_VARS)
        self._q[_T] = -1.0
        self._cones = [clarabel.ZeroConeT(_N_EQ), clarabel.NonnegativeConeT(_N_BOUND)] + [
            clarabel.SecondOrderConeT(3) for _ in range(4)
        ]
        self._solver = self._new_solver(self._csc, fast=True)

    def _constraint_matrix(self, grasp_matrix: np.ndarray) -> np.ndarray:
        """The dense A (22 x 13) of Clarabel's form for one G (6 x 12)."""
        a = np.zeros((_N_EQ + _N_BOUND + _N_SOC_ROWS, _N_VARS))
        a[:_N_EQ, :12] = grasp_matrix
        for i in range(4):
            normal, tangent_u, tangent_v = 3 * i, 3 * i + 1, 3 * i + 2
            a[_N_EQ + i, normal] = 1.0  # s = 1 - f_n >= 0
            row = _N_EQ + _N_BOUND + 3 * i
            a[row, normal] = -self.mu  # s0 = mu f_n - t
            a[row, _T] = 1.0
            a[row + 1, tangent_u] = -1.0  # s1 = f_u
            a[row + 2, tangent_v] = -1.0  # s2 = f_v
        return a

    def _new_solver(self, a: sparse.csc_matrix, fast: bool) -> clarabel.DefaultSolver:
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # both needed for in-place data updates
        settings.input_sparse_dropzeros = False
        # Iterative refinement costs a quarter of the solve time on this
        # 22 x 13 problem and changes t* by < 1e-10; the retry path keeps it.
        settings.iterative_refinement_enable = not fast
        return clarabel.DefaultSolver(sparse.csc_matrix((_N_VARS, _N_VARS)), self._q, a, self._b, self._cones, settings)

    def solve(self, grasp_matrix: np.ndarray) -> np.ndarray:
        """Optimal t*/mu for each grasp matrix.

        Parameters
        ----------
        grasp_matrix : (K, 6, 12) float

        Returns
        -------
        (K,) float64 in [0, 1]
        """
        values = np.broadcast_to(self._values, (grasp_matrix.shape[0], self._values.size)).copy()
        values[:, self._g_slots] = grasp_matrix
        t = np.empty(grasp_matrix.shape[0])
        solver = self._solver
        for k in range(grasp_matrix.shape[0]):
            solver.update(A=values[k])
            solution = solver.solve()
            if solution.status not in _ACCEPTED:
                solution = self._retry(grasp_matrix[k])
            t[k] = solution.x[_T]
        return np.clip(t / self.mu, 0.0, 1.0)

    def _retry(self, grasp_matrix: np.ndarray):
        """Solve one grasp on a fresh solver with iterative refinement."""
        a = sparse.csc_matrix(self._constraint_matrix(grasp_matrix))
        solution = self._new_solver(a, fast=False).solve()
        if solution.status not in _ACCEPTED:
            raise SolverError(f"Clarabel could not solve a force-closure SOCP (status {solution.status})")
        return solution


def margins_of(points: np.ndarray, normals: np.ndarray, solver: MarginSolver) -> np.ndarray:
    """Margins of validated grasps with a given solver (the pipeline's entry).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Validated: finite, unit normals.
    solver : MarginSolver

    Returns
    -------
    (K,) float64
        t*/mu in [0, 1]; exactly 0 where rank(G) < 6.
    """
    grasp_matrix = grasp_matrices(normalized_positions(points), normals)
    margin = np.zeros(points.shape[0])
    spanning = full_rank(grasp_matrix)
    if spanning.any():
        margin[spanning] = solver.solve(grasp_matrix[spanning])
    return margin


def force_closure_margin(points, normals, mu: float) -> np.ndarray:
    """Exact force-closure margin of four-finger grasps.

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
    margin : (K,) float64, or a 0-d array for one (4, 3) grasp
        t*/mu of the design.md SOCP, in [0, 1]; 0 where rank(G) < 6.
        Invariant to rigid motion, uniform scaling and contact order.
    """
    p, n, single = check_grasps(points, normals)
    margin = margins_of(p, n, MarginSolver(mu))
    return margin[0] if single else margin


def is_force_closure(points, normals, mu: float) -> np.ndarray:
    """Whether four-finger grasps are force closure.

    Parameters
    ----------
    points : (K, 4, 3) or (4, 3) float
    normals : (K, 4, 3) or (4, 3) float
    mu : float

    Returns
    -------
    (K,) bool, or 0-d for one grasp
        rank(G) = 6 and margin > ``tol.margin``.
    """
    return np.asarray(force_closure_margin(points, normals, mu)) > tol.margin
