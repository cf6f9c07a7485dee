"""The two marks of a kernel function: plain Python at run time, numba's ``njit`` when the package is built.

Every function of the compiled per-grasp code carries one of two marks:

``kernel``
    a function compiled on its own and called by the others;
``inlined``
    a function inlined into each caller (numba IR inlining), for the
    per-grasp path where a call costs more than the work it does.

At run time a mark changes nothing: it returns the function itself, so the
kernels' modules import without numba, and their functions are the
readable reference that the tests run against the compiled module. The
build (``build``) calls ``compile_marked`` before it imports those modules:
the marks then hand each function to numba, with the options below, and
the exported entry points (``registry``) call the compiled functions.

No ``fastmath`` anywhere: it reorders and contracts operations, which would
void the certificates' explicit rounding bounds and the filter's order
independence. ``error_model="numpy"``: a float division by zero gives inf
or NaN, as in numpy, instead of a Python exception check in the hot loop.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["compile_marked", "inlined", "kernel", "marked_modules"]

#: numba's options for every kernel function (``inlined`` adds inlining).
OPTIONS = {"nogil": True, "error_model": "numpy"}

_njit: Callable | None = None  # numba.njit while the build compiles, else None
_modules: set[str] = set()  # the modules whose functions were marked while compiling


def compile_marked(njit: Callable) -> None:
    """From now on, marked functions are compiled by ``njit`` (the build, before it imports the kernels)."""
    global _njit
    _njit = njit


def marked_modules() -> set[str]:
    """The modules whose functions were marked since ``compile_marked`` (the build checks its source list)."""
    return set(_modules)


def _mark(function: Callable, inline: bool):
    if _njit is None:
        return function
    _modules.add(function.__module__)
    return _njit(**OPTIONS, **({"inline": "always"} if inline else {}))(function)


def kernel(function: Callable):
    """Mark a kernel function: itself at run time, compiled when the package is built."""
    return _mark(function, inline=False)


def inlined(function: Callable):
    """Mark a kernel function that the build inlines into each caller: itself at run time."""
    return _mark(function, inline=True)
