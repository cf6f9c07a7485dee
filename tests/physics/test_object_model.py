"""The object as a MuJoCo body: the original mesh's mass properties (not the hulls'), in metres."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from graspscan.errors import InvalidInputError, MeshError, MissingExtraError
from graspscan.physics.collision import collision_shape
from graspscan.physics.mass import mass_properties
from graspscan.physics.mujoco_import import mujoco_module
from graspscan.physics.object_model import GeomContact, add_object_body, load_run_mesh, object_model
from graspscan.surface.mesh import load_mesh
from tests.common import MESHES, needs_sim
from tests.physics.test_collision import two_overlapping_boxes

pytestmark = needs_sim

CONTACT = GeomContact(3, (0.5, 0.0, 0.0), (0.005, 1.0), (0.95, 0.99, 0.0005, 0.5, 2.0))


def box_inertia(mass: float, extents) -> np.ndarray:
    a, b, c = extents
    return mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def test_the_box_has_a_solid_boxs_inertia_in_metres():
    mesh = load_mesh(MESHES / "box.stl")
    model = object_model(mesh, collision_shape(mesh), units="cm", mass=0.2)
    assert model.scale == 0.01 and model.mass == 0.2
    assert model.centre == pytest.approx(np.zeros(3), abs=1e-12)
    assert model.inertia == pytest.approx(box_inertia(0.2, (0.02, 0.014, 0.01)), rel=1e-6)
    assert model.size == pytest.approx(0.01 * np.sqrt(4 + 1.96 + 1))
    assert np.allclose(np.abs(model.axes), np.eye(3))  # the box's axes, smallest moment (x) first


def test_the_l_prism_takes_its_mass_from_the_mesh_not_from_its_hulls():
    mesh = load_mesh(MESHES / "l_prism.stl")
    model = object_model(mesh, collision_shape(mesh, method="hull"), units="cm", mass=0.1)
    # two boxes: [-1, 1] x [-1, -0.2] (1.6 of area) and [-1, -0.2] x [-0.2, 1] (0.96): centroid -0.225 on x and y
    assert model.centre == pytest.approx([-0.00225, -0.00225, 0.0], abs=1e-9)  # the STL's float32 coordinates
    hull_centre = mass_properties(_hull_mesh(mesh)).centre * 0.01
    assert np.linalg.norm(hull_centre - model.centre) > 1e-3  # the hull's would be a millimetre off
    assert model.inertia[0, 1] > 0  # the L's product of inertia (mass along -x and -y): I_xy = -integral xy > 0


def _hull_mesh(mesh):
    import trimesh

    return trimesh.convex.convex_hull(mesh.vertices)


def test_overlapping_bodies_have_the_unions_mass_not_the_sum_of_theirs():
    solid = mass_properties(two_overlapping_boxes())
    assert solid.method == "grid"
    # A = [-1, 1] x [-0.5, 0.5] x [-0.5, 0.5] and B = [0, 1] x [-0.5, 1.5] x [-0.25, 0.75], volume 2 each,
    # overlap [0, 1] x [-0.5, 0.5] x [-0.25, 0.5], volume 0.75 at (0.5, 0, 0.125): the union holds 3.25, not 4
    assert solid.volume == pytest.approx(3.25, rel=0.01)
    centre = (2 * np.zeros(3) + 2 * np.array([0.5, 0.5, 0.25]) - 0.75 * np.array([0.5, 0.0, 0.125])) / 3.25
    assert solid.centre == pytest.approx(centre, abs=0.01)


def test_sizes_out_of_range_name_units():
    mesh = load_mesh(MESHES / "box.stl")  # 2.44 units across
    shape = collision_shape(mesh)
    with pytest.raises(InvalidInputError, match="--units") as error:
        object_model(mesh, shape, units="mm")  # 2.4 mm
    assert "\n" not in str(error.value)
    with pytest.raises(InvalidInputError, match="--units"):
        object_model(mesh, shape, units="km")
    with pytest.raises(InvalidInputError, match="--mass"):
        object_model(mesh, shape, units="m", mass=-1.0)


def test_the_body_in_mujoco_has_the_meshs_mass_and_inertia():
    mujoco = pytest.importorskip("mujoco")
    mesh = load_mesh(MESHES / "l_prism.stl")
    model = object_model(mesh, collision_shape(mesh), units="cm", mass=0.1)
    spec = mujoco.MjSpec()
    add_object_body(spec, model, CONTACT)
    compiled = spec.compile()
    body = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_BODY, "object")
    assert compiled.body_mass[body] == pytest.approx(0.1)
    assert compiled.body_ipos[body] == pytest.approx(model.centre)
    assert np.sort(compiled.body_inertia[body]) == pytest.approx(np.sort(np.linalg.eigvalsh(model.inertia)))
    geoms = np.flatnonzero(compiled.geom_bodyid == body)
    assert len(geoms) == len(model.pieces) >= 2
    assert compiled.geom_friction[geoms] == pytest.approx(np.tile([0.5, 0, 0], (len(geoms), 1)))
    assert compiled.geom_solref[geoms] == pytest.approx(np.tile([0.005, 1.0], (len(geoms), 1)))


def test_a_missing_mujoco_is_one_line_naming_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(MissingExtraError, match=r"pip install graspscan\[sim\]") as error:
        mujoco_module()
    assert "\n" not in str(error.value)


def test_the_run_mesh_is_the_recorded_one_or_the_one_given(tmp_path):
    recorded = load_run_mesh({"mesh": str(MESHES / "box.stl")})
    assert recorded.path == MESHES / "box.stl" and len(recorded.sha256) == 64
    given = load_run_mesh({"mesh": "/nowhere/box.stl"}, MESHES / "l_prism.stl")
    assert given.path == MESHES / "l_prism.stl"
    for metadata, words in (
        ({"mesh": str(tmp_path / "gone.stl")}, "is not there"),
        ({"mesh": None}, "records no mesh"),
        ({"mesh": "cloud.ply", "object": "cloud"}, "point cloud"),
    ):
        with pytest.raises(MeshError, match=words):
            load_run_mesh(metadata)
