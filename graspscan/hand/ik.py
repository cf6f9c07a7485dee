"""Inverse kinematics: the root pose and the joints that put each fingertip centre on its target.

Damped least squares (Levenberg-Marquardt) on MuJoCo's Jacobians. The
residual, by finger f with target t_f and contact normal n_f:

- the centre's miss (c_f - t_f) / R_f, three rows: the main term;
- the pad's angle phi_f = angle(d_f, n_f) past ``tol_hand.aim_pad_angle_deg``,
  times ``HAND_PAD_WEIGHT``: no pull inside that cone, so the centres are not
  traded for a straighter pad; its Jacobian row is -a^T J_rot, a the unit
  axis d_f x n_f / |d_f x n_f| (a turn w of the body changes phi by -a . w);
- with ``collisions``: each geom pair (``collisions.pair_distances``) deeper
  than ``tol_hand.aim_penetration_m``, by how much deeper, over the mean
  fingertip radius, times ``HAND_COLLISION_WEIGHT``; its Jacobian row is the
  separating direction times the difference of the two witness points'
  translational Jacobians.

Each step minimises |r + J x|^2 + lambda x^T D x (D the diagonal of J^T J:
Marquardt's scaling) over the dofs that move the four fingertips (the root's
six and the used fingers' and wrist's joints; the unused fingers stay at
rest) as one bounded problem (``bounded_step``): every hinge and slide
inside its limits, every coupling tendon inside its range, and no joint or
root rotation moving more than ``HAND_STEP_ANGLE``, no translation more than
``HAND_STEP_LENGTH`` of the hand's span. A step that lowers the cost is
taken and lambda shrinks, the more the better the linear model predicted the
fall; one that does not is refused and lambda grows, faster each time in a
row (Nielsen's update, Madsen, Nielsen and Tingleff, Methods for
Non-Linear Least Squares Problems, 2004, section 3.2).
A run ends when it meets its aims, after ``max_iterations`` steps, when its
cost has stalled (``HAND_STALL_STEPS``, ``HAND_STALL_FRACTION``) or lambda
passes ``HAND_MAX_DAMPING``.

A run without the collision term, the most of them, is one call of the
compiled kernel ``ik_kernels.solve_pose``: this loop, step for step, on the
chain's own kinematics (``chain``); one with it runs here, on MuJoCo's
kinematics and ``mj_geomDistance`` (``run_in_mujoco``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import (
    HAND_COLLISION_WEIGHT, HAND_FIRST_DAMPING, HAND_LEAST_DAMPING, HAND_MAX_DAMPING,
    HAND_PAD_WEIGHT, HAND_PATIENCE, HAND_STALL_FRACTION, HAND_STALL_STEPS, HAND_STEP_ANGLE, HAND_STEP_LENGTH,
    tol_hand,
)
from ..compiled.loader import compiled_kernels
from .bounded_step import bounded_least_squares
from .chain import kinematic_chain
from .collisions import pair_distances
from . import ik_kernels
from .ik_kernels import cost_stalled
from .kinematics import fingertip_jacobians, set_pose

__all__ = ["IKRun", "IKSolver"]

#: The least factor of Nielsen's update on a taken step.
_SHRINK = 1.0 / 3.0

#: The cost of one centre missing by the acceptance tolerance, everything else on aim: a run whose
#: cost cannot come down to it is not going to pass.
_GOAL_COST = tol_hand.centre**2


@dataclass
class IKRun:
    """One run's end: the pose, the steps it took (refused ones too), whether it met its aims."""

    qpos: np.ndarray
    iterations: int
    aims_met: bool
    cost: float


