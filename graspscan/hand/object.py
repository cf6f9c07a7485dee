"""The object a hand grasps: the run's mesh and its collision shape, or nothing for a run without a mesh.

``load_run_object`` is the one place ``graspscan hand`` loads a run's mesh
(``physics.object_model.load_run_mesh``, which every command that puts the
object into MuJoCo goes through); a run without one (its contacts came
from a file, or its object is a point cloud) has no collision shape, and the
hand's geoms are then checked against each other only. The collision shape
is ``physics.collision``'s: the mesh's convex bodies as they are, CoACD's
pieces for the others, cached by the mesh's sha256.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["HandObject", "load_run_object", "mesh_object", "object_size"]


@dataclass(frozen=True)
class HandObject:
    """The object's mesh (object units), where it came from, and its collision shape's convex pieces.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    path : Path or None
    sha256 : str or None
    pieces : list of (vertices (m, 3) float64, faces (f, 3) int64)
    collision : dict
        ``CollisionShape.describe()``, for the output's metadata.
    """

    mesh: object
    path: Path | None
    sha256: str | None
    pieces: list
    collision: dict


def mesh_object(mesh, path: Path | None = None, sha256: str | None = None, scale: float = 1.0) -> HandObject:
    """A loaded mesh with its collision shape (``physics.collision.collision_shape``).

    ``mesh`` is already in the contacts' units: a run's mesh times its
    ``--scale`` (``physics.object_model.load_run_mesh``); ``scale`` says what
    the file's coordinates were multiplied by, so the shape cached for the
    file's sha256 is the one for this scale.

    Raises
    ------
    MeshError
        The mesh is not closed (the collision shape needs a volume).
    """
    from ..physics.collision import collision_shape

    shape = collision_shape(mesh, sha256, scale=float(scale))
    pieces = list(zip(shape.scaled(1.0), shape.faces))
    collision = {**shape.describe(), "scale": float(scale)}
    return HandObject(mesh, path, sha256, pieces, collision)


def load_run_object(metadata: dict, mesh=None, allow_changed_mesh: bool = False) -> HandObject | None:
    """The run's object: ``mesh`` if given, else the mesh the run records, times the run's ``--scale``; None when
    it has none.

    Raises
    ------
    MeshError
        The given or recorded mesh is not there, not a mesh, or not closed.
    MeshChangedError
        The mesh's sha256 is not the run's and ``allow_changed_mesh`` is False.
    """
    from ..physics.object_model import load_run_mesh

    if mesh is None and (metadata.get("object") == "cloud" or not metadata.get("mesh")):
        return None
    run_mesh = load_run_mesh(metadata, mesh, allow_changed_mesh)
    return mesh_object(run_mesh.mesh, run_mesh.path, run_mesh.sha256, run_mesh.scale)


def object_size(hand_object: HandObject | None, points: np.ndarray) -> float:
    """The object's bounding-box diagonal: its mesh's, else its contacts' (object units)."""
    vertices = np.asarray(hand_object.mesh.vertices) if hand_object is not None else np.asarray(points).reshape(-1, 3)
    return float(np.linalg.norm(np.ptp(vertices, axis=0))) if len(vertices) else 0.0
