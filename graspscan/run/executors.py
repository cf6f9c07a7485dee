"""Executors run chunks and hand their results back in rank order; ``make_executor`` picks one.

An executor takes an iterable of tasks (``chunk.Task``: rank ranges or
rank arrays), consumes it lazily with a bounded look-ahead, and yields the
``ChunkResult`` of each task in the order given, so the output never depends
on where or how many workers run. The local ones live here; the Dask one
(optional extra) in ``dask``, which ``make_executor`` imports only
when a scheduler is named. The chunk worker (``chunk``) knows none of them.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Protocol

from ..contacts import Contacts
from ..compiled.loader import compiled_kernels
from .chunk import LOOKAHEAD_PER_WORKER, ChunkEvaluator, ChunkResult, ExactOptions, Task, evaluate_task


class Executor(Protocol):
    """Runs chunks and yields their results in the order the tasks were given."""

    def run(self, tasks: Iterable[Task]) -> Iterator[ChunkResult]: ...

    def close(self) -> None: ...


class InProcessExecutor:
    """Runs every chunk in the calling process (``workers=1``)."""

    def __init__(self, evaluator: ChunkEvaluator):
        self.evaluator = evaluator

    def run(self, tasks: Iterable[Task]) -> Iterator[ChunkResult]:
        for task in tasks:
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


class ProcessPoolExecutor:
    """Runs chunks on a multiprocessing pool with bounded look-ahead.

    Parameters
    ----------
    contacts, mu, use_filter, exact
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
        # Tasks are drawn from the iterable only as results go out: the
        # driver holds at most ``limit`` tasks and results, whatever the run's size.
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


def check_scheduler(address: str) -> str:
    """``address`` if it names a Dask scheduler; a one-line error if not, or if the extra is missing."""
    from .dask import check_scheduler_address  # dask is an optional extra

    return check_scheduler_address(address)


def make_executor(
    contacts: Contacts,
    mu: float,
    use_filter: bool,
    *,
    workers: int,
    task_count: int,
    scheduler: str | None = None,
    exact: ExactOptions | None = None,
) -> Executor:
    """The executor for a run of ``task_count`` chunks: the pool or the cluster connection starts here.

    ``scheduler`` (a Dask address) runs the chunks on that cluster; else one
    chunk, or one worker, runs in this process and more on a local pool of
    ``min(workers, task_count)`` processes.

    The compiled kernels are loaded here first, before any worker starts (a
    forked worker inherits them): a missing or stale module is one line now,
    not one per worker.
    """
    compiled_kernels()
    if scheduler is not None:
        from .dask import DaskExecutor  # dask is an optional extra

        return DaskExecutor(scheduler, contacts, mu, use_filter, exact=exact)
    if workers == 1 or task_count <= 1:
        return InProcessExecutor(ChunkEvaluator(contacts, mu, use_filter, exact))
    return ProcessPoolExecutor(contacts, mu, use_filter, min(workers, task_count), exact)
