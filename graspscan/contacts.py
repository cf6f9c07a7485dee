"""The contacts of one object.

A ``Contacts`` holds n candidate finger positions on an object's surface with
the unit normal pointing INTO the object at each (the direction a finger
pushes) and the mesh face each lies on. Contact ``i`` of a grasp row is row
``i`` here. Their files (Parquet and text) are ``io.contacts_file``'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .constants import tol_surface
from .errors import InvalidInputError
from .validation import check_coordinates, float_rows

__all__ = ["Contacts", "contact_id_dtype"]

_UINT16_IDS = 65535  # the most contacts whose ids are written as uint16
#: The most contacts an object may have: their ids are written as uint32 at most.
MAX_CONTACT_IDS = 2**32 - 1


def contact_id_dtype(n: int) -> np.dtype:
    """The dtype of contact ids for ``n`` contacts: uint16, or uint32 when n > 65535."""
    return np.dtype(np.uint16) if n <= _UINT16_IDS else np.dtype(np.uint32)


@dataclass(frozen=True, eq=False)
class Contacts:
    """n contacts on an object's surface.

    Parameters
    ----------
    points : (n, 3) float
        Contact positions.
    normals : (n, 3) float
        Unit normals pointing into the object (within ``tol_surface.unit_normal``).
    faces : (n,) int or None
        The mesh face each contact lies on, -1 where unknown (e.g. contacts
        read from a point cloud); None means all unknown.
    point_ids : (n,) int or None
        For contacts picked from a point cloud: the id of the cloud point
        each one is (>= 0); None otherwise.

    Raises
    ------
    InvalidInputError
        A shape is wrong, a value is not finite, a coordinate is beyond
        ``MAX_MESH_COORDINATE`` in magnitude (as meshes), a normal is not
        unit length or a face id is below -1.

    Notes
    -----
    The arrays are stored as read-only float64 / int64 copies.
    """

    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray | None = field(default=None)
    point_ids: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        points = float_rows("points", self.points)
        check_coordinates(points)
        n = len(points)
        normals = float_rows("normals", self.normals)
        if normals.shape != points.shape:
            raise InvalidInputError(
                f"normals must have the shape of points {points.shape}, got {normals.shape}"
            )
        length = np.linalg.norm(normals, axis=1)
        bad = np.flatnonzero(np.abs(length - 1.0) > tol_surface.unit_normal)
        if bad.size:
            raise InvalidInputError(
                f"normals must be unit vectors: normal {bad[0]} has length {length[bad[0]]:.17g}"
            )
        if self.faces is None:
            faces = np.full(n, -1, dtype=np.int64)
        else:
            raw = np.asarray(self.faces)
            if raw.shape != (n,):
                raise InvalidInputError(f"faces must have shape ({n},), got {raw.shape}")
            if raw.size and not np.issubdtype(raw.dtype, np.integer):
                raise InvalidInputError(f"faces must be integers, got dtype {raw.dtype}")
            faces = np.array(raw, dtype=np.int64)
            if faces.size and faces.min() < -1:
                raise InvalidInputError("faces must be face indices >= 0, or -1 when unknown")
        if self.point_ids is not None:
            ids = np.asarray(self.point_ids)
            if ids.shape != (n,) or (ids.size and not np.issubdtype(ids.dtype, np.integer)):
                raise InvalidInputError(f"point_ids must be ({n},) integers, got {ids.dtype} {ids.shape}")
            ids = np.array(ids, dtype=np.int64)
            if ids.size and ids.min() < 0:
                raise InvalidInputError("point_ids must be cloud point ids >= 0")
            ids.flags.writeable = False
            object.__setattr__(self, "point_ids", ids)
        for name, value in (("points", points), ("normals", normals), ("faces", faces)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return self.points.shape[0]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Contacts):
            return NotImplemented
        return (
            np.array_equal(self.points, other.points)
            and np.array_equal(self.normals, other.normals)
            and np.array_equal(self.faces, other.faces)
            and (self.point_ids is None) == (other.point_ids is None)
            and (self.point_ids is None or np.array_equal(self.point_ids, other.point_ids))
        )

    __hash__ = None  # equality compares the arrays; like arrays, not hashable

    def __repr__(self) -> str:
        return f"Contacts(n={len(self)})"
