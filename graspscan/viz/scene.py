"""The glTF scene of one grasp: the object, a sphere at each contact, each contact's friction cone.

One grasp (``view.GraspView``) becomes a ``trimesh.Scene``:

- ``mesh``: the object, light grey and semi-transparent;
- ``contact_0`` .. ``contact_3``: a small sphere at each contact;
- ``cone_0`` .. ``cone_3``: each contact's friction cone, one colour per
  finger (the colours of ``FINGER_COLORS``, in the order of the ids);
- ``fingertip_0`` .. ``fingertip_3``, when the run had a finger radius R: the
  fingertip, a translucent sphere of radius R resting on the contact from
  outside (centre p - R n, n the inward normal), in the finger's colour;
- ``hand_GEOM`` for each drawn geom of the hand, for a file ``graspscan
  hand`` wrote, at the row's pose (``hand.draw``).

Which way the cones point: the forces a finger may apply at contact p with
inward normal n form the cone {f : angle(f, n) <= theta}, theta = arctan(mu),
which opens INTO the object. Drawn there it would sit inside the object,
hidden behind its surface. Each cone is therefore drawn as its mirror image
through the contact: apex at p, axis along -n, so the body lies OUTSIDE the
object, on the side the finger comes from. It has the same axis line (the
contact's inward normal line) and the same half angle, and reads as "a finger
pushing from anywhere in this cone towards its apex applies an admissible
force". The scene's metadata (glTF ``extras``) says so too.

A run without a mesh draws points instead (``view.run_drawable``): in the
scene they are one glTF point primitive named ``points``. Cones and spheres
are sized by the bounding-box diagonal of what is drawn (``scene_scale``).

The scene is in the mesh file's coordinates and units (glTF viewers take +y as
up, so a z-up mesh may show lying on its side).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import trimesh
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial

from ..exact import contact_frames
from ..filter.reasons import friction_half_angle
from ..io.files import write_atomically
from .view import GraspView

__all__ = [
    "CONE_HEIGHT_FRACTION",
    "FINGER_COLORS",
    "SPHERE_RADIUS_FRACTION",
    "contact_spheres",
    "friction_cones",
    "grasp_scene",
    "mesh_part",
    "scene_parts",
    "scene_scale",
    "write_glb",
]

#: A cone's height, as a fraction of the mesh's bounding-box diagonal.
CONE_HEIGHT_FRACTION = 0.15
#: A contact sphere's radius, as a fraction of the bounding-box diagonal.
SPHERE_RADIUS_FRACTION = 0.02
#: Triangles around a cone, and the icosphere subdivisions of a contact sphere.
CONE_SECTIONS = 32
SPHERE_SUBDIVISIONS = 2
#: One colour per finger, RGB 0-255 (Okabe-Ito: vermillion, blue, bluish
#: green, reddish purple; told apart with the common colour-vision deficiencies).
FINGER_COLORS = ((213, 94, 0), (0, 114, 178), (0, 158, 115), (204, 121, 167))
#: The object: light grey, this opaque.
MESH_COLOR = (175, 180, 190)
MESH_ALPHA = 0.35
#: Points drawn for a run without a mesh: grey.
POINT_COLOR = (95, 100, 110)
#: A fingertip sphere: this opaque, and the icosphere subdivisions it is drawn with.
FINGERTIP_ALPHA = 0.6
FINGERTIP_SUBDIVISIONS = 3


def scene_scale(mesh: trimesh.Trimesh | np.ndarray) -> float:
    """The mesh's (or the (p, 3) points') bounding-box diagonal: what cones and spheres are sized by."""
    vertices = mesh if isinstance(mesh, np.ndarray) else np.asarray(mesh.vertices)
    return float(np.linalg.norm(np.ptp(vertices, axis=0)))


def friction_cones(
    points, normals, half_angle: float, height: float, sections: int = CONE_SECTIONS
) -> tuple[np.ndarray, np.ndarray]:
    """Closed cone meshes with apex at each contact and body along -normal.

    Parameters
    ----------
    points : (c, 3) float
        Apexes (the contacts).
    normals : (c, 3) float
        Unit inward normals; each cone's axis runs from its apex along
        ``-normal`` (outside the object, see the module docstring).
    half_angle : float
        Half angle in radians, in (0, pi/2).
    height : float
        Distance from apex to base.
    sections : int
        Triangles around each cone.

    Returns
    -------
    vertices : (c, sections + 2, 3) float64
        Per cone: the apex, the base centre, then the base rim.
    faces : (2 * sections, 3) int64
        The same for every cone, wound outward: the sides, then the base.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    frames = contact_frames(np.asarray(normals, dtype=np.float64).reshape(-1, 3))
    axis, u, v = frames[..., 0], frames[..., 1], frames[..., 2]  # (c, 3) each
    phi = np.linspace(0.0, 2.0 * math.pi, sections, endpoint=False)
    radius = height * math.tan(half_angle)
    base = points - height * axis
    rim = base[:, None] + radius * (np.cos(phi)[:, None] * u[:, None] + np.sin(phi)[:, None] * v[:, None])
    vertices = np.concatenate((points[:, None], base[:, None], rim), axis=1)
    k = np.arange(sections)
    rim_k, rim_next = 2 + k, 2 + (k + 1) % sections
    # (u, v, n) is right-handed and the body runs along -n, so going round the
    # rim in +phi and closing at the apex winds the sides outward
    sides = np.column_stack((np.zeros(sections, dtype=np.int64), rim_k, rim_next))
    bottom = np.column_stack((np.ones(sections, dtype=np.int64), rim_next, rim_k))
    return vertices, np.concatenate((sides, bottom))


