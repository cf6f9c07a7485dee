"""Executors run chunks and hand their results back in rank order; ``make_executor`` picks one.

An executor takes an iterable of tasks (``chunk.Task``: rank ranges or
rank arrays), consumes it lazily with a bounded look-ahead, and yields the
``ChunkResult`` of each task in the order given, so the output never depends
on where or how many workers run. The local ones live here; the Dask one
(optional extra) in ``dask``, which ``make_executor`` imports only
when a scheduler is named. The chunk worker (``chunk``) knows none of them.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Protocol

from ..compiled.loader import compiled_kernels
from ..workers import worker_pool
from .chunk import LOOKAHEAD_PER_WORKER, ChunkEvaluator, ChunkInputs, Task, evaluate_task
from .chunk_result import ChunkResult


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


def _init_worker(inputs: ChunkInputs) -> None:
    """Pool initializer: each worker receives the contacts once (its signals are ``workers.worker_pool``'s)."""
    global _worker_evaluator
    _worker_evaluator = inputs.evaluator()


def _run_chunk(task: Task) -> ChunkResult:
    assert _worker_evaluator is not None, "worker not initialised"
    return evaluate_task(_worker_evaluator, task)


class ProcessPoolExecutor:
    """Runs chunks on a multiprocessing pool with bounded look-ahead.

    Parameters
    ----------
    inputs : ChunkInputs
        Sent to each worker once.
    workers : int
        Number of worker processes (>= 1).
    """

    def __init__(self, inputs: ChunkInputs, workers: int):
        self.workers = workers
        self.pool = worker_pool(workers, _init_worker, (inputs,))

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


def make_executor(inputs: ChunkInputs, *, workers: int, task_count: int, scheduler: str | None = None) -> Executor:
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

        return DaskExecutor(scheduler, inputs)
    if workers == 1 or task_count <= 1:
        return InProcessExecutor(inputs.evaluator())
    return ProcessPoolExecutor(inputs, min(workers, task_count))
