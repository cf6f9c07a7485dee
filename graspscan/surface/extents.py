"""An object's size as a run states it, and the length options checked against it: numpy only, no mesh code."""

from __future__ import annotations

import numpy as np

from ..constants import MAX_LENGTH_SHARE_OF_SIZE
from ..errors import InvalidInputError

__all__ = ["bounding_extents", "check_length_fits", "extents_text"]


def bounding_extents(points: np.ndarray) -> np.ndarray:
    """(3,) float64: the sides of the axis-aligned bounding box of ``points`` (n, 3), zeros for none.

    What a run says about its object's size in its first line (cheap for any
    number of points, and the plainest sign of the units it is in).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.ptp(points, axis=0) if len(points) else np.zeros(3)


def extents_text(extents) -> str:
    """``2 x 1.4 x 1``."""
    return " x ".join(f"{float(side):.6g}" for side in extents)


def check_length_fits(option: str, given, value: float, extents, whose: str = "object") -> float:
    """``value``, the length ``option`` gave (``given``, as typed) in the object's units, if under half its largest extent.

    ``extents`` (3,) are the sides of the bounding box of the ``whose``
    (``"object"``, or a contacts file's ``"contacts"``).

    Raises
    ------
    InvalidInputError
        ``value`` is at least ``MAX_LENGTH_SHARE_OF_SIZE`` times the largest
        side, in one line naming it.
    """
    largest = float(np.max(extents))
    if value < MAX_LENGTH_SHARE_OF_SIZE * largest:
        return value
    shown = f"{given}" if f"{given}" == f"{value:g}" else f"{given} (= {value:.6g})"
    owner, box = ("contacts'", "their") if whose == "contacts" else ("object's", "its")
    raise InvalidInputError(
        f"{option} {shown} is at least half the {owner} largest extent, {largest:.6g} ({box} bounding box is "
        f"{extents_text(extents)}): give it in the {owner} units, or scale the {whose} with --scale S"
    )
