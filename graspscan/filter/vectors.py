"""Small vector helpers of the compiled filter.

A vector is a tuple of three floats; every product is written out left to
right, so that a quantity is rounded the same way wherever it is computed
(the filter's order independence rests on it: ``cross(b, a)`` is exactly
``-cross(a, b)``). No ``fastmath``: it would reorder and contract them.

The filter's functions carry the marks of ``compiled.marks``: ``kernel``,
or ``inlined`` (inlined into each caller) on the per-grasp path from the chunk
loop down to ``torque.torque_sets_span``, where a call costs more than the
work (those functions pass tens of floats in tuples: on the box, 3.1 -> 4.5
M grasps/s). Below it, the functions called three times per torque test
(``torque_sets.torque_set``) or that decide most grasps in one go
(``torque.separating_plane``) are called, not inlined, which keeps the
compiled code small. At run time the marks change nothing: these are plain
Python functions, the readable reference of the compiled module.
"""

from __future__ import annotations

import math

from ..compiled.marks import inlined, kernel

__all__ = ["FINGERS", "cross", "difference", "dot", "orient", "row", "scaled", "strict_sign", "triple", "unit"]

FINGERS = 4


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


@inlined
def row(array, i):
    """Row i of an (n, 3) array as a vector (inlined: its callers pass constant indices too)."""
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

