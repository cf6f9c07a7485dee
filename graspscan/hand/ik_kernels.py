"""The inverse kinematics' run towards the centres and pads as one kernel (``compiled``): no Python per step.

``solve_pose`` is ``ik.IKSolver.run`` without the collision term, on the
hand's kinematic chain (``chain.KinematicChain``) instead of MuJoCo's data:
the same residual (each centre's miss over its radius, each pad's angle past
its aim), the same Jacobians, the same bounded step (the method of ``step_kernels``,
specialised to its box bounds in ``box_step_kernels``) and
the same damping and stopping rules (``ik``'s docstring), step for step.

``forward_kinematics`` follows MuJoCo's ``mj_kinematics`` for the joints a
hand may have (``structure``): the root's free joint sets its body's pose
from ``qpos`` (position, then the quaternion (w, x, y, z), normalised);
every other body is placed by its offset from its parent (``body_pos``,
``body_quat``) and then turned by each of its joints in order: a hinge by
the angle ``q - q_ref`` about its axis through its anchor, a slide moved by
``q - q_ref`` along its axis (axis and anchor in the body's frame). The
Jacobian columns are ``mj_jac``'s: a hinge's a x (p - anchor) (translation)
and a (rotation), a slide's a; the free joint's three translations the
world's axes, its three rotations the root body's own axes (MuJoCo turns a
free joint in its local frame), and a step is integrated as
``mj_integratePos`` does. The tests hold this kinematics to MuJoCo's on
random poses, and every pose a run returns is judged by MuJoCo itself
(``checks.check_pose``). Plain Python at run time (the readable reference
the tests run), compiled when the package is built.

The chain's arrays (``chain``): ``body_ints`` (B, 3) parent in the chain
(body 0 is the root), first joint, number of joints; ``body_frames`` (B, 7)
offset position and quaternion; ``joint_ints`` (J, 3) type (``HINGE``,
``SLIDE``), qpos address, dof address; ``joint_frames`` (J, 7) axis,
anchor, reference position; ``tips`` (4, 7) each finger's centre and pad
direction in its body's frame and its radius; ``fingers`` (4,) the chain
body of each fingertip.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled.marks import inlined, kernel
from .box_step_kernels import box_step, box_step_space

__all__ = [
    "HINGE", "RESIDUAL_ROWS", "SLIDE", "cost_stalled", "fingertip_jacobians", "fingertip_residual", "forward_kinematics",
    "pad_turn_axis", "residual_jacobian", "solve_pose",
]

#: ``joint_ints`` type codes.
HINGE = 0
SLIDE = 1

#: Residual rows: 3 per fingertip centre, then 1 per pad.
RESIDUAL_ROWS = 16


@inlined
def _multiply(a, b, out) -> None:
    """out = a b, quaternions (w, x, y, z); out may not be a or b."""
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@inlined
def _normalize(q) -> None:
    """Scale the quaternion q to unit length (the identity if it is 0)."""
    size = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if size > 0.0:
        for i in range(4):
            q[i] = q[i] / size
    else:
        q[0] = 1.0
        q[1] = 0.0
        q[2] = 0.0
        q[3] = 0.0


@inlined
def _axis_angle(x, y, z, angle, out) -> None:
    """out = the unit quaternion of a turn by ``angle`` about the unit axis (x, y, z)."""
    half = 0.5 * angle
    s = math.sin(half)
    out[0] = math.cos(half)
    out[1] = x * s
    out[2] = y * s
    out[3] = z * s


@inlined
def _matrix(q, out) -> None:
    """out (3, 3) = the rotation matrix of the unit quaternion q."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0, 0] = w * w + x * x - y * y - z * z
    out[1, 1] = w * w - x * x + y * y - z * z
    out[2, 2] = w * w - x * x - y * y + z * z
    out[0, 1] = 2.0 * (x * y - w * z)
    out[0, 2] = 2.0 * (x * z + w * y)
    out[1, 0] = 2.0 * (x * y + w * z)
    out[1, 2] = 2.0 * (y * z - w * x)
    out[2, 0] = 2.0 * (x * z - w * y)
    out[2, 1] = 2.0 * (y * z + w * x)


