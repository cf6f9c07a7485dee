"""The chunk worker, the executors that run chunks, and ``enumerate_grasps``.

One chunk is the unit of work everywhere: ranks [a, b) of the C(n, 4)
four-finger grasps in lexicographic order (``combinations``). A worker gathers
the chunk's (K, 4, 3) points and normals, runs the positive-span filter
(``span``), sends the survivors to the exact test (``closure``) and returns
the force-closure rows with the chunk's counts. Executors run chunks and hand
results back in rank order, so the output never depends on the number of
workers. ``dask_executor.DaskExecutor`` (optional extra) runs them on a Dask
cluster under the same ``Executor`` protocol.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, field
from typing import Protocol

import numpy as np
import pyarrow as pa

from .closure import MarginSolver, margins_of
from .combinations import FINGERS, chunk_ranges, combinations_from_ranks, grasp_count
from .constants import tol
from .contacts import Contacts
from .errors import InvalidInputError
from .span import PASSED, REJECTED_BY_FORCE, friction_half_angle, reasons_of

#: Grasps per chunk unless told otherwise: large enough for the vectorized
#: filter to run at full speed, small enough that a chunk's arrays stay tens
#: of megabytes.
DEFAULT_CHUNK_SIZE = 50_000

#: One unit of work: a rank range [start, stop) or an ascending array of ranks.
Task = tuple[int, int] | np.ndarray

#: Chunks submitted ahead of the one being written, per worker: keeps every
#: worker busy while bounding the driver's memory.
LOOKAHEAD_PER_WORKER = 2


@dataclass
class Counts:
    """What a run (or a chunk) did with its grasps.

    grasps = rejected_force + rejected_torque + exact_checks, and
    exact_checks >= force_closure.
    """

    grasps: int = 0
    rejected_force: int = 0
    rejected_torque: int = 0
    exact_checks: int = 0
    force_closure: int = 0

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
    """

    start: int
    stop: int
    combinations: np.ndarray
    margins: np.ndarray
    counts: Counts = field(default_factory=Counts)
    timing: Timing = field(default_factory=Timing)
    #: Labelled runs only (``ChunkEvaluator(labelled=...)``): the rows are every kept
    #: grasp, not just the force-closure ones; reasons (m,) int8 are the filter's codes
    #: (``span``), verdicts (m,) int8 ``VERDICT_*``, margins NaN where not computed.
    reasons: np.ndarray | None = None
    verdicts: np.ndarray | None = None


#: The exact verdict of a labelled row: not computed (the filter rejected the
#: grasp), not force closure, force closure.
VERDICT_NOT_COMPUTED, VERDICT_NOT_FORCE_CLOSURE, VERDICT_FORCE_CLOSURE = -1, 0, 1


