"""The scene a grasp is simulated in: the object and four fingertips, one MuJoCo model per run.

The object is a free body (``physics.object_model.add_object_body``) that
starts at the world's origin in the mesh's frame, so a contact p of the run
is at ``scale * p``. Each fingertip is a sphere of radius R and mass m on
three slide joints along the world's axes, its position the joints' values;
each joint has a position actuator of gain k (``--stiffness``) and damping
2 sqrt(k m) (critically damped for the fingertip alone), so the fingertip
pushes with k (set-point - position). Fingertips collide with the object
only (not with each other). Gravity is off.

One ``Scene`` is built per worker and reused for every row: ``start``
resets MuJoCo's data, so a row's simulation does not depend on the rows
before it (the same bytes whatever the worker).
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.mujoco_import import mujoco_module
from ..physics.object_model import ObjectModel, add_object_body

__all__ = ["FINGERS", "Scene", "scene_spec"]

FINGERS = 4
_AXES = "xyz"


def scene_spec(model: ObjectModel, settings, *, keys: dict | None = None):
    """The scene's ``mujoco.MjSpec`` (module docstring); ``keys`` (name -> ``{"qpos", "ctrl"}``) adds keyframes.

    ``settings`` is a resolved ``SimSettings`` (its ``mu`` and ``finger_radius`` known).
    """
    mujoco = mujoco_module()
    spec = mujoco.MjSpec()
    spec.modelname = "graspscan_grasp"
    option = spec.option
    option.timestep = settings.timestep
    option.impratio = settings.impratio
    option.noslip_iterations = settings.noslip_iterations
    option.cone = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}[settings.cone]
    option.integrator = {
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    }[settings.integrator]
    option.gravity = [0.0, 0.0, 0.0]
    option.disableflags |= mujoco.mjtDisableBit.mjDSBL_GRAVITY
    add_object_body(spec, model, settings.object_contact(settings.mu))
    finger = settings.finger_contact(settings.mu)
    damping = 2.0 * math.sqrt(settings.stiffness * settings.finger_mass)
    for i in range(FINGERS):
        body = spec.worldbody.add_body(name=f"finger{i}")
        for a, axis in enumerate(np.eye(3)):
            body.add_joint(name=f"finger{i}_{_AXES[a]}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist())
            actuator = spec.add_actuator(name=f"finger{i}_{_AXES[a]}", target=f"finger{i}_{_AXES[a]}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_position(kp=settings.stiffness, kv=damping)
        geom = body.add_geom(name=f"fingertip{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[settings.finger_radius, 0, 0])
        geom.mass = settings.finger_mass
        geom.contype, geom.conaffinity = 2, 1  # touches the object (contype 1, conaffinity 1), never another fingertip
        geom.rgba = [0.9, 0.5, 0.2, 1.0]
        finger.apply(geom)
    for name, key in (keys or {}).items():
        spec.add_key(name=name, qpos=[float(x) for x in key["qpos"]], ctrl=[float(x) for x in key["ctrl"]])
    return spec


def _rotate(w: float, x: float, y: float, z: float, a: float, b: float, c: float) -> tuple[float, float, float]:
    """The vector (a, b, c) rotated by the unit quaternion (w, x, y, z)."""
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    tx, ty, tz = 2 * (y * c - z * b), 2 * (z * a - x * c), 2 * (x * b - y * a)
    return a + w * tx + (y * tz - z * ty), b + w * ty + (z * tx - x * tz), c + w * tz + (x * ty - y * tx)


class Scene:
    """A compiled scene and its data, with what the simulation reads of it.

    Parameters
    ----------
    model : ObjectModel
    settings : SimSettings
        Resolved (``SimSettings.resolved``).
    """

    def __init__(self, model: ObjectModel, settings):
        self.mujoco = mujoco_module()
        mujoco = self.mujoco
        self.object = model
        self.settings = settings
        self.spec = scene_spec(model, settings)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "object")
        self.tips = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"fingertip{i}") for i in range(FINGERS)])
        self.finger_of_geom = np.full(self.model.ngeom, -1)
        self.finger_of_geom[self.tips] = np.arange(FINGERS)
        self.state_kind = mujoco.mjtState.mjSTATE_INTEGRATION
        self._centre = tuple(float(x) for x in model.centre)
        self._force = np.zeros(6)

    # -- the state

    def start(self, centres: np.ndarray, setpoints: np.ndarray) -> None:
        """Reset: the object at the origin, fingertip centres (4, 3) and set-points (4, 3), metres, world frame."""
        mujoco, data = self.mujoco, self.data
        mujoco.mj_resetData(self.model, data)
        data.qpos[:7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        data.qpos[7:] = np.asarray(centres, dtype=np.float64).reshape(-1)
        data.ctrl[:] = np.asarray(setpoints, dtype=np.float64).reshape(-1)
        mujoco.mj_forward(self.model, data)

    def key(self) -> dict:
        """The current qpos and ctrl, as a keyframe (``scene_spec(keys=...)``)."""
        return {"qpos": self.data.qpos.copy(), "ctrl": self.data.ctrl.copy()}

    def save(self) -> np.ndarray:
        """The whole integration state (``mj_getState``)."""
        state = np.empty(self.mujoco.mj_stateSize(self.model, self.state_kind))
        self.mujoco.mj_getState(self.model, self.data, state, self.state_kind)
        return state

    def restore(self, state: np.ndarray) -> None:
        """Back to a saved state (``mj_setState``), with no applied force."""
        self.mujoco.mj_setState(self.model, self.data, state, self.state_kind)
        self.data.xfrc_applied[:] = 0.0
        self.mujoco.mj_forward(self.model, self.data)

    def step(self) -> None:
        self.mujoco.mj_step(self.model, self.data)

    def set_setpoints(self, setpoints: np.ndarray) -> None:
        self.data.ctrl[:] = np.asarray(setpoints, dtype=np.float64).reshape(-1)

    def setpoints(self) -> np.ndarray:
        return self.data.ctrl.reshape(FINGERS, 3).copy()

    def apply(self, wrench: np.ndarray) -> None:
        """A force (3,) and torque (3,), world frame, at the object's centre of mass (``xfrc_applied``)."""
        self.data.xfrc_applied[self.body] = wrench

    # -- what is read

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's centre of mass (3,) and rotation (3, 3), world frame."""
        rotation = self.data.xmat[self.body].reshape(3, 3)
        return self.data.xipos[self.body].copy(), rotation.copy()

    def motion(self, fingers: bool = True) -> tuple[tuple, tuple, float, float, float]:
        """The object's centre of mass (3 floats), quaternion (w, x, y, z), centre-of-mass speed (m/s), turning
        rate (rad/s) and the fastest fingertip's speed (m/s; 0 unless ``fingers``), now.

        Read once per step, so in plain floats: a few microseconds beside MuJoCo's step.
        """
        q, v = self.data.qpos.tolist(), self.data.qvel.tolist()
        w, x, y, z = q[3:7]
        cx, cy, cz = self._centre
        # the centre of mass: origin + R c; its velocity: v + R (omega x c), omega in the body's frame
        wx, wy, wz = v[3:6]
        ox, oy, oz = wy * cz - wz * cy, wz * cx - wx * cz, wx * cy - wy * cx
        rc = _rotate(w, x, y, z, cx, cy, cz)
        ro = _rotate(w, x, y, z, ox, oy, oz)
        centre = (q[0] + rc[0], q[1] + rc[1], q[2] + rc[2])
        linear = math.sqrt((v[0] + ro[0]) ** 2 + (v[1] + ro[1]) ** 2 + (v[2] + ro[2]) ** 2)
        angular = math.sqrt(wx * wx + wy * wy + wz * wz)
        finger = max(math.sqrt(v[i] ** 2 + v[i + 1] ** 2 + v[i + 2] ** 2) for i in range(6, 6 + 3 * FINGERS, 3)) if fingers else 0.0
        return centre, (w, x, y, z), linear, angular, finger

    def contacts_moved(self, points: np.ndarray, start: tuple) -> float:
        """How far the object's points at ``points`` ((4, 3), metres, object frame) are now from where they were
        at ``start`` (the centre of mass and quaternion ``motion`` gave then), metres: the largest of the four."""
        centre, quat = self.motion(fingers=False)[:2]
        cx, cy, cz = self._centre
        farthest = 0.0
        for x, y, z in points.tolist():
            now = _rotate(*quat, x - cx, y - cy, z - cz)
            then = _rotate(*start[1], x - cx, y - cy, z - cz)
            farthest = max(farthest, math.sqrt(sum(
                (centre[k] + now[k] - start[0][k] - then[k]) ** 2 for k in range(3)
            )))
        return farthest

    def penetration(self) -> float:
        """The deepest fingertip-object penetration now, metres (0 without contact)."""
        if self.data.ncon == 0:
            return 0.0
        return max(0.0, -float(self.data.contact.dist[: self.data.ncon].min()))

    def _finger_contacts(self):
        """Each fingertip-object contact now: (its index, the contact, its fingertip, whether the fingertip is geom1)."""
        data = self.data
        for k in range(data.ncon):
            contact = data.contact[k]
            g1, g2 = int(contact.geom[0]), int(contact.geom[1])
            first = self.finger_of_geom[g1] >= 0
            finger = int(self.finger_of_geom[g1] if first else self.finger_of_geom[g2])
            if finger >= 0:
                yield k, contact, finger, first

    def contact_forces(self) -> np.ndarray:
        """(4, 3) the force each fingertip exerts on the object now, world frame (``mj_contactForce``, summed)."""
        forces = np.zeros((FINGERS, 3))
        for k, contact, finger, first in self._finger_contacts():
            self.mujoco.mj_contactForce(self.model, self.data, k, self._force)
            on_second = contact.frame.reshape(3, 3).T @ self._force[:3]  # geom1 on geom2: rows normal, tangents
            forces[finger] += on_second if first else -on_second
        return forces

    def touches(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every fingertip-object contact now: its fingertip (C,), point (C, 3) and normal into the object (C, 3)."""
        fingers, points, normals = [], [], []
        for _, contact, finger, first in self._finger_contacts():
            normal = np.array(contact.frame[:3])  # from geom1 to geom2
            fingers.append(finger)
            points.append(np.array(contact.pos))
            normals.append(normal if first else -normal)
        return np.array(fingers, dtype=np.int64), np.array(points).reshape(-1, 3), np.array(normals).reshape(-1, 3)

    def xml(self, keys: dict | None = None) -> str:
        """The scene as MJCF with ``keys``' keyframes, to open in ``python -m mujoco.viewer``."""
        return scene_spec(self.object, self.settings, keys=keys).to_xml()
