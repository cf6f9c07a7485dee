"""The chunk worker: one chunk of grasps in, its force-closure rows and counts out.

One chunk is the unit of work everywhere: ranks [a, b) of the C(n, 4)
four-finger grasps in lexicographic order (``ranks``). A worker runs the
compiled positive-span filter straight from the ranks (``filter.chunks.
filter_chunk``: unrank, skip overlapping fingertips, gather the four
contacts, the five tests, per grasp, in one pass), which hands back the
survivors and the counts of the rest; it gathers the
survivors' (m, 4, 3) points and normals for the exact stage (``exact``) and
returns the force-closure rows with the chunk's counts.

This module depends on no executor: the executors that run chunks
(``executors``: in process, a local pool; ``dask``: a Dask cluster)
depend on it, and ``enumeration`` plans the chunks and hands them to one.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from ..compiled.loader import compiled_kernels
from ..contacts import Contacts
from ..validation import unit_scaled
from ..exact import ExactResult, ExactStage
from ..exact.critical import critical_frictions
from ..filter import filter_tolerances, friction_half_angle
from ..codes import Reason, Verdict
from ..filter.fingers import close_pairs
from .options import ExactOptions

#: One unit of work: a rank range [start, stop) or an ascending array of ranks.
Task = tuple[int, int] | np.ndarray

_NO_RANKS = np.empty(0, dtype=np.int64)  # the chunk kernel's "no ranks given" (a range), and "no close pairs"

#: Grasps a worker evaluates at once (``evaluate_task`` slices larger chunks):
#: a slice whose grasps all reach the exact test holds about 2.7 kB a grasp
#: (filter arrays and the conic programs' data), so ~30 MB, while the filter
#: runs at the same speed per grasp as on 50,000.
EVALUATION_BATCH = 10_000

#: Chunks submitted ahead of the one being written, per worker: keeps every
#: worker busy while bounding the driver's memory.
LOOKAHEAD_PER_WORKER = 2


@dataclass
class Counts:
    """What a run (or a chunk) did with its grasps.

    grasps = rejected_fingers + rejected_force + rejected_torque +
    exact_checks, and exact_checks >= force_closure + undecided.
    ``rejected_fingers``: grasps with two fingertips that overlap (centres
    p - R n closer than 2R, ``ExactOptions.finger_radius``), never tested. ``undecided``: grasps the exact
    stage could prove neither force closure nor not (``exact.certificate``);
    they are not written (treated as not force closure).
    """

    grasps: int = 0
    rejected_force: int = 0
    rejected_torque: int = 0
    exact_checks: int = 0
    force_closure: int = 0
    undecided: int = 0
    #: exact checks that went to Clarabel (``--exact auto``: those the compiled stage left).
    clarabel: int = 0
    #: grasps skipped because two of their fingertips would overlap (``filter.fingers``).
    rejected_fingers: int = 0

    def add(self, other: Counts) -> None:
        for name, value in asdict(other).items():
            setattr(self, name, getattr(self, name) + value)

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass
class Timing:
    """Seconds a worker spent in each stage of a chunk (gathering counts as filter)."""

    filter_s: float = 0.0
    exact_s: float = 0.0

    def add(self, other: Timing) -> None:
        self.filter_s += other.filter_s
        self.exact_s += other.exact_s


@dataclass
class ChunkResult:
    """The force-closure grasps of ranks [start, stop).

    combinations : (m, 4) int64, rows i < j < k < l in rank order (the Dask
        executor's come back in the output's uint16/uint32, to travel light)
    margins : (m,) float32
    forces : (m, 12) float64 or None
        The force-closure certificates (``ExactOptions.certificates``).
    """

    start: int
    stop: int
    combinations: np.ndarray
    margins: np.ndarray
    counts: Counts = field(default_factory=Counts)
    timing: Timing = field(default_factory=Timing)
    forces: np.ndarray | None = None
    #: Labelled runs only (``ExactOptions.labelled``): the rows are every kept
    #: grasp, not just the force-closure ones; reasons (m,) int8 are the filter's codes
    #: (``codes.Reason``), verdicts (m,) int8 ``codes.Verdict``, margins NaN where not computed.
    reasons: np.ndarray | None = None
    verdicts: np.ndarray | None = None
    #: ``ExactOptions.critical_friction`` only: (m,) float32 mu_min and (m,) bool
    #: whether its lower end is proved too (``exact.critical``).
    mu_min: np.ndarray | None = None
    mu_min_bracketed: np.ndarray | None = None


def sampled(ranks: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """Whether each grasp is in the seeded sample of ``fraction`` of all grasps.

    A hash of (rank, seed) compared with the fraction: the same grasps are
    drawn whatever the chunks, workers or resumption. The hash is
    splitmix64's: the mix of the seed starts a sequence and rank r's hash is
    the mix of its step r + 1, so rank 0 under seed 0 is drawn as rarely as
    any other (the mix of 0 is 0). It is read as u in (0, 1), an odd
    multiple of 2^-53: a fraction below 2^-53 draws no grasp, 1 draws all.

    Parameters
    ----------
    ranks : (K,) int64

    Returns
    -------
    (K,) bool
    """
    with np.errstate(over="ignore"):
        start = _splitmix64(np.array([seed % 2**64], dtype=np.uint64) + _GOLDEN_GAMMA)
        x = _splitmix64(start + (ranks.astype(np.uint64) + np.uint64(1)) * _GOLDEN_GAMMA)
    return ((x >> np.uint64(11)) | np.uint64(1)).astype(np.float64) * 2.0**-53 < fraction


#: splitmix64's increment, the odd integer nearest 2^64 / golden ratio.
_GOLDEN_GAMMA = np.uint64(0x9E3779B97F4A7C15)


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """splitmix64's output mix of each uint64 (a bijection; wraps around, so call under ``errstate(over="ignore")``)."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


