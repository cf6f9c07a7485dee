"""Forward kinematics of the fingertips: their sphere centres, pad directions and Jacobians.

A fingertip of finger f is a sphere of radius R_f whose centre sits at a
fixed point of its body, with the pad's outward direction fixed in that
body too (the hand file's ``centre`` and ``pad``). On a contact p with inward
normal n the centre goes to p - R_f n and the pad faces along n (the
direction the fingertip pushes). MuJoCo computes the bodies' poses
(``mj_kinematics``) and the Jacobians of points on them (``mj_jac``, after
``mj_comPos``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["fingertip_jacobians", "fingertips", "pad_points", "place_root", "set_pose"]


def place_root(structure, qpos: np.ndarray, position, quaternion) -> np.ndarray:
    """``qpos`` with the root's free joint at ``position`` (3,) and unit ``quaternion`` (4,) (w, x, y, z)."""
    qpos = np.array(qpos, dtype=np.float64)
    qpos[structure.free_qpos:structure.free_qpos + 3] = position
    quat = np.asarray(quaternion, dtype=np.float64)
    qpos[structure.free_qpos + 3:structure.free_qpos + 7] = quat / np.linalg.norm(quat)
    return qpos


def set_pose(mujoco, model, data, qpos: np.ndarray) -> None:
    """Put ``qpos`` into ``data`` and compute the bodies' and geoms' poses and the tendons' lengths."""
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_tendon(model, data)


def fingertips(structure, data) -> tuple[np.ndarray, np.ndarray]:
    """The fingertip centres and pad directions in world coordinates, after ``set_pose``.

    Returns
    -------
    centres : (4, 3) float64
    pads : (4, 3) float64
        Unit outward pad directions.
    """
    bodies = structure.finger_bodies
    rotations = np.asarray(data.xmat)[bodies].reshape(-1, 3, 3)
    centres = np.asarray(data.xpos)[bodies] + np.einsum("fij,fj->fi", rotations, structure.centres)
    pads = np.einsum("fij,fj->fi", rotations, structure.pads)
    return centres, pads


def pad_points(structure, data) -> tuple[np.ndarray, np.ndarray]:
    """Where each fingertip touches what it pushes on: the centre plus R along the pad, and the pad direction.

    Returns
    -------
    points : (4, 3) float64
        c_f + R_f d_f: the contact a fingertip in this pose makes.
    normals : (4, 3) float64
        d_f: the contact's inward normal.
    """
    centres, pads = fingertips(structure, data)
    return centres + structure.radii[:, None] * pads, pads


def fingertip_jacobians(
    mujoco, model, data, structure, centres: np.ndarray, positional: np.ndarray | None = None,
    rotational: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The translational Jacobian at each fingertip centre and the rotational one of its body.

    Parameters
    ----------
    centres : (4, 3) float
        The centres in world coordinates (``fingertips``).
    positional, rotational : (4, 3, nv) float64, optional
        Where to write them (a caller's buffers, reused step after step); default new arrays.

    Returns
    -------
    positional : (4, 3, nv) float64
    rotational : (4, 3, nv) float64
    """
    if positional is None:
        positional = np.zeros((len(centres), 3, model.nv))
    if rotational is None:
        rotational = np.zeros((len(centres), 3, model.nv))
    for f, body in enumerate(structure.finger_bodies):
        mujoco.mj_jac(model, data, positional[f], rotational[f], centres[f], int(body))
    return positional, rotational
