"""Closest points on a mesh for moved contacts: the compiled search against every face, by brute force."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from trimesh.triangles import closest_point

from graspscan.analysis.robust import MeshSurface
from tests.common import MESHES


@pytest.mark.parametrize("name", ["l_prism", "star_prism", "torus"])
def test_closest_points_match_the_nearest_of_every_face(name):
    mesh = trimesh.load(MESHES / f"{name}.stl")
    surface = MeshSurface(mesh)
    rng = np.random.default_rng(0)
    centres = mesh.sample(12, seed=1)
    moved = centres[:, None, :] + rng.normal(0, 0.03 * surface.size, (12, 20, 3))
    on, inward = surface.project(centres, moved)
    flat = moved.reshape(-1, 3)
    faces = len(mesh.faces)
    every = closest_point(np.tile(mesh.triangles, (len(flat), 1, 1)), np.repeat(flat, faces, axis=0)).reshape(len(flat), faces, 3)
    nearest = np.linalg.norm(every - flat[:, None], axis=-1).min(axis=1)
    np.testing.assert_allclose(np.linalg.norm(on.reshape(-1, 3) - flat, axis=-1), nearest, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(inward, axis=-1), 1.0)
    # the normal is that of a face the point lies on
    points, normals = on.reshape(-1, 3), inward.reshape(-1, 3)
    for p in range(len(flat)):
        touching = np.linalg.norm(every[p] - points[p], axis=-1) < 1e-9
        assert np.isclose(-mesh.face_normals[touching] @ normals[p], 1.0).any()
