"""How hard a hand in a reached pose can squeeze: ``hand_max_grip``.

A force-closure row's proof is a set of contact forces f_a in equilibrium
(normal components at most 1, ``exact``). To press with s f_a at contact a,
the hand's joints must bear tau = s sum_a J_a^T f_a (J_a the translational
Jacobian of the contact point on its fingertip's body): the object pushes
back with -s f_a. In a static pose that load is carried by

- the actuators: generalised force ``actuator_rows^T u``, each u within its
  force range;
- the coupling tendons (limited fixed tendons over several joints), with a
  force of either sign: under load the joints take up the tendon's play and
  the limit on that side carries the rest;
- a joint (or one-joint tendon) limit the pose sits on, pushing one way only.

``max_grip`` is the largest s for which such forces exist: a linear
program (HiGHS, through scipy). The forces' unit is the model's (newtons
for a model in metres and newton-metres), so s is the largest normal force
any one finger is asked for. Infinite when nothing in the model limits the
load (no force ranges); 0 when a joint that nothing drives or couples must
bear torque.
"""

from __future__ import annotations

import math

import numpy as np

from ..constants import tol_hand
from ..exact import contact_frames

__all__ = ["max_grip", "world_forces"]


def world_forces(normals: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """(4, 3) the proof's forces in world coordinates, from (12,) contact-frame components (normal first)."""
    frames = contact_frames(np.asarray(normals, dtype=np.float64))
    return np.einsum("aij,aj->ai", frames, np.asarray(forces, dtype=np.float64).reshape(4, 3))


def max_grip(mujoco, model, data, structure, points: np.ndarray, finger_of: np.ndarray, forces: np.ndarray) -> float:
    """The largest scale of ``forces`` the pose in ``data`` can bear (module docstring).

    Parameters
    ----------
    points : (4, 3) float
        The contacts, model units, world frame.
    finger_of : (4,) int
        The finger at each contact.
    forces : (4, 3) float
        The proof's force at each contact, world frame (``world_forces``).
    """
    from scipy.optimize import linprog

    if not np.all(np.isfinite(forces)):
        return math.nan
    torque = np.zeros(model.nv)
    jacobian = np.zeros((3, model.nv))
    for a in range(4):
        mujoco.mj_jac(model, data, jacobian, None, points[a], int(structure.finger_bodies[finger_of[a]]))
        torque += jacobian.T @ forces[a]
    dofs = structure.joint_dofs
    by_dof = np.zeros(model.nv)
    by_dof[dofs] = np.asarray(data.qpos)[structure.joint_qpos]
    at_lower = by_dof[dofs] <= structure.lower[dofs] + tol_hand.limit_active
    at_upper = by_dof[dofs] >= structure.upper[dofs] - tol_hand.limit_active
    limits = np.eye(len(dofs))[:, at_lower | at_upper]
    columns = [torque[dofs][:, None], -structure.actuator_rows[:, dofs].T, -structure.coupling_rows[:, dofs].T, -limits]
    equality = np.concatenate(columns, axis=1)
    bounds = [(0.0, None)]
    bounds += [(None if not math.isfinite(lo) else lo, None if not math.isfinite(hi) else hi)
               for lo, hi in zip(structure.actuator_lower, structure.actuator_upper)]
    bounds += [(None, None)] * len(structure.coupling_rows)
    bounds += [(0.0, None) if low else (None, 0.0) for low in at_lower[at_lower | at_upper]]
    objective = np.zeros(equality.shape[1])
    objective[0] = -1.0
    result = linprog(objective, A_eq=equality, b_eq=np.zeros(len(dofs)), bounds=bounds, method="highs")
    if result.status == 3:  # unbounded: nothing limits the load
        return math.inf
    if result.status != 0:
        return math.nan
    return float(result.x[0])
