"""The squeeze: fingertips pressed onto the object with the preload until it is still.

Each fingertip starts tangent to the surface at its contact, its centre at
p - R n (n the inward normal); its set-point moves from there to
p - R n + f / k over ``SIM_SQUEEZE_RAMP_S``, so its spring comes to push
with the preload f without striking the object. The scene is stepped
until the object and the fingertips are still (``SIM_STILL_*`` for
``SIM_STILL_WINDOW_S``), at most ``SIM_SQUEEZE_MAX_S``; then the contact
forces are read back (``mj_contactForce``) and, while they differ from the
preload by more than ``SIM_FORCE_MATCH`` of the grip, each set-point is
moved by (f - F) / k and the squeeze goes on. What is checked (statuses,
with ``squeeze_checks``): the object moving more than ``SIM_SQUEEZE_MOVED_M``
("squeeze moved object"), a contact off the row's by more than
``SIM_CONTACT_MOVED_RADII`` R or ``SIM_CONTACT_TURNED_DEG`` ("contact
moved"), the forces never matching ("preload not reached"), a fingertip
sinking deeper than the penetration limit ("penetration too deep").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import constants as c

__all__ = ["Squeezed", "distance", "quaternion_turn_deg", "squeeze", "still_steps"]


def still_steps(settings) -> int:
    """Steps the object must stay still for to be still (``SIM_STILL_WINDOW_S``)."""
    return max(1, int(round(c.SIM_STILL_WINDOW_S / settings.timestep)))


def quaternion_turn_deg(q, reference) -> float:
    """The angle of the rotation between two unit quaternions (w, x, y, z), degrees."""
    dot = abs(q[0] * reference[0] + q[1] * reference[1] + q[2] * reference[2] + q[3] * reference[3])
    return math.degrees(2.0 * math.acos(min(1.0, dot)))


def distance(a, b) -> float:
    """The distance between two points given as 3 floats."""
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


@dataclass
class Squeezed:
    """The squeeze's outcome.

    status : str
        ``""`` or the status that stops the row.
    forces : (4, 3) float
        The contact forces read back on the object, world frame, newtons.
    force_err : float
        max_i |F_i - f_i| over the grip.
    penetration : float
        The deepest penetration during the squeeze, metres.
    moved : float
        How far the object's centre of mass went, metres.
    state : ndarray
        The integration state at its end (``Scene.save``).
    start : ((3 floats), (4 floats))
        The object's centre of mass and quaternion before the squeeze.
    seconds : float
        Simulated time.
    """

    status: str
    forces: np.ndarray
    force_err: float
    penetration: float
    moved: float
    state: np.ndarray
    start: tuple
    seconds: float


def _run_until_still(scene, settings, start, limit_steps: int, penetration: list) -> tuple[bool, float, int]:
    """Step until the object and the fingertips are still, at most ``limit_steps``.

    Returns whether it moved too far (``squeeze_checks``), the farthest it
    moved (a centre-of-mass shift, or a turn times half its size) and the
    steps taken; ``penetration[0]`` keeps the deepest penetration seen.
    """
    speed_limit, turn_limit = c.SIM_STILL_SPEED_M_S, math.radians(c.SIM_STILL_TURN_DEG_S)
    need, still, moved = still_steps(settings), 0, 0.0
    half_size = scene.object.half_size
    for step in range(1, limit_steps + 1):
        scene.step()
        penetration[0] = max(penetration[0], scene.penetration())
        centre, quat, linear, angular, finger = scene.motion()
        moved = max(moved, distance(centre, start[0]), math.radians(quaternion_turn_deg(quat, start[1])) * half_size)
        if settings.squeeze_checks and moved > c.SIM_SQUEEZE_MOVED_M:
            return True, moved, step
        still = still + 1 if (linear < speed_limit and angular < turn_limit and finger < speed_limit) else 0
        if still >= need:
            return False, moved, step
    return False, moved, limit_steps


def squeeze(scene, points: np.ndarray, normals: np.ndarray, preload: np.ndarray, settings) -> Squeezed:
    """Squeeze the object with ``preload`` (module docstring).

    Parameters
    ----------
    scene : Scene
    points : (4, 3) float
        The row's contacts, metres, in the object's (world's) frame.
    normals : (4, 3) float
        Their unit inward normals.
    preload : (4, 3) float
        The forces on the object, newtons, world frame (``preload.Preload.world``).
    settings : SimSettings
        Resolved.
    """
    radius, k = settings.finger_radius, settings.stiffness
    centres = points - radius * normals
    scene.start(centres, centres)
    start = scene.motion()[:2]
    limit = max(1, int(round(c.SIM_SQUEEZE_MAX_S / settings.timestep)))
    penetration, status = [0.0], ""
    ramp = max(1, int(round(c.SIM_SQUEEZE_RAMP_S / settings.timestep)))
    for step in range(1, ramp + 1):  # the set-points from tangent to the preload's, linearly
        scene.set_setpoints(centres + preload / k * (step / ramp))
        scene.step()
        penetration[0] = max(penetration[0], scene.penetration())
    steps = ramp
    forces = np.zeros((4, 3))
    error, moved = math.inf, 0.0
    for _ in range(c.SIM_SETPOINT_ROUNDS + 1):
        too_far, farthest, taken = _run_until_still(scene, settings, start, limit, penetration)
        steps += taken
        moved = max(moved, farthest)
        if too_far:
            status = "squeeze moved object"
            break
        forces = scene.contact_forces()
        error = float(np.linalg.norm(forces - preload, axis=1).max()) / settings.grip
        if error <= c.SIM_FORCE_MATCH:
            break
        scene.set_setpoints(scene.setpoints() + (preload - forces) / k)
    if not status and settings.squeeze_checks:
        status = _check_contacts(scene, points, normals, settings) or (
            "preload not reached" if error > c.SIM_FORCE_MATCH else ""
        ) or ("penetration too deep" if penetration[0] > settings.penetration_limit else "")
    return Squeezed(status, forces, error, penetration[0], moved, scene.save(), start, steps * settings.timestep)


def _check_contacts(scene, points, normals, settings) -> str:
    """``"contact moved"`` when a fingertip touches nothing, or touches the object anywhere off its row's contact
    (farther than ``SIM_CONTACT_MOVED_RADII`` R, or a normal more than ``SIM_CONTACT_TURNED_DEG`` off; object frame):
    a fingertip that also rests on an edge or another face is not the row's grasp."""
    fingers, found, inward = scene.touches()
    if len(set(fingers.tolist())) < len(points):
        return "contact moved"
    _, rotation = scene.pose()
    origin = scene.data.xpos[scene.body]
    local_points = (found - origin) @ rotation  # world -> object frame
    local_normals = inward @ rotation
    off = np.linalg.norm(local_points - points[fingers], axis=1) > c.SIM_CONTACT_MOVED_RADII * settings.finger_radius
    cosine = np.clip((local_normals * normals[fingers]).sum(1), -1.0, 1.0)
    turned = np.degrees(np.arccos(cosine)) > c.SIM_CONTACT_TURNED_DEG
    return "contact moved" if (off | turned).any() else ""
