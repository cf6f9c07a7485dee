"""Run chunks on an existing Dask distributed cluster (``--scheduler tcp://HOST:PORT``).

The optional extra ``graspscan[dask]`` brings ``distributed``; nothing else in
graspscan imports it, and this module imports it only when an executor is
made (``executors.make_executor`` imports this module only for a run that
names a scheduler). The executor keeps the ``Executor`` protocol of
``executors``: results come back in rank order, so the driver writes exactly
what a local run writes. It depends on the chunk worker (``chunk``), never
the other way round.

How the work travels:

- the contacts (with mu and the filter switch) are scattered to every worker
  once, with ``broadcast=True``; each task carries only a rank range and a
  token naming that contact set;
- each worker thread keeps the ``ChunkEvaluator`` of the latest token, so the
  Clarabel solver (``exact.ExactStage``) is built once per worker (per thread: a solver is
  not shared between threads), not once per chunk;
- chunks are submitted with bounded look-ahead (``LOOKAHEAD_PER_WORKER`` per
  worker thread), so the driver holds only a window of futures and the
  finished results of that window;
- a task whose worker is lost is recomputed by the scheduler elsewhere, and a
  task that raises is retried ``TASK_RETRIES`` times; a chunk that still
  fails ends the run with ``DistributedRunError`` (nothing is ever skipped).

Every worker must have the same graspscan version as the driver installed
(it unpickles ``ChunkEvaluator``); the executor checks that when it connects.
It waits for the scheduler, and for a first worker, as long as Dask's
``distributed.comm.timeouts.connect`` (30 s unless configured, e.g. with the
environment variable ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``).
"""

from __future__ import annotations

import hashlib
import threading
import uuid
from collections import deque
from collections.abc import Iterable, Iterator

from .._version import __version__
from ..contacts import contact_id_dtype
from ..io.files import contacts_sha256
from ..errors import DistributedRunError, GraspscanError, MissingExtraError
from .chunk import LOOKAHEAD_PER_WORKER, ChunkEvaluator, ChunkInputs, Task, evaluate_task
from .chunk_result import ChunkResult

#: A task that raises is run again this many times before the run fails
#: (a lost worker does not count: the scheduler reschedules its tasks itself,
#: up to its ``distributed.scheduler.allowed-failures``).
TASK_RETRIES = 2

INSTALL_HINT = "pip install 'graspscan[dask]'"


def import_distributed():
    """The ``distributed`` module, or a one-line error naming the extra to install."""
    try:
        import distributed
    except ImportError:
        raise MissingExtraError(f"--scheduler needs Dask distributed: {INSTALL_HINT}") from None
    return distributed


def check_scheduler_address(address: str) -> str:
    """``address`` if it names a scheduler (``tcp://HOST:PORT``, ``HOST:PORT``, ``tls://...``).

    Raises
    ------
    MissingExtraError
        Dask distributed is not installed.
    DistributedRunError
        The address has no port or an unknown form.
    """
    import_distributed()
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port
    from distributed.comm.registry import get_backend

    try:
        scheme, location = parse_address(address)
        parse_host_port(location)
    except (ValueError, TypeError):
        raise DistributedRunError(f"a Dask scheduler address looks like tcp://HOST:PORT, got {address!r}") from None
    try:  # before a Client exists: one refused later complains again when it is garbage-collected
        get_backend(scheme)
    except ValueError:
        raise DistributedRunError(
            f"a Dask scheduler address looks like tcp://HOST:PORT (or tls://, ws://), got {address!r}: "
            f"{scheme}:// is not a Dask protocol"
        ) from None
    return address


def inputs_token(inputs: ChunkInputs) -> str:
    """A name for a run's chunk inputs: equal inputs give equal tokens on every machine."""
    described = f"{contacts_sha256(inputs.contacts)} {float(inputs.mu).hex()} {inputs.work!r} {inputs.rows!r} {inputs.fingertips!r}"
    return hashlib.sha256(described.encode()).hexdigest()


# --- on the workers ----------------------------------------------------------

_worker_cache = threading.local()


def _worker_evaluator(token: str, inputs: ChunkInputs) -> ChunkEvaluator:
    """This worker thread's evaluator for ``token``, built on first use."""
    if getattr(_worker_cache, "token", None) != token:
        _worker_cache.evaluator = inputs.evaluator()
        _worker_cache.token = token
    return _worker_cache.evaluator


