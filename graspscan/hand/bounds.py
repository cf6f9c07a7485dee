"""Which finger may go to which contact: every assignment but those a reach bound rules out.

A grasp's four contacts can be given to the hand's four fingers in 24 ways.
An assignment is ruled out only when it is proved impossible:

Let B be the deepest body that all four fingertip bodies hang from (the palm),
and finger f's chain the joints between B and its fingertip body, with
anchors a_1 .. a_k (a_1 fixed in B: the finger's base b_f). A hinge (or ball)
joint turns everything after it about its anchor, so |a_{i+1} - a_i| and
|c_f - a_k| never change; a slide joint changes the next distance by at most
its travel. So the fingertip centre c_f is never farther from b_f than

    L_f = sum_i |a_{i+1} - a_i| + |c_f - a_k| (+ each slide joint's largest travel),

the sum of its link lengths, and for any two fingers f, g, in any pose of the
hand,

    |c_f - c_g| <= L_f + |b_f - b_g| + L_g.

An assignment whose targets t (the centres p - R_f n of its fingers, each
allowed to miss by ``tol_hand.centre`` R_f) break this for some pair is
impossible; a grasp whose every assignment is impossible is ``beyond reach``,
a proof. Nothing else prunes (no thumb opposition, no preferred finger):
the rest are only ordered, best guess first, so that a reachable grasp is
found sooner (``rest_alignment``).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import permutations

import numpy as np

from ..constants import tol_hand

__all__ = ["ASSIGNMENTS", "ReachBounds", "feasible_assignments", "reach_bounds", "targets_of"]

#: Every assignment of fingers to the four contacts: ASSIGNMENTS[s, a] is the finger at contact a.
ASSIGNMENTS = np.array(list(permutations(range(4))), dtype=np.int64)


@dataclass(frozen=True)
class ReachBounds:
    """The reach bound's pieces (module docstring), in model units.

    Parameters
    ----------
    lengths : (4,) float64
        L_f, the sum of finger f's link lengths from its base.
    base_distances : (4, 4) float64
        |b_f - b_g|.
    """

    lengths: np.ndarray
    base_distances: np.ndarray

    @property
    def span(self) -> float:
        """The widest the hand can ever open: max over pairs of L_f + |b_f - b_g| + L_g."""
        total = self.lengths[:, None] + self.base_distances + self.lengths[None, :]
        np.fill_diagonal(total, 0.0)
        return float(total.max())


def _path(model, body: int) -> list[int]:
    """The bodies from the world's child down to ``body``."""
    path = []
    while body > 0:
        path.append(body)
        body = int(model.body_parentid[body])
    return path[::-1]


def reach_bounds(mujoco, model, structure) -> ReachBounds:
    """L_f and |b_f - b_g| of a hand (module docstring), measured in its rest pose."""
    data = mujoco.MjData(model)
    data.qpos[:] = structure.rest_qpos
    mujoco.mj_kinematics(model, data)
    paths = [_path(model, int(b)) for b in structure.finger_bodies]
    common = 0
    while all(len(p) > common for p in paths) and len({p[common] for p in paths}) == 1:
        common += 1
    centres = np.asarray(data.xpos)[structure.finger_bodies] + np.einsum(
        "fij,fj->fi", np.asarray(data.xmat)[structure.finger_bodies].reshape(-1, 3, 3), structure.centres
    )
    lengths, bases = np.zeros(4), np.zeros((4, 3))
    for f, path in enumerate(paths):
        points, travel = [], 0.0
        for body in path[common:]:
            for joint in range(int(model.body_jntadr[body]), int(model.body_jntadr[body]) + int(model.body_jntnum[body])):
                points.append(np.array(data.xanchor[joint]))
                if int(model.jnt_type[joint]) == int(mujoco.mjtJoint.mjJNT_SLIDE):
                    rest = structure.rest_qpos[int(model.jnt_qposadr[joint])]
                    low, high = model.jnt_range[joint] if model.jnt_limited[joint] else (-np.inf, np.inf)
                    travel += max(abs(low - rest), abs(high - rest))
        points.append(centres[f])
        bases[f] = points[0]
        lengths[f] = float(np.sum(np.linalg.norm(np.diff(np.array(points), axis=0), axis=1))) + travel
    distances = np.linalg.norm(bases[:, None] - bases[None, :], axis=2)
    return ReachBounds(lengths, distances)


def targets_of(points: np.ndarray, normals: np.ndarray, radii: np.ndarray, assignment: np.ndarray) -> np.ndarray:
    """(4, 3) fingertip centre targets p_a - R_f n_a, f = assignment[a] the finger at contact a."""
    return points - radii[assignment][:, None] * normals


def feasible_assignments(points, normals, radii: np.ndarray, bounds: ReachBounds) -> np.ndarray:
    """The assignments (rows of ``ASSIGNMENTS``, in its order) the reach bound does not rule out.

    Parameters
    ----------
    points, normals : (4, 3) float
        The contacts and their inward normals, in model units.
    radii : (4,) float
        The fingers' fingertip radii.

    Returns
    -------
    (s, 4) int64
        Possibly empty: then the grasp is beyond reach (module docstring).
    """
    points, normals = np.asarray(points, dtype=np.float64), np.asarray(normals, dtype=np.float64)
    first, second = np.triu_indices(4, k=1)
    kept = []
    for assignment in ASSIGNMENTS:
        targets = targets_of(points, normals, radii, assignment)
        f, g = assignment[first], assignment[second]
        gaps = np.linalg.norm(targets[first] - targets[second], axis=1)
        slack = tol_hand.centre * (radii[f] + radii[g])
        if np.all(gaps <= bounds.lengths[f] + bounds.base_distances[f, g] + bounds.lengths[g] + slack):
            kept.append(assignment)
    return np.array(kept, dtype=np.int64).reshape(-1, 4)
