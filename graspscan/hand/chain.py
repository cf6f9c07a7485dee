"""The hand's kinematic chain as flat arrays: what the compiled inverse kinematics (``ik_kernels``) moves.

``kinematic_chain`` reads, from a compiled model and its structure, the
bodies on the paths from the root to the four fingertip bodies (in MuJoCo's
order: a parent before its children), each with its offset from its parent
and its hinge and slide joints (axis, anchor, reference position, qpos and
dof addresses), the fingertips' centres, pads and radii, and the step's
limits over the active dofs (``ik.IKSolver``'s): the arrays laid out as the
``ik_kernels`` docstring says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ik_kernels import HINGE, SLIDE

__all__ = ["KinematicChain", "kinematic_chain"]


@dataclass(frozen=True, eq=False)
class KinematicChain:
    """The chain's arrays (``ik_kernels`` docstring), C-contiguous, ready for the kernel.

    Parameters
    ----------
    body_ints : (B, 3) int64
    body_frames : (B, 7) float64
    joint_ints : (J, 3) int64
    joint_frames : (J, 7) float64
    tips : (4, 7) float64
    fingers : (4,) int64
    free_qpos, free_dof : int
    dof_qpos : (nv,) int64
        Each hinge and slide dof's qpos address, -1 for the root's.
    """

    body_ints: np.ndarray
    body_frames: np.ndarray
    joint_ints: np.ndarray
    joint_frames: np.ndarray
    tips: np.ndarray
    fingers: np.ndarray
    free_qpos: int
    free_dof: int
    dof_qpos: np.ndarray


def _path_from(model, root: int, body: int) -> list[int]:
    """The bodies from ``root`` down to ``body``."""
    path = []
    while body != root:
        path.append(body)
        body = int(model.body_parentid[body])
    return [root, *path[::-1]]


def kinematic_chain(mujoco, model, structure) -> KinematicChain:
    """The chain of ``structure``'s four fingertip bodies below its root (module docstring)."""
    root = int(structure.root_body)
    bodies = sorted({b for finger in structure.finger_bodies for b in _path_from(model, root, int(finger))})
    index = {body: k for k, body in enumerate(bodies)}
    kinds = mujoco.mjtJoint
    body_ints = np.zeros((len(bodies), 3), dtype=np.int64)
    body_frames = np.zeros((len(bodies), 7))
    joint_ints, joint_frames = [], []
    for k, body in enumerate(bodies):
        body_frames[k, :3], body_frames[k, 3:] = model.body_pos[body], model.body_quat[body]
        body_ints[k, 0] = -1 if body == root else index[int(model.body_parentid[body])]
        body_ints[k, 1] = len(joint_ints)
        if body == root:
            continue  # its one joint is the free joint, read from qpos directly
        for joint in range(int(model.body_jntadr[body]), int(model.body_jntadr[body]) + int(model.body_jntnum[body])):
            kind = int(model.jnt_type[joint])
            code = SLIDE if kind == int(kinds.mjJNT_SLIDE) else HINGE
            address = int(model.jnt_qposadr[joint])
            joint_ints.append((code, address, int(model.jnt_dofadr[joint])))
            joint_frames.append((*model.jnt_axis[joint], *model.jnt_pos[joint], float(model.qpos0[address])))
        body_ints[k, 2] = len(joint_ints) - body_ints[k, 1]
    tips = np.column_stack((structure.centres, structure.pads, structure.radii))
    dof_qpos = np.full(model.nv, -1, dtype=np.int64)
    dof_qpos[structure.joint_dofs] = structure.joint_qpos
    return KinematicChain(
        body_ints=body_ints,
        body_frames=np.ascontiguousarray(body_frames),
        joint_ints=np.array(joint_ints, dtype=np.int64).reshape(-1, 3),
        joint_frames=np.array(joint_frames, dtype=np.float64).reshape(-1, 7),
        tips=np.ascontiguousarray(tips, dtype=np.float64),
        fingers=np.array([index[int(b)] for b in structure.finger_bodies], dtype=np.int64),
        free_qpos=int(structure.free_qpos),
        free_dof=int(structure.free_dof),
        dof_qpos=dof_qpos,
    )
