"""The chunk worker, the executors that run chunks, and ``enumerate_grasps``.

One chunk is the unit of work everywhere: ranks [a, b) of the C(n, 4)
four-finger grasps in lexicographic order (``combinations``). A worker gathers
the chunk's (K, 4, 3) points and normals, runs the positive-span filter
(``span``), sends the survivors to the exact stage (``exact.decide``) and returns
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

from .combinations import FINGERS, chunk_ranges, combinations_from_ranks, grasp_count
from .contacts import Contacts
from .errors import InvalidInputError
from .exact import FORCE_CLOSURE, UNDECIDED, ExactStage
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
    exact_checks >= force_closure + undecided. ``undecided``: grasps the exact
    stage could prove neither force closure nor not (``exact.certificate``);
    they are not written (treated as not force closure).
    """

    grasps: int = 0
    rejected_force: int = 0
    rejected_torque: int = 0
    exact_checks: int = 0
    force_closure: int = 0
    undecided: int = 0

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


@dataclass(frozen=True)
class ExactOptions:
    """How the exact stage runs and what it returns.

    margin : bool
        False: verdicts only (no margin column; the stage stops at a proof).
    certificates : bool
        Return each force-closure grasp's forces (its proof) for the output.
    method : {"auto", "clarabel"}
        ``exact.decide``'s solver choice.
    """

    margin: bool = True
    certificates: bool = False
    method: str = "auto"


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
        self.points = np.ascontiguousarray(contacts.points, dtype=np.float64)
        self.normals = np.ascontiguousarray(contacts.normals, dtype=np.float64)
        self.n = len(self.points)
        self.theta = friction_half_angle(mu)
        self.use_filter = use_filter
        self.exact = ExactOptions() if exact is None else exact
        self.stage = ExactStage(mu, want_margin=self.exact.margin, method=self.exact.method)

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
        if self.use_filter:
            reasons = reasons_of(points, normals, self.theta)
            survivors = np.flatnonzero(reasons == PASSED)
            counts.rejected_force = int(np.count_nonzero(reasons == REJECTED_BY_FORCE))
            counts.rejected_torque = counts.grasps - counts.rejected_force - survivors.size
        else:
            survivors = np.arange(len(ranks))
        filtered = time.perf_counter()
        counts.exact_checks = int(survivors.size)
        decided = self.stage.decide(points[survivors], normals[survivors])
        closure = decided.verdict == FORCE_CLOSURE
        counts.force_closure = int(np.count_nonzero(closure))
        counts.undecided = int(np.count_nonzero(decided.verdict == UNDECIDED))
        timing = Timing(filter_s=filtered - started, exact_s=time.perf_counter() - filtered)
        first, last = (int(ranks[0]), int(ranks[-1]) + 1) if len(ranks) else (0, 0)
        forces = decided.forces[closure] if self.exact.certificates else None
        margins = decided.margin[closure].astype(np.float32)
        return ChunkResult(first, last, combos[survivors[closure]], margins, counts, timing, forces)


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


def _init_worker(contacts: Contacts, mu: float, use_filter: bool, exact: ExactOptions | None = None) -> None:
    """Pool initializer: each worker receives the contacts once."""
    global _worker_evaluator
    # Ctrl-C reaches the whole process group; the driver alone handles it
    # and terminates the pool, so workers ignore it instead of printing.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A forked worker inherits the driver's SIGTERM handler; the pool stops
    # workers with SIGTERM, which must simply end them.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker_evaluator = ChunkEvaluator(contacts, mu, use_filter, exact)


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

    def __init__(self, contacts: Contacts, mu: float, use_filter: bool, workers: int, exact: ExactOptions | None = None):
        methods = multiprocessing.get_all_start_methods()
        context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
        self.workers = workers
        self.pool = context.Pool(workers, initializer=_init_worker, initargs=(contacts, mu, use_filter, exact))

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


