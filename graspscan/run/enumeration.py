"""``enumerate_grasps``: every grasp of a contact set, planned in chunks and run on an executor.

The run's ranks (all C(n, 4), a rank range, or an explicit array of ranks)
are cut into chunks by a ``ChunkPlan`` that computes each chunk from its
index, so nothing here grows with the size of the run: a run of C(100000, 4)
~ 4e18 grasps starts in the memory of its contacts. The chunks go to an
executor (``executors.make_executor``) that consumes them lazily, a bounded
window at a time, and returns their results in rank order.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
import pyarrow as pa

from ..constants import TIMED_ROUND_FLOOR_S
from ..contacts import Contacts
from ..errors import InvalidInputError
from ..io.schema import grasp_schema, record_batch
from ..ranks import FINGERS, ChunkPlan, check_rank_space
from ..record import Counts, ExecutionOptions, RowOptions, WorkOptions
from ..record.lengths import FingertipLimits
from ..record.parts import fingertip_limits_of
from ..validation import check_mu
from .chunk import ChunkInputs, Task
from .chunk_result import ChunkResult, Timing
from .executors import Executor, check_scheduler, default_workers, make_executor

#: Grasps per worker in the first (untimed) round of ``GraspEnumeration.estimate``'s
#: sample: each worker's first solves and array allocations are slower than the rest.
ESTIMATE_WARM_UP_GRASPS = 200

#: Grasps per worker in the first timed round; each later round is as many
#: more as the last round's rate says will take ``ESTIMATE_MIN_SECONDS``.
ESTIMATE_FIRST_GRASPS = 1000

#: A timed round at least this long (wall seconds, the pool's) times the run's
#: rate well: the pool's start and each task's round trip are then a small
#: part of it. A run whose whole sample is quicker is "too quick to time well".
ESTIMATE_MIN_SECONDS = 0.1

#: The sample never grows past this share of the run's grasps (nor past the
#: run): beyond it the estimate would cost a noticeable part of the run.
ESTIMATE_MAX_SHARE = 0.05

#: A run whose grasps take at most this long on one core runs in this
#: process: starting a pool of workers (each a process with its own exact
#: stage) costs more than the pool would save.
ONE_PROCESS_SECONDS = 0.25

#: Grasps the driver times (after a few untimed) to tell such a run, before any pool starts.
SMALL_RUN_PROBE_GRASPS = 400


@dataclass(frozen=True)
class RunEstimate:
    """How long a run takes at this machine's rate, from a timed sample on the run's own pool.

    ``seconds_per_grasp`` is wall time per grasp with every worker of the
    run's executor busy (the sample ran through it, so its pool, its
    processes and the machine's load at the time are in it); ``workers`` is
    how many there are (None: a Dask cluster). ``startup_s`` is the time
    the run spent before its first chunk (loading, sampling, the pool's
    start, the sample itself). ``trusted`` is False when even the largest
    sample allowed (``ESTIMATE_MAX_SHARE`` of the run) took less than
    ``ESTIMATE_MIN_SECONDS``: too quick to time well, so no duration is said.
    """

    grasps: int
    seconds_per_grasp: float
    sampled: int
    workers: int | None
    startup_s: float = 0.0
    trusted: bool = True

    @property
    def seconds(self) -> float:
        """Wall seconds of the whole run: its start-up and ``grasps`` at the measured rate."""
        return self.startup_s + self.grasps * self.seconds_per_grasp

    def for_grasps(self, grasps: int, startup_s: float | None = None) -> RunEstimate:
        """The same rate for another number of grasps (what a resumed run has left), and its start-up so far."""
        return replace(self, grasps=grasps, startup_s=self.startup_s if startup_s is None else startup_s)

    def describe(self) -> str:
        """E.g. ``3,374,999,250,000 grasps, about 290 days on 2 workers at this machine's rate``."""
        where = "on a Dask cluster" if self.workers is None else f"on {self.workers} worker{'s' if self.workers != 1 else ''}"
        if not self.trusted:
            return f"{grasps_text(self.grasps)} grasps {where}: too quick to time well"
        return f"{grasps_text(self.grasps)} grasps, about {duration_text(self.seconds)} {where} at this machine's rate"


def grasps_text(count: int) -> str:
    """``3,921,225``: every digit, grouped, as the run's summary counts them."""
    return f"{count:,}"


