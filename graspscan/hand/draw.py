"""The hand at a row's pose as triangle meshes, for ``show``'s scene and picture.

The hand file the row's run recorded (metadata ``hand.file``) is built again
(``model.build_hand_model``), the row's ``root_pos``, ``root_quat`` and
``qpos`` put into a fresh ``MjData`` (``mj_kinematics``), and every geom of
the hand that MuJoCo's viewer shows by default (groups 0, 1 and 2: the
Shadow hand's visual meshes) becomes a mesh in the object's coordinates and
units, in its own colour; a hand with no such geoms is drawn with its
collision geoms. Mesh geoms keep their own triangles; spheres, capsules,
cylinders, boxes and ellipsoids are tessellated.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import HandError, printable

__all__ = ["HAND_ALPHA", "VISIBLE_GROUPS", "hand_parts"]

#: The groups of the geoms drawn (MuJoCo's viewer shows these by default).
VISIBLE_GROUPS = (0, 1, 2)
#: How opaque the hand is drawn, so the contacts stay visible through it.
HAND_ALPHA = 0.85
#: The tessellation of spheres, capsules and cylinders.
_SUBDIVISIONS, _SECTIONS = 2, 24


def _primitive(mujoco, kind: int, size: np.ndarray):
    """A trimesh of a primitive geom in its own frame, or None for a type that is not drawn (a plane)."""
    import trimesh

    geoms = mujoco.mjtGeom
    if kind == int(geoms.mjGEOM_SPHERE):
        return trimesh.creation.icosphere(subdivisions=_SUBDIVISIONS, radius=size[0])
    if kind == int(geoms.mjGEOM_CAPSULE):
        return trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[_SECTIONS, _SECTIONS])
    if kind == int(geoms.mjGEOM_CYLINDER):
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=_SECTIONS)
    if kind == int(geoms.mjGEOM_BOX):
        return trimesh.creation.box(extents=2 * size)
    if kind == int(geoms.mjGEOM_ELLIPSOID):
        sphere = trimesh.creation.icosphere(subdivisions=_SUBDIVISIONS, radius=1.0)
        sphere.apply_scale(size)
        return sphere
    return None


def _geom_triangles(mujoco, model, geom: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces) of a geom in its own frame."""
    kind = int(model.geom_type[geom])
    if kind == int(mujoco.mjtGeom.mjGEOM_MESH):
        mesh = int(model.geom_dataid[geom])
        start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        first, faces = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        return np.asarray(model.mesh_vert[start:start + count], dtype=np.float64), np.asarray(model.mesh_face[first:first + faces])
    primitive = _primitive(mujoco, kind, np.asarray(model.geom_size[geom], dtype=np.float64))
    return None if primitive is None else (np.asarray(primitive.vertices), np.asarray(primitive.faces))


def hand_parts(entry: dict, row: dict) -> list[tuple]:
    """The hand at one row's pose: (name, vertices (v, 3), faces (f, 3), rgba 0-255) per drawn geom.

    Parameters
    ----------
    entry : dict
        The grasps file's ``hand`` metadata (its hand file, joints and scale).
    row : dict
        The row's ``root_pos`` (object units), ``root_quat`` and ``qpos``.

    Raises
    ------
    HandError
        The recorded hand file is gone or no longer has the joints the row names.
    """
    from .handfile import read_hand_file
    from ..physics.mujoco_import import mujoco_module
    from .model import build_hand_model

    mujoco = mujoco_module()
    path = Path(entry["file"])
    if not path.is_file():
        raise HandError(f"the run's hand file {printable(str(path))} is not there: the hand cannot be drawn")
    hand_model = build_hand_model(read_hand_file(path), None, float(entry["scale"]))
    model, structure, scale = hand_model.model, hand_model.structure, hand_model.scale
    if list(structure.joint_names) != list(entry["joints"]):
        raise HandError(f"the hand file {printable(str(path))} changed since the run: its joints are not the row's")
    data = hand_model.new_data()
    qpos = np.array(structure.rest_qpos)
    free = structure.free_qpos
    qpos[free:free + 3] = np.asarray(row["root_pos"], dtype=np.float64) * scale
    qpos[free + 3:free + 7] = row["root_quat"]
    qpos[structure.joint_qpos] = row["qpos"]
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    below_root = {b for b in range(model.nbody) if _is_below(model, b, structure.root_body)}
    shown = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in below_root and int(model.geom_group[g]) in VISIBLE_GROUPS]
    geoms = shown or [int(g) for g in structure.hand_geoms]
    parts = []
    for geom in geoms:
        triangles = _geom_triangles(mujoco, model, geom)
        if triangles is None:
            continue
        vertices, faces = triangles
        rotation = np.asarray(data.geom_xmat[geom]).reshape(3, 3)
        world = (vertices @ rotation.T + np.asarray(data.geom_xpos[geom])) / scale
        material = int(model.geom_matid[geom])  # a geom with a material takes the material's colour
        rgba = np.clip(np.asarray(model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom]), 0.0, 1.0)
        color = (*(int(round(255 * c)) for c in rgba[:3]), int(round(255 * HAND_ALPHA)))
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom{geom}"
        parts.append((f"hand_{name}", world, faces.astype(np.int64), color))
    return parts


def _is_below(model, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False