@inlined
def _turned(m, v0, v1, v2, out) -> None:
    """out (3,) = m (3, 3) (v0, v1, v2)."""
    for i in range(3):
        out[i] = m[i, 0] * v0 + m[i, 1] * v1 + m[i, 2] * v2


@inlined
def _place_body(b, qpos, body_ints, body_frames, joint_ints, joint_frames, free_qpos, xpos, xquat, xmat, xanchor, xaxis, turn, moved, vector) -> None:
    """Body b's pose and its joints' anchors and axes, its parent's already placed (``forward_kinematics``)."""
    if b == 0:
        for i in range(3):
            xpos[0, i] = qpos[free_qpos + i]
        for i in range(4):
            xquat[0, i] = qpos[free_qpos + 3 + i]
    else:
        p = body_ints[b, 0]
        _turned(xmat[p], body_frames[b, 0], body_frames[b, 1], body_frames[b, 2], vector)
        for i in range(3):
            xpos[b, i] = xpos[p, i] + vector[i]
        _multiply(xquat[p], body_frames[b, 3:7], xquat[b])
        for j in range(body_ints[b, 1], body_ints[b, 1] + body_ints[b, 2]):
            _normalize(xquat[b])
            _matrix(xquat[b], xmat[b])
            _turned(xmat[b], joint_frames[j, 0], joint_frames[j, 1], joint_frames[j, 2], vector)
            for i in range(3):
                xaxis[j, i] = vector[i]
            _turned(xmat[b], joint_frames[j, 3], joint_frames[j, 4], joint_frames[j, 5], vector)
            for i in range(3):
                xanchor[j, i] = xpos[b, i] + vector[i]
            shift = qpos[joint_ints[j, 1]] - joint_frames[j, 6]
            if joint_ints[j, 0] == SLIDE:
                for i in range(3):
                    xpos[b, i] += xaxis[j, i] * shift
            else:
                _axis_angle(joint_frames[j, 0], joint_frames[j, 1], joint_frames[j, 2], shift, turn)
                _multiply(xquat[b], turn, moved)
                for i in range(4):
                    xquat[b, i] = moved[i]
                _normalize(xquat[b])
                _matrix(xquat[b], xmat[b])
                _turned(xmat[b], joint_frames[j, 3], joint_frames[j, 4], joint_frames[j, 5], vector)
                for i in range(3):
                    xpos[b, i] = xanchor[j, i] - vector[i]
    _normalize(xquat[b])
    _matrix(xquat[b], xmat[b])


@kernel
def forward_kinematics(qpos, body_ints, body_frames, joint_ints, joint_frames, free_qpos, xpos, xquat, xmat, xanchor, xaxis) -> None:
    """The chain's body poses and joint axes at ``qpos``, as ``mj_kinematics`` computes them (module docstring).

    Parameters
    ----------
    qpos : (nq,) float64
    body_ints, body_frames, joint_ints, joint_frames : the chain (module docstring)
    free_qpos : int
        The root's free joint's qpos address.
    xpos, xquat, xmat : (B, 3), (B, 4), (B, 3, 3) float64
        Out: each chain body's position, orientation and rotation matrix.
    xanchor, xaxis : (J, 3) float64
        Out: each joint's anchor and unit axis in world coordinates.
    """
    turn, moved, vector = np.empty(4), np.empty(4), np.empty(3)
    for b in range(body_ints.shape[0]):
        _place_body(b, qpos, body_ints, body_frames, joint_ints, joint_frames, free_qpos, xpos, xquat, xmat, xanchor, xaxis, turn, moved, vector)


@inlined
def _tip(f, tips, fingers, xpos, xmat, centre, pad) -> None:
    """Finger f's fingertip centre and pad direction in world coordinates, its body placed."""
    b = fingers[f]
    for i in range(3):
        centre[i] = xpos[b, i] + xmat[b, i, 0] * tips[f, 0] + xmat[b, i, 1] * tips[f, 1] + xmat[b, i, 2] * tips[f, 2]
        pad[i] = xmat[b, i, 0] * tips[f, 3] + xmat[b, i, 1] * tips[f, 4] + xmat[b, i, 2] * tips[f, 5]


