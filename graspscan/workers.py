"""Local worker processes: the one pool set-up every stage's pool uses (``worker_pool``).

A pool's workers are forked from the driver (spawned where fork is not
available) and each starts by:

- ignoring SIGINT: Ctrl-C reaches the whole process group, and the driver
  alone handles it (it terminates the pool);
- taking SIGTERM's default action: a forked worker inherits the driver's
  handler, and the pool stops its workers with SIGTERM, which must simply
  end them;
- ending with the driver: when the driver is gone (a SIGKILL, a crash) the
  kernel sends the worker SIGTERM (Linux ``PR_SET_PDEATHSIG``; elsewhere a
  thread that watches the parent's pid), so it stops computing at once,
  quietly, instead of finishing its task and failing to hand it back (a
  ``BrokenPipeError`` traceback on the terminal).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable

__all__ = ["worker_pool"]

#: prctl's option that sends a signal to the calling process when its parent ends (linux/prctl.h).
_PR_SET_PDEATHSIG = 1

#: Seconds between two looks at the parent's pid where the kernel cannot be asked to signal.
_WATCH_INTERVAL_S = 0.5


def worker_pool(workers: int, initializer: Callable | None = None, initargs: tuple = ()):
    """A ``multiprocessing`` pool of ``workers`` processes, set up as the module docstring says.

    Parameters
    ----------
    workers : int
        Processes (>= 1).
    initializer : callable, optional
        Called once in each worker with ``initargs`` after the set-up (e.g.
        to receive a run's contacts once).

    Returns
    -------
    multiprocessing.pool.Pool
        The caller terminates and joins it.
    """
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    return context.Pool(workers, initializer=_start_worker, initargs=(os.getpid(), initializer, initargs))


def _start_worker(driver: int, initializer: Callable | None, initargs: tuple) -> None:
    """A worker's first act: its signals, its end with the driver, then the pool's own initializer."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _end_with(driver)
    if initializer is not None:
        initializer(*initargs)


def _end_with(driver: int) -> None:
    """Make this process end (SIGTERM) when the process ``driver`` that started it is gone."""
    if not _signal_on_parent_exit(signal.SIGTERM):
        threading.Thread(target=_watch_parent, args=(driver,), name="graspscan-driver-watch", daemon=True).start()
    if os.getppid() != driver:  # the driver died before the kernel was told: end now
        os._exit(0)


def _signal_on_parent_exit(signum: int) -> bool:
    """Ask the kernel to send ``signum`` when the parent ends (Linux); False where it cannot."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, signum, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(driver: int) -> None:
    """Poll the parent's pid; once it is no longer the driver's, end this process as SIGTERM would."""
    while os.getppid() == driver:
        time.sleep(_WATCH_INTERVAL_S)
    os.kill(os.getpid(), signal.SIGTERM)
