"""One grasp and a hand: which finger goes where, the pose that puts them there, and whether it holds.

``HandReacher.reach`` takes a grasp's four contacts (object units) and:

1. rules out the assignments a reach bound proves impossible
   (``bounds``); none left: ``beyond reach``;
2. rules out those that put a fingertip sphere, at its target, into the
   object's collision shape (``checks.fingertip_inside``); none left:
   ``fingertip inside the object``;
3. orders the rest by how well the rest pose fits them (``starts.align``)
   and, start by start (``starts``: for start k, every assignment in that
   order), runs inverse kinematics (``ik``) towards the centres and pads;
   a pose that meets them but overlaps something is run on with the
   collision term; a pose that passes the acceptance test
   (``checks.check_pose``) is moved to the pre-grasp targets (each centre
   ``tol_hand.pregrasp_m`` out along -n), which must pass too (centres and
   overlaps). The first assignment and start that pass: ``reached``; none:
   ``no solution found``, with the measures of the attempt that came
   closest (its largest ratio of a measure to its tolerance, smallest).

Each start gets at most ``max_iterations`` steps in all (grasp pose,
collision term and pre-grasp pose together). A local method proves nothing
about what it does not find: only statuses 1 and 2 are proofs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import HAND_MAX_ITERATIONS, HAND_SEED, HAND_STARTS, tol_hand
from .bounds import feasible_assignments, reach_bounds, targets_of
from .checks import check_pose, fingertip_inside, with_overlaps
from .collisions import checked_pairs
from .grip import max_grip, world_forces
from .ik import IKSolver
from .kinematics import place_root, set_pose
from .starts import align, grasp_rotations, quaternion_of, rest_pose

__all__ = ["BEYOND_REACH", "FINGERTIP_INSIDE", "NO_SOLUTION", "REACHED", "STATUS_NAMES", "GraspReach", "HandReacher"]

#: ``hand_status`` codes.
REACHED = 0
BEYOND_REACH = 1  # proved: every assignment breaks the reach bound
FINGERTIP_INSIDE = 2  # proved: every other assignment puts a fingertip sphere into the object's collision shape
NO_SOLUTION = 3  # no start of any assignment passed: not a proof
STATUS_NAMES = {
    REACHED: "reached", BEYOND_REACH: "beyond reach", FINGERTIP_INSIDE: "fingertip inside the object",
    NO_SOLUTION: "no solution found",
}


@dataclass
class GraspReach:
    """One grasp's answer (object units; NaN where nothing was tried).

    Parameters
    ----------
    status : int
        ``STATUS_NAMES``.
    finger_of : (4,) int
        The finger at each contact (-1: none).
    root_pos : (3,) float64
        The root body's position, object frame and units.
    root_quat : (4,) float64
        Its orientation, (w, x, y, z).
    qpos : (J,) float64
        The hand's joints (``structure.joint_names`` order).
    error : float
        The largest centre miss.
    pad_angle : float
        The largest pad angle, degrees.
    penetration : float
        The deepest overlap of the grasp and the pre-grasp pose.
    max_grip : float
        ``grip.max_grip`` of the proof's forces (reached rows only).
    starts, iterations : int
        Inverse-kinematics runs made, and their steps in all.
    """

    status: int
    finger_of: np.ndarray
    root_pos: np.ndarray
    root_quat: np.ndarray
    qpos: np.ndarray
    error: float = math.nan
    pad_angle: float = math.nan
    penetration: float = math.nan
    max_grip: float = math.nan
    starts: int = 0
    iterations: int = 0

    @property
    def ok(self) -> bool:
        return self.status == REACHED


@dataclass
class _Attempt:
    """One assignment and start's end, as the closest-attempt record keeps it."""

    violation: float
    assignment: np.ndarray
    qpos: np.ndarray
    error: float
    pad_angle: float
    penetration: float