@kernel
def fingertip_jacobians(body_ints, joint_ints, free_dof, fingers, centres, xpos, xmat, xanchor, xaxis, positional, rotational) -> None:
    """Each fingertip centre's translational Jacobian and its body's rotational one, as ``mj_jac`` gives them.

    Parameters
    ----------
    body_ints, joint_ints, fingers : the chain (module docstring)
    free_dof : int
        The root's free joint's first dof.
    centres : (4, 3) float64
        The fingertip centres (world).
    xpos, xmat, xanchor, xaxis : the chain's pose (``forward_kinematics``)
    positional, rotational : (4, 3, nv) float64
        Out (zero where a dof does not move the fingertip).
    """
    positional[:, :, :] = 0.0
    rotational[:, :, :] = 0.0
    for f in range(4):
        b = fingers[f]
        while b > 0:
            for j in range(body_ints[b, 1], body_ints[b, 1] + body_ints[b, 2]):
                dof = joint_ints[j, 2]
                if joint_ints[j, 0] == SLIDE:
                    for i in range(3):
                        positional[f, i, dof] = xaxis[j, i]
                else:
                    ax, ay, az = xaxis[j, 0], xaxis[j, 1], xaxis[j, 2]
                    rx, ry, rz = centres[f, 0] - xanchor[j, 0], centres[f, 1] - xanchor[j, 1], centres[f, 2] - xanchor[j, 2]
                    positional[f, 0, dof] = ay * rz - az * ry
                    positional[f, 1, dof] = az * rx - ax * rz
                    positional[f, 2, dof] = ax * ry - ay * rx
                    rotational[f, 0, dof] = ax
                    rotational[f, 1, dof] = ay
                    rotational[f, 2, dof] = az
            b = body_ints[b, 0]
        rx, ry, rz = centres[f, 0] - xpos[0, 0], centres[f, 1] - xpos[0, 1], centres[f, 2] - xpos[0, 2]
        for k in range(3):
            positional[f, k, free_dof + k] = 1.0
            ax, ay, az = xmat[0, 0, k], xmat[0, 1, k], xmat[0, 2, k]  # the root's own axis k
            positional[f, 0, free_dof + 3 + k] = ay * rz - az * ry
            positional[f, 1, free_dof + 3 + k] = az * rx - ax * rz
            positional[f, 2, free_dof + 3 + k] = ax * ry - ay * rx
            rotational[f, 0, free_dof + 3 + k] = ax
            rotational[f, 1, free_dof + 3 + k] = ay
            rotational[f, 2, free_dof + 3 + k] = az


@inlined
def fingertip_residual(targets, normals, tips, fingers, xpos, xmat, centres, pads, over, residual, pad_aim, pad_met, aim_centre, pad_weight):
    """``ik``'s centre and pad rows at a placed pose (bodies ``fingers`` of ``xpos`` (B, 3), ``xmat`` (B, 3, 3): the
    chain's, or MuJoCo's) into ``residual`` (16,), the centres and pads (4, 3) and ``over`` (4,); their cost and
    whether the centres' and pads' aims are met."""
    met = True
    centre, pad = np.empty(3), np.empty(3)
    for f in range(4):
        _tip(f, tips, fingers, xpos, xmat, centre, pad)
        miss, cosine = 0.0, 0.0
        for i in range(3):
            centres[f, i] = centre[i]
            pads[f, i] = pad[i]
            value = (centre[i] - targets[f, i]) / tips[f, 6]
            residual[3 * f + i] = value
            miss += value * value
            cosine += pad[i] * normals[f, i]
        angle = math.acos(min(max(cosine, -1.0), 1.0))
        over[f] = max(angle - pad_aim, 0.0)
        residual[12 + f] = pad_weight * over[f]
        if not (math.sqrt(miss) <= aim_centre and angle <= pad_met):
            met = False
    cost = 0.0
    for r in range(RESIDUAL_ROWS):
        cost += residual[r] * residual[r]
    return cost, met


