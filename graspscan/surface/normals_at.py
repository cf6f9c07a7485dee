"""The inward normal a point on a mesh's face gets under a run's normal model.

A run's contacts carry the normals of its ``--normals`` mode
(``sampling.sample_contacts``): ``"face"``, the inward normal of the face
(or planar facet) the contact lies on; ``"smooth"``, minus the barycentric
interpolation of the area-weighted vertex normals of that face, normalised.
``MeshNormals`` gives any point on a face the same, so that a contact slid
a little along the surface (``analysis.robust``'s perturbed copies) keeps
the normals of the run it came from: the smooth model is the very function
the sampler uses (``mesh_surface.MeshSurface.smooth_normals``), at the point's barycentric
coordinates in its face.
"""

from __future__ import annotations

import numpy as np
import trimesh

from ..errors import InvalidInputError
from .mesh_surface import MeshSurface
from .sampling import NORMAL_MODES

__all__ = ["MeshNormals", "barycentric_weights"]


def barycentric_weights(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(m, 3) float64: the barycentric coordinates of ``points`` (m, 3) in ``triangles`` (m, 3, 3).

    The points lie on their triangles (closest points, say): the
    coordinates are clipped to [0, 1] and summed to 1, so rounding never
    extrapolates past an edge. A degenerate triangle gives its centroid's.
    """
    triangles = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    a = triangles[:, 0]
    ab, ac, ax = triangles[:, 1] - a, triangles[:, 2] - a, points - a
    d00, d01, d11 = (ab * ab).sum(1), (ab * ac).sum(1), (ac * ac).sum(1)
    d20, d21 = (ax * ab).sum(1), (ax * ac).sum(1)
    denominator = d00 * d11 - d01 * d01
    usable = denominator > 0.0
    safe = np.where(usable, denominator, 1.0)
    v = np.where(usable, (d11 * d20 - d01 * d21) / safe, 1.0 / 3.0)
    w = np.where(usable, (d00 * d21 - d01 * d20) / safe, 1.0 / 3.0)
    weights = np.clip(np.column_stack((1.0 - v - w, v, w)), 0.0, 1.0)
    return weights / weights.sum(axis=1, keepdims=True)


class MeshNormals:
    """Inward unit normals of points on a mesh's faces, by a normal model ("face" or "smooth").

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The run's mesh, as loaded (and scaled) for the run.
    model : {"face", "smooth"}
        The run's ``--normals`` mode.
    """

    def __init__(self, mesh: trimesh.Trimesh, model: str = "face"):
        if model not in NORMAL_MODES:
            raise InvalidInputError(f"normals must be one of {', '.join(NORMAL_MODES)}; got {model!r}")
        self.model = model
        self.face_inward = -np.asarray(mesh.face_normals, dtype=np.float64)
        self._surface = MeshSurface.from_mesh(mesh) if model == "smooth" else None

    def at(self, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(m, 3) float64: the inward normals at ``points`` (m, 3), each on its face of ``faces`` (m,) int."""
        faces = np.asarray(faces, dtype=np.int64).reshape(-1)
        if self._surface is None:
            return self.face_inward[faces]
        weights = barycentric_weights(self._surface.triangles[faces], points)
        return -self._surface.smooth_normals(faces, weights, -self.face_inward[faces])