class HandReacher:
    """``reach`` for one hand model (module docstring); one ``MjData`` reused throughout.

    Parameters
    ----------
    hand_model : model.HandModel
    starts, max_iterations : int
    seed : int
    """

    def __init__(self, hand_model, *, starts: int = HAND_STARTS, max_iterations: int = HAND_MAX_ITERATIONS, seed: int = HAND_SEED):
        import mujoco

        self.mujoco, self.hand_model = mujoco, hand_model
        self.structure = hand_model.structure
        self.starts, self.max_iterations, self.seed = starts, max_iterations, seed
        self.bounds = reach_bounds(mujoco, hand_model.model, self.structure)
        self.rest = rest_pose(mujoco, hand_model)
        self.solver = IKSolver(mujoco, hand_model, self.bounds.span)
        self.pairs = checked_pairs(hand_model)
        self.data = hand_model.new_data()
        metres = hand_model.hand.metres
        self.pregrasp = tol_hand.pregrasp_m / metres
        self.tolerance = tol_hand.penetration_m / metres

    def _empty(self, status: int, **measures) -> GraspReach:
        joints = len(self.structure.joint_names)
        return GraspReach(
            status, np.full(4, -1, dtype=np.int8), np.full(3, np.nan), np.full(4, np.nan), np.full(joints, np.nan), **measures
        )

    def reach(self, ids, points, normals, forces=None) -> GraspReach:
        """The answer for one grasp (module docstring).

        Parameters
        ----------
        ids : (4,) int
            Its contact ids (its starts' random stream).
        points, normals : (4, 3) float
            Contacts (object units) and unit inward normals.
        forces : (12,) float, optional
            Its proof's forces (contact frames, normal first): for ``max_grip``.
        """
        scale = self.hand_model.scale
        points = np.asarray(points, dtype=np.float64) * scale
        normals = np.asarray(normals, dtype=np.float64)
        radii = self.structure.radii
        assignments = feasible_assignments(points, normals, radii, self.bounds)
        if not len(assignments):
            return self._empty(BEYOND_REACH)
        inside = fingertip_inside(self.mujoco, self.hand_model, self.data, points, normals)
        assignments = assignments[~inside[np.arange(4), assignments].any(axis=1)]
        if not len(assignments):
            return self._empty(FINGERTIP_INSIDE)
        plans = []
        for assignment in assignments:
            contact_of = np.argsort(assignment)  # the contact each finger goes to
            targets = targets_of(points, normals, radii, assignment)[contact_of]
            rotation, translation, residual = align(self.rest, targets, normals[contact_of])
            plans.append((residual, assignment, contact_of, targets, rotation, translation))
        plans.sort(key=lambda plan: plan[0])  # a stable sort: ties keep ASSIGNMENTS' order
        rotations = grasp_rotations(ids, self.seed, self.starts)
        closest, runs, iterations = None, 0, 0
        for turn in rotations:
            for _, assignment, contact_of, targets, rotation, translation in plans:
                centre = targets.mean(axis=0)
                placed = turn @ rotation
                position = turn @ (translation - centre) + centre
                start = place_root(self.structure, self.structure.rest_qpos, position, quaternion_of(self.mujoco, placed))
                beaten = math.inf if closest is None else closest.violation
                attempt, steps, passed = self._attempt(start, targets, normals[contact_of], assignment, beaten)
                runs, iterations = runs + 1, iterations + steps
                if passed:
                    return self._answer(attempt, points, forces, normals, runs, iterations)
                if closest is None or attempt.violation < closest.violation:
                    closest = attempt
        answer = self._answer(closest, points, None, normals, runs, iterations)
        answer.status = NO_SOLUTION
        answer.max_grip = math.nan
        return answer

    def _attempt(self, start, targets, normals, assignment, beaten: float) -> tuple[_Attempt, int, bool]:
        """One start of one assignment: grasp pose, collision term, pre-grasp pose (module docstring).

        ``beaten``: the closest attempt's violation so far. A pose off its centres or pads whose violation
        without its overlaps is already no smaller cannot be closer whatever its overlaps: they are not
        measured (its penetration NaN), the answer is the same. Nor can one with an overlap whose measure
        reaches ``beaten``: its overlaps stop being measured there (its penetration that overlap's depth).
        """
        mujoco, hand_model, solver = self.mujoco, self.hand_model, self.solver
        budget = self.max_iterations
        run = solver.run(start, targets, normals, max_iterations=budget)
        used = run.iterations
        qpos = run.qpos
        check = check_pose(mujoco, hand_model, self.data, qpos, targets, normals, None)
        reached = check.on_target
        violation = check.violation(self.structure.radii, hand_model.hand.metres)
        if not reached and violation >= beaten:
            attempt = _Attempt(violation, assignment, qpos, float(check.misses.max()), float(check.pad_angles.max()), math.nan)
            return attempt, used, False
        metres = hand_model.hand.metres
        cannot_beat = None if reached else lambda depth: depth * metres / tol_hand.penetration_m >= beaten  # violation's term
        check = with_overlaps(mujoco, hand_model, self.data, check, self.pairs, cannot_beat)  # self.data still at qpos
        if reached and check.depth > self.tolerance and used < budget:  # on target but overlapping: push apart
            run = solver.run(qpos, targets, normals, max_iterations=budget - used, collisions=True, pairs=self.pairs)
            used += run.iterations
            qpos = run.qpos
            check = check_pose(mujoco, hand_model, self.data, qpos, targets, normals, self.pairs)
        depth = check.depth
        violation = check.violation(self.structure.radii, hand_model.hand.metres)
        if check.ok:
            away = targets - self.pregrasp * normals
            before = solver.run(qpos, away, normals, max_iterations=max(budget - used, 0), collisions=True, pairs=self.pairs)
            used += before.iterations
            pre = check_pose(mujoco, hand_model, self.data, before.qpos, away, normals, self.pairs, pads=False)
            depth = max(depth, pre.depth)
            violation = max(violation, pre.violation(self.structure.radii, hand_model.hand.metres))
            passed = pre.ok
        else:
            passed = False
        attempt = _Attempt(violation, assignment, qpos, float(check.misses.max()), float(check.pad_angles.max()), depth)
        return attempt, used, passed

    def _answer(self, attempt: _Attempt, points, forces, normals, runs: int, iterations: int) -> GraspReach:
        """The row of ``attempt`` (reached), in object units; its grip when the proof's forces are given."""
        structure, scale = self.structure, self.hand_model.scale
        qpos = attempt.qpos
        grip = math.nan
        if forces is not None:
            set_pose(self.mujoco, self.hand_model.model, self.data, qpos)
            grip = max_grip(
                self.mujoco, self.hand_model.model, self.data, structure, points, attempt.assignment,
                world_forces(normals, forces),
            )
        free = structure.free_qpos
        return GraspReach(
            status=REACHED,
            finger_of=attempt.assignment.astype(np.int8),
            root_pos=qpos[free:free + 3] / scale,
            root_quat=np.array(qpos[free + 3:free + 7]),
            qpos=np.array(qpos[structure.joint_qpos]),
            error=attempt.error / scale,
            pad_angle=attempt.pad_angle,
            penetration=attempt.penetration / scale,
            max_grip=grip,
            starts=runs,
            iterations=iterations,
        )
