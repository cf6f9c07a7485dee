"""The object a hand grasps: the run's mesh, its size, and its collision shape as convex pieces.

``load_run_object`` is the one place ``graspscan hand`` (and ``show``'s hand
drawing) loads a run's mesh: the one given, or the one the run recorded;
None for a run without a mesh (its contacts came from a file, or its object
is a point cloud), which then has no collision shape.

``object_geoms_adapter`` gives a mesh's collision shape as convex pieces in
the mesh's frame and units: its own bodies (the connected parts of its
surface) when every one of them is convex; any other mesh needs a convex
decomposition, which this module does not make.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import HandError, MeshError, printable

__all__ = ["load_run_object", "object_geoms_adapter", "object_size"]


def load_run_object(metadata: dict, mesh=None):
    """(mesh or None, its path or None): ``mesh`` if given, else the mesh the run's metadata records.

    Raises
    ------
    MeshError
        The given or recorded mesh is not there or cannot be read.
    """
    from ..surface.mesh import load_mesh
    from ..surface.objects import object_kind

    if mesh is not None:
        path = Path(mesh)
    else:
        recorded = metadata.get("mesh")
        if not recorded or metadata.get("object") == "cloud":
            return None, None
        path = Path(recorded)
        if not path.exists():
            raise MeshError(f"the run's mesh {printable(str(path))} is not there: give --mesh PATH")
    if object_kind(path) == "cloud":
        return None, path
    return load_mesh(path), path


def object_size(mesh, points: np.ndarray) -> float:
    """The object's bounding-box diagonal: its mesh's, else its contacts' (object units)."""
    vertices = np.asarray(mesh.vertices) if mesh is not None else np.asarray(points).reshape(-1, 3)
    return float(np.linalg.norm(np.ptp(vertices, axis=0)))


def object_geoms_adapter(mesh) -> tuple[list, str]:
    """The mesh's convex pieces (module docstring) and where they came from.

    Returns
    -------
    pieces : list of (vertices (m, 3) float64, faces (f, 3) int64)
    source : str

    Raises
    ------
    HandError
        A body of the mesh is not convex.
    """
    bodies = mesh.split(only_watertight=False) if len(mesh.faces) else []
    bodies = bodies if len(bodies) else [mesh]
    pieces = []
    for body in bodies:
        if not body.is_convex:
            raise HandError(
                "the object's collision shape needs a convex decomposition (a body of its mesh is not convex), "
                "which this build does not make: only meshes made of convex bodies can be checked"
            )
        pieces.append((np.asarray(body.vertices, dtype=np.float64), np.asarray(body.faces, dtype=np.int64)))
    return pieces, "convex bodies"
