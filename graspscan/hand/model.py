"""A hand file's model built with MuJoCo's ``MjSpec``: elements removed, a free root, the object beside it.

``build_hand_model`` loads the model the hand file names (MJCF or URDF),
deletes what ``[model.remove]`` names (a floor, target sites), gives the root
body a free joint, adds the object's collision shape as static mesh geoms of
the world body (in the model's units) and one hidden probe sphere per finger
(a mocap body: the fingertip sphere alone, for the test that a fingertip
would sit inside the object), compiles it and reads off its structure
(``structure.HandStructure``). Every problem is one ``HandError`` line naming
the hand file.

MuJoCo (the optional ``graspscan[sim]`` extra) is imported when a model is built
(``physics.mujoco_import``: one line when it is missing), never by
the core.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import HandError, printable
from .handfile import HandFile
from .structure import HandStructure, hand_structure

__all__ = ["HandModel", "build_hand_model"]

#: The geom group of what graspscan adds to a model (the object's pieces, the
#: probes): MuJoCo's viewer hides it by default, and so does ``show``.
ADDED_GROUP = 5


@dataclass(frozen=True, eq=False)
class HandModel:
    """A compiled hand model, the object beside it, and its structure.

    Parameters
    ----------
    hand : HandFile
    model : mujoco.MjModel
    structure : HandStructure
        Fingers, joints, limits, tendons, collision pairs (``structure``).
    object_geoms : (g,) int
        The object's collision pieces (static geoms of the world body).
    probe_bodies : (4,) int
        Each finger's probe sphere (a mocap body, by finger).
    scale : float
        Model units per object unit.
    """

    hand: HandFile
    model: object
    structure: HandStructure
    object_geoms: np.ndarray
    probe_bodies: np.ndarray
    scale: float

    def new_data(self):
        """A fresh ``MjData`` of the model."""
        import mujoco

        return mujoco.MjData(self.model)


def _fail(hand: HandFile, message: str):
    raise HandError(f"hand file {printable(str(hand.path))}: {message}")


def _load_spec(mujoco, hand: HandFile):
    try:
        return mujoco.MjSpec.from_file(str(hand.model))
    except Exception as error:  # MuJoCo's parser raises ValueError with its own multi-line text
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        _fail(hand, f"MuJoCo cannot load the model {printable(str(hand.model))}: {printable(first)}")


def _remove_elements(hand: HandFile, spec) -> None:
    finders = {"bodies": spec.body, "geoms": spec.geom, "sites": spec.site, "lights": spec.light, "cameras": spec.camera}
    for kind, names in hand.remove.items():
        for name in names:
            element = finders[kind](name)
            if element is None:
                _fail(hand, f"model.remove.{kind} names {name!r}, which the model does not have")
            spec.delete(element)


def _free_root(mujoco, hand: HandFile, spec) -> None:
    root = spec.body(hand.root)
    if root is None:
        _fail(hand, f"model.root {hand.root!r} is not a body of the model")
    if root.parent is None or root.parent.name != spec.worldbody.name:
        _fail(hand, f"model.root {hand.root!r} is not a child of the world body (the free joint goes on a top-level body)")
    joints = list(root.joints)
    if any(joint.type != mujoco.mjtJoint.mjJNT_FREE for joint in joints):
        _fail(hand, f"model.root {hand.root!r} has joints of its own: name a body without joints as the root")
    if not joints:
        root.add_freejoint()


def _add_object(mujoco, spec, pieces, scale: float) -> list[str]:
    """Each convex piece (vertices (m, 3), faces (f, 3), object units) as a static mesh geom, in model units."""
    names = []
    for index, (vertices, faces) in enumerate(pieces):
        name = f"graspscan_object_{index}"
        spec.add_mesh(
            name=name,
            uservert=(np.asarray(vertices, dtype=np.float64) * scale).ravel().tolist(),
            userface=np.asarray(faces, dtype=np.int64).ravel().tolist(),
            inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL,  # a static geom: no mass, and no volume test
        )
        spec.worldbody.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, contype=0, conaffinity=0, group=ADDED_GROUP,
            rgba=[0.7, 0.7, 0.75, 0.4],
        )
        names.append(name)
    return names


def _add_probes(mujoco, hand: HandFile, spec) -> list[str]:
    """One hidden, non-colliding sphere of each finger's radius on a mocap body of its own."""
    names = []
    for f, finger in enumerate(hand.fingers):
        name = f"graspscan_probe_{f}"
        body = spec.worldbody.add_body(name=name, mocap=True)
        body.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[finger.radius, 0.0, 0.0], contype=0, conaffinity=0,
            group=ADDED_GROUP, rgba=[1.0, 1.0, 1.0, 0.0],
        )
        names.append(name)
    return names


def build_hand_model(hand: HandFile, pieces=None, scale: float = 1.0) -> HandModel:
    """The hand file's model with a free root, the object's collision ``pieces`` and the fingertip probes.

    Parameters
    ----------
    hand : HandFile
    pieces : list of (vertices (m, 3) float, faces (f, 3) int), optional
        The object's convex collision pieces in object units; none: no object.
    scale : float
        Model units per object unit.

    Raises
    ------
    HandError
        The model does not load or compile; a removed element, the root, a
        finger's body or a rest joint is not there; the root is not a child
        of the world; a joint type or tendon graspscan does not handle; the
        rest pose outside the limits; no collision geoms.
    MissingExtraError
        MuJoCo is not installed.
    """
    from ..physics.mujoco_import import mujoco_module

    mujoco = mujoco_module()
    spec = _load_spec(mujoco, hand)
    _remove_elements(hand, spec)
    _free_root(mujoco, hand, spec)
    object_names = _add_object(mujoco, spec, pieces or [], scale)
    probe_names = _add_probes(mujoco, hand, spec)
    try:
        model = spec.compile()
    except Exception as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        _fail(hand, f"MuJoCo cannot compile the model: {printable(first)}")
    geom = mujoco.mjtObj.mjOBJ_GEOM
    object_geoms = np.array([mujoco.mj_name2id(model, geom, name) for name in object_names], dtype=np.int64)
    probes = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in probe_names], dtype=np.int64)
    structure = hand_structure(mujoco, model, hand, excluded_bodies=set(probes.tolist()))
    return HandModel(hand, model, structure, object_geoms, probes, float(scale))
