"""Objects and grasps the simulation tests share: the 20 x 14 x 10 cm box pinched by two antipodal pairs, a wedge."""

from __future__ import annotations

import math

import numpy as np
import trimesh

from graspscan.physics.collision import collision_shape
from graspscan.physics.object_model import object_model
from graspscan.sim.scene import Scene
from graspscan.sim.settings import sim_settings
from graspscan.surface.mesh import clean_mesh

#: The box's half extents, metres (the size of a box a hand holds), and its grasp: the centres of the +-x and +-y faces.
HALF = np.array([0.1, 0.07, 0.05])
BOX_POINTS = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.0, 0.07, 0.0], [0.0, -0.07, 0.0]])
BOX_NORMALS = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, -1.0, 0], [0, 1.0, 0]])  # inward


def box_model(mass: float = 0.1, scale: float = 1.0):
    """The box (``scale`` times its size) as a simulated object, metres."""
    mesh = clean_mesh(trimesh.creation.box(extents=2 * HALF * scale))
    return object_model(mesh, collision_shape(mesh), units="m", mass=mass)


def scene_of(model, mu: float = 0.5, finger_radius: float = 0.008, **options) -> Scene:
    """A scene at the default settings (``options`` changed) with friction ``mu``, fingertips of 8 mm."""
    settings = sim_settings(**options).resolved(mu=mu, finger_radius=finger_radius)
    return Scene(model, settings)


def wedge_model(half_angle_deg: float):
    """A prism 6 cm long whose cross-section is an isosceles triangle of apex half-angle ``half_angle_deg``.

    The apex at y = +h on the y axis, the base (8 cm wide) at y = 0; the prism runs along z.
    """
    half_width = 0.04
    height = half_width / math.tan(math.radians(half_angle_deg))
    section = [(-half_width, 0.0), (half_width, 0.0), (0.0, height)]
    vertices = np.array([(x, y, z) for z in (-0.03, 0.03) for x, y in section])
    hull = trimesh.convex.convex_hull(vertices)
    mesh = clean_mesh(hull)
    return object_model(mesh, collision_shape(mesh), units="m", mass=0.1), height


def wedge_grasp(half_angle_deg: float, height: float):
    """Two fingertips on each inclined face, at a third of the height, z = +-1.5 cm: points and inward normals (4, 3)."""
    a = math.radians(half_angle_deg)
    y = height / 3
    x = (height - y) * math.tan(a)  # the right face: x = (h - y) tan a
    outward_right = np.array([math.cos(a), math.sin(a), 0.0])
    outward_left = np.array([-math.cos(a), math.sin(a), 0.0])
    points = np.array([[x, y, 0.015], [x, y, -0.015], [-x, y, 0.015], [-x, y, -0.015]])
    normals = -np.array([outward_right, outward_right, outward_left, outward_left])
    return points, normals
