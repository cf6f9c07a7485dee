"""The chunk worker: one chunk of grasps in, its force-closure rows and counts out.

One chunk is the unit of work everywhere: ranks [a, b) of the C(n, 4)
four-finger grasps in lexicographic order (``ranks``). A worker runs the
compiled positive-span filter straight from the ranks (``filter.chunks.
filter_chunk``: unrank, skip overlapping fingertips and grasps wider than
the largest span, gather the four contacts, the five tests, per grasp, in
one pass), which hands back the
survivors and the counts of the rest; it gathers the
survivors' (m, 4, 3) points and normals for the exact stage (``exact``) and
returns the force-closure rows with the chunk's counts (``chunk_result``;
a labelled run's sample of the filter's rejections: ``label_sample``).

This module depends on no executor: the executors that run chunks
(``executors``: in process, a local pool; ``dask``: a Dask cluster)
depend on it, and ``enumeration`` plans the chunks and hands them to one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..codes import Reason, Verdict
from ..compiled.loader import compiled_kernels
from ..contacts import Contacts
from ..exact import ExactResult, ExactStage
from ..exact.critical import critical_frictions
from ..filter import filter_tolerances
from ..filter.fingers import close_pairs
from ..fingertips import fingertip_centres, span_limit
from ..record import Counts, RowOptions, WorkOptions
from ..record.lengths import FingertipLimits
from ..validation import unit_scaled
from .chunk_result import ChunkResult, Timing, joined_results
from .label_sample import in_label_sample

#: One unit of work: a rank range [start, stop) or an ascending array of ranks.
Task = tuple[int, int] | np.ndarray

_NO_RANKS = np.empty(0, dtype=np.int64)  # the chunk kernel's "no ranks given" (a range), and "no close pairs"
_NO_CENTRES = np.empty((0, 3), dtype=np.float64)  # the chunk kernel's "no largest span"

#: Grasps a worker evaluates at once (``evaluate_task`` slices larger chunks):
#: a slice whose grasps all reach the exact test holds about 2.7 kB a grasp
#: (filter arrays and the conic programs' data), so ~30 MB, while the filter
#: runs at the same speed per grasp as on 50,000.
EVALUATION_BATCH = 10_000

#: Chunks submitted ahead of the one being written, per worker: keeps every
#: worker busy while bounding the driver's memory.
LOOKAHEAD_PER_WORKER = 2


class ChunkEvaluator:
    """Evaluates chunks of one contact set: filter, then the exact test.

    Parameters
    ----------
    contacts : Contacts
        n contacts (points and unit inward normals, each (n, 3)).
    mu : float
        Coulomb friction coefficient, checked by whoever made it (a run's
        ``Friction``, ``GraspEnumeration``).
    work : WorkOptions, optional
        What each grasp gets: the filter or not, margins, proofs, mu_min,
        the exact stage's method.
    rows : RowOptions, optional
        Which rows come back: the force-closure ones, or labelled ones
        (``labelled``, ``label_seed``).
    fingertips : record.lengths.FingertipLimits, optional
        In the contacts' units, from the run's record: the fingertip centres
        (p - R n for fingertips of radius R, else the contacts); a grasp two
        of whose centres are closer than ``closest`` (2R: fingertips that
        overlap) is skipped and counted (``rejected_fingers``,
        ``filter.fingers``), and one whose centres fit but two of which are
        farther apart than ``widest`` (``fingertips``) is skipped and
        counted (``rejected_span``). Default: no limits.
    """

    def __init__(self, contacts: Contacts, mu: float, work: WorkOptions | None = None, rows: RowOptions | None = None,
                 fingertips: FingertipLimits | None = None):
        # C-contiguous and writeable float64: the compiled kernels' one
        # signature (a read-only array, e.g. unpickled on a Dask worker,
        # would be another type and compile again). The positions times a
        # power of two (exact; verdicts and margins do not depend on scale),
        # so no product of lever arms under- or overflows at any scale.
        self.points = np.require(unit_scaled(contacts.points), dtype=np.float64, requirements=("C", "W"))
        self.normals = np.require(contacts.normals, dtype=np.float64, requirements=("C", "W"))
        self.n = len(self.points)
        self.theta = math.atan(mu)  # the cone's half angle (``filter.friction_half_angle``, mu already checked)
        self.tolerances = filter_tolerances()
        self.work = WorkOptions() if work is None else work
        self.rows = RowOptions() if rows is None else rows
        self.labelled = self.rows.labelled
        self.stage = ExactStage(mu, want_margin=self.work.margin, method=self.work.exact_method)
        tips = FingertipLimits() if fingertips is None else fingertips
        # the pairs of contacts whose fingertip centres are closer than the closest,
        # from the unscaled positions (the limits are in the contacts' units)
        self.close = None if tips.closest is None else close_pairs(contacts.points, contacts.normals, tips.radius, tips.closest)
        # the fingertip centres the span is measured between, in the contacts' units (as every output computes them)
        self.centres = _NO_CENTRES if tips.widest is None else np.require(
            fingertip_centres(contacts.points, contacts.normals, tips.radius), dtype=np.float64, requirements=("C", "W"))
        self.span_limit = 0.0 if tips.widest is None else span_limit(float(tips.widest))  # the kernel's squared bound

    def __call__(self, start: int, stop: int) -> ChunkResult:
        """Evaluate the grasps of ranks [start, stop)."""
        start, stop = int(start), int(stop)
        if self.labelled is None and stop > start:
            started = time.perf_counter()
            return self._decided(start, stop, started, *self._survivors(_NO_RANKS, start, stop - start))
        return self.evaluate(np.arange(start, stop, dtype=np.int64))

    def evaluate(self, ranks: np.ndarray) -> ChunkResult:
        """Evaluate the grasps of the given ranks (ascending), e.g. a random sample.

        Parameters
        ----------
        ranks : (K,) int64
        """
        ranks = np.require(ranks, dtype=np.int64, requirements=("C", "W"))
        started = time.perf_counter()
        first, last = (int(ranks[0]), int(ranks[-1]) + 1) if len(ranks) else (0, 0)
        if self.labelled is not None:
            return self._labelled_result(ranks, first, last, started)
        return self._decided(first, last, started, *self._survivors(ranks, 0, len(ranks)))

    def _filtered(self, ranks: np.ndarray, start: int, count: int, test: bool):
        """The chunk kernel (``filter.chunks.filter_chunk``) on ``ranks``, or the range of ``count`` from ``start`` when empty."""
        offsets, neighbours = (_NO_RANKS, _NO_RANKS) if self.close is None else self.close
        return compiled_kernels().filter_chunk(
            self.points, self.normals, ranks, start, count, offsets, neighbours, self.centres, self.span_limit, self.theta,
            *self.tolerances, test,
        )

    def _survivors(self, ranks: np.ndarray, start: int, count: int):
        """(combinations, ranks, the counts of the rest) of the grasps that reach the exact stage."""
        _, combos, kept, rejected = self._filtered(ranks, start, count, self.work.use_filter)
        fingers, force, torque, span = (int(value) for value in rejected)
        counts = Counts(grasps=len(kept) + fingers + force + torque + span, rejected_force=force, rejected_torque=torque,
                        rejected_fingers=fingers, rejected_span=span)
        return combos, kept, counts

    def _decided(self, first, last, started, combos, ranks, counts: Counts) -> ChunkResult:
        """The exact stage on the (m, 4) grasps ``combos`` that reach it; ``first``..``last`` the chunk's ranks; ``counts`` the rest's."""
        decided, filtered = self._exact(combos, counts)
        closure = decided.verdict == Verdict.FORCE_CLOSURE
        timing = Timing(filter_s=filtered - started, exact_s=time.perf_counter() - filtered)
        forces = decided.forces[closure] if self.work.certificates else None
        margins = decided.margin[closure].astype(np.float32)
        result = ChunkResult(first, last, combos[closure], margins, counts, timing, forces)
        if self.work.critical_friction:
            add_critical_frictions(self, result, decided[closure], combos[closure])
        return result

    def _exact(self, combos: np.ndarray, counts: Counts) -> tuple[ExactResult, float]:
        """The exact stage on the grasps ``combos`` (m, 4): only they are gathered; ``counts`` gets its share.

        Returns the stage's result and the clock when the gathering ended (the filter's time ends there).
        """
        points, normals = self.points[combos], self.normals[combos]  # (m, 4, 3) each
        filtered = time.perf_counter()
        counts.exact_checks = len(combos)
        decided = self.stage.decide(points, normals)
        counts.force_closure = int(np.count_nonzero(decided.verdict == Verdict.FORCE_CLOSURE))
        counts.undecided = int(np.count_nonzero(decided.verdict == Verdict.UNDECIDED))
        counts.clarabel = int(np.count_nonzero(decided.by_clarabel))
        return decided, filtered

    def _labelled_result(self, ranks, first, last, started) -> ChunkResult:
        """A labelled chunk: the exact test's grasps and the sampled filter rejections
        (every grasp when ``labelled`` is 1), with (K,) float32 margins and int8 verdicts."""
        # the filter's codes of every grasp, FINGERS where fingertips would overlap, SPAN where they are too far apart
        # (neither tested)
        reasons = self._filtered(ranks, 0, len(ranks), True)[0]
        apart = (reasons != Reason.FINGERS) & (reasons != Reason.SPAN)
        combos = compiled_kernels().combinations_of_ranks(ranks, self.n)
        survivors = np.flatnonzero(reasons == Reason.PASSED) if self.work.use_filter else np.flatnonzero(apart)
        counts = Counts(grasps=len(ranks))
        counts.rejected_fingers = int(np.count_nonzero(reasons == Reason.FINGERS))
        counts.rejected_span = int(np.count_nonzero(reasons == Reason.SPAN))
        if self.work.use_filter:
            counts.rejected_force = int(np.count_nonzero(reasons == Reason.FORCE))
            counts.rejected_torque = (counts.grasps - counts.rejected_fingers - counts.rejected_span - counts.rejected_force
                                      - survivors.size)
        decided, filtered = self._exact(combos[survivors], counts)
        timing = Timing(filter_s=filtered - started, exact_s=time.perf_counter() - filtered)
        all_margins = np.full(len(ranks), np.nan, dtype=np.float32)
        all_margins[survivors] = decided.margin
        verdicts = np.full(len(ranks), Verdict.NOT_COMPUTED, dtype=np.int8)
        verdicts[survivors] = decided.verdict
        keep = verdicts != Verdict.NOT_COMPUTED
        if self.labelled >= 1.0:
            keep[:] = True
        elif self.labelled > 0.0:
            keep |= in_label_sample(ranks, self.labelled, self.rows.label_seed)
        forces = decided_forces_of(decided, survivors, len(ranks))[keep] if self.work.certificates else None
        return ChunkResult(
            first, last, combos[keep], all_margins[keep], counts, timing, forces, reasons=reasons[keep], verdicts=verdicts[keep]
        )


@dataclass(frozen=True)
class ChunkInputs:
    """What every chunk of a run is evaluated with (``ChunkEvaluator``'s arguments), sent to each worker once."""

    contacts: Contacts
    mu: float
    work: WorkOptions = field(default_factory=WorkOptions)
    rows: RowOptions = field(default_factory=RowOptions)
    fingertips: FingertipLimits = field(default_factory=FingertipLimits)

    def evaluator(self) -> ChunkEvaluator:
        return ChunkEvaluator(self.contacts, self.mu, self.work, self.rows, self.fingertips)


def decided_forces_of(decided, survivors: np.ndarray, count: int) -> np.ndarray:
    """(count, 12) forces of a chunk's grasps: the exact stage's proof where it gave one, NaN elsewhere."""
    forces = np.full((count, 12), np.nan)
    forces[survivors] = decided.forces
    return forces


def evaluate_task(evaluator: ChunkEvaluator, task: Task) -> ChunkResult:
    """A task is a rank range (start, stop) or an ascending array of ranks.

    A task of more than ``EVALUATION_BATCH`` grasps is evaluated in slices of
    that many and the slices' results joined, so a worker's memory is bounded
    whatever the chunk size and however many grasps survive the filter.
    """
    if isinstance(task, np.ndarray):
        if len(task) <= EVALUATION_BATCH:
            return evaluator.evaluate(task)
        slices = range(0, len(task), EVALUATION_BATCH)
        return joined_results([evaluator.evaluate(task[a : a + EVALUATION_BATCH]) for a in slices])
    start, stop = task
    if stop - start <= EVALUATION_BATCH:
        return evaluator(start, stop)
    slices = range(start, stop, EVALUATION_BATCH)
    return joined_results([evaluator(a, min(a + EVALUATION_BATCH, stop)) for a in slices])


def add_critical_frictions(evaluator: ChunkEvaluator, result: ChunkResult, closure: ExactResult, combos: np.ndarray) -> None:
    """Add the force-closure rows' mu_min (``exact.critical``) to ``result``; its time counts as exact."""
    started = time.perf_counter()
    found = critical_frictions(
        evaluator.points[combos], evaluator.normals[combos], evaluator.stage.mu, closure.forces, closure.t_lo,
        evaluator.work.exact_method,
    )
    result.mu_min, result.mu_min_bracketed = found.mu_min, found.bracketed
    result.timing.exact_s += time.perf_counter() - started
