"""A mesh's triangles as the samplers use them: areas, face normals, smooth normals; uniform points in triangles."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import trimesh

from ..errors import InvalidInputError
from .topology import degenerate_faces

__all__ = ["MeshSurface", "uniform_in_triangles"]


@dataclass(frozen=True)
class MeshSurface:
    """The triangles of a mesh and the per-face quantities the samplers use."""

    vertices: np.ndarray  # (v, 3) float64
    faces: np.ndarray  # (f, 3) int64
    triangles: np.ndarray  # (f, 3, 3) float64
    twice_area: np.ndarray  # (f,) float64, zero for degenerate faces
    unit_normals: np.ndarray  # (f, 3) float64, outward by the winding
    mesh: trimesh.Trimesh

    @classmethod
    def from_mesh(cls, mesh) -> MeshSurface:
        if not isinstance(mesh, trimesh.Trimesh):
            raise InvalidInputError(f"mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
            raise InvalidInputError("mesh has no triangles to sample")
        if not np.isfinite(vertices).all():
            raise InvalidInputError("mesh has a non-finite vertex coordinate (NaN or inf)")
        triangles = vertices[faces]
        cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
        twice_area = np.linalg.norm(cross, axis=1)
        scale = float(np.linalg.norm(np.ptp(triangles.reshape(-1, 3), axis=0)))
        # a degenerate face has no normal and (almost) no area: never sample it
        usable = ~degenerate_faces(triangles, scale)
        if not usable.any():
            raise InvalidInputError("mesh has no face of positive area to sample")
        twice_area = np.where(usable, twice_area, 0.0)
        unit = np.zeros_like(cross)
        unit[usable] = cross[usable] / twice_area[usable, None]
        return cls(vertices, faces, triangles, twice_area, unit, mesh)

    @functools.cached_property
    def vertex_normals(self) -> np.ndarray:
        """(v, 3) float64: unit outward vertex normals, area-weighted (zero where they cancel out)."""
        # each face adds its cross product (twice its area times its normal)
        # to its three vertices: an area-weighted sum
        area_normals = self.unit_normals * self.twice_area[:, None]
        vertex = np.zeros_like(self.vertices)
        np.add.at(vertex, self.faces, area_normals[:, None, :])
        length = np.linalg.norm(vertex, axis=1, keepdims=True)
        return np.divide(vertex, length, out=np.zeros_like(vertex), where=length > 0.0)

    def smooth_normals(self, faces: np.ndarray, weights: np.ndarray, fallback: np.ndarray):
        """Outward normals interpolated from area-weighted vertex normals.

        Parameters
        ----------
        faces : (n,) int
        weights : (n, 3) float, barycentric coordinates in those faces
        fallback : (n, 3) float, unit outward normals used where the
            interpolation cancels out

        Returns
        -------
        normals : (n, 3) float64, unit
        """
        blended = np.einsum("ni,nij->nj", weights, self.vertex_normals[self.faces[faces]])
        length = np.linalg.norm(blended, axis=1, keepdims=True)
        return np.where(length > 0.0, blended / np.where(length > 0.0, length, 1.0), fallback)


def uniform_in_triangles(rng, n, cumulative_area, start, stop):
    """Uniform points in triangles: a row in [start, stop) by area, then barycentric.

    Parameters
    ----------
    cumulative_area : (t,) float, running sum of the rows' (twice) areas
    start, stop : (n,) int, the range of rows each point chooses from

    Returns
    -------
    row : (n,) int64
    weights : (n, 3) float64, uniform barycentric coordinates
    """
    before = np.where(start > 0, cumulative_area[np.maximum(start - 1, 0)], 0.0)
    total = cumulative_area[stop - 1] - before
    target = before + rng.random(n) * total
    row = np.searchsorted(cumulative_area, target, side="right")
    row = np.clip(row, start, stop - 1)
    # sqrt trick: (1 - sqrt(r1), sqrt(r1)(1 - r2), sqrt(r1) r2) is uniform on a triangle
    r = rng.random((n, 2))
    root = np.sqrt(r[:, 0])
    weights = np.column_stack((1.0 - root, root * (1.0 - r[:, 1]), root * r[:, 1]))
    return row.astype(np.int64), weights
