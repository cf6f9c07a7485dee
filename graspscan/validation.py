"""``check_*`` validators: coerce once at the boundary, return clean arrays.

Each raises ``InvalidInputError`` (a ``ValueError``) naming the parameter,
the expected shape and what it received.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .constants import DEFAULT_FRICTION_ANGLE_DEG, MAX_MESH_COORDINATE, MAX_MU
from .errors import InvalidInputError, OptionConflictError


def check_extension(path: Path | None, option: str, kind: str, suffixes: tuple[str, ...]) -> None:
    """Refuse an output name whose extension names another format than the one written.

    Raises
    ------
    InvalidInputError
        ``path``'s extension (case aside) is none of ``suffixes``.
    """
    if path is not None and path.suffix.lower() not in suffixes:
        named = f"a {path.suffix} name" if path.suffix else "a name without an extension"
        raise InvalidInputError(f"{option} {path}: {named}, but it writes {kind}; give a name ending {' or '.join(suffixes)}")


def is_number(word: str) -> bool:
    """Whether a text field reads as a float (a header word does not)."""
    try:
        float(word)
    except ValueError:
        return False
    return True


def check_mu(mu: float) -> float:
    """Return ``mu`` as a float; it must be > 0 and at most ``constants.MAX_MU``."""
    try:
        value = float(mu)
    except (TypeError, ValueError):
        raise InvalidInputError(f"mu must be a number, got {mu!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise InvalidInputError(f"mu (friction coefficient) must be finite and > 0, got {mu!r}")
    if value > MAX_MU:
        raise InvalidInputError(
            f"mu (friction coefficient) must be at most {MAX_MU:g} (a friction angle of "
            f"{math.degrees(math.atan(MAX_MU)):.5f} degrees), got {value!r}"  # every digit: 1000001.0 is not 1e+06
        )
    return value


def check_friction_angle(theta: float) -> float:
    """Return the cone half angle ``theta`` (radians) as a float in (0, pi/2)."""
    try:
        value = float(theta)
    except (TypeError, ValueError):
        raise InvalidInputError(f"theta must be a number, got {theta!r}") from None
    if not math.isfinite(value) or not 0.0 < value < math.pi / 2:
        raise InvalidInputError(f"theta (friction cone half angle, radians) must be in (0, pi/2), got {theta!r}")
    return value


def friction_coefficient(mu: float | None = None, friction_angle: float | None = None) -> float:
    """mu from ``--mu`` or ``--friction-angle`` (degrees), the paper's 10 degrees when neither is given.

    Raises
    ------
    OptionConflictError
        Both are given.
    InvalidInputError
        The angle is not strictly between 0 and 90 degrees, or mu is out of
        range (``check_mu``).
    """
    check_not_both("--mu", mu, "--friction-angle", friction_angle)
    if mu is not None:
        return check_mu(mu)
    angle = DEFAULT_FRICTION_ANGLE_DEG if friction_angle is None else friction_angle
    if not 0.0 < angle < 90.0:
        raise InvalidInputError(f"--friction-angle must be between 0 and 90 degrees, got {angle}")
    return check_mu(math.tan(math.radians(angle)))


def friction_angle_deg(mu: float) -> float:
    """The friction cone half angle arctan(mu), in degrees, as a run's metadata records it."""
    return math.degrees(math.atan(mu))


def check_not_both(first: str, first_value, second: str, second_value) -> None:
    """Refuse two options that exclude each other (None or False is "not given"; 0 is given).

    Raises
    ------
    OptionConflictError
        ``give FIRST or SECOND, not both``.
    """
    if all(value is not None and value is not False for value in (first_value, second_value)):
        raise OptionConflictError(f"give {first} or {second}, not both")


def check_coordinates(points: np.ndarray, name: str = "points") -> None:
    """Refuse finite positions beyond ``MAX_MESH_COORDINATE`` in magnitude, as meshes are refused.

    Past it, the squares and products the tests take overflow or lose the
    contacts' geometry; the first such position is named.

    Raises
    ------
    InvalidInputError
        A coordinate of ``points`` (any shape, last axis x, y, z) is beyond the bound.
    """
    _refuse_far(np.abs(points).reshape(-1, 3).max(axis=1) if points.size else np.zeros(0), name)


