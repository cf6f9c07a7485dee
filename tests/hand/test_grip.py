"""hand_max_grip: the largest scale of the forces that the joints bear inside the actuators' force ranges."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from graspscan.hand.grip import max_grip
from graspscan.hand.kinematics import pad_points, set_pose


def torques_by_finite_differences(hand_model, qpos, finger: int, force: np.ndarray) -> dict:
    """f . dp/dq_j at finger's pad point, for each joint of the hand, by central differences of forward kinematics."""
    s = hand_model.structure
    data = hand_model.new_data()
    out = {}
    for name, adr in zip(s.joint_names, s.joint_qpos):
        moved = []
        for step in (1e-6, -1e-6):
            q = np.array(qpos)
            q[adr] += step
            set_pose(mujoco, hand_model.model, data, q)
            # the material point of the pad: the centre plus R along the pad, both fixed in the body
            moved.append(pad_points(s, data)[0][finger])
        out[name] = float(force @ (moved[0] - moved[1]) / 2e-6)
    return out


def pose(hand_model, bends: float = 0.2) -> np.ndarray:
    s = hand_model.structure
    qpos = np.array(s.rest_qpos)
    qpos[s.joint_qpos] = bends  # inside every joint limit and the coupling's range
    return qpos


def grip_of(hand_model, qpos, finger: int, force) -> float:
    s = hand_model.structure
    data = hand_model.new_data()
    set_pose(mujoco, hand_model.model, data, qpos)
    points = pad_points(s, data)[0]
    forces = np.zeros((4, 3))
    forces[0] = force
    finger_of = np.array([finger] + [f for f in range(4) if f != finger])
    return max_grip(mujoco, hand_model.model, data, s, points[finger_of], finger_of, forces)


def test_a_driven_finger_is_held_by_its_most_loaded_motor(hand_model):
    """The index finger: every joint has a motor of range +-1, so the grip is 1 over the largest joint torque."""
    qpos = pose(hand_model)
    force = np.array([0.0, -1.0, 0.0])
    torques = torques_by_finite_differences(hand_model, qpos, 0, force)
    expected = 1.0 / max(abs(torques[f"f0_j{j}"]) for j in (1, 2, 3))
    assert grip_of(hand_model, qpos, 0, force) == pytest.approx(expected, rel=1e-6)


def test_a_coupled_joint_passes_its_load_to_its_partners_motor(hand_model):
    """The middle finger's last joint has no motor: the coupling tendon (q2 - q3) carries its torque to j2's."""
    qpos = pose(hand_model)
    force = np.array([0.0, -1.0, 0.0])
    torques = torques_by_finite_differences(hand_model, qpos, 1, force)
    expected = 1.0 / max(abs(torques["f1_j1"]), abs(torques["f1_j2"] + torques["f1_j3"]))
    assert grip_of(hand_model, qpos, 1, force) == pytest.approx(expected, rel=1e-6)


def test_the_grip_scales_with_the_forces(hand_model):
    qpos = pose(hand_model)
    force = np.array([0.3, -1.0, 0.2])
    assert grip_of(hand_model, qpos, 0, force / 2) == pytest.approx(2 * grip_of(hand_model, qpos, 0, force), rel=1e-9)


def test_no_forces_give_no_bound(hand_model):
    assert grip_of(hand_model, pose(hand_model), 0, np.zeros(3)) == math.inf
