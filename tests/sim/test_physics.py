"""The simulation's physics at the pinned settings, on a box pinched by two antipodal pairs and on a wedge.

Each number a test holds the simulation to is computed in the test from the
set-up: the springs' stiffness, the friction limit, the wedge's angle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from graspscan.sim.disturb import window
from graspscan.sim.preload import preload_of
from graspscan.sim.squeeze import distance, squeeze
from tests.common import needs_sim
from tests.sim.scenes import BOX_NORMALS, BOX_POINTS, box_model, scene_of, wedge_grasp, wedge_model

pytestmark = needs_sim

K = 800.0  # the default stiffness, N/m
GRIP = 10.0


@pytest.fixture(scope="module")
def box():
    return box_model()


def pinch(scene, grip: float = GRIP):
    """Squeeze the box with normal forces of ``grip`` on all four fingertips (two antipodal pairs: in equilibrium)."""
    return squeeze(scene, BOX_POINTS, BOX_NORMALS, grip * BOX_NORMALS, scene.settings)


def test_the_contact_forces_match_the_preload_and_the_fingertips_barely_sink(box):
    scene = scene_of(box)
    squeezed = pinch(scene)
    assert squeezed.status == "" and squeezed.force_err <= 0.05
    normal = (squeezed.forces * BOX_NORMALS).sum(axis=1)
    assert normal == pytest.approx([GRIP] * 4, rel=0.05)
    assert squeezed.penetration < 0.0005
    assert squeezed.moved < 1e-4


def run_for(scene, state, wrench, seconds: float) -> list[tuple]:
    """The object's centre of mass after each step of ``seconds`` under ``wrench``, from ``state``."""
    scene.restore(state)
    scene.apply(np.asarray(wrench, dtype=np.float64))
    centres = []
    for _ in range(int(round(seconds / scene.settings.timestep))):
        scene.step()
        centres.append(scene.motion()[0])
    return centres