def _refuse_far(magnitude: np.ndarray, name: str) -> None:
    """Refuse the first of the positions whose largest coordinate magnitude (n,) is beyond the bound."""
    beyond = np.flatnonzero(magnitude > MAX_MESH_COORDINATE)
    if beyond.size:
        raise _far_error(name, int(beyond[0]), float(magnitude[beyond[0]]))


def _far_error(name: str, index: int, magnitude: float) -> InvalidInputError:
    return InvalidInputError(
        f"{name} must be at most {MAX_MESH_COORDINATE:g} in magnitude, as a mesh's are (point {index} has a "
        f"coordinate of {magnitude:g}); rescale them"
    )


_NOT_FINITE = "points and normals must be finite (found NaN or inf)"
_ZERO_NORMAL = "normals must be non-zero vectors (found a zero normal)"


def grasp_arrays(points, normals) -> tuple[np.ndarray, np.ndarray, bool]:
    """``points``, ``normals`` as C-contiguous (K, 4, 3) float64 arrays of the same shape, and whether one grasp was given.

    Raises
    ------
    InvalidInputError
        A shape is wrong.
    """
    p = np.ascontiguousarray(points, dtype=np.float64)
    n = np.ascontiguousarray(normals, dtype=np.float64)
    single = p.ndim == 2
    if p.ndim not in (2, 3) or p.shape[-2:] != (4, 3):
        raise InvalidInputError(f"points must have shape (K, 4, 3) or (4, 3), got {p.shape}")
    if n.shape != p.shape:
        raise InvalidInputError(f"normals must have the shape of points {p.shape}, got {n.shape}")
    return (p[None], n[None], True) if single else (p, n, False)


def raise_grasp_problem(status: int, index: int, magnitude: float) -> None:
    """Raise ``check_grasps``' error for a compiled check's problem (``grasp_arrays``' status codes); nothing if VALID."""
    from .grasp_arrays import NOT_FINITE, TOO_FAR, ZERO_NORMAL

    if status == NOT_FINITE:
        raise InvalidInputError(_NOT_FINITE)
    if status == TOO_FAR:
        raise _far_error("points", index, magnitude)
    if status == ZERO_NORMAL:
        raise InvalidInputError(_ZERO_NORMAL)


def prepared_grasps(points, normals) -> tuple[np.ndarray, np.ndarray, bool]:
    """``check_grasps`` in one compiled pass (``grasp_arrays.prepare_grasps``): the same arrays, bit for bit, and errors."""
    from .compiled.loader import compiled_kernels

    p, n, single = grasp_arrays(points, normals)
    scaled, unit = np.empty_like(p), np.empty_like(n)
    raise_grasp_problem(*compiled_kernels().prepare_grasps(p, n, MAX_MESH_COORDINATE, scaled, unit))
    return scaled, unit, single


def check_grasps(points, normals) -> tuple[np.ndarray, np.ndarray, bool]:
    """Validate a batch of four-finger grasps.

    Parameters
    ----------
    points : (K, 4, 3) or (4, 3) float
        Contact positions.
    normals : (K, 4, 3) or (4, 3) float
        Inward contact normals; any positive length, normalised here.

    Returns
    -------
    points : (K, 4, 3) float64
        Each grasp's positions times the power of two that brings its
        largest coordinate into [0.5, 1) (``unit_scaled``). Exact, and a
        grasp's verdict and margin do not depend on its scale, so they are
        those of the given positions, without the underflow of squared lever
        arms at 1e-200 or the overflow at 1e154. Callers whose result has
        units (``analysis.quality``) use the given positions.
    normals : (K, 4, 3) float64, unit length
    single : bool
        True when one grasp of shape (4, 3) was given (results are 0-d).

    Raises
    ------
    InvalidInputError
        A shape is wrong, a value is not finite, a position is beyond
        ``MAX_MESH_COORDINATE`` in magnitude (``check_coordinates``) or a
        normal is zero.
    """
    p, n, single = grasp_arrays(points, normals)
    # one reduction per array: the largest magnitude of each contact's coordinates decides
    # finiteness (a NaN or inf survives the max), the mesh bound and the powers of two
    reach, size = np.abs(p).max(axis=-1), np.abs(n).max(axis=-1)  # (K, 4) each
    if not (np.isfinite(reach).all() and np.isfinite(size).all()):
        raise InvalidInputError(_NOT_FINITE)
    _refuse_far(reach.reshape(-1), "points")
    n = np.ldexp(n, -np.frexp(size)[1][..., None])
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    if (length == 0.0).any():
        raise InvalidInputError(_ZERO_NORMAL)
    return np.ldexp(p, -np.frexp(reach.max(axis=-1))[1][:, None, None]), n / length, single