@inlined
def pad_turn_axis(pads, normals, f, axis) -> None:
    """axis (3,) = the unit axis a = d x n / |d x n| about which finger f's pad d turns towards its normal n (a
    turn w of its body changes their angle by -a . w); any axis perpendicular to d when d points straight away."""
    axis[0] = pads[f, 1] * normals[f, 2] - pads[f, 2] * normals[f, 1]
    axis[1] = pads[f, 2] * normals[f, 0] - pads[f, 0] * normals[f, 2]
    axis[2] = pads[f, 0] * normals[f, 1] - pads[f, 1] * normals[f, 0]
    length = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    if not length > 0.0:
        smallest = 0  # the axis of d's smallest component, crossed with d
        for i in range(1, 3):
            if abs(pads[f, i]) < abs(pads[f, smallest]):
                smallest = i
        e = np.zeros(3)
        e[smallest] = 1.0
        axis[0] = pads[f, 1] * e[2] - pads[f, 2] * e[1]
        axis[1] = pads[f, 2] * e[0] - pads[f, 0] * e[2]
        axis[2] = pads[f, 0] * e[1] - pads[f, 1] * e[0]
        length = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    for i in range(3):
        axis[i] = axis[i] / length


@inlined
def residual_jacobian(tips, pads, normals, over, pad_weight, active, positional, rotational, jacobian) -> None:
    """jacobian (16, a): the centre and pad rows' derivatives over the ``active`` dofs, from each fingertip's
    ``positional`` and ``rotational`` Jacobians (4, 3, nv) (the chain's, or MuJoCo's)."""
    axis = np.empty(3)
    for f in range(4):
        for i in range(3):
            for c in range(active.shape[0]):
                jacobian[3 * f + i, c] = positional[f, i, active[c]] / tips[f, 6]
        for c in range(active.shape[0]):
            jacobian[12 + f, c] = 0.0
        if over[f] > 0.0:
            pad_turn_axis(pads, normals, f, axis)
            for c in range(active.shape[0]):
                dof = active[c]
                jacobian[12 + f, c] = -pad_weight * (axis[0] * rotational[f, 0, dof] + axis[1] * rotational[f, 1, dof] + axis[2] * rotational[f, 2, dof])


@inlined
def _integrate(qpos, step, active, dof_qpos, free_qpos, free_dof, out, turn, moved) -> None:
    """out = qpos moved by ``step`` over the active dofs, as ``mj_integratePos`` moves it (module docstring)."""
    for i in range(qpos.shape[0]):
        out[i] = qpos[i]
    wx, wy, wz = 0.0, 0.0, 0.0
    for c in range(active.shape[0]):
        dof = active[c]
        if dof_qpos[dof] >= 0:
            out[dof_qpos[dof]] += step[c]
        elif dof < free_dof + 3:
            out[free_qpos + dof - free_dof] += step[c]
        elif dof == free_dof + 3:
            wx = step[c]
        elif dof == free_dof + 4:
            wy = step[c]
        else:
            wz = step[c]
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle > 0.0:
        _axis_angle(wx / angle, wy / angle, wz / angle, angle, turn)
        _multiply(out[free_qpos + 3:free_qpos + 7], turn, moved)
        _normalize(moved)
        for i in range(4):
            out[free_qpos + 3 + i] = moved[i]


@inlined
def cost_stalled(history, count, remaining, goal_cost, stall_steps, stall_fraction, patience) -> bool:
    """Whether a run's cost, at its pace over the last ``stall_steps`` of its ``count`` taken steps' costs
    (``history``), would not come down to ``goal_cost`` within ``patience`` more steps (nor within the ``remaining``
    ones): a positive-residual minimum (``ik``'s docstring)."""
    last = history[count - 1]
    if count <= stall_steps or last <= goal_cost:
        return False
    pace = (last / history[count - 1 - stall_steps]) ** (1.0 / stall_steps)
    if pace >= 1.0 - stall_fraction:
        return True
    needed = math.log(goal_cost / last) / math.log(pace)
    return needed > min(patience, remaining)


