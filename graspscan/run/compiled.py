"""The compiled kernels, compiled once: loaded (or compiled) in the driver before any worker starts.

The chunk worker's per-grasp path is compiled code (``filter``:
unrank, gather, the five tests; ``exact.kernels``: the interior-point method
and its proofs), ``@njit(cache=True)``: numba compiles each kernel on its
first call for the argument types it gets and stores the machine code on
disk, and later processes load it. Where: numba's own cache locators, in
order -- ``NUMBA_CACHE_DIR`` if set; else the ``__pycache__`` folder beside
the package's sources; else, when that folder is not writable (a system-wide
or read-only install), a user-wide folder (numba's ``_UserWideCacheLocator``:
``~/.cache/numba`` on Linux, the platform's user cache folder elsewhere),
keyed by the source file's path so two installs never share an entry.

``load_kernels`` calls every kernel the chunk worker calls, through the
worker's own code (``ChunkEvaluator``, ``ExactStage``) on a few grasps, so the
types -- and the cache entries -- are exactly the worker's. A run calls it in
the driver before its timed sample (``GraspEnumeration.estimate``) and before
its executor starts workers (``executors.make_executor``): a forked pool
worker inherits the loaded kernels, a spawned one or a Dask worker on this
install loads them from the cache; none compiles. The first run after an
install (an empty cache) compiles them all, some tens of seconds on one core;
``announce`` says so in one line.

This module imports numba (through the kernels); nothing imports it before a
run needs the kernels, so ``graspscan --version`` and ``--help`` do not.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: The line ``load_kernels`` shows while it compiles (followed by the seconds it took).
COMPILING = "compiling graspscan's kernels (first run after install)..."


@dataclass(frozen=True)
class KernelLoad:
    """What ``load_kernels`` did in this process.

    compiled : names of the kernels numba compiled (cache misses); empty when
        every kernel came from the on-disk cache
    loaded : names of the kernels loaded from the cache (cache hits)
    seconds : wall time of the whole load
    """

    compiled: tuple[str, ...]
    loaded: tuple[str, ...]
    seconds: float

    @property
    def from_cache(self) -> bool:
        """Every kernel was loaded from the cache: nothing was compiled."""
        return not self.compiled


_done: KernelLoad | None = None


def _dispatchers() -> dict[str, object]:
    """Every compiled function of the kernel modules, by qualified name."""
    from numba.core.registry import CPUDispatcher

    from ..exact import certificate_kernels, critical_kernels, kernels as exact_kernels
    from ..filter import chunks, fingers, force, grasp, torque, torque_sets, vectors

    found = {}
    modules = (vectors, force, torque_sets, torque, grasp, chunks, fingers, certificate_kernels, exact_kernels, critical_kernels)
    for module in modules:
        for name, value in vars(module).items():  # a kernel imported from another module is listed under its own
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == module.__name__:
                found[f"{module.__name__}.{name}"] = value
    return found


def _cache_events(dispatchers: dict[str, object]) -> tuple[set[str], set[str]]:
    """(names with a cache miss, names with a cache hit) so far in this process."""
    missed, hit = set(), set()
    for name, dispatcher in dispatchers.items():
        stats = dispatcher.stats
        if sum(stats.cache_misses.values()):
            missed.add(name)
        if sum(stats.cache_hits.values()):
            hit.add(name)
    return missed, hit


#: The stages whose kernels ``load_kernels`` loads, in its order.
STAGES = ("filter", "exact")


def _warm_up_steps(stage: str) -> list[Callable[[], object]]:
    """Calls that reach every kernel of one stage with the chunk worker's argument types.

    The filter's steps call its kernels on the arrays a ``ChunkEvaluator``
    prepares (so the types are the worker's) and reach no exact-stage code;
    the first is a small kernel, so a miss there means an empty cache and
    the announcement comes before the long compilations, not after them.
    """
    from ..contacts import Contacts
    from .chunk import ChunkEvaluator

    # five contacts on a sphere, normals to its centre: grasps that pass the filter and reach the exact stage
    points = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1], [0, 0, 1.7]], dtype=np.float64) / np.sqrt(3.0)
    worker = ChunkEvaluator(Contacts(points, -points / np.linalg.norm(points, axis=1, keepdims=True)), 0.5)
    if stage == "exact":
        grasp = np.ascontiguousarray(worker.points[None, :4]), np.ascontiguousarray(worker.normals[None, :4])
        from ..exact.critical import critical_frictions

        def critical():  # --critical-friction: exact.critical_kernels, from the stage's proof
            decided = worker.stage.decide(*grasp)
            return critical_frictions(*grasp, worker.stage.mu, decided.forces, decided.t_lo)

        return [lambda: worker.stage.decide(*grasp), critical]  # exact.kernels.decide_grasps and the certificate checks
    from ..filter import reasons_of_grasps, reasons_of_rank_array, survivors_of_rank_array, survivors_of_ranks
    from ..filter.chunks import combination_from_rank
    from ..filter.fingers import close_pairs, fingers_apart

    arrays, friction = (worker.points, worker.normals), (worker.theta, *worker.tolerances)
    ranks = np.arange(5, dtype=np.int64)
    grasps = np.ascontiguousarray(worker.points[None, :4]), np.ascontiguousarray(worker.normals[None, :4])
    close = close_pairs(points, worker.normals, 1.0)  # the fifth's fingertip centre is 1.83 from the first's: a close pair
    return [
        lambda: combination_from_rank(0, 4),
        lambda: survivors_of_ranks(*arrays, 0, 5, *friction),  # rank ranges
        lambda: survivors_of_rank_array(*arrays, ranks, *friction),  # rank arrays
        lambda: reasons_of_rank_array(*arrays, ranks, *friction),  # labelled rows
        lambda: reasons_of_grasps(*grasps, *friction),  # the library's filter_reasons
        lambda: fingers_apart(*close, ranks, 0, len(ranks)),  # --finger-radius
    ]


def compile_stage(stage: str) -> None:
    """Load (or compile) one stage's kernels, ``"filter"`` or ``"exact"``, and nothing of the other's.

    Two processes can so compile the two stages at once into the shared
    cache (a fresh checkout's test session does), after which
    ``load_kernels`` loads everything.
    """
    for step in _warm_up_steps(stage):
        step()


def load_kernels(announce: Callable[..., None] | None = None) -> KernelLoad:
    """Load the chunk worker's compiled kernels from the cache, compiling those it lacks; once per process.

    Parameters
    ----------
    announce : callable, optional
        ``announce(text, end="")`` then ``announce(text)``: called only if
        something is compiled, to show one line, ``COMPILING`` and then the
        seconds it took (e.g. a rich console's ``print``).

    Returns
    -------
    KernelLoad
        What was compiled and what loaded (the first call's, on every call).
    """
    global _done
    if _done is not None:
        return _done
    started = time.perf_counter()
    dispatchers = _dispatchers()
    announced = False
    for step in [step for stage in STAGES for step in _warm_up_steps(stage)]:
        step()
        if announce is not None and not announced and _cache_events(dispatchers)[0]:
            announce(COMPILING, end="")
            announced = True
    seconds = time.perf_counter() - started
    if announced:
        announce(f" {seconds:.0f} s")
    missed, hit = _cache_events(dispatchers)
    _done = KernelLoad(tuple(sorted(missed)), tuple(sorted(hit - missed)), seconds)
    return _done