def unit_scaled(x: np.ndarray, axis=None) -> np.ndarray:
    """``x`` times the power of two that brings its largest magnitude along ``axis`` into [0.5, 1).

    Multiplying by a power of two is exact, and every later sum, product,
    quotient and square root of the scaled values is the scaled one of the
    originals: only underflow and overflow change, and they go. So a norm of
    a vector of 1e300s, or a product of lever arms of 1e-200, comes out
    right. Zeros stay zeros.

    Parameters
    ----------
    x : (...) float64
    axis : int, tuple of int or None
        The axes whose largest magnitude sets the power (None: all).

    Returns
    -------
    (...) float64
    """
    largest = np.abs(x).max(axis=axis, keepdims=True)
    _, exponent = np.frexp(largest)
    return np.ldexp(x, -exponent)


@dataclass(frozen=True)
class Length:
    """A length option: ``value`` in the object's units, or a percentage of its size when ``percent``.

    An object's size is the largest distance between two of its vertices
    (a cloud's: between two of its points), so ``1%`` means the same on a
    part in millimetres and in metres.
    """

    value: float
    percent: bool = False

    def __str__(self) -> str:
        """``0.05``, ``3%``: six digits where they are the value, every digit where they are not (``0.1234567``)."""
        shown = f"{self.value:g}" if float(f"{self.value:g}") == self.value else repr(float(self.value))
        return f"{shown}%" if self.percent else shown

    def resolve(self, size: float) -> float:
        """The length in the object's units, for an object of this ``size``."""
        return self.value * size / 100.0 if self.percent else self.value


def check_scale(scale) -> float:
    """``--scale S``, the factor an object's coordinates are multiplied by: a finite number > 0 (None is 1).

    Raises
    ------
    InvalidInputError
        Not a finite number > 0.
    """
    if scale is None:
        return 1.0
    try:
        value = float(scale)
    except (TypeError, ValueError):
        raise InvalidInputError(f"--scale must be a finite number > 0, got {scale!r}") from None
    if isinstance(scale, bool) or not (math.isfinite(value) and value > 0.0):
        raise InvalidInputError(f"--scale must be a finite number > 0, got {scale!r}")
    return value


def parse_length(text, option: str, positive: bool = False) -> Length | None:
    """``D`` (object units) or ``D%`` (of the object's size) as a ``Length``; None stays None.

    A ``Length`` or a number passes through (a number is in object units).

    Raises
    ------
    InvalidInputError
        Not a finite number >= 0 (> 0 when ``positive``), with or without a trailing ``%``.
    """
    if text is None or isinstance(text, Length):
        return text
    if isinstance(text, bool):
        raise InvalidInputError(f"{option} takes a length (D, or D% of the object's size), got {text!r}")
    raw = str(text).strip()
    percent = raw.endswith("%")
    try:
        value = float(raw[:-1] if percent else raw)
    except ValueError:
        raise InvalidInputError(f"{option} takes a length (D, or D% of the object's size), got {text!r}") from None
    if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
        raise InvalidInputError(f"{option} must be a finite length {'> 0' if positive else '>= 0'}, got {text!r}")
    return Length(value, percent)


def float_rows(name: str, value) -> np.ndarray:
    """``value`` as a fresh (n, 3) float64 array of finite numbers."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be an (n, 3) array of numbers") from None
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidInputError(f"{name} must have shape (n, 3), got {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidInputError(f"{name} must be finite (found NaN or inf)")
    return array
