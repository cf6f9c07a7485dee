"""Small vector helpers of the compiled filter, and its two numba decorators.

A vector is a tuple of three floats; every product is written out left to
right, so that a quantity is rounded the same way wherever it is computed
(the filter's order independence rests on it: ``cross(b, a)`` is exactly
``-cross(a, b)``). No ``fastmath``: it would reorder and contract them.

``kernel`` compiles a function (``@njit(cache=True, nogil=True)``); ``hot``
also inlines it into each caller (numba IR inlining), used only on the
per-grasp path where a call costs more than the work it does. Run
uncompiled (``NUMBA_DISABLE_JIT=1``, or ``uncompiled`` below) the same
functions are the readable reference.
"""

from __future__ import annotations

import math
import types

from numba import njit
from numba.core.dispatcher import Dispatcher

__all__ = ["FINGERS", "cross", "difference", "dot", "hot", "kernel", "orient", "row", "scaled", "strict_sign",
           "triple", "uncompiled", "unit"]

# error_model="numpy": float division follows IEEE (inf/nan), instead of a
# Python ZeroDivisionError check on every division. No
# division by zero happens on valid input (each is guarded by the case that
# reaches it), and a NaN sign is a tie, so this changes no code; it only
# removes the checks from the hot loop.
kernel = njit(cache=True, nogil=True, error_model="numpy")
# The per-grasp path from the chunk loop down to torque_sets_span is inlined
# into its caller (numba IR inlining): those functions pass tens of floats
# in tuples, and a call cost more than their work (on the box, 3.1 -> 4.5 M
# grasps/s; calling torque_sets_span instead costs 18%). Each call site gets
# a copy, which costs compile time, so the functions below it that are
# called three times per torque test (torque_set) or decide most grasps in
# one go (separating_plane) are called, not inlined: the four chunk entry
# points then compile in 18.7 s CPU instead of 28.5 s, at 4.73 instead of
# 4.78 M grasps/s (examples/bench_filter.py's grasps, one core).
hot = njit(cache=True, nogil=True, error_model="numpy", inline="always")


FINGERS = 4


def uncompiled(function, copies=None):
    """The pure-Python form of a compiled function and of every compiled function it calls.

    ``function.py_func`` alone would still call the compiled helpers (they
    are looked up in its module's globals); this copies the function with
    globals in which every dispatcher is replaced, recursively, by its
    uncompiled copy. Same code, run by the Python interpreter.
    """
    copies = {} if copies is None else copies
    if function in copies:
        return copies[function]
    source = function.py_func
    namespace = dict(source.__globals__)
    copy = types.FunctionType(source.__code__, namespace, source.__name__, source.__defaults__, source.__closure__)
    copy.__doc__ = source.__doc__
    copies[function] = copy
    for name, value in source.__globals__.items():
        if isinstance(value, Dispatcher):
            namespace[name] = uncompiled(value, copies)
    return copy




@kernel
def dot(a, b):
    """a . b, summed x + y then + z."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross(a, b):
    """a x b; cross(b, a) is exactly its negative."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def triple(x, y, z):
    """det(x, y, z) = (x x y) . z: the side of z relative to the plane of x, y."""
    return dot(cross(x, y), z)


@kernel
def scaled(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@kernel
def difference(a, b):
    """a - b."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def row(array, i):
    """Row i of an (n, 3) array as a vector."""
    return (array[i, 0], array[i, 1], array[i, 2])


@kernel
def unit(v):
    """v / |v| (the caller has excluded v = 0)."""
    length = math.sqrt(dot(v, v))
    return (v[0] / length, v[1] / length, v[2] / length)


@kernel
def strict_sign(value, limit):
    """-1, 0 or +1: below -limit, within limit of zero (a tie), above limit."""
    return int(value > limit) - int(value < -limit)


@kernel
def orient(x, y, z, sign):
    """Side of z relative to the plane of x, y (normal x x y), ties within ``sign``."""
    return strict_sign(triple(x, y, z), sign)

