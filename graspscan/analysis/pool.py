"""The rating commands' worker pool: a function of batches of grasps, in this process or in worker processes.

``BatchPool(make_worker, args, workers)`` builds ``make_worker(*args)``
once per worker process (its initializer: a MuJoCo model, a friction
coefficient and a torque frame, whatever the rating needs) and
``rate(batches)`` yields ``worker(batch)`` for each batch in order, with at
most twice the workers' batches in flight, so an iterator of batches read
as they are needed keeps the memory bounded. With one worker everything runs
in this process. A rating whose every grasp is computed from itself alone
gives the same rows for any number of workers. Used as a context manager:
leaving it (finished, failed or interrupted) terminates the workers; a
worker ignores Ctrl-C (the driver handles it and terminates the pool).
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Iterable, Iterator

from ..errors import InvalidInputError

__all__ = ["BatchPool"]

_worker: Callable | None = None


def _init_worker(make_worker: Callable, args: tuple) -> None:
    global _worker
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver handles Ctrl-C and terminates the pool
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker = make_worker(*args)


def _run(batch):
    assert _worker is not None, "worker not initialised"
    return _worker(batch)


class BatchPool:
    """``make_worker(*args)(batch)`` of batches, in order, in ``workers`` processes (module docstring).

    Parameters
    ----------
    make_worker : callable
        Picklable (a module-level function or class); returns the callable
        a batch is given to.
    args : tuple
        Its arguments, sent to each worker once.
    workers : int
        >= 1; 1 computes in this process.
    """

    def __init__(self, make_worker: Callable, args: tuple, *, workers: int = 1):
        if workers < 1:
            raise InvalidInputError(f"workers must be >= 1, got {workers}")
        self.make_worker, self.args, self.workers = make_worker, args, workers
        self.pool = None
        self.local = None

    def __enter__(self) -> BatchPool:
        if self.workers > 1:
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
            self.pool = context.Pool(self.workers, initializer=_init_worker, initargs=(self.make_worker, self.args))
        return self

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None

    def rate(self, batches: Iterable) -> Iterator:
        """Yield ``worker(batch)`` for each batch, in order."""
        if self.pool is None:
            if self.local is None:
                self.local = self.make_worker(*self.args)
            for batch in batches:
                yield self.local(batch)
            return
        pending = []
        for batch in batches:
            pending.append(self.pool.apply_async(_run, (batch,)))
            while len(pending) >= 2 * self.workers:
                yield pending.pop(0).get()
        while pending:
            yield pending.pop(0).get()