def duration_text(seconds: float) -> str:
    """Two significant digits in the unit that suits: ``12 s``, ``38 min``, ``3.3 h``, ``290 days``, ``920,000 years``."""
    for unit, size, up_to in (("s", 1, 90), ("min", 60, 90 * 60), ("h", 3600, 48 * 3600), ("days", 86400, 730 * 86400)):
        if seconds < up_to:
            break
    else:
        unit, size = "years", 365.25 * 86400
    value = seconds / size
    if value <= 0:
        return f"0 {unit}"
    rounded = round(value, 1 - math.floor(math.log10(value)))  # two significant digits
    return f"{rounded:,.0f} {unit}" if rounded >= 10 else f"{rounded:.2g} {unit}"


class GraspEnumeration:
    """Every four-finger grasp of a contact set, evaluated chunk by chunk.

    Iterate to get one ``pyarrow.RecordBatch`` per chunk (possibly empty) of
    the force-closure grasps ``i, j, k, l, margin`` in rank order;
    ``counts`` grows as chunks arrive. ``table()`` collects everything.
    Chunks are made as they are needed (``tasks``), never listed.

    Parameters
    ----------
    contacts : Contacts
        n >= 4 contacts (at most ``ranks.MAX_CONTACTS``).
    mu : float
        Coulomb friction coefficient, > 0 (checked here, once for every worker).
    ranks : range or (K,) int, optional
        Evaluate only these lexicographic ranks: a ``range(A, B)`` (a part of
        the grasp space, chunked lazily: any size) or an array (deduplicated
        and sorted); default ``rows.ranks``, else all C(n, 4).
    work : WorkOptions, optional
        What each grasp gets: the filter or not (``use_filter``: the same
        rows, slower), margins (``margin=False``: verdicts only), proofs in
        the rows (``certificates=True``), mu_min, the exact stage's method.
    rows : RowOptions, optional
        Labelled rows (``labelled``: every grasp the exact test decided and a
        seeded fraction of the filter's rejections, with ``reason`` and
        ``verdict``), and the ranks when ``ranks`` is not given.
    fingertips : record.lengths.FingertipLimits, optional
        What the chunk worker skips grasps by, in the contacts' units: a
        run's ``SamplingOptions.fingertip_limits()``.
    finger_radius, max_span : float, optional
        Shorthands for ``fingertips`` (not with it): skip the grasps whose
        fingertips of this radius would overlap, and those whose fingertip
        centres (``fingertips``) are farther apart than the span.
    execution : ExecutionOptions, optional
        Local workers (default all cores) or a Dask scheduler's address
        (``tcp://HOST:PORT``, needs ``pip install 'graspscan[dask]'``), and
        the grasps per chunk (default ``record.DEFAULT_CHUNK_SIZE``).
    use_filter, workers, chunk_size, scheduler : optional
        Shorthands for ``work`` and ``execution`` (not with them).
    """

    def __init__(
        self,
        contacts: Contacts,
        mu: float,
        *,
        ranks=None,
        work: WorkOptions | None = None,
        rows: RowOptions | None = None,
        fingertips: FingertipLimits | None = None,
        finger_radius: float | None = None,
        max_span: float | None = None,
        execution: ExecutionOptions | None = None,
        use_filter: bool | None = None,
        workers: int | None = None,
        chunk_size: int | None = None,
        scheduler: str | None = None,
    ):
        n = len(contacts)
        if n < FINGERS:
            raise InvalidInputError(f"need at least 4 contacts for a four-finger grasp, got n = {n}")
        space = check_rank_space(n)
        if work is not None and use_filter is not None:
            raise InvalidInputError("give work or use_filter, not both")
        self.work = work if work is not None else WorkOptions(use_filter=True if use_filter is None else use_filter)
        self.rows = RowOptions() if rows is None else rows
        lengths = {name: value for name, value in (("finger_radius", finger_radius), ("max_span", max_span)) if value is not None}
        if fingertips is not None and lengths:
            raise InvalidInputError(f"give fingertips or {', '.join(lengths)}, not both")
        fingertips = fingertips if fingertips is not None else fingertip_limits_of(**lengths)
        self.inputs = ChunkInputs(contacts, check_mu(mu), self.work, self.rows, fingertips)  # checked before any worker starts
        self.contacts = contacts
        self.mu = self.inputs.mu
        self.fingertips = fingertips
        self.execution = execution_options(execution, workers=workers, chunk_size=chunk_size, scheduler=scheduler)
        self.workers = worker_count(self.execution)
        self.chunk_size = self.execution.chunk_size
        self.scheduler = self.execution.scheduler
        if self.scheduler is not None:
            check_scheduler(self.scheduler)
        if ranks is None:
            ranks = self.rows.rank_range(space)
        self.explicit_ranks: np.ndarray | None = None
        if ranks is None:
            self.rank_range = (0, space)
        elif isinstance(ranks, range):  # a contiguous part of the grasp space, e.g. --ranks A:B
            if ranks.step != 1 or not 0 <= ranks.start < ranks.stop <= space:
                raise InvalidInputError(
                    f"a rank range A:B needs 0 <= A < B <= C({n}, 4) = {space:,}, got {ranks.start}:{ranks.stop}"
                    + (f" with step {ranks.step}" if ranks.step != 1 else "")
                )
            self.rank_range = (ranks.start, ranks.stop)
        else:  # a subset of the grasp space, e.g. the random sample of graspscan bench
            self.explicit_ranks = np.unique(np.asarray(ranks, dtype=np.int64))
            self.rank_range = None
        if self.explicit_ranks is None:
            self.plan = ChunkPlan(*self.rank_range, self.chunk_size)
        else:
            self.plan = ChunkPlan(0, len(self.explicit_ranks), self.chunk_size)  # chunks of positions in the array
        self.total = self.plan.grasps
        self.schema = grasp_schema(
            n, margin=self.work.margin, certificates=self.work.certificates, labelled=self.rows.labelled is not None,
            critical_friction=self.work.critical_friction,
        )
        self.counts = Counts()
        self.timing = Timing()
        self._executor: Executor | None = None  # opened by ``estimate``, then used by ``results``
        self._one_process: bool | None = None  # whether the run is small enough for this process (``executor``)

    @property
    def chunk_count(self) -> int:
        return len(self.plan)

    def tasks(self, first_chunk: int = 0) -> Iterator[Task]:
        """The chunks from ``first_chunk`` on, made one at a time as they are drawn."""
        if self.explicit_ranks is None:
            return self.plan.ranges(first_chunk)
        return (self.explicit_ranks[a:b] for a, b in self.plan.ranges(first_chunk))

    def executor(self, task_count: int | None = None) -> Executor:
        """A fresh executor for ``task_count`` chunks (default all): the pool or the cluster connection starts here.

        A run of several chunks for local workers that takes at most
        ``ONE_PROCESS_SECONDS`` on one core (``fits_one_process``) runs in
        this process, with no pool.
        """
        return make_executor(
            self.inputs, workers=self.local_workers(), task_count=self.chunk_count if task_count is None else task_count,
            scheduler=self.scheduler,
        )

    def local_workers(self) -> int:
        """The processes the run's local executor uses: ``workers``, or 1 for a run that fits one process."""
        if self.scheduler is None and self.workers > 1 and self.chunk_count > 1 and self.fits_one_process():
            return 1
        return self.workers

    def fits_one_process(self) -> bool:
        """Whether all the run's grasps take at most ``ONE_PROCESS_SECONDS`` on one core.

        Timed here, on ``SMALL_RUN_PROBE_GRASPS`` random grasps of the run
        (after a few untimed ones: a process's first solves are slower), once.
        """
        if self._one_process is None:
            ranks = self._sample_ranks(np.random.default_rng(0), min(self.total, SMALL_RUN_PROBE_GRASPS))
            evaluator = self.inputs.evaluator()
            evaluator.evaluate(ranks[: len(ranks) // 8])
            started = time.perf_counter()
            evaluator.evaluate(ranks)
            self._one_process = self.total * (time.perf_counter() - started) / max(len(ranks), 1) <= ONE_PROCESS_SECONDS
        return self._one_process

    def estimate(
        self, rng=0, *, min_seconds: float = ESTIMATE_MIN_SECONDS, max_share: float = ESTIMATE_MAX_SHARE
    ) -> RunEstimate:
        """Time random grasps of this run on the executor the run will use, and scale to all of them.

        The executor (the local pool, this process, or the Dask cluster) is
        started here and kept for ``results``, so its start is measured once
        and paid once. Its workers first get a small untimed round each, then
        timed rounds of random grasps, each larger, until one lasts
        ``min_seconds`` or the sample reaches ``max_share`` of the run.

        Parameters
        ----------
        rng : {numpy.random.Generator, int, None}
            Picks the sampled grasps; the run's output does not depend on it.
        min_seconds, max_share : float
            When a timed round is long enough, and how large the sample may grow.

        Returns
        -------
        RunEstimate
            The wall rate per grasp; ``startup_s`` the time this took (the
            executor's start and the sample).
        """
        started = time.perf_counter()
        workers = None if self.scheduler is not None else min(self.local_workers(), self.chunk_count)
        if self.total < 1:
            return RunEstimate(self.total, 0.0, 0, workers)
        executor = self._open_executor()
        width = workers or 4  # tasks per round: every worker busy (a cluster's size is unknown here)
        generator = np.random.default_rng(rng)
        budget = max(1, min(self.total, int(max_share * self.total)))
        self._run_sample(executor, self._sample_ranks(generator, min(budget, ESTIMATE_WARM_UP_GRASPS * width)), width)
        count = min(budget, ESTIMATE_FIRST_GRASPS * width)
        while True:
            ranks = self._sample_ranks(generator, count)
            round_started = time.perf_counter()
            self._run_sample(executor, ranks, width)
            seconds = time.perf_counter() - round_started
            per_grasp = seconds / len(ranks)
            if seconds >= min_seconds or count >= budget:
                break
            # as many as the rate says fill the round, at least twice and at most 32 times the last
            count = min(budget, int(count * min(32.0, max(2.0, 1.2 * min_seconds / max(seconds, TIMED_ROUND_FLOOR_S)))))
        trusted = seconds >= min_seconds
        return RunEstimate(self.total, per_grasp, len(ranks), workers, time.perf_counter() - started, trusted)

    def _sample_ranks(self, generator: np.random.Generator, count: int) -> np.ndarray:
        """(m,) int64, ascending: ``count`` random ranks of this run (fewer, deduplicated)."""
        positions = np.unique(generator.integers(0, self.total, size=count, dtype=np.int64))
        return self.rank_range[0] + positions if self.explicit_ranks is None else self.explicit_ranks[positions]

    @staticmethod
    def _run_sample(executor: Executor, ranks: np.ndarray, width: int) -> None:
        """Evaluate ``ranks`` on ``executor`` as ``width`` tasks (one per worker); the results are dropped."""
        pieces = [np.ascontiguousarray(piece) for piece in np.array_split(ranks, min(width, len(ranks))) if len(piece)]
        for _ in executor.run(pieces):
            pass

    def _open_executor(self) -> Executor:
        """The run's executor, started on first use and kept until ``results`` ends (or ``close``)."""
        if self._executor is None:
            self._executor = self.executor()
        return self._executor

    def close(self) -> None:
        """Stop an executor ``estimate`` started that no ``results`` took (a run refused after its estimate)."""
        if self._executor is not None:
            executor, self._executor = self._executor, None
            executor.close()

    def results(self, first_chunk: int = 0) -> Iterator[tuple[int, ChunkResult]]:
        """``(chunk index, result)`` for chunks ``first_chunk, first_chunk + 1, ...`` in order.

        ``counts`` and ``timing`` grow as results arrive. Skipping the first
        chunks is how a resumed run continues; with nothing left to run, no
        executor starts.
        """
        if first_chunk >= self.chunk_count:
            self.close()
            return
        executor, self._executor = self._executor or self.executor(self.chunk_count - first_chunk), None
        try:
            for index, result in enumerate(executor.run(self.tasks(first_chunk)), start=first_chunk):
                self.counts.add(result.counts)
                self.timing.add(result.timing)
                yield index, result
        finally:
            executor.close()

    def __iter__(self) -> Iterator[pa.RecordBatch]:
        results = self.results()
        try:
            for _, result in results:
                yield record_batch(result, self.schema)
        finally:
            results.close()  # stops the executor now, not when garbage-collected

    def table(self) -> pa.Table:
        return pa.Table.from_batches(list(self), schema=self.schema)


def worker_count(execution: ExecutionOptions) -> int:
    """The local workers of ``execution``: those given, else all cores this process may run on."""
    return default_workers() if execution.workers is None else int(execution.workers)


def execution_options(execution: ExecutionOptions | None = None, **given) -> ExecutionOptions:
    """``execution``, or one made of the keywords ``workers``, ``chunk_size``, ``scheduler`` (not both)."""
    shorthand = {name: value for name, value in given.items() if value is not None}
    if execution is not None and shorthand:
        raise InvalidInputError(f"give execution or {', '.join(shorthand)}, not both")
    return execution if execution is not None else ExecutionOptions(**shorthand)


def enumerate_grasps(contacts: Contacts, mu: float, **options) -> GraspEnumeration:
    """All force-closure grasps of ``contacts``, for planners: ``GraspEnumeration(contacts, mu, **options)``.

    Returns
    -------
    GraspEnumeration
        Iterable of record batches ``i, j, k, l, margin`` in rank order,
        with ``counts`` and ``table()``.
    """
    return GraspEnumeration(contacts, mu, **options)