def sampled(ranks: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """Whether each grasp is in the seeded sample of ``fraction`` of all grasps.

    A hash of (rank, seed) (splitmix64) compared with the fraction: the same
    grasps are drawn whatever the chunks, workers or resumption.

    Parameters
    ----------
    ranks : (K,) int64

    Returns
    -------
    (K,) bool
    """
    with np.errstate(over="ignore"):
        x = ranks.astype(np.uint64) + np.uint64(seed % 2**64) * np.uint64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        x = x ^ (x >> np.uint64(31))
    return (x >> np.uint64(11)).astype(np.float64) * 2.0**-53 < fraction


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
    labelled : float or None
        None: the rows are the force-closure grasps. A fraction F in [0, 1]:
        the rows are labelled grasps (``ChunkResult.reasons``/``verdicts``):
        every grasp the exact test decided, and the seeded sample
        (``sampled``) of F of those the filter rejected; 1 keeps every grasp.
    label_seed : int
        The sample's seed.
    """

    def __init__(
        self, contacts: Contacts, mu: float, use_filter: bool = True, labelled: float | None = None, label_seed: int = 0
    ):
        self.points = np.ascontiguousarray(contacts.points, dtype=np.float64)
        self.normals = np.ascontiguousarray(contacts.normals, dtype=np.float64)
        self.n = len(self.points)
        self.theta = friction_half_angle(mu)
        self.use_filter = use_filter
        self.solver = MarginSolver(mu)
        self.labelled = labelled
        self.label_seed = label_seed

    def __call__(self, start: int, stop: int) -> ChunkResult:
        """Evaluate the grasps of ranks [start, stop)."""
        return self.evaluate(np.arange(start, stop, dtype=np.int64))

    def evaluate(self, ranks: np.ndarray) -> ChunkResult:
        """Evaluate the grasps of the given ranks (ascending), e.g. a random sample.

        Parameters
        ----------
        ranks : (K,) int64
        """
        started = time.perf_counter()
        combos = combinations_from_ranks(ranks, self.n)
        points, normals = self.points[combos], self.normals[combos]  # (K, 4, 3) each
        counts = Counts(grasps=len(ranks))
        reasons = None
        if self.use_filter or self.labelled is not None:
            reasons = reasons_of(points, normals, self.theta)
        if self.use_filter:
            survivors = np.flatnonzero(reasons == PASSED)
            counts.rejected_force = int(np.count_nonzero(reasons == REJECTED_BY_FORCE))
            counts.rejected_torque = counts.grasps - counts.rejected_force - survivors.size
        else:
            survivors = np.arange(len(ranks))
        filtered = time.perf_counter()
        counts.exact_checks = int(survivors.size)
        margins = margins_of(points[survivors], normals[survivors], self.solver)
        closure = margins > tol.margin
        counts.force_closure = int(np.count_nonzero(closure))
        timing = Timing(filter_s=filtered - started, exact_s=time.perf_counter() - filtered)
        first, last = (int(ranks[0]), int(ranks[-1]) + 1) if len(ranks) else (0, 0)
        if self.labelled is not None:
            keep, all_margins, verdicts = self._labelled_rows(ranks, survivors, margins, closure)
            return ChunkResult(
                first, last, combos[keep], all_margins[keep], counts, timing, reasons=reasons[keep], verdicts=verdicts[keep]
            )
        return ChunkResult(first, last, combos[survivors[closure]], margins[closure].astype(np.float32), counts, timing)

    def _labelled_rows(self, ranks, survivors, margins, closure):
        """Which grasps of a chunk are labelled rows, and their (K,) float32 margins and int8 verdicts.

        The rows: the exact test's grasps and the sampled filter rejections
        (every grasp when ``labelled`` is 1).
        """
        all_margins = np.full(len(ranks), np.nan, dtype=np.float32)
        all_margins[survivors] = margins
        verdicts = np.full(len(ranks), VERDICT_NOT_COMPUTED, dtype=np.int8)
        verdicts[survivors] = np.where(closure, VERDICT_FORCE_CLOSURE, VERDICT_NOT_FORCE_CLOSURE)
        keep = verdicts != VERDICT_NOT_COMPUTED
        if self.labelled >= 1.0:
            keep[:] = True
        elif self.labelled > 0.0:
            keep |= sampled(ranks, self.labelled, self.label_seed)
        return keep, all_margins, verdicts


class Executor(Protocol):
    """Runs chunks and yields their results in the order the ranges were given."""

    def run(self, tasks: Iterable[Task]) -> Iterator[ChunkResult]: ...

    def close(self) -> None: ...


class InProcessExecutor:
    """Runs every chunk in the calling process (``workers=1``)."""

    def __init__(self, evaluator: ChunkEvaluator):
        self.evaluator = evaluator

    def run(self, ranges: Iterable[Task]) -> Iterator[ChunkResult]:
        for task in ranges:
            yield evaluate_task(self.evaluator, task)

    def close(self) -> None:
        pass


_worker_evaluator: ChunkEvaluator | None = None


def _init_worker(contacts: Contacts, mu: float, use_filter: bool, labels: tuple = ()) -> None:
    """Pool initializer: each worker receives the contacts once."""
    global _worker_evaluator
    # Ctrl-C reaches the whole process group; the driver alone handles it
    # and terminates the pool, so workers ignore it instead of printing.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A forked worker inherits the driver's SIGTERM handler; the pool stops
    # workers with SIGTERM, which must simply end them.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker_evaluator = ChunkEvaluator(contacts, mu, use_filter, *labels)


def _run_chunk(task: Task) -> ChunkResult:
    assert _worker_evaluator is not None, "worker not initialised"
    return evaluate_task(_worker_evaluator, task)


def evaluate_task(evaluator: ChunkEvaluator, task: Task) -> ChunkResult:
    """A task is a rank range (start, stop) or an ascending array of ranks."""
    if isinstance(task, np.ndarray):
        return evaluator.evaluate(task)
    return evaluator(*task)


class ProcessPoolExecutor:
    """Runs chunks on a multiprocessing pool with bounded look-ahead.

    Parameters
    ----------
    contacts, mu, use_filter
        As for ``ChunkEvaluator``; sent to each worker once.
    workers : int
        Number of worker processes (>= 1).
    """

    def __init__(self, contacts: Contacts, mu: float, use_filter: bool, workers: int, labels: tuple = ()):
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self.workers = workers
        self.pool = context.Pool(workers, initializer=_init_worker, initargs=(contacts, mu, use_filter, labels))

    def run(self, tasks: Iterable[Task]) -> Iterator[ChunkResult]:
        pending: deque = deque()
        limit = LOOKAHEAD_PER_WORKER * self.workers
        for task in tasks:
            pending.append(self.pool.apply_async(_run_chunk, (task,)))
            if len(pending) >= limit:
                yield pending.popleft().get()
        while pending:
            yield pending.popleft().get()

    def close(self) -> None:
        self.pool.terminate()
        self.pool.join()


def default_workers() -> int:
    """All cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def grasp_schema(n: int, labelled: bool = False) -> pa.Schema:
    """design.md's grasp rows: contact ids (uint16, uint32 past 65535) and margin.

    Labelled rows (``--all-grasps``, ``--sample-rejected``) add ``reason``
    (int8, the filter's code of ``span``) and ``verdict`` (int8, ``VERDICT_*``);
    their margin is NaN where the exact test did not run.
    """
    index_type = pa.uint16() if n <= 65536 else pa.uint32()
    labels = [("reason", pa.int8()), ("verdict", pa.int8())] if labelled else []
    return pa.schema([(name, index_type) for name in "ijkl"] + [("margin", pa.float32())] + labels)


def record_batch(result: ChunkResult, schema: pa.Schema) -> pa.RecordBatch:
    """A chunk's rows as a record batch of ``schema``."""
    index_dtype = schema.field("i").type.to_pandas_dtype()
    columns = [pa.array(result.combinations[:, c].astype(index_dtype)) for c in range(FINGERS)]
    columns.append(pa.array(result.margins))
    if "reason" in schema.names:
        columns += [pa.array(result.reasons), pa.array(result.verdicts)]
    return pa.RecordBatch.from_arrays(columns, schema=schema)


class GraspEnumeration:
    """Every four-finger grasp of a contact set, evaluated chunk by chunk.

    Iterate to get one ``pyarrow.RecordBatch`` per chunk (possibly empty) of
    the force-closure grasps ``i, j, k, l, margin`` in rank order;
    ``counts`` grows as chunks arrive. ``table()`` collects everything.
    """

    def __init__(
        self, contacts: Contacts, mu: float, *, workers=None, use_filter=True, chunk_size=None, ranks=None, scheduler=None,
        labelled=None, label_seed=0,
    ):
        n = len(contacts)
        if n < FINGERS:
            raise InvalidInputError(f"need at least 4 contacts for a four-finger grasp, got n = {n}")
        friction_half_angle(mu)  # validate mu before any worker starts
        self.contacts = contacts
        self.mu = mu
        self.use_filter = use_filter
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise InvalidInputError(f"workers must be >= 1, got {workers}")
        self.chunk_size = DEFAULT_CHUNK_SIZE if chunk_size is None else int(chunk_size)
        if self.chunk_size < 1:
            raise InvalidInputError(f"chunk size must be >= 1, got {chunk_size}")
        if scheduler is not None:
            from .dask_executor import check_scheduler_address  # dask is an optional extra

            check_scheduler_address(scheduler)
        self.scheduler = scheduler
        if ranks is None:
            self.total = grasp_count(n)
            self.tasks: list[Task] = chunk_ranges(self.total, self.chunk_size)
        else:  # a subset of the grasp space, e.g. the random sample of graspscan bench
            ranks = np.unique(np.asarray(ranks, dtype=np.int64))
            self.total = len(ranks)
            self.tasks = [ranks[a:b] for a, b in chunk_ranges(self.total, self.chunk_size)]
        if labelled is not None and not 0.0 <= float(labelled) <= 1.0:
            raise InvalidInputError(f"the sampled fraction of rejected grasps must be in [0, 1], got {labelled}")
        self.labelled = None if labelled is None else float(labelled)
        self.label_seed = int(label_seed)
        self.labels = () if self.labelled is None else (self.labelled, self.label_seed)
        self.schema = grasp_schema(n, labelled=self.labelled is not None)
        self.counts = Counts()
        self.timing = Timing()

    def executor(self, task_count: int | None = None) -> Executor:
        """A fresh executor for ``task_count`` chunks (default all): the pool or the cluster connection starts here."""
        task_count = len(self.tasks) if task_count is None else task_count
        if self.scheduler is not None:
            from .dask_executor import DaskExecutor  # dask is an optional extra

            return DaskExecutor(self.scheduler, self.contacts, self.mu, self.use_filter, labels=self.labels)
        if self.workers == 1 or task_count <= 1:
            return InProcessExecutor(ChunkEvaluator(self.contacts, self.mu, self.use_filter, *self.labels))
        return ProcessPoolExecutor(self.contacts, self.mu, self.use_filter, min(self.workers, task_count), self.labels)

    def results(self, first_chunk: int = 0) -> Iterator[tuple[int, ChunkResult]]:
        """``(chunk index, result)`` for chunks ``first_chunk, first_chunk + 1, ...`` in order.

        ``counts`` and ``timing`` grow as results arrive. Skipping the first
        chunks is how a resumed run continues; with nothing left to run, no
        executor starts.
        """
        tasks = self.tasks[first_chunk:]
        if not tasks:
            return
        executor = self.executor(len(tasks))
        try:
            for index, result in enumerate(executor.run(tasks), start=first_chunk):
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


def enumerate_grasps(
    contacts: Contacts, mu: float, *, workers=None, use_filter=True, chunk_size=None, ranks=None, scheduler=None,
    labelled=None, label_seed=0,
):
    """All force-closure grasps of ``contacts``, for planners.

    Parameters
    ----------
    contacts : Contacts
        n >= 4 contacts.
    mu : float
        Coulomb friction coefficient, > 0.
    workers : int, optional
        Worker processes; default all cores.
    use_filter : bool
        False sends every grasp to the exact test (same rows, slower).
    chunk_size : int, optional
        Grasps per chunk (default ``DEFAULT_CHUNK_SIZE``).
    ranks : (K,) int, optional
        Evaluate only the grasps of these lexicographic ranks (deduplicated
        and sorted); default all C(n, 4).
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://HOST:PORT``): run
        the chunks on that cluster instead of local processes (``workers``
        is then unused). Needs ``pip install 'graspscan[dask]'``.
    labelled : float, optional
        Labelled grasps instead of the force-closure ones (``ChunkEvaluator``):
        every grasp the exact test decided and this seeded fraction of the
        filter's rejections (1: every grasp), with ``reason`` and ``verdict``.
    label_seed : int
        The seed of that sample.

    Returns
    -------
    GraspEnumeration
        Iterable of record batches ``i, j, k, l, margin`` in rank order,
        with ``counts`` and ``table()``.
    """
    return GraspEnumeration(
        contacts, mu, workers=workers, use_filter=use_filter, chunk_size=chunk_size, ranks=ranks, scheduler=scheduler,
        labelled=labelled, label_seed=label_seed,
    )
