"""The normal a point on a mesh gets under a run's normal model, as the sampler gives its contacts."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspscan.errors import InvalidInputError
from graspscan.surface.normals_at import MeshNormals, barycentric_weights
from graspscan.surface.sampling import sample_contacts
from tests.common import MESHES


@pytest.mark.parametrize("model", ["face", "smooth"])
def test_a_sampled_contact_gets_its_own_normal_back(model):
    """At each contact's point and face, the model gives the normal the sampler gave it (to rounding)."""
    mesh = trimesh.load(MESHES / "torus.stl")
    contacts = sample_contacts(mesh, 200, rng=2, sampler="area", normals=model)
    found = MeshNormals(mesh, model).at(contacts.faces, contacts.points)
    np.testing.assert_allclose(found, contacts.normals, atol=1e-12)


def test_smooth_normals_turn_across_a_face_and_face_normals_do_not():
    mesh = trimesh.creation.icosphere(subdivisions=1)
    triangle = mesh.triangles[0]
    points = np.array([triangle[0] * 0.9 + triangle[1] * 0.1, triangle.mean(axis=0)])
    face = MeshNormals(mesh, "face").at([0, 0], points)
    smooth = MeshNormals(mesh, "smooth").at([0, 0], points)
    assert np.allclose(face[0], face[1]) and not np.allclose(smooth[0], smooth[1])
    np.testing.assert_allclose(np.linalg.norm(smooth, axis=1), 1.0)


def test_barycentric_weights_of_vertices_and_centroids():
    triangle = np.array([[0.0, 0, 0], [1, 0, 0], [0, 2, 0]])
    points = np.vstack([triangle, triangle.mean(axis=0)])
    np.testing.assert_allclose(barycentric_weights(np.tile(triangle, (4, 1, 1)), points), np.vstack([np.eye(3), [1 / 3] * 3]), atol=1e-15)


def test_an_unknown_model_is_refused():
    with pytest.raises(InvalidInputError, match="normals"):
        MeshNormals(trimesh.creation.box(), "given")
