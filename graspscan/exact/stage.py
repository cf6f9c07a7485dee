"""The exact stage: a proved verdict (and margin) for each grasp that reaches it.

``decide`` is what the pipeline calls on a chunk's filter survivors. For a
block of grasps it builds the normalised grasp matrices, proves rank
deficiency where it can (``certificate.sigma_upper_bounds``), then asks a
solver for candidate proofs -- equilibrium forces f and a dual wrench w -- and
checks them (``certificate``). A grasp whose candidates prove nothing goes
once more to a fresh Clarabel solver with iterative refinement and tight
tolerances; if that proves nothing either, the grasp is Verdict.UNDECIDED (counted,
written as not force closure).

The solvers, in order, for ``method``:

- ``"clarabel"``: Clarabel on every grasp (the solver of record).
- ``"auto"``: the compiled exact stage (``kernels.decide_grasps``) first:
  per grasp, G~, its rank proof, an interior-point method and the compiled
  certificate checks (``certificate_kernels``, the formulas of
  ``certificate``). The grasps it settles keep its proved verdict, bounds,
  margin and forces; only the rest go through the numpy path below (rank
  deficiency, Clarabel, the retry), exactly as with ``"clarabel"``. The
  kernel leaves alone what needs more than its checks: grasps near the rank
  threshold (``tol_exact.proposer_condition``), rank-deficient ones, those at
  t* = 0 without a strict separating wrench, and any it cannot bracket within
  ``KERNEL_ITERATIONS``.

Blocks of ``EXACT_BLOCK`` grasps bound the memory of a call of any size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compiled.loader import compiled_kernels
from ..constants import tol_exact
from ..errors import InvalidInputError
from ..validation import check_mu, prepared_grasps
from .certificate import (
    dual_upper_bounds,
    gamma,
    model_error,
    polished_forces,
    primal_lower_bounds,
    sigma_lower_bounds,
    sigma_upper_bounds,
)
from . import kernels
from .grasp_matrix import contact_frames, grasp_matrices, normalized_positions
from ..codes import Verdict

#: Verdict codes of ``ExactResult.verdict``.

assert (Verdict.NOT_FORCE_CLOSURE, Verdict.FORCE_CLOSURE) == (kernels.NOT_FORCE_CLOSURE, kernels.FORCE_CLOSURE)

#: ``decide``'s methods (the CLI's ``--exact``).
METHODS = ("auto", "clarabel")

#: Interior-point iterations of the compiled kernel before a grasp is left to
#: Clarabel, and the fraction of the step to the cone boundary an iterate takes.
KERNEL_ITERATIONS = 40
KERNEL_STEP_FRACTION = 0.99

#: Grasps per block inside ``decide``: its arrays stay a few megabytes
#: whatever the number of grasps.
EXACT_BLOCK = 4096


@dataclass
class ExactResult:
    """The exact stage's answer for K grasps.

    verdict : (K,) int8
        ``Verdict.FORCE_CLOSURE`` (proved), ``Verdict.NOT_FORCE_CLOSURE`` (proved: rank
        deficiency or a dual certificate) or ``Verdict.UNDECIDED``.
    margin : (K,) float64
        t_lo/mu in [0, 1] where rank(G) = 6 is proved, else 0: a proved lower
        bound on the margin, > tol_exact.margin exactly where force closure is proved.
    forces : (K, 12) float64
        The primal certificate (forces in contact frames) where force
        closure is proved; NaN elsewhere.
    t_lo, t_hi : (K,) float64
        Proved bounds t_lo <= t* <= t_hi (t_lo = -inf where nothing is proved).
    by_clarabel : (K,) bool
        The grasp went to Clarabel (all of them with ``method="clarabel"``;
        with ``"auto"`` those the compiled kernel did not settle).
    """

    verdict: np.ndarray
    margin: np.ndarray
    forces: np.ndarray
    t_lo: np.ndarray
    t_hi: np.ndarray
    by_clarabel: np.ndarray

    _FIELDS = ("verdict", "margin", "forces", "t_lo", "t_hi", "by_clarabel")

    @classmethod
    def empty(cls, count: int) -> ExactResult:
        return cls(
            np.full(count, Verdict.UNDECIDED, dtype=np.int8),
            np.zeros(count),
            np.full((count, 12), np.nan),
            np.full(count, -np.inf),
            np.full(count, np.inf),
            np.zeros(count, dtype=bool),
        )

    def __getitem__(self, rows) -> ExactResult:
        return ExactResult(*(getattr(self, name)[rows] for name in self._FIELDS))

    def __setitem__(self, rows, other: ExactResult) -> None:
        for name in self._FIELDS:
            getattr(self, name)[rows] = getattr(other, name)


def _compiled_block(points: np.ndarray, normals: np.ndarray, mu: float, threshold: float, want_margin: bool) -> ExactResult:
    """The compiled exact stage on a block (``kernels.decide_grasps``).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Validated (unit normals).
    threshold : float
        tau = fl(mu tol_exact.margin).

    Returns
    -------
    ExactResult
        Proved rows have their final verdict (and margin, forces, bounds);
        the others are ``Verdict.UNDECIDED`` for the numpy path to take.
    """
    count = points.shape[0]
    result = ExactResult.empty(count)
    iterations = np.empty(count, dtype=np.int64)
    compiled_kernels().decide_grasps(
        np.ascontiguousarray(points), np.ascontiguousarray(normals), np.full(count, mu), np.full(count, threshold),
        tol_exact.rank, tol_exact.margin_gap, tol_exact.proposer_condition, KERNEL_ITERATIONS, KERNEL_STEP_FRACTION,
        want_margin, result.verdict, result.t_lo, result.t_hi, result.forces, iterations,
    )
    settled = result.verdict != Verdict.UNDECIDED  # kernels.UNSETTLED
    # rank(G*) = 6 is proved wherever the kernel settled a grasp
    result.margin[settled] = np.clip(result.t_lo[settled] / mu, 0.0, 1.0)
    return result


class ExactStage:
    """Reusable exact stage for one mu: Clarabel solvers are built once, when a grasp first needs them.

    Parameters
    ----------
    mu : float
    want_margin : bool
        False: a verdict is enough (the first solve uses loose tolerances,
        a margin is not refined).
    method : {"auto", "clarabel"} (module docstring)
    """

    def __init__(self, mu: float, want_margin: bool = True, method: str = "auto"):
        if method not in METHODS:
            raise InvalidInputError(f"exact method must be one of {', '.join(METHODS)}, got {method!r}")
        self.mu = check_mu(mu)
        self.want_margin = bool(want_margin)
        self.method = method
        self.threshold = self.mu * tol_exact.margin  # tau: force closure iff t* > tau
        self._solvers = None  # (first solvers, retry): Clarabel is imported only when a grasp reaches it

    @property
    def solvers(self) -> list:
        """The Clarabel solvers tried in turn (``loose`` first for verdicts only, then ``fast``)."""
        return self._clarabel()[0]

    @property
    def retry(self):
        """The ``tight`` Clarabel solver for the grasps the others leave."""
        return self._clarabel()[1]

    def _clarabel(self):
        if self._solvers is None:
            from .clarabel_socp import ClarabelSOCP

            profiles = ("fast",) if self.want_margin else ("loose", "fast")
            self._solvers = [ClarabelSOCP(self.mu, profile) for profile in profiles], ClarabelSOCP(self.mu, "tight")
        return self._solvers

    def decide(self, points: np.ndarray, normals: np.ndarray) -> ExactResult:
        """Verdicts for validated grasps.

        Parameters
        ----------
        points, normals : (K, 4, 3) float64
            Finite; unit normals (``validation.check_grasps``).

        Returns
        -------
        ExactResult
        """
        result = ExactResult.empty(points.shape[0])
        for start in range(0, points.shape[0], EXACT_BLOCK):
            stop = min(start + EXACT_BLOCK, points.shape[0])
            result[start:stop] = self._decide_block(points[start:stop], normals[start:stop])
        return result

    def _decide_block(self, points: np.ndarray, normals: np.ndarray) -> ExactResult:
        if self.method != "auto" or points.shape[0] == 0:
            return self._numpy_block(points, normals)
        result = _compiled_block(points, normals, self.mu, self.threshold, self.want_margin)
        left = np.flatnonzero(result.verdict == Verdict.UNDECIDED)
        if left.size:
            result[left] = self._numpy_block(points[left], normals[left])
        return result

    def _numpy_block(self, points: np.ndarray, normals: np.ndarray) -> ExactResult:
        """Rank proofs, then candidate proofs from Clarabel."""
        count = points.shape[0]
        result = ExactResult.empty(count)
        if count == 0:
            return result
        positions = normalized_positions(points)
        frames = contact_frames(normals)
        g = grasp_matrices(positions, normals, frames)
        errors = model_error(positions, frames)
        eps_g = np.sqrt(np.sum(errors * errors, axis=-1)) * (1 + gamma(4))
        sigma_lo, gram = sigma_lower_bounds(g)
        full_rank = sigma_lo - eps_g > tol_exact.rank
        deficient = np.zeros(count, dtype=bool)
        unsure = np.flatnonzero(~full_rank)
        if unsure.size:
            sigma_hi = sigma_upper_bounds(g[unsure], gram[unsure]) + eps_g[unsure]
            deficient[unsure] = sigma_hi <= tol_exact.rank
        result.verdict[deficient] = Verdict.NOT_FORCE_CLOSURE
        result.t_hi[deficient] = self.mu  # rank decides; t* itself may be large
        pending = np.flatnonzero(~deficient)
        context = (g, gram, errors, sigma_lo, full_rank)
        result.by_clarabel[pending] = True
        for solver in self.solvers if pending.size else ():
            if not pending.size:
                break
            _, forces, wrenches, _ = solver.solve(g[pending])
            pending = self._settle(result, pending, forces, wrenches, context)
        if pending.size:
            _, forces, wrenches, _ = self.retry.solve(g[pending])
            self._settle(result, pending, forces, wrenches, context)
        return result

    def _settle(self, result: ExactResult, rows: np.ndarray, forces, wrenches, context) -> np.ndarray:
        """Check candidate proofs for ``rows``, keep the best bounds; return the rows still unsettled."""
        g, gram, errors, sigma_lo, full_rank = context
        forces = np.where(np.isfinite(forces), forces, 0.0)
        wrenches = np.where(np.isfinite(wrenches), wrenches, 0.0)
        invertible = full_rank[rows]
        if invertible.any():  # onto the null space of G~: the residual drops to rounding
            forces[invertible] = polished_forces(g[rows[invertible]], gram[rows[invertible]], forces[invertible])
        t_lo = primal_lower_bounds(g[rows], errors[rows], sigma_lo[rows], forces, self.mu)
        t_lo = np.where(invertible, t_lo, -np.inf)  # force closure needs rank(G) = 6 proved
        t_hi = dual_upper_bounds(g[rows], errors[rows], wrenches, self.mu)
        better = t_lo > result.t_lo[rows]
        result.t_lo[rows] = np.where(better, t_lo, result.t_lo[rows])
        result.forces[rows] = np.where(better[:, None], forces, result.forces[rows])
        result.t_hi[rows] = np.minimum(t_hi, result.t_hi[rows])
        low, high = result.t_lo[rows], result.t_hi[rows]
        closure, not_closure = low > self.threshold, high <= self.threshold
        # Both at once would mean a wrong proof: leave such a grasp undecided, never guess.
        verdict = np.where(closure & ~not_closure, Verdict.FORCE_CLOSURE, np.where(not_closure & ~closure, Verdict.NOT_FORCE_CLOSURE, Verdict.UNDECIDED))
        result.verdict[rows] = verdict
        result.margin[rows] = np.where(invertible, np.clip(low / self.mu, 0.0, 1.0), 0.0)
        result.forces[rows[verdict != Verdict.FORCE_CLOSURE]] = np.nan
        settled = verdict != Verdict.UNDECIDED
        if self.want_margin:  # a margin known to tol_exact.margin_gap, or the next solver tries
            settled &= (verdict == Verdict.NOT_FORCE_CLOSURE) | (high - low <= tol_exact.margin_gap * self.mu)
        return rows[~settled]


def decide(points, normals, mu: float, want_margin: bool = True, method: str = "auto") -> ExactResult:
    """Proved force-closure verdicts (and margins) of four-finger grasps.

    Parameters
    ----------
    points : (K, 4, 3) float
        Contact positions.
    normals : (K, 4, 3) float
        Inward contact normals (normalised here).
    mu : float
        Coulomb friction coefficient, > 0.
    want_margin : bool
        False: stop at a proved verdict (faster; margins less tight).
    method : {"auto", "clarabel"}
        Which solver proposes the proofs first (module docstring).

    Returns
    -------
    ExactResult
        ``verdict`` (K,) int8, ``margin`` (K,), ``forces`` (K, 12), ``t_lo``, ``t_hi`` (K,).
    """
    p, n, single = prepared_grasps(points, normals)
    if single:
        raise InvalidInputError("decide takes a batch of shape (K, 4, 3); use force_closure_margin for one grasp")
    return ExactStage(mu, want_margin, method).decide(p, n)