class ChunkEvaluator:
    """Evaluates chunks of one contact set: filter, then the exact test.

    Parameters
    ----------
    contacts : Contacts
        n contacts (points and unit inward normals, each (n, 3)).
    mu : float
        Coulomb friction coefficient.
    use_filter : bool
        False sends every grasp to the exact test.
    exact : ExactOptions, optional
    """

    def __init__(self, contacts: Contacts, mu: float, use_filter: bool = True, exact: ExactOptions | None = None):
        # C-contiguous and writeable float64: the compiled kernels' one
        # signature (a read-only array, e.g. unpickled on a Dask worker,
        # would be another type and compile again). The positions times a
        # power of two (exact; verdicts and margins do not depend on scale),
        # so no product of lever arms under- or overflows at any scale.
        self.points = np.require(unit_scaled(contacts.points), dtype=np.float64, requirements=("C", "W"))
        self.normals = np.require(contacts.normals, dtype=np.float64, requirements=("C", "W"))
        self.n = len(self.points)
        self.theta = friction_half_angle(mu)
        self.tolerances = filter_tolerances()
        self.use_filter = use_filter
        self.exact = ExactOptions() if exact is None else exact
        self.stage = ExactStage(mu, want_margin=self.exact.margin, method=self.exact.method)
        # the pairs of contacts whose fingertip centres p - R n are closer than 2R,
        # from the unscaled positions (R is in the contacts' units)
        radius = self.exact.finger_radius
        self.close = None if radius is None else close_pairs(contacts.points, contacts.normals, radius)

    def __call__(self, start: int, stop: int) -> ChunkResult:
        """Evaluate the grasps of ranks [start, stop)."""
        start, stop = int(start), int(stop)
        if self.exact.labelled is None and stop > start:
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
        if self.exact.labelled is not None:
            return self._labelled_result(ranks, first, last, started)
        return self._decided(first, last, started, *self._survivors(ranks, 0, len(ranks)))

    def _filtered(self, ranks: np.ndarray, start: int, count: int, test: bool):
        """The chunk kernel (``filter.chunks.filter_chunk``) on ``ranks``, or the range of ``count`` from ``start`` when empty."""
        offsets, neighbours = (_NO_RANKS, _NO_RANKS) if self.close is None else self.close
        return compiled_kernels().filter_chunk(
            self.points, self.normals, ranks, start, count, offsets, neighbours, self.theta, *self.tolerances, test,
        )

    def _survivors(self, ranks: np.ndarray, start: int, count: int):
        """(combinations, ranks, rejected_force, rejected_torque, rejected_fingers) of the grasps that reach the exact stage."""
        _, combos, kept, rejected = self._filtered(ranks, start, count, self.use_filter)
        return combos, kept, int(rejected[1]), int(rejected[2]), int(rejected[0])

    def _decided(self, first, last, started, combos, ranks, rejected_force, rejected_torque, rejected_fingers=0) -> ChunkResult:
        """The exact stage on the (m, 4) grasps ``combos`` that reach it; ``first``..``last`` the chunk's ranks."""
        counts = Counts(grasps=len(ranks) + rejected_force + rejected_torque + rejected_fingers)
        counts.rejected_force, counts.rejected_torque = int(rejected_force), int(rejected_torque)
        counts.rejected_fingers = int(rejected_fingers)
        decided, filtered = self._exact(combos, counts)
        closure = decided.verdict == Verdict.FORCE_CLOSURE
        timing = Timing(filter_s=filtered - started, exact_s=time.perf_counter() - filtered)
        forces = decided.forces[closure] if self.exact.certificates else None
        margins = decided.margin[closure].astype(np.float32)
        result = ChunkResult(first, last, combos[closure], margins, counts, timing, forces)
        if self.exact.critical_friction:
            critical_of(self, result, decided[closure], combos[closure])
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
        # the filter's codes of every grasp, FINGERS where fingertips would overlap (never tested)
        reasons = self._filtered(ranks, 0, len(ranks), True)[0]
        apart = reasons != Reason.FINGERS
        combos = compiled_kernels().combinations_of_ranks(ranks, self.n)
        survivors = np.flatnonzero(reasons == Reason.PASSED) if self.use_filter else np.flatnonzero(apart)
        counts = Counts(grasps=len(ranks))
        counts.rejected_fingers = len(ranks) - int(np.count_nonzero(apart))
        if self.use_filter:
            counts.rejected_force = int(np.count_nonzero(reasons == Reason.FORCE))
            counts.rejected_torque = counts.grasps - counts.rejected_fingers - counts.rejected_force - survivors.size
        decided, filtered = self._exact(combos[survivors], counts)
        timing = Timing(filter_s=filtered - started, exact_s=time.perf_counter() - filtered)
        all_margins = np.full(len(ranks), np.nan, dtype=np.float32)
        all_margins[survivors] = decided.margin
        verdicts = np.full(len(ranks), Verdict.NOT_COMPUTED, dtype=np.int8)
        verdicts[survivors] = decided.verdict
        keep = verdicts != Verdict.NOT_COMPUTED
        if self.exact.labelled >= 1.0:
            keep[:] = True
        elif self.exact.labelled > 0.0:
            keep |= sampled(ranks, self.exact.labelled, self.exact.label_seed)
        forces = decided_forces_of(decided, survivors, len(ranks))[keep] if self.exact.certificates else None
        return ChunkResult(
            first, last, combos[keep], all_margins[keep], counts, timing, forces, reasons=reasons[keep], verdicts=verdicts[keep]
        )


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