class IKSolver:
    """Damped least squares for one hand model (module docstring), reusing one ``MjData``.

    Parameters
    ----------
    mujoco : module
    hand_model : model.HandModel
    span : float
        The hand's span (``bounds.ReachBounds.span``), model units: the step bound's scale.
    """

    def __init__(self, mujoco, hand_model, span: float):
        self.mujoco, self.hand_model = mujoco, hand_model
        self.model, self.structure = hand_model.model, hand_model.structure
        self.data = hand_model.new_data()
        s = self.structure
        self.active = s.active_dofs
        metres = hand_model.hand.metres
        self.radius = float(np.mean(s.radii))
        self.aim_depth = tol_hand.aim_penetration_m / metres
        self.margin = self.aim_depth  # a pair whose bounding spheres do not overlap cannot be deeper than this
        free = np.arange(s.free_dof, s.free_dof + 6)
        is_free = np.isin(self.active, free)
        is_slide = np.isin(self.active, s.joint_dofs[[self._is_slide(d) for d in s.joint_dofs]]) if len(s.joint_dofs) else False
        translation = np.isin(self.active, free[:3]) | is_slide
        self.step_bound = np.where(translation, HAND_STEP_LENGTH * span, HAND_STEP_ANGLE)
        self.lower = np.where(is_free, -np.inf, s.lower[self.active])
        self.upper = np.where(is_free, np.inf, s.upper[self.active])
        used = np.abs(s.coupling_rows[:, self.active]).sum(axis=1) > 0 if len(s.coupling_rows) else np.zeros(0, bool)
        self.coupling = s.coupling_rows[used]
        self.coupling_lower, self.coupling_upper = s.coupling_lower[used], s.coupling_upper[used]
        self.pad_aim = math.radians(tol_hand.aim_pad_angle_deg)
        self.pad_met = math.radians(tol_hand.met_pad_angle_deg)
        self.met_depth = tol_hand.met_penetration_m / metres
        self._joint_dof_qpos = np.full(self.model.nv, -1, dtype=np.int64)
        self._joint_dof_qpos[s.joint_dofs] = s.joint_qpos
        self._joint_dofs = np.flatnonzero(self._joint_dof_qpos >= 0)
        self._joint_qpos = self._joint_dof_qpos[self._joint_dofs]
        self._active_coupling = self.coupling[:, self.active] if len(self.coupling) else None
        self._positional = np.zeros((4, 3, self.model.nv))
        self._rotational = np.zeros((4, 3, self.model.nv))
        self.chain = kinematic_chain(mujoco, self.model, s)
        self._limits = np.ascontiguousarray(np.column_stack((self.lower, self.upper, self.step_bound)))
        self._coupling_limits = np.ascontiguousarray(np.column_stack((self.coupling_lower, self.coupling_upper)).reshape(-1, 2))
        self._coupling_rows = np.ascontiguousarray(self.coupling.reshape(-1, self.model.nv), dtype=np.float64)
        self._active = np.ascontiguousarray(self.active, dtype=np.int64)

    def _is_slide(self, dof: int) -> bool:
        return int(self.model.jnt_type[int(self.model.dof_jntid[dof])]) == int(self.mujoco.mjtJoint.mjJNT_SLIDE)

    def _by_dof(self, qpos: np.ndarray) -> np.ndarray:
        """(nv,) the hinge and slide positions at their dofs (0 at the root's)."""
        values = np.zeros(self.model.nv)
        values[self._joint_dofs] = qpos[self._joint_qpos]
        return values

    def _evaluate(self, targets, normals, collisions: bool, pairs) -> "_State":
        """The residual at the pose in ``self.data`` and what its Jacobian needs; whether the aims are met.

        The centres' and pads' rows are the compiled run's own (``ik_kernels.fingertip_residual``, on MuJoCo's
        body poses), the collision rows follow them."""
        s, data = self.structure, self.data
        tips = np.empty(ik_kernels.RESIDUAL_ROWS), np.empty((4, 3)), np.empty((4, 3)), np.empty(4)
        residual, centres, pads, over = tips
        _, met = ik_kernels.fingertip_residual(
            targets, normals, self.chain.tips, s.finger_bodies, np.asarray(data.xpos), np.asarray(data.xmat).reshape(-1, 3, 3),
            centres, pads, over, residual, self.pad_aim, self.pad_met, tol_hand.aim_centre, HAND_PAD_WEIGHT,
        )
        measured = pair_distances(self.mujoco, self.model, data, pairs, self.margin) if collisions else None
        deep = np.zeros(0, dtype=np.int64)
        if measured is not None:
            deep = np.flatnonzero(-measured.distances > self.aim_depth)
            residual = np.concatenate((residual, HAND_COLLISION_WEIGHT * (-measured.distances[deep] - self.aim_depth) / self.radius))
            met = met and measured.depth <= self.met_depth
        return _State(residual, float(residual @ residual), bool(met), centres, pads, over, measured, deep)

    def _jacobian(self, state: "_State", normals) -> np.ndarray:
        """(r, a) d(residual)/d(active dofs) at the pose ``state`` was evaluated at (still in ``self.data``).

        The centres' and pads' rows are the compiled run's own (``ik_kernels.residual_jacobian``, on MuJoCo's
        Jacobians)."""
        positional, rotational = fingertip_jacobians(
            self.mujoco, self.model, self.data, self.structure, state.centres, self._positional, self._rotational
        )
        rows = np.empty((ik_kernels.RESIDUAL_ROWS, len(self._active)))
        ik_kernels.residual_jacobian(self.chain.tips, state.pads, normals, state.over, HAND_PAD_WEIGHT, self._active,
                                     positional, rotational, rows)
        if not len(state.deep):
            return rows
        return np.concatenate((rows, self._collision_rows(state.measured, state.deep)[:, self.active]))

    def _collision_rows(self, measured, deep: np.ndarray) -> np.ndarray:
        """d(depth)/dq of each deep pair, times the collision weight over the mean radius."""
        mujoco, model, data = self.mujoco, self.model, self.data
        out = np.zeros((len(deep), model.nv))
        point_jacobian = np.zeros((3, model.nv))
        for row, index in enumerate(deep):
            a, b = (int(g) for g in measured.pairs[index])
            segment = measured.segments[index]
            direction = segment[3:] - segment[:3]
            length = np.linalg.norm(direction)
            if length == 0.0:
                continue
            separating = -direction / length  # overlapping: moving geom b this way lessens the depth
            change = np.zeros(model.nv)
            for geom, point, sign in ((b, segment[3:], 1.0), (a, segment[:3], -1.0)):
                body = int(model.geom_bodyid[geom])
                if body == 0:
                    continue  # the object: static
                mujoco.mj_jac(model, data, point_jacobian, None, point, body)
                change += sign * (separating @ point_jacobian)
            out[row] = -HAND_COLLISION_WEIGHT * change / self.radius  # depth falls as the distance grows
        return out

    def _step_bounds(self, qpos: np.ndarray):
        by_dof = self._by_dof(qpos)
        active = by_dof[self.active]
        lower = np.maximum(self.lower - active, -self.step_bound)
        upper = np.minimum(self.upper - active, self.step_bound)
        if len(self.coupling):
            lengths = self.coupling @ by_dof
            return lower, upper, self._active_coupling, self.coupling_lower - lengths, self.coupling_upper - lengths
        return lower, upper, None, None, None

    def _moved(self, qpos: np.ndarray, step: np.ndarray) -> np.ndarray:
        velocity = np.zeros(self.model.nv)
        velocity[self.active] = step
        moved = np.array(qpos)
        self.mujoco.mj_integratePos(self.model, moved, velocity, 1.0)
        return moved

    def run(self, qpos, targets, normals, *, max_iterations: int, collisions: bool = False, pairs=None) -> IKRun:
        """Damped least squares from ``qpos`` towards the targets (module docstring).

        Without ``collisions`` the run is the compiled kernel ``ik_kernels.solve_pose`` (the same steps);
        with them, this module's loop on MuJoCo's kinematics (``run_in_mujoco``).

        Parameters
        ----------
        qpos : (nq,) float
            Inside every limit.
        targets, normals : (4, 3) float
            By finger: its centre's target and its contact's inward normal (model units, world frame).
        max_iterations : int
        collisions : bool
            Push overlapping geom ``pairs`` ((p, 2) int) apart too.
        """
        if collisions:
            return self.run_in_mujoco(qpos, targets, normals, max_iterations=max_iterations, collisions=True, pairs=pairs)
        return self.run_compiled(qpos, targets, normals, max_iterations=max_iterations)

    def run_compiled(self, qpos, targets, normals, *, max_iterations: int, solve_pose=None) -> IKRun:
        """``run`` without collisions, as one call of ``ik_kernels.solve_pose`` (``solve_pose``: another form of it,
        e.g. its Python source for the tests); the pose it ends at left in ``self.data``."""
        chain = self.chain
        solve_pose = compiled_kernels().solve_pose if solve_pose is None else solve_pose
        start = np.ascontiguousarray(qpos, dtype=np.float64)
        out = np.empty_like(start)
        iterations, met, cost = solve_pose(
            start, np.ascontiguousarray(targets, dtype=np.float64), np.ascontiguousarray(normals, dtype=np.float64),
            chain.body_ints, chain.body_frames, chain.joint_ints, chain.joint_frames, chain.tips, chain.fingers,
            chain.free_qpos, chain.free_dof, self._active, chain.dof_qpos, self._limits, self._coupling_rows,
            self._coupling_limits, int(max_iterations), self.pad_aim, self.pad_met, tol_hand.aim_centre, HAND_PAD_WEIGHT,
            HAND_FIRST_DAMPING, HAND_LEAST_DAMPING, HAND_MAX_DAMPING, _SHRINK, _GOAL_COST, HAND_STALL_STEPS,
            HAND_STALL_FRACTION, HAND_PATIENCE, tol_hand.active_set, tol_hand.dependent_rows, out,
        )
        if iterations < 0:
            raise np.linalg.LinAlgError("the step's matrix is not positive definite")
        set_pose(self.mujoco, self.model, self.data, out)
        return IKRun(out, int(iterations), bool(met), float(cost))

    def run_in_mujoco(self, qpos, targets, normals, *, max_iterations: int, collisions: bool = False, pairs=None) -> IKRun:
        """``run`` on MuJoCo's kinematics, step by step in Python (the collision term needs MuJoCo's distances)."""
        mujoco, model, data = self.mujoco, self.model, self.data
        qpos = np.array(qpos, dtype=np.float64)
        set_pose(mujoco, model, data, qpos)
        state = self._evaluate(targets, normals, collisions, pairs)
        jacobian = self._jacobian(state, normals)
        damping, growth, warm, history, iterations = HAND_FIRST_DAMPING, 2.0, None, [state.cost], 0
        normal, gradient = jacobian.T @ jacobian, -jacobian.T @ state.residual
        while not state.met and iterations < max_iterations and damping <= HAND_MAX_DAMPING:
            iterations += 1
            h = normal + damping * np.diag(np.diag(normal) + HAND_LEAST_DAMPING)
            lower, upper, rows, row_lower, row_upper = self._step_bounds(qpos)
            step, active = bounded_least_squares(h, gradient, lower, upper, rows, row_lower, row_upper, warm)
            model_residual = state.residual + jacobian @ step
            predicted = state.cost - float(model_residual @ model_residual)
            trial = self._moved(qpos, step)
            set_pose(mujoco, model, data, trial)
            trial_state = self._evaluate(targets, normals, collisions, pairs)
            if trial_state.cost < state.cost:
                # Nielsen's damping update: shrink the more, the better the linear model predicted the fall
                gain = (state.cost - trial_state.cost) / predicted if predicted > 0 else 1.0
                damping = max(damping * max(_SHRINK, 1.0 - (2.0 * gain - 1.0) ** 3), HAND_LEAST_DAMPING)
                growth, warm = 2.0, active
                qpos, state = trial, trial_state
                jacobian = self._jacobian(state, normals)
                normal, gradient = jacobian.T @ jacobian, -jacobian.T @ state.residual
                history.append(state.cost)
                if cost_stalled(history, len(history), max_iterations - iterations, _GOAL_COST, HAND_STALL_STEPS,
                                HAND_STALL_FRACTION, HAND_PATIENCE):
                    break
            else:
                damping, growth = damping * growth, growth * 2.0
        set_pose(mujoco, model, data, qpos)
        return IKRun(qpos, iterations, state.met, state.cost)


@dataclass
class _State:
    """The residual at one pose, and the pieces its Jacobian is built from."""

    residual: np.ndarray
    cost: float
    met: bool
    centres: np.ndarray
    pads: np.ndarray
    over: np.ndarray
    measured: object
    deep: np.ndarray
