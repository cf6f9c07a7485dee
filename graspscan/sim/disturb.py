"""The disturbances and the verdict: does the squeezed grasp hold, and up to which load.

From the squeezed state (saved with ``mj_getState`` and restored with
``mj_setState`` for each), the object is pushed by a force along +-x, +-y,
+-z of its principal axes through its centre of mass (``--force``), then by
torques of that force times half its size about the same axes, each for
``--duration``. Shift (the centre of mass's distance) and turn (the rotation's
angle) are the largest over the window, from the squeezed pose (from the
pose before the squeeze under ``shift_from="initial"``). A window ends early
once the object is still again (``settle_early``) or once past ``--max-shift``
or ``--max-turn``. The grasp holds when every disturbance leaves it below
both; ``sim_max_load`` is the largest multiple (``SIM_LOADS``) of the base
disturbance under which it still holds every one (0 when it does not hold
the base), the multiples tried in increasing order, the disturbances that
moved the object most at the base first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import constants as c
from .squeeze import distance, quaternion_turn_deg, still_steps

__all__ = ["Disturbance", "Graded", "Window", "disturbances", "grade", "window"]


@dataclass(frozen=True)
class Disturbance:
    """One disturbance at the base load: its name (``-z``, ``torque +x``) and wrench (6,), world frame."""

    name: str
    wrench: np.ndarray


@dataclass(frozen=True)
class Window:
    """One disturbance's window: largest shift (m) and turn (degrees), held, deepest penetration (m), seconds."""

    shift: float
    turn: float
    held: bool
    penetration: float
    seconds: float


@dataclass(frozen=True)
class Graded:
    """The verdict: held, max load, largest shift and turn at the base load, the worst disturbance, and the deepest
    penetration under the base disturbances while the contacts were the row's (once the object slides past the
    fingertips they strike wherever they land, which says nothing of the row's contacts)."""

    held: bool
    max_load: float
    shift: float
    turn: float
    worst: str
    penetration: float
    windows: int


def disturbances(scene, settings) -> list[Disturbance]:
    """The base disturbances, for the object as it is now (squeezed): forces, then torques (module docstring)."""
    _, rotation = scene.pose()
    axes = rotation @ scene.object.axes if settings.axes == "principal" else np.eye(3)
    force = settings.force
    found = []
    for k, name in enumerate("xyz"):
        for sign in (1.0, -1.0):
            found.append(Disturbance(f"{'+' if sign > 0 else '-'}{name}", np.concatenate([sign * force * axes[:, k], np.zeros(3)])))
    if settings.torques:
        torque = force * scene.object.half_size
        for k, name in enumerate("xyz"):
            for sign in (1.0, -1.0):
                found.append(Disturbance(f"torque {'+' if sign > 0 else '-'}{name}", np.concatenate([np.zeros(3), sign * torque * axes[:, k]])))
    return found


def window(scene, state: np.ndarray, wrench: np.ndarray, settings, reference: tuple, contacts=None) -> Window:
    """One disturbance from the squeezed ``state``: ``wrench`` (6,) for ``settings.duration`` (module docstring).

    ``reference`` is the pose shift and turn are measured from: centre of mass (3 floats), quaternion (4 floats);
    With ``contacts`` (the row's contacts (4, 3), metres, object frame), the deepest penetration is tracked
    while each contact's point of the object stays within ``SIM_CONTACT_MOVED_RADII`` R of where the window
    began, so that the fingertips still rest on the row's contacts (the base windows; 0 otherwise).
    """
    scene.restore(state)
    scene.apply(wrench)
    steps = max(1, int(round(settings.duration / settings.timestep)))
    need, still = still_steps(settings), 0
    speed_limit, turn_limit = c.SIM_STILL_SPEED_M_S, math.radians(c.SIM_STILL_TURN_DEG_S)
    shift = turn = deepest = 0.0
    slid = c.SIM_CONTACT_MOVED_RADII * settings.finger_radius
    tracking, start = contacts is not None, scene.motion(fingers=False)[:2]
    held = True
    for step in range(1, steps + 1):
        scene.step()
        centre, quat, linear, angular, _ = scene.motion(fingers=False)
        shift = max(shift, distance(centre, reference[0]))
        if tracking:  # until a contact's point of the object has moved off its fingertip: then it touches elsewhere
            tracking = scene.contacts_moved(contacts, start) <= slid
            if tracking:
                deepest = max(deepest, scene.penetration())
        turn = max(turn, quaternion_turn_deg(quat, reference[1]))
        if shift >= settings.max_shift or turn >= settings.max_turn:
            held = False
            break
        if settings.settle_early:
            still = still + 1 if (linear < speed_limit and angular < turn_limit) else 0
            if still >= need:
                break
    return Window(shift, turn, held, deepest, step * settings.timestep)


def _reference(scene, squeezed, settings) -> tuple:
    """The pose shift and turn are measured from: the squeezed one, or (``shift_from="initial"``) the start's."""
    if settings.shift_from == "initial":
        return squeezed.start
    scene.restore(squeezed.state)
    return scene.motion()[:2]


def grade(scene, squeezed, settings, contacts: np.ndarray) -> Graded:
    """Every base disturbance, then the multiples while it holds (module docstring); ``contacts`` (4, 3), metres."""
    reference = _reference(scene, squeezed, settings)
    found = disturbances(scene, settings)
    base = [window(scene, squeezed.state, d.wrench, settings, reference, contacts) for d in found]
    motion = [max(w.shift / settings.max_shift, w.turn / settings.max_turn) for w in base]
    worst = int(np.argmax(motion))
    held = all(w.held for w in base)
    max_load, windows = (settings.loads[0] if held else 0.0), len(base)
    if held:
        order = np.argsort(motion, kind="stable")[::-1]  # the most moved first: the likeliest to fail
        for multiple in settings.loads[1:]:
            factor = multiple / settings.loads[0]
            holds = True
            for index in order:
                windows += 1
                if not window(scene, squeezed.state, found[index].wrench * factor, settings, reference).held:
                    holds = False
                    break
            if not holds:
                break
            max_load = multiple
    return Graded(
        held, float(max_load), max(w.shift for w in base), max(w.turn for w in base), found[worst].name,
        max(w.penetration for w in base), windows,
    )