@kernel
def solve_pose(
    start, targets, normals, body_ints, body_frames, joint_ints, joint_frames, tips, fingers, free_qpos, free_dof,
    active, dof_qpos, limits, coupling, coupling_limits, max_iterations, pad_aim, pad_met, aim_centre, pad_weight,
    first_damping, least_damping, max_damping, shrink, goal_cost, stall_steps, stall_fraction, patience,
    active_set_tolerance, dependent_rows, qpos,
):
    """Damped least squares from ``start`` towards the targets: ``ik.IKSolver.run`` without collisions.

    Parameters
    ----------
    start : (nq,) float64
        Inside every limit.
    targets, normals : (4, 3) float64
        By finger: its centre's target and its contact's inward normal.
    body_ints, body_frames, joint_ints, joint_frames, tips, fingers : the chain (module docstring)
    free_qpos, free_dof : int
        The root's free joint's qpos and dof addresses.
    active : (a,) int64
        The dofs a step moves, ascending.
    dof_qpos : (nv,) int64
        The qpos address of each hinge and slide dof, -1 for the root's.
    limits : (a, 3) float64
        Each active dof's lower and upper limit (+-inf for the root's) and its step bound.
    coupling : (C, nv) float64
        The coupling tendons' rows over the dofs; ``coupling_limits`` (C, 2) their ranges.
    max_iterations : int
    pad_aim, pad_met, aim_centre, pad_weight, first_damping, least_damping, max_damping, shrink, goal_cost,
    stall_steps, stall_fraction, patience : ``ik``'s settings (``constants``)
    active_set_tolerance, dependent_rows : the bounded step's tolerances (``box_step``, ``step_kernels.active_set_step``)
    qpos : (nq,) float64
        Out: the pose the run ends at.

    Returns
    -------
    iterations : int
        Steps tried (refused ones too); -1 if a step's matrix was not positive definite.
    met : bool
    cost : float
    """
    n_bodies, n_joints, n_active, n_rows = body_ints.shape[0], joint_ints.shape[0], active.shape[0], coupling.shape[0]
    nv = dof_qpos.shape[0]
    xpos, xquat, xmat = np.empty((n_bodies, 3)), np.empty((n_bodies, 4)), np.empty((n_bodies, 3, 3))
    xanchor, xaxis = np.empty((n_joints, 3)), np.empty((n_joints, 3))
    turn, moved, vector = np.empty(4), np.empty(4), np.empty(3)
    centres, pads, over = np.empty((4, 3)), np.empty((4, 3)), np.empty(4)
    residual, trial_residual = np.empty(RESIDUAL_ROWS), np.empty(RESIDUAL_ROWS)
    trial_centres, trial_pads, trial_over = np.empty((4, 3)), np.empty((4, 3)), np.empty(4)
    positional, rotational = np.empty((4, 3, nv)), np.empty((4, 3, nv))
    jacobian = np.empty((RESIDUAL_ROWS, n_active))
    normal, h, gradient = np.empty((n_active, n_active)), np.empty((n_active, n_active)), np.empty(n_active)
    k = 2 * n_active + 2 * n_rows  # the step's rows: upper, lower bounds, then the tendons' upper, lower (box_step)
    rows = np.empty((n_rows, n_active))
    for r in range(n_rows):
        for a in range(n_active):
            rows[r, a] = coupling[r, active[a]]
    d = np.empty(k)
    space = box_step_space(n_active, n_rows)
    working, warm = np.zeros(k, dtype=np.bool_), np.zeros(k, dtype=np.bool_)
    has_warm = False
    step, trial = np.empty(n_active), np.empty(start.shape[0])
    history = np.empty(max_iterations + 1)

    for i in range(start.shape[0]):
        qpos[i] = start[i]
    forward_kinematics(qpos, body_ints, body_frames, joint_ints, joint_frames, free_qpos, xpos, xquat, xmat, xanchor, xaxis)
    cost, met = fingertip_residual(targets, normals, tips, fingers, xpos, xmat, centres, pads, over, residual, pad_aim, pad_met, aim_centre, pad_weight)
    fingertip_jacobians(body_ints, joint_ints, free_dof, fingers, centres, xpos, xmat, xanchor, xaxis, positional, rotational)
    residual_jacobian(tips, pads, normals, over, pad_weight, active, positional, rotational, jacobian)
    _normal_equations(jacobian, residual, normal, gradient)
    damping, growth = first_damping, 2.0
    history[0] = cost
    taken, iterations = 1, 0
    while not met and iterations < max_iterations and damping <= max_damping:
        iterations += 1
        for a in range(n_active):
            for b in range(n_active):
                h[a, b] = normal[a, b]
            h[a, a] += damping * (normal[a, a] + least_damping)
        for a in range(n_active):  # the step's bounds: the joint limits and the step's size, 0 inside
            dof = active[a]
            value = qpos[dof_qpos[dof]] if dof_qpos[dof] >= 0 else 0.0
            d[a] = max(min(limits[a, 1] - value, limits[a, 2]), 0.0)
            d[n_active + a] = max(-max(limits[a, 0] - value, -limits[a, 2]), 0.0)
        for r in range(n_rows):  # the coupling tendons' ranges from their lengths now
            length = 0.0
            for dof in range(nv):
                if dof_qpos[dof] >= 0:
                    length += coupling[r, dof] * qpos[dof_qpos[dof]]
            d[2 * n_active + r] = max(coupling_limits[r, 1] - length, 0.0)
            d[2 * n_active + n_rows + r] = max(-(coupling_limits[r, 0] - length), 0.0)
        for j in range(k):
            working[j] = has_warm and warm[j] and d[j] <= active_set_tolerance
        if box_step(h, gradient, rows, d, working, step, active_set_tolerance, dependent_rows, space) < 0:
            return -1, False, cost
        predicted = cost
        for r in range(RESIDUAL_ROWS):
            value = residual[r]
            for a in range(n_active):
                value += jacobian[r, a] * step[a]
            predicted -= value * value
        _integrate(qpos, step, active, dof_qpos, free_qpos, free_dof, trial, turn, moved)
        forward_kinematics(trial, body_ints, body_frames, joint_ints, joint_frames, free_qpos, xpos, xquat, xmat, xanchor, xaxis)
        trial_cost, trial_met = fingertip_residual(
            targets, normals, tips, fingers, xpos, xmat, trial_centres, trial_pads, trial_over, trial_residual, pad_aim,
            pad_met, aim_centre, pad_weight,
        )
        if trial_cost < cost:
            gain = (cost - trial_cost) / predicted if predicted > 0.0 else 1.0
            damping = max(damping * max(shrink, 1.0 - (2.0 * gain - 1.0) ** 3), least_damping)
            growth, has_warm = 2.0, True
            for j in range(k):
                warm[j] = working[j]
            for i in range(start.shape[0]):
                qpos[i] = trial[i]
            for r in range(RESIDUAL_ROWS):
                residual[r] = trial_residual[r]
            for f in range(4):
                over[f] = trial_over[f]
                for i in range(3):
                    centres[f, i], pads[f, i] = trial_centres[f, i], trial_pads[f, i]
            cost, met = trial_cost, trial_met
            fingertip_jacobians(body_ints, joint_ints, free_dof, fingers, centres, xpos, xmat, xanchor, xaxis, positional, rotational)
            residual_jacobian(tips, pads, normals, over, pad_weight, active, positional, rotational, jacobian)
            _normal_equations(jacobian, residual, normal, gradient)
            history[taken] = cost
            taken += 1
            if cost_stalled(history, taken, max_iterations - iterations, goal_cost, stall_steps, stall_fraction, patience):
                break
        else:
            damping, growth = damping * growth, growth * 2.0
    return iterations, met, cost


@inlined
def _normal_equations(jacobian, residual, normal, gradient) -> None:
    """normal = J^T J, gradient = -J^T r."""
    rows, n = jacobian.shape[0], jacobian.shape[1]
    for a in range(n):
        total = 0.0
        for r in range(rows):
            total -= jacobian[r, a] * residual[r]
        gradient[a] = total
        for b in range(a, n):
            total = 0.0
            for r in range(rows):
                total += jacobian[r, a] * jacobian[r, b]
            normal[a, b] = total
            normal[b, a] = total
