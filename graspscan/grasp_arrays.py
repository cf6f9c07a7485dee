"""Grasps validated and scaled in one compiled pass: what ``validation.check_grasps`` does in numpy, per grasp.

``prepared_grasp`` checks one grasp's (4, 3) points and normals (finite,
positions within the mesh bound, no zero normal) and writes, in the same
pass, its positions times the power of two that brings their largest
magnitude into [0.5, 1) and its unit normals (each first scaled by its own
power of two, then divided by its length), bit for bit what
``validation.check_grasps`` computes: ``frexp``/``ldexp`` are exact, and
every length is the same three squares summed left to right. The library's
filter (``filter.chunks.filter_grasps``) and the exact stage's entry
(``prepare_grasps``) call it; ``validation.check_grasps`` stays the plain
numpy form (``verify_certificates`` uses it, independent of this code).

A problem is reported, not raised, as (status, contact index, magnitude):
over a batch the first problem of the most serious kind wins, in the order
numpy's checks run (``NOT_FINITE``, then ``TOO_FAR``, then ``ZERO_NORMAL``),
and ``validation.raise_grasp_problem`` turns it into numpy's message.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled.marks import inlined, kernel

__all__ = ["NOT_FINITE", "TOO_FAR", "VALID", "ZERO_NORMAL", "check_grasp_batch", "prepare_grasps", "prepared_grasp"]

#: Status codes of a grasp's check, most serious first after VALID.
VALID, NOT_FINITE, TOO_FAR, ZERO_NORMAL = 0, 1, 2, 3

CONTACTS = 4


@inlined
def power_of_two(exponent):
    """2^-exponent where it is a normal float, else 0.0 (then ``times_power`` calls ldexp)."""
    if -1022 <= -exponent <= 1023:
        return math.ldexp(1.0, -exponent)
    return 0.0


@inlined
def times_power(x, exponent, power):
    """ldexp(x, -exponent), bit for bit: one multiplication by ``power`` = 2^-exponent when it is a normal float.

    Multiplying by a power of two is exact, or, where the result is
    subnormal, correctly rounded, as ldexp is: the same bits, without a
    function call per coordinate.
    """
    if power != 0.0:
        return x * power
    return math.ldexp(x, -exponent)


@inlined
def prepared_grasp(points, normals, bound, p, n):
    """Check one grasp and write its scaled positions ``p`` and unit normals ``n`` (each (4, 3)).

    Parameters
    ----------
    points, normals : (4, 3) float64
        As given (normals of any positive length).
    bound : float
        ``constants.MAX_MESH_COORDINATE``.
    p, n : (4, 3) float64, out

    Returns
    -------
    status, contact, magnitude : int, int, float
        ``VALID``, or the problem and the contact (0 to 3) it was found at
        (with ``TOO_FAR``, the contact's largest coordinate magnitude).
    """
    for c in range(CONTACTS):
        for d in range(3):
            if not (math.isfinite(points[c, d]) and math.isfinite(normals[c, d])):
                return NOT_FINITE, c, 0.0
    largest = 0.0
    for c in range(CONTACTS):
        magnitude = max(max(abs(points[c, 0]), abs(points[c, 1])), abs(points[c, 2]))
        if magnitude > bound:
            return TOO_FAR, c, magnitude
        largest = max(largest, magnitude)
    for c in range(CONTACTS):
        exponent = math.frexp(max(max(abs(normals[c, 0]), abs(normals[c, 1])), abs(normals[c, 2])))[1]
        power = power_of_two(exponent)
        x = times_power(normals[c, 0], exponent, power)
        y = times_power(normals[c, 1], exponent, power)
        z = times_power(normals[c, 2], exponent, power)
        length = math.sqrt(x * x + y * y + z * z)
        if length == 0.0:
            return ZERO_NORMAL, c, 0.0
        n[c, 0], n[c, 1], n[c, 2] = x / length, y / length, z / length
    exponent = math.frexp(largest)[1]
    power = power_of_two(exponent)
    for c in range(CONTACTS):
        for d in range(3):
            p[c, d] = times_power(points[c, d], exponent, power)
    return VALID, 0, 0.0


@kernel
def check_grasp_batch(points, normals):
    """Raise ValueError unless points and normals are both (K, 4, 3): the compiled code reads them unchecked."""
    if points.shape[1] != CONTACTS or points.shape[2] != 3 or normals.shape[0] != points.shape[0] \
            or normals.shape[1] != CONTACTS or normals.shape[2] != 3:
        raise ValueError("points and normals must have shape (K, 4, 3)")


@inlined
def first_problem(status, where, value, found, at, magnitude):
    """The batch's problem so far (status, where, value) against a grasp's (found, at, magnitude): the more serious, else the first."""
    if found != VALID and (status == VALID or found < status):
        return found, at, magnitude
    return status, where, value


@kernel
def prepare_grasps(points, normals, bound, scaled_points, unit_normals):
    """Validate K grasps and write their scaled positions and unit normals (``prepared_grasp``).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
    bound : float
    scaled_points, unit_normals : (K, 4, 3) float64, out

    Returns
    -------
    status, index, magnitude : int, int, float
        The batch's problem (``first_problem``), its contact as a flat index
        4 k + c; ``VALID`` when every grasp passed.
    """
    check_grasp_batch(points, normals)
    check_grasp_batch(scaled_points, unit_normals)
    if scaled_points.shape[0] != points.shape[0]:
        raise ValueError("the outputs must have the shape of points")
    status, where, value = VALID, 0, 0.0
    for k in range(points.shape[0]):
        found, at, magnitude = prepared_grasp(points[k], normals[k], bound, scaled_points[k], unit_normals[k])
        status, where, value = first_problem(status, where, value, found, CONTACTS * k + at, magnitude)
        if status == NOT_FINITE:
            break
    return status, where, value


def empty_like_grasps(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Two (count, 4, 3) float64 arrays for ``prepare_grasps``' outputs."""
    return np.empty((count, CONTACTS, 3)), np.empty((count, CONTACTS, 3))
