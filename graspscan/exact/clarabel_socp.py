"""The cone program of one grasp (``docs/method.md``), solved by Clarabel (the solver of record).

    maximize t  subject to  G f = 0,  f_n,i <= 1,  ||(f_u,i, f_v,i)|| <= mu f_n,i - t

on the true quadratic Coulomb cone (no linearization). Clarabel's standard
form is  min q'x  s.t.  b - A x in K.  With x = (f, t):

    rows 0-5    zero cone        G f = 0
    rows 6-9    nonnegative      1 - f_n,i >= 0
    rows 10-21  four SOC(3)      (mu f_n,i - t, f_u,i, f_v,i) in SOC

Only the G block changes from grasp to grasp, so one solver is built per
settings profile and updated in place (Clarabel's data-update API); the
per-grasp cost is the solve itself.

What comes back is what ``certificate`` needs: the forces f = x[:12] (the
primal proof) and the wrench w = -z[:6], minus the dual of the zero-cone rows
(the dual proof). The sign: Clarabel's optimality condition is
A'z + q = 0, so on the f_n,i column  (G'z)_n,i + z_bound,i - mu z_soc0,i = 0;
the Lagrangian of ``certificate`` has  lambda_i = g_n,i + mu z0_i  with
g = G'w, hence w = -z[:6]
(``tests/exact/test_certificates.py::test_clarabel_dual_wrench_sign_gives_a_tight_upper_bound``
pins it).
"""

from __future__ import annotations

import clarabel
import numpy as np
from scipy import sparse

from ..constants import tol_exact
from ..validation import check_mu

_N_EQ, _N_BOUND, _N_SOC_ROWS = 6, 4, 12
_N_VARS = 13  # 12 force components and t
_T = 12  # index of t in x

_ACCEPTED = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}

#: Settings profiles (tolerances in ``constants.tol_exact``):
#: ``loose`` finds a verdict's proof fast (--no-margin), ``fast`` is the
#: margin run's default, ``tight`` the retry on a fresh solver with iterative
#: refinement.
PROFILES = ("loose", "fast", "tight")

#: Interior-point iterations of the ``loose`` profile. Its iterate need not
#: have converged: the certificate checks whatever it is. On 1,500 box
#: survivors (n = 100, 10 degrees) 5 iterations proved 99.4% of the verdicts
#: (4: 96%, 6: all), against 8.9 iterations for a converged ``fast`` solve;
#: the rest go on to ``fast``.
VERDICT_ITERATIONS = 5


def _settings(profile: str) -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.presolve_enable = False  # both needed for in-place data updates
    settings.input_sparse_dropzeros = False
    gap = {"loose": tol_exact.solver_gap_loose, "fast": tol_exact.solver_gap, "tight": tol_exact.solver_gap_tight}[profile]
    settings.tol_gap_abs = settings.tol_gap_rel = gap
    settings.tol_feas = min(gap, settings.tol_feas)
    if profile == "tight":
        settings.tol_ktratio = min(gap, settings.tol_ktratio)
    if profile == "loose":
        settings.max_iter = VERDICT_ITERATIONS
    # Iterative refinement costs a quarter of the solve time on this
    # 22 x 13 problem; the certificate does its own polishing (``certificate.
    # polished_forces``), so only the retry keeps it.
    settings.iterative_refinement_enable = profile == "tight"
    return settings


class ClarabelSOCP:
    """One Clarabel solver for the cone program, reused across grasps.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient, > 0.
    profile : {"loose", "fast", "tight"}
        Tolerance profile (``PROFILES``). ``tight`` builds a fresh solver for
        every grasp (the retry path).
    """

    def __init__(self, mu: float, profile: str = "fast"):
        self.mu = check_mu(mu)
        self.profile = profile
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
        self._settings = _settings(profile)
        self._solver = None if profile == "tight" else self._new_solver(self._csc)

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

    def _new_solver(self, a: sparse.csc_matrix) -> clarabel.DefaultSolver:
        return clarabel.DefaultSolver(
            sparse.csc_matrix((_N_VARS, _N_VARS)), self._q, a, self._b, self._cones, self._settings
        )

    def solve(self, grasp_matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Solve the SOCP of each grasp matrix.

        Parameters
        ----------
        grasp_matrix : (K, 6, 12) float64

        Returns
        -------
        t : (K,) float64
            Clarabel's t (not clipped; NaN where it failed).
        forces : (K, 12) float64
            x[:12], the primal forces in contact frames.
        wrenches : (K, 6) float64
            -z[:6], the dual wrench.
        solved : (K,) bool
            Status Solved or AlmostSolved. The iterate comes back whatever
            the status (e.g. the ``loose`` profile's iteration cap): it is a
            candidate proof, and ``certificate`` decides what it proves.
        """
        count = grasp_matrix.shape[0]
        if count == 0:
            return np.zeros(0), np.zeros((0, 12)), np.zeros((0, 6)), np.zeros(0, dtype=bool)
        values = np.broadcast_to(self._values, (count, self._values.size)).copy()
        values[:, self._g_slots] = grasp_matrix
        solver = self._solver
        primal, dual, statuses = [], [], []  # one conversion to arrays at the end: less per-grasp overhead
        for k in range(count):
            if solver is None:
                solution = self._new_solver(sparse.csc_matrix(self._constraint_matrix(grasp_matrix[k]))).solve()
            else:
                solver.update(A=values[k])
                solution = solver.solve()
            primal.append(solution.x)
            dual.append(solution.z)
            statuses.append(solution.status)
        x, z = np.array(primal, dtype=np.float64), np.array(dual, dtype=np.float64)
        solved = np.array([status in _ACCEPTED for status in statuses], dtype=bool)
        return x[:, _T].copy(), x[:, :12].copy(), -z[:, :_N_EQ], solved