def contact_spheres(points, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Icospheres centred on the contacts.

    Returns
    -------
    vertices : (c, v, 3) float64
    faces : (f, 3) int64, the same for every sphere
    """
    unit = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=1.0)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return points[:, None] + radius * np.asarray(unit.vertices)[None], np.asarray(unit.faces, dtype=np.int64)


def mesh_part(mesh: trimesh.Trimesh, alpha: float):
    """The object as a scene part: ("mesh", vertices (v, 3), faces (f, 3), rgba 0-255)."""
    rgba = (*MESH_COLOR, round(255 * alpha))
    return "mesh", np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), rgba


def scene_parts(view: GraspView, mesh: trimesh.Trimesh):
    """(name, vertices (v, 3), faces (f, 3), rgba 0-255) of every part of the scene."""
    scale = scene_scale(mesh)
    theta = friction_half_angle(view.mu)
    cone_v, cone_f = friction_cones(view.points, view.normals, theta, CONE_HEIGHT_FRACTION * scale)
    sphere_v, sphere_f = contact_spheres(view.points, SPHERE_RADIUS_FRACTION * scale)
    parts = [] if isinstance(mesh, np.ndarray) else [mesh_part(mesh, MESH_ALPHA)]
    for finger, color in enumerate(FINGER_COLORS):
        parts.append((f"contact_{finger}", sphere_v[finger], sphere_f, (*color, 255)))
    for finger, color in enumerate(FINGER_COLORS):
        parts.append((f"cone_{finger}", cone_v[finger], cone_f, (*color, 255)))
    if view.finger_radius is not None:
        unit = trimesh.creation.icosphere(subdivisions=FINGERTIP_SUBDIVISIONS, radius=1.0)
        centres = view.fingertips.centres[0]
        for finger, color in enumerate(FINGER_COLORS):
            vertices = centres[finger] + view.finger_radius * np.asarray(unit.vertices)
            parts.append((f"fingertip_{finger}", vertices, np.asarray(unit.faces), (*color, round(255 * FINGERTIP_ALPHA))))
    return parts + list(view.hand)


def grasp_scene(view: GraspView, mesh: trimesh.Trimesh, mesh_sha256: str | None = None) -> trimesh.Scene:
    """The glTF-ready scene of one grasp (module docstring): mesh, 4 spheres, 4 cones (and 4 fingertips).

    Every part is in world coordinates (identity node transforms); node and
    geometry names are ``mesh``, ``contact_0..3``, ``cone_0..3``. The scene's
    metadata ``graspscan`` holds the ids, margin, mu, cone convention, the
    fingertip radius and the grasp's span (``fingertips``), and the sha256 of the object file drawn (``mesh_sha256``, None without one).
    """
    scene = trimesh.Scene()
    for name, vertices, faces, rgba in scene_parts(view, mesh):
        blend = rgba[3] < 255
        material = PBRMaterial(
            name=name,
            baseColorFactor=[c / 255.0 for c in rgba],
            metallicFactor=0.0,
            roughnessFactor=0.7,
            alphaMode="BLEND" if blend else "OPAQUE",
            doubleSided=True,
        )
        part = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
        part.visual = TextureVisuals(material=material)
        scene.add_geometry(part, geom_name=name, node_name=name)
    if isinstance(mesh, np.ndarray):  # no mesh: the cloud's points
        points = trimesh.PointCloud(mesh, colors=np.tile([*POINT_COLOR, 255], (len(mesh), 1)))
        scene.add_geometry(points, geom_name="points", node_name="points")
    scene.metadata["graspscan"] = {
        "ids": list(view.ids),
        "margin": view.margin,
        "in_file": view.in_file,
        "best": view.best,
        "mu": view.mu,
        "half_angle_deg": math.degrees(friction_half_angle(view.mu)),
        "cones": "apex at the contact, axis along -inward normal (drawn outside the object)",
        "finger_radius": view.finger_radius,
        "span": float(view.fingertips.span[0]),
        "hand_status": view.hand_status,
        "mesh_sha256": mesh_sha256,
    }
    return scene


def write_glb(scene: trimesh.Scene, path: str | os.PathLike) -> Path:
    """Write ``scene`` as a glTF binary (``.glb``), atomically.

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    data = scene.export(file_type="glb", include_normals=True)
    return write_atomically(path, lambda handle: handle.write(data))
