"""The friction each force-closure grasp needs: ``critical_frictions``, bracketed by proofs.

For grasps proved force closure at the run's mu, mu_min is the smallest
friction at which each is force closure, up to a proved bracket:

- force closure is proved at mu_min (a float32 value: the column holds it
  exactly, never rounded below what was proved);
- not force closure is proved at fl(mu_min (1 - w)), w =
  ``constants.CRITICAL_FRICTION_WIDTH``.

Force closure only grows with mu (``critical_kernels``), so a grasp with
mu_min <= x is force closure at x, and one with mu_min > x is not force
closure at x unless x > mu_min (1 - w), inside its bracket.

The compiled method (``critical_kernels.critical_frictions`` in the compiled module, method
``"auto"``) brackets almost every grasp; the rest, and every grasp with
method ``"clarabel"``, are bisected with Clarabel (the solver of record),
each end checked with ``certificate``'s proofs. A grasp whose lower end
cannot be proved, or that is force closure at ``constants.
CRITICAL_FRICTION_FLOOR`` (two antipodal pairs need no friction), keeps the
proved upper end as mu_min with ``bracketed`` False (the lower end then
claims nothing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import CRITICAL_FRICTION_FLOOR, CRITICAL_FRICTION_WIDTH, tol_exact
from ..errors import InvalidInputError
from ..compiled.loader import compiled_kernels
from . import critical_kernels
from .certificate import dual_upper_bounds, gamma, model_error, polished_forces, primal_lower_bounds, sigma_lower_bounds
from .grasp_matrix import contact_frames, grasp_matrices, normalized_positions
from .stage import KERNEL_ITERATIONS, KERNEL_STEP_FRACTION, METHODS

#: Interior-point solves per grasp in the compiled method before it goes to Clarabel.
CRITICAL_SOLVES = 48

#: Clarabel solves per grasp in the bisection (2^-50 of the start: far past the width).
CLARABEL_BISECTIONS = 60


@dataclass
class CriticalFriction:
    """``critical_frictions``' answer for K grasps.

    mu_min : (K,) float32
        Force closure proved at mu_min.
    bracketed : (K,) bool
        Not force closure also proved at fl(mu_min (1 - w)).
    solves : (K,) int64
        Interior-point solves of the compiled method.
    by_clarabel : (K,) bool
        The grasp was bisected with Clarabel.
    """

    mu_min: np.ndarray
    bracketed: np.ndarray
    solves: np.ndarray
    by_clarabel: np.ndarray


def lower_end(mu_min) -> np.ndarray:
    """fl(mu_min (1 - w)): where not force closure is proved, for float32 (or float64) mu_min."""
    return np.asarray(mu_min, dtype=np.float64) * (1.0 - CRITICAL_FRICTION_WIDTH)


def critical_frictions(points, normals, mu: float, forces=None, t_lo=None, method: str = "auto") -> CriticalFriction:
    """The critical friction of grasps proved force closure at ``mu`` (module docstring).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Validated grasps (unit normals), each proved force closure at ``mu``.
    mu : float
        The friction they were proved at.
    forces : (K, 12) float64, optional
        Their certificates at ``mu`` (the exact stage's ``forces``): the
        compiled method starts from them.
    t_lo : (K,) float64, optional
        Their proved lower bounds on t*(mu) (the exact stage's ``t_lo``).
    method : {"auto", "clarabel"}

    Returns
    -------
    CriticalFriction
    """
    if method not in METHODS:
        raise InvalidInputError(f"exact method must be one of {', '.join(METHODS)}, got {method!r}")
    count = points.shape[0]
    hi = np.full(count, np.nan)
    status = np.full(count, critical_kernels.UNSETTLED, dtype=np.int8)
    solves = np.zeros(count, dtype=np.int64)
    lo = np.zeros(count)
    if method == "auto" and count:
        start = np.full((count, 12), np.nan) if forces is None else np.ascontiguousarray(forces, dtype=np.float64)
        run_t = np.full(count, np.nan) if t_lo is None else np.ascontiguousarray(t_lo, dtype=np.float64)
        compiled_kernels().critical_frictions(
            np.ascontiguousarray(points), np.ascontiguousarray(normals), float(mu), start, run_t, tol_exact.margin,
            tol_exact.rank, tol_exact.margin_gap, tol_exact.proposer_condition, KERNEL_ITERATIONS, KERNEL_STEP_FRACTION,
            1.0 - CRITICAL_FRICTION_WIDTH, CRITICAL_FRICTION_FLOOR, CRITICAL_SOLVES, hi, lo, status, solves,
        )
    bracketed = status == critical_kernels.BRACKETED
    left = np.flatnonzero(status == critical_kernels.UNSETTLED)
    for row in left:
        start = (lo[row], hi[row]) if method == "auto" and np.isfinite(hi[row]) else (0.0, mu)
        hi[row], bracketed[row] = bisected_with_clarabel(points[row], normals[row], mu, *start)
    by_clarabel = np.zeros(count, dtype=bool)
    by_clarabel[left] = True
    # hi holds float32 values: the cast is exact, never below what was proved
    return CriticalFriction(hi.astype(np.float32), bracketed, solves, by_clarabel)


class _Grasp:
    """One grasp's G~ and the bounds its proofs need (``certificate``, sections 1 and 2)."""

    def __init__(self, points: np.ndarray, normals: np.ndarray):
        positions = normalized_positions(points[None])
        frames = contact_frames(normals[None])
        self.g = grasp_matrices(positions, normals[None], frames)
        self.errors = model_error(positions, frames)
        self.sigma_lo, self.gram = sigma_lower_bounds(self.g)
        eps_g = np.sqrt(np.sum(self.errors * self.errors, axis=-1)) * (1 + gamma(4))
        self.full_rank = bool(self.sigma_lo[0] - eps_g[0] > tol_exact.rank)

    def candidates(self, mu: float, profile: str) -> tuple[np.ndarray, np.ndarray]:
        """Clarabel's forces (1, 12) (polished onto null(G~) where rank 6 is proved) and wrench (1, 6) at mu."""
        from .clarabel_socp import ClarabelSOCP

        _, forces, wrenches, _ = ClarabelSOCP(mu, profile).solve(self.g)
        forces = np.where(np.isfinite(forces), forces, 0.0)
        wrenches = np.where(np.isfinite(wrenches), wrenches, 0.0)
        return (polished_forces(self.g, self.gram, forces) if self.full_rank else forces), wrenches

    def verdict(self, mu: float) -> int:
        """+1 force closure proved at mu, -1 not force closure proved, 0 neither (Clarabel proposes, ``certificate`` checks)."""
        tau = mu * tol_exact.margin
        # a duality gap of solver_gap cannot settle t* against a tau below it: straight to the tight solve
        for profile in ("fast", "tight") if tau > 10 * tol_exact.solver_gap else ("tight",):
            forces, wrenches = self.candidates(mu, profile)
            t_hi = dual_upper_bounds(self.g, self.errors, wrenches, mu)[0]
            t_lo = primal_lower_bounds(self.g, self.errors, self.sigma_lo, forces, mu)[0] if self.full_rank else -np.inf
            closure, not_closure = t_lo > tau, t_hi <= tau
            if closure != not_closure:
                return 1 if closure else -1
        return 0


def bisected_with_clarabel(
    points: np.ndarray, normals: np.ndarray, mu: float, low: float = 0.0, high: float | None = None
) -> tuple[float, bool]:
    """mu_min of one grasp proved force closure at ``mu``, by bisection with Clarabel.

    Parameters
    ----------
    points, normals : (4, 3) float64
    low, high : float, optional
        A friction already proved not force closure (0: none) and one proved
        force closure (default ``mu``): where the bisection starts.

    Returns
    -------
    mu_min : float
        A float32 value at which force closure is proved (at worst the
        float32 at or above ``mu``: force closure at mu holds above it).
    bracketed : bool
        Not force closure is proved at fl(mu_min (1 - w)).
    """
    grasp = _Grasp(points, normals)
    hi = critical_kernels.float32_at_least(mu if high is None else high)
    lo = low  # at 0 it needs no proof: t* <= mu = 0
    # Steps down from hi of w, 2w, 4w, ... while force closure holds (a start near the
    # root, as the compiled search leaves it, ends in a few solves), then bisection.
    step = CRITICAL_FRICTION_WIDTH if high is not None else 0.5
    for _ in range(CLARABEL_BISECTIONS):
        final = float(lower_end(hi))
        if lo >= final or hi <= CRITICAL_FRICTION_FLOOR:
            break
        x = hi * (1.0 - step) if lo == low and step < 0.5 else 0.5 * (lo + hi)
        step *= 2.0
        verdict = grasp.verdict(x)
        if verdict > 0:
            hi = critical_kernels.float32_at_least(x)  # force closure at x, hence at the float32 above it
        elif verdict < 0:
            lo = x
        else:
            return hi, False
    final = float(lower_end(hi))
    return hi, bool(hi > CRITICAL_FRICTION_FLOOR and lo >= final and grasp.verdict(final) < 0)


def proved_ends(points, normals, mu_min, bracketed) -> tuple[np.ndarray, np.ndarray]:
    """Re-prove each grasp's critical-friction bracket from scratch, as ``graspscan verify`` does.

    Clarabel proposes (nothing of the compiled search is used); the upper end
    is checked by ``certificate.verify_certificates`` (plain numpy, from the
    points, normals and forces alone) at mu_min as stored, the lower end by
    ``certificate``'s dual proof at fl(mu_min (1 - w)).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
    mu_min : (K,) float32 or float64
    bracketed : (K,) bool
        Rows whose lower end is claimed.

    Returns
    -------
    upper : (K,) bool
        Force closure is proved at mu_min.
    lower : (K,) bool
        Not force closure is proved at fl(mu_min (1 - w)) (True where not claimed).
    """
    from .certificate import verify_certificates

    mu_min = np.asarray(mu_min, dtype=np.float64)
    upper = np.zeros(len(mu_min), dtype=bool)
    lower = ~np.asarray(bracketed, dtype=bool)
    for k, mu in enumerate(mu_min):
        if not (np.isfinite(mu) and mu > 0.0):
            lower[k] = False
            continue
        grasp = _Grasp(points[k], normals[k])
        for profile in ("fast", "tight"):
            upper[k] = bool(verify_certificates(points[k][None], normals[k][None], float(mu), grasp.candidates(float(mu), profile)[0])[0])
            if upper[k]:
                break
        if not lower[k]:
            lower[k] = grasp.verdict(float(lower_end(mu))) < 0
    return upper, lower
