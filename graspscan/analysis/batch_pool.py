"""Batches of rows rated in this process or in a pool of worker processes, the results in order.

What every rating command (``quality``, ``simulate``) shares: each worker
makes its worker function once (``make_worker(*args)``: whatever a worker
needs, built in the worker, e.g. a simulation's compiled model), then
applies it to one batch after another. ``rate(batches)`` yields each
batch's result in the batches' order, with at most twice the workers'
batches in flight, so an iterator of batches read as they are needed keeps
the memory bounded. Results do not depend on the number of workers when the
worker function's result depends only on its batch. Used as a context
manager: leaving it (finished, failed or interrupted) terminates the
workers, which ``workers.worker_pool`` sets up (they ignore SIGINT, which the
driver handles, and end with the driver).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

from ..errors import InvalidInputError
from ..workers import worker_pool

__all__ = ["BatchPool"]

_worker: Callable | None = None


def _init_worker(make_worker: Callable, args: tuple) -> None:
    """Pool initializer: the worker function, made once in each worker (the signals are ``workers.worker_pool``'s)."""
    global _worker
    _worker = make_worker(*args)


def _run(batch):
    assert _worker is not None, "worker not initialised"
    return _worker(batch)


class BatchPool:
    """``make_worker(*args)(batch)`` for each batch, in ``workers`` processes (1: this one).

    Parameters
    ----------
    make_worker : callable
        A module-level function (it is sent to the workers) returning the
        worker function.
    args : tuple
        Its arguments, sent to each worker once.
    workers : int
    """

    def __init__(self, make_worker: Callable, args: tuple, *, workers: int = 1):
        if workers < 1:
            raise InvalidInputError(f"workers must be >= 1, got {workers}")
        self.make_worker = make_worker
        self.args = args
        self.workers = workers
        self.pool = None
        self._local: Callable | None = None

    def __enter__(self):
        if self.workers > 1:
            self.pool = worker_pool(self.workers, _init_worker, (self.make_worker, self.args))
        return self

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None

    def rate(self, batches: Iterable) -> Iterator:
        """Yield each batch's result, in order."""
        if self.pool is None:
            if self._local is None:
                self._local = self.make_worker(*self.args)
            for batch in batches:
                yield self._local(batch)
            return
        pending = []
        for batch in batches:
            pending.append(self.pool.apply_async(_run, (batch,)))
            while len(pending) >= 2 * self.workers:
                yield pending.pop(0).get()
        while pending:
            yield pending.pop(0).get()