#: The certificate column: the 12 float64 forces (contact frames, normal
#: component first, contact by contact) that prove a row force closure.
FORCES_TYPE = pa.list_(pa.float64(), 12)


def grasp_schema(n: int, margin: bool = True, certificates: bool = False) -> pa.Schema:
    """design.md's grasp rows: contact ids (uint16, uint32 past 65535), margin, and optionally forces."""
    index_type = pa.uint16() if n <= 65536 else pa.uint32()
    fields = [(name, index_type) for name in "ijkl"]
    fields += [("margin", pa.float32())] if margin else []
    fields += [("forces", FORCES_TYPE)] if certificates else []
    return pa.schema(fields)


def record_batch(result: ChunkResult, schema: pa.Schema) -> pa.RecordBatch:
    """A chunk's rows as a record batch of ``schema``."""
    index_dtype = schema.field("i").type.to_pandas_dtype()
    columns = [pa.array(result.combinations[:, c].astype(index_dtype)) for c in range(FINGERS)]
    if "margin" in schema.names:
        columns.append(pa.array(result.margins))
    if "forces" in schema.names:
        forces = np.ascontiguousarray(result.forces, dtype=np.float64).reshape(-1)
        columns.append(pa.FixedSizeListArray.from_arrays(pa.array(forces), 12))
    return pa.RecordBatch.from_arrays(columns, schema=schema)


class GraspEnumeration:
    """Every four-finger grasp of a contact set, evaluated chunk by chunk.

    Iterate to get one ``pyarrow.RecordBatch`` per chunk (possibly empty) of
    the force-closure grasps ``i, j, k, l, margin`` in rank order;
    ``counts`` grows as chunks arrive. ``table()`` collects everything.
    """

    def __init__(
        self,
        contacts: Contacts,
        mu: float,
        *,
        workers=None,
        use_filter=True,
        chunk_size=None,
        ranks=None,
        scheduler=None,
        exact: ExactOptions | None = None,
    ):
        n = len(contacts)
        if n < FINGERS:
            raise InvalidInputError(f"need at least 4 contacts for a four-finger grasp, got n = {n}")
        friction_half_angle(mu)  # validate mu before any worker starts
        self.contacts = contacts
        self.mu = mu
        self.use_filter = use_filter
        self.exact = ExactOptions() if exact is None else exact
        ExactStage(mu, method=self.exact.method)  # validate the method before any worker starts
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
        self.schema = grasp_schema(n, margin=self.exact.margin, certificates=self.exact.certificates)
        self.counts = Counts()
        self.timing = Timing()

    def executor(self, task_count: int | None = None) -> Executor:
        """A fresh executor for ``task_count`` chunks (default all): the pool or the cluster connection starts here."""
        task_count = len(self.tasks) if task_count is None else task_count
        if self.scheduler is not None:
            from .dask_executor import DaskExecutor  # dask is an optional extra

            return DaskExecutor(self.scheduler, self.contacts, self.mu, self.use_filter, exact=self.exact)
        if self.workers == 1 or task_count <= 1:
            return InProcessExecutor(ChunkEvaluator(self.contacts, self.mu, self.use_filter, self.exact))
        return ProcessPoolExecutor(self.contacts, self.mu, self.use_filter, min(self.workers, task_count), self.exact)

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
    contacts: Contacts,
    mu: float,
    *,
    workers=None,
    use_filter=True,
    chunk_size=None,
    ranks=None,
    scheduler=None,
    exact: ExactOptions | None = None,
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
    exact : ExactOptions, optional
        Verdicts only (``margin=False``), certificates in the rows
        (``certificates=True``), the exact stage's method.

    Returns
    -------
    GraspEnumeration
        Iterable of record batches ``i, j, k, l, margin`` in rank order,
        with ``counts`` and ``table()``.
    """
    return GraspEnumeration(
        contacts,
        mu,
        workers=workers,
        use_filter=use_filter,
        chunk_size=chunk_size,
        ranks=ranks,
        scheduler=scheduler,
        exact=exact,
    )
