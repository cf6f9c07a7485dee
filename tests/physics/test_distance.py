"""A point's signed distance to the collision shape and the shape's normal there; contacts off the shape."""

from __future__ import annotations

import numpy as np
import pytest

from graspscan.physics.collision import collision_shape
from graspscan.physics.distance import closest_points_on_triangles, shape_contacts, surface_distance
from graspscan.physics.object_model import GeomContact, add_object_body, object_model
from graspscan.surface.mesh import load_mesh
from tests.common import MESHES, needs_sim

pytestmark = needs_sim

#: The L prism's inner corner edge runs along z through (-0.2, -0.2); its inner faces are x = -0.2 and y = -0.2.
CORNER = np.array([-0.2, -0.2, 0.0])


def test_closest_points_on_triangles_match_a_dense_sample():
    rng = np.random.default_rng(3)
    triangles = rng.normal(size=(5, 3, 3))
    points = rng.normal(size=(40, 3)) * 2
    closest = closest_points_on_triangles(points, triangles)
    u, v = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    keep = (u + v) <= 1
    weights = np.column_stack([1 - u[keep] - v[keep], u[keep], v[keep]])
    for t, triangle in enumerate(triangles):
        sample = weights @ triangle
        brute = np.sqrt(((points[:, None] - sample[None]) ** 2).sum(-1)).min(axis=1)
        found = np.linalg.norm(points - closest[:, t], axis=1)
        assert np.all(found <= brute + 1e-12)  # never farther than a sampled point
        assert np.allclose(found, brute, atol=0.02)


def test_signed_distance_of_a_box():
    shape = collision_shape(load_mesh(MESHES / "box.stl"))  # 2 x 1.4 x 1
    points = np.array([[0, 0, 0], [0.9, 0, 0], [0, 0, 0.75], [1.5, 0.9, 0], [1.0, 0.2, 0.1]])
    distance, normal = surface_distance(shape.vertices, shape.faces, points)
    assert distance == pytest.approx([-0.5, -0.1, 0.25, np.hypot(0.5, 0.2), 0.0], abs=1e-6)
    assert normal[1] == pytest.approx([1, 0, 0]) and normal[2] == pytest.approx([0, 0, 1])
    assert normal[3] == pytest.approx(np.array([0.5, 0.2, 0]) / np.hypot(0.5, 0.2))
    assert normal[4] == pytest.approx([1, 0, 0])  # on the face: the face's normal


def sphere_distances(shape, centre, radius, units="cm") -> list[float]:
    """MuJoCo's distance (mj_geomDistance, metres) from a sphere at ``centre`` (metres) to each collision geom."""
    import mujoco

    model_object = object_model(load_mesh(MESHES / "l_prism.stl"), shape, units=units)
    spec = mujoco.MjSpec()
    add_object_body(spec, model_object, GeomContact(3, (0.5, 0, 0), (0.005, 1), (0.95, 0.99, 0.0005, 0.5, 2)), free=False)
    tip = spec.worldbody.add_body(name="tip", pos=[float(x) for x in centre])
    tip.add_geom(name="tip", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    sphere = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
    return [mujoco.mj_geomDistance(model, data, g, sphere, 1.0, None) for g in range(model.ngeom) if g != sphere]


def test_a_sphere_tangent_in_the_l_prisms_inner_corner_touches_the_decomposition():
    """At --units cm: the corner is 12 mm deep, a fingertip of 8 mm touches both inner faces."""
    mesh = load_mesh(MESHES / "l_prism.stl")
    radius, scale = 0.008, 0.01
    centre = CORNER * scale + np.array([radius, radius, 0.0])
    decomposed = min(sphere_distances(collision_shape(mesh), centre, radius))
    assert abs(decomposed) < 1e-4  # within 0.1 mm of touching
    one_hull = min(sphere_distances(collision_shape(mesh, method="hull"), centre, radius))
    # the hull fills the notch: the sphere's centre lies 5 mm inside it, below its top face z = 5 mm,
    # nearer than its diagonal face (8.49 mm - sqrt(2) r away): the sphere sinks r + 5 mm deeper than tangent
    expected = -min(0.5 * scale + radius, (0.6 * np.sqrt(2) * scale - np.sqrt(2) * radius) + radius)
    assert one_hull == pytest.approx(expected, abs=1e-5) and one_hull < -0.005
    points = np.array([CORNER + [radius / scale, 0, 0], CORNER + [0, radius / scale, 0]])  # the two tangent points
    assert np.abs(surface_distance(*_pieces(collision_shape(mesh)), points)[0]).max() * scale < 1e-4


def _pieces(shape):
    return shape.vertices, shape.faces


@pytest.mark.parametrize("method, off", [("auto", False), ("hull", True)])
def test_a_contact_in_a_filled_concavity_is_off_the_collision_shape(method, off):
    mesh = load_mesh(MESHES / "l_prism.stl")
    shape = collision_shape(mesh, method=method)
    scale = 0.01
    points = np.array([[-0.2, 0.4, 0.1], [0.4, -0.2, -0.2]]) * scale  # on the two inner faces
    inward = np.array([[-1.0, 0, 0], [0, -1.0, 0]])  # into the arms
    found = shape_contacts(shape.scaled(scale), shape.faces, points, inward, 0.008)
    assert found.limit == pytest.approx(max(2e-4, 0.05 * 0.008))
    assert list(found.off) == [off, off]


def test_a_normal_more_than_five_degrees_off_is_off_the_shape():
    shape = collision_shape(load_mesh(MESHES / "box.stl"))
    point = np.array([[1.0, 0.0, 0.0]])
    for degrees, off in ((3.0, False), (7.0, True)):
        a = np.radians(degrees)
        inward = np.array([[-np.cos(a), np.sin(a), 0.0]])
        found = shape_contacts(shape.vertices, shape.faces, point, inward, 0.008)
        assert found.off[0] == off and found.angle_deg[0] == pytest.approx(degrees)