def joined_results(parts: list[ChunkResult]) -> ChunkResult:
    """One result for consecutive parts of a chunk (in rank order): rows concatenated, counts and times added."""
    counts, timing = Counts(), Timing()
    for part in parts:
        counts.add(part.counts)
        timing.add(part.timing)
    def joined(name: str) -> np.ndarray | None:  # an optional column (forces, labels): present in every part or none
        values = [getattr(part, name) for part in parts]
        return None if values[0] is None else np.concatenate(values)

    return ChunkResult(
        parts[0].start,
        parts[-1].stop,
        joined("combinations"),
        joined("margins"),
        counts,
        timing,
        forces=joined("forces"),
        reasons=joined("reasons"),
        verdicts=joined("verdicts"),
        mu_min=joined("mu_min"),
        mu_min_bracketed=joined("mu_min_bracketed"),
    )


def critical_of(evaluator: ChunkEvaluator, result: ChunkResult, closure: ExactResult, combos: np.ndarray) -> None:
    """Add the force-closure rows' mu_min (``exact.critical``) to ``result``; its time counts as exact."""
    started = time.perf_counter()
    found = critical_frictions(
        evaluator.points[combos], evaluator.normals[combos], evaluator.stage.mu, closure.forces, closure.t_lo,
        evaluator.exact.method,
    )
    result.mu_min, result.mu_min_bracketed = found.mu_min, found.bracketed
    result.timing.exact_s += time.perf_counter() - started