def test_a_sideways_newton_shifts_the_box_as_the_springs_predict_and_it_does_not_creep(box):
    scene = scene_of(box)
    squeezed = pinch(scene)
    scene.restore(squeezed.state)
    start = scene.motion()[0]
    centres = run_for(scene, squeezed.state, [0, 0, 1.0, 0, 0, 0], 1.0)  # along z: sideways to every fingertip
    springs = 1.0 / (4 * K)  # the four fingertips' z springs in parallel: 0.31 mm
    halfway, end = centres[len(centres) // 2 - 1], centres[-1]
    assert distance(end, start) == pytest.approx(springs, rel=0.25)
    assert distance(end, halfway) < 1e-4  # less than 0.1 mm more between 0.5 s and 1 s


@pytest.mark.parametrize("margin, holds", [(1.2, True), (0.8, False)])
def test_it_holds_a_newton_along_z_only_when_friction_can(box, margin, holds):
    """Four contacts of normal force N hold a 1 N push along their faces when 4 mu N exceeds 1 N."""
    mu = 0.5
    grip = margin * 1.0 / (4 * mu)  # 4 mu N = margin x 1 N
    scene = scene_of(box, mu=mu)
    squeezed = pinch(scene, grip)
    assert squeezed.status == ""
    for sign in (1.0, -1.0):
        result = window(scene, squeezed.state, np.array([0, 0, sign, 0, 0, 0]), scene.settings, scene.motion()[:2])
        assert result.held == holds, (sign, result)


def test_without_friction_it_fails(box):
    scene = scene_of(box, mu=0.0)
    squeezed = pinch(scene)
    scene.restore(squeezed.state)
    result = window(scene, squeezed.state, np.array([0, 0, 1.0, 0, 0, 0]), scene.settings, scene.motion()[:2])
    assert not result.held and result.shift >= scene.settings.max_shift


@pytest.mark.parametrize("factor, stays", [(1.25, True), (0.8, False)])
def test_a_wedge_stays_pinched_only_when_friction_exceeds_tan_a(factor, stays):
    """A wedge pinched on its faces needs a tangential force tan(a) times the normal one at each contact."""
    angle = 20.0
    model, height = wedge_model(angle)
    points, normals = wedge_grasp(angle, height)
    tan_a = math.tan(math.radians(angle))
    equilibrium = preload_of(points, normals, 1.25 * tan_a, GRIP)  # the forces that hold it, inside the wider cones
    assert equilibrium.residual < 1e-6
    scene = scene_of(model, mu=factor * tan_a)
    squeezed = squeeze(scene, points, normals, equilibrium.world, scene.settings)
    if stays:
        assert squeezed.status == "" and squeezed.moved < 5e-4
    else:
        assert squeezed.status == "squeeze moved object"
        # and by the preload's rule there is no equilibrium inside the narrower cones
        assert preload_of(points, normals, factor * tan_a, GRIP).residual > 0.01


def test_every_contact_has_the_runs_friction_and_the_pinned_contact_parameters(box):
    """Both geoms carry mu (MuJoCo mixes the two geoms' friction: the fingertip's default of 1 would win)."""
    scene = scene_of(box, mu=0.3)
    pinch(scene)
    contacts = scene.data.contact
    count = scene.data.ncon
    assert count >= 4
    assert contacts.friction[:count, 0] == pytest.approx([0.3] * count)
    assert contacts.solref[:count] == pytest.approx(np.tile([0.005, 1.0], (count, 1)))
    assert contacts.solimp[:count, :3] == pytest.approx(np.tile([0.95, 0.99, 0.0005], (count, 1)))
    assert contacts.dim[:count].tolist() == [3] * count


def test_the_squeeze_does_not_strike_the_object():
    """Regression: the set-points were stepped to the preload's, so each fingertip hit the object and sank 1.9 mm
    for a moment (at 10 N); they now ramp over 50 ms, and the deepest penetration is the squeeze's own."""
    model = box_model(scale=10.0)  # the bundled box's size, 2 x 1.4 x 1 m
    points = np.array([[1.0, 0.3, 0.0], [-1.0, 0.3, 0.0], [0.3, 0.7, 0.0], [0.3, -0.7, 0.0]])
    preload = preload_of(points, BOX_NORMALS, 0.5, GRIP)  # the least-residual forces, with tangential parts
    scene = scene_of(model)
    squeezed = squeeze(scene, points, BOX_NORMALS, preload.world, scene.settings)
    assert squeezed.status == "" and squeezed.penetration < 0.0004


def test_a_fingertip_that_also_touches_another_face_is_a_moved_contact():
    """Regression: only each fingertip's strongest contact was checked, so a fingertip resting in the L prism's
    inner corner, on the row's face and on the other inner face at once, passed for the row's one-contact grasp."""
    from graspscan.physics.collision import collision_shape
    from graspscan.physics.object_model import object_model
    from graspscan.sim.squeeze import _check_contacts
    from graspscan.surface.mesh import load_mesh
    from tests.common import MESHES

    mesh = load_mesh(MESHES / "l_prism.stl")
    model = object_model(mesh, collision_shape(mesh), units="cm")  # the corner at (-2, -2) mm, its notch 12 mm deep
    radius, sink = 0.004, 1e-4
    corner = np.array([-0.002, -0.002, 0.0])
    points = np.array([corner + [0, radius, 0], [-0.01, 0.005, 0], [0.005, -0.01, 0], [-0.01, -0.008, 0]])
    normals = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [1.0, 0, 0]])  # inward
    scene = scene_of(model, finger_radius=radius)
    centres = points - (radius - sink) * normals
    centres[0] = corner + [radius - 1.5 * sink, radius - 0.5 * sink, 0]  # pressed into the row's face, and lightly the other
    scene.start(centres, centres)
    assert _check_contacts(scene, points, normals, scene.settings) == "contact moved"
    fingers, _, _ = scene.touches()
    assert np.count_nonzero(fingers == 0) == 2  # the row's face and the other inner face
    centres[0] = points[0] - (radius - sink) * normals[0] + [0, 0.002, 0]  # 2 mm up the face: the row's face alone
    points[0] = points[0] + [0, 0.002, 0]
    scene.start(centres, centres)
    assert _check_contacts(scene, points, normals, scene.settings) == ""