def run_dask_chunk(token: str, inputs: ChunkInputs, task: Task) -> ChunkResult:
    """A Dask task: evaluate one chunk with this worker's cached evaluator.

    The rows travel back with the contact ids in the output's own integer
    type (``contacts.contact_id_dtype``), a quarter of the int64 bytes on
    the network; the values, and so the output, are unchanged.
    """
    result = evaluate_task(_worker_evaluator(token, inputs), task)
    result.combinations = result.combinations.astype(contact_id_dtype(len(inputs.contacts)))  # labelled rows: the same ids
    return result


def worker_graspscan_version() -> str:
    return __version__


# --- on the driver -----------------------------------------------------------


class DaskExecutor:
    """Runs chunks as tasks on a Dask cluster; yields their results in rank order.

    Parameters
    ----------
    scheduler : str
        The scheduler's address, e.g. ``tcp://10.0.0.5:8786``.
    inputs : ChunkInputs
        Scattered to the workers once.
    retries : int
        Times a task that raises is run again.
    """

    def __init__(
        self, scheduler: str, inputs: ChunkInputs, *, retries: int = TASK_RETRIES
    ):
        distributed = import_distributed()
        from dask.config import get as dask_setting
        from dask.utils import parse_timedelta

        self._errors = (distributed.KilledWorker, distributed.CancelledError, distributed.TimeoutError, OSError)
        self.retries = retries
        self.pending: deque = deque()
        connect_timeout_s = parse_timedelta(dask_setting("distributed.comm.timeouts.connect"), default="seconds")
        check_scheduler_address(scheduler)
        try:
            self.client = distributed.Client(scheduler, timeout=connect_timeout_s, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as error:
            raise DistributedRunError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None
        try:
            try:
                self.client.wait_for_workers(1, timeout=connect_timeout_s)
            except TimeoutError:
                raise DistributedRunError(
                    f"no Dask worker joined the scheduler at {scheduler} within {connect_timeout_s:g} s"
                ) from None
            self._check_worker_versions()
            self.token = inputs_token(inputs)
            self.run_id = uuid.uuid4().hex[:12]
            self.inputs = self.client.scatter(inputs, broadcast=True, hash=False)
        except BaseException as error:
            self.client.close()
            if isinstance(error, (GraspscanError, KeyboardInterrupt)):
                raise
            raise DistributedRunError(f"the Dask cluster at {scheduler} is not usable: {error}") from None

    def _check_worker_versions(self) -> None:
        try:
            versions = self.client.run(worker_graspscan_version)
        except Exception as error:  # graspscan missing on a worker: unpickling the function fails
            raise DistributedRunError(f"the Dask workers cannot run graspscan ({error}); install graspscan {__version__} on every worker") from None
        wrong = {worker: version for worker, version in versions.items() if version != __version__}
        if wrong:
            worker, version = next(iter(wrong.items()))
            raise DistributedRunError(
                f"{len(wrong)} Dask worker(s) run graspscan {version} (e.g. {worker}), the driver {__version__}: install the same version everywhere"
            )

    def _window(self) -> int:
        """Chunks in flight: ``LOOKAHEAD_PER_WORKER`` per worker thread now in the cluster."""
        threads = sum(self.client.nthreads().values())
        return LOOKAHEAD_PER_WORKER * max(threads, 1)

    def _submit(self, index: int, task: Task):
        return self.client.submit(
            run_dask_chunk, self.token, self.inputs, task,
            key=f"graspscan-chunk-{self.run_id}-{index}", pure=False, retries=self.retries,
        )

    def _result(self, future) -> ChunkResult:
        try:
            return future.result()
        except GraspscanError:
            raise
        except self._errors as error:
            raise DistributedRunError(
                f"the Dask cluster lost chunk {future.key} for good ({type(error).__name__}: {error})"
            ) from None

    def run(self, tasks: Iterable[Task]) -> Iterator[ChunkResult]:
        window = self._window()
        for index, task in enumerate(tasks):
            self.pending.append(self._submit(index, task))
            if len(self.pending) >= window:
                yield self._result(self.pending.popleft())
                if index % window == 0:  # the cluster may have grown or shrunk
                    window = self._window()
        while self.pending:
            yield self._result(self.pending.popleft())

    def close(self) -> None:
        """Cancel the chunks still in flight and disconnect (the cluster keeps running)."""
        try:
            if self.pending:
                self.client.cancel(list(self.pending))
            self.pending.clear()
        finally:
            self.client.close()
