"""Where inverse kinematics starts: the rest pose, its root placed by seeded rotations about the grasp.

Start 0 of an assignment puts the hand, in its rest pose, where its
fingertips best match their targets: the rotation R and translation x that
minimise sum_f |R r_f + x - t_f|^2 + w sum_f |R d_f - n_f|^2 (r_f, d_f the
rest pose's centres and pads in the root's frame, t_f, n_f the targets and
normals; w the rest centres' mean squared spread, so that the pads weigh as
much as the centres), by the Kabsch-Umeyama SVD. The other starts turn that
placement about the targets' centroid by seeded random rotations (a
uniform axis, an angle uniform in [0, pi]): one set per grasp, drawn from
``SeedSequence([seed, i, j, k, l])`` of its contact ids, so a grasp's starts
are the same whatever the order, the batches or the number of workers. The
joints always start at rest: no start is taken from a known answer.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RestPose", "align", "grasp_rotations", "rest_pose", "rotation_about", "quaternion_of"]


class RestPose:
    """The rest pose's fingertip centres and pads in the root's frame.

    Parameters
    ----------
    centres, pads : (4, 3) float64
        By finger.
    spread : float
        Mean squared distance of the centres from their centroid (w).
    """

    def __init__(self, centres: np.ndarray, pads: np.ndarray):
        self.centres, self.pads = centres, pads
        self.spread = float(np.mean(np.sum((centres - centres.mean(axis=0)) ** 2, axis=1)))


def rest_pose(mujoco, hand_model) -> RestPose:
    """The rest pose's fingertips, the root at the origin unrotated."""
    from .kinematics import fingertips, set_pose

    data = hand_model.new_data()
    set_pose(mujoco, hand_model.model, data, hand_model.structure.rest_qpos)
    return RestPose(*fingertips(hand_model.structure, data))


def align(rest: RestPose, targets: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The placement of start 0 (module docstring) and its residual.

    Parameters
    ----------
    targets, normals : (4, 3) float
        By finger.

    Returns
    -------
    rotation : (3, 3) float64
    translation : (3,) float64
    residual : float
        The minimised sum over the rest centres' spread: small when the rest
        pose nearly fits (an ordering key, never a pruning one).
    """
    source_mean, target_mean = rest.centres.mean(axis=0), targets.mean(axis=0)
    w = max(rest.spread, np.finfo(float).tiny)
    cross = (rest.centres - source_mean).T @ (targets - target_mean) + w * rest.pads.T @ normals
    u, _, vt = np.linalg.svd(cross)
    flip = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rotation = vt.T @ np.diag([1.0, 1.0, flip]) @ u.T
    translation = target_mean - rotation @ source_mean
    moved = rest.centres @ rotation.T + translation
    residual = float(np.sum((moved - targets) ** 2) + w * np.sum((rest.pads @ rotation.T - normals) ** 2)) / w
    return rotation, translation, residual


def grasp_rotations(ids, seed: int, count: int) -> np.ndarray:
    """(count, 3, 3) seeded rotations of one grasp (module docstring): the first the identity."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), *(int(c) for c in ids)]))
    rotations = np.empty((count, 3, 3))
    rotations[0] = np.eye(3)
    for k in range(1, count):
        axis = rng.normal(size=3)
        rotations[k] = rotation_about(axis / np.linalg.norm(axis), rng.uniform(0.0, np.pi))
    return rotations


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) the rotation by ``angle`` radians about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def quaternion_of(mujoco, rotation: np.ndarray) -> np.ndarray:
    """(4,) the unit quaternion (w, x, y, z) of a rotation matrix."""
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
    return quaternion
