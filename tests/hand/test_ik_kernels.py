"""The compiled inverse kinematics against MuJoCo: its kinematics on random poses, its runs step for step.

``ik_kernels`` replaces MuJoCo's ``mj_kinematics``, ``mj_jac`` and
``mj_integratePos`` inside a run; these tests hold each to MuJoCo on the
test hand (a slide-free hand of hinges, one coupling tendon, a free root),
and a whole run to the same run on MuJoCo's kinematics (``run_in_mujoco``).
"""

import numpy as np
import pytest

from graspscan.hand import ik_kernels
from graspscan.hand.chain import kinematic_chain
from graspscan.hand.ik import IKSolver
from graspscan.hand.kinematics import fingertip_jacobians, fingertips, pad_points, set_pose
from tests.hand.common import random_pose

mujoco = pytest.importorskip("mujoco")


def chain_pose(chain, qpos):
    """The chain's pose at qpos by ``ik_kernels.forward_kinematics`` (its Python source)."""
    bodies, joints = len(chain.body_ints), len(chain.joint_ints)
    xpos, xquat, xmat = np.empty((bodies, 3)), np.empty((bodies, 4)), np.empty((bodies, 3, 3))
    xanchor, xaxis = np.empty((joints, 3)), np.empty((joints, 3))
    ik_kernels.forward_kinematics(
        qpos, chain.body_ints, chain.body_frames, chain.joint_ints, chain.joint_frames, chain.free_qpos, xpos, xquat, xmat,
        xanchor, xaxis,
    )
    return xpos, xmat, xanchor, xaxis


def test_fingertips_and_jacobians_are_mujocos_on_random_poses(hand_model):
    model, structure = hand_model.model, hand_model.structure
    chain = kinematic_chain(mujoco, model, structure)
    data, rng = hand_model.new_data(), np.random.default_rng(11)
    for _ in range(20):
        qpos = random_pose(hand_model, rng, mujoco)
        set_pose(mujoco, model, data, qpos)
        centres, pads = fingertips(structure, data)
        positional, rotational = fingertip_jacobians(mujoco, model, data, structure, centres)
        xpos, xmat, xanchor, xaxis = chain_pose(chain, qpos)
        bodies = chain.fingers
        ours = xpos[bodies] + np.einsum("fij,fj->fi", xmat[bodies], structure.centres)
        our_pads = np.einsum("fij,fj->fi", xmat[bodies], structure.pads)
        our_positional, our_rotational = np.empty_like(positional), np.empty_like(rotational)
        ik_kernels.fingertip_jacobians(
            chain.body_ints, chain.joint_ints, chain.free_dof, chain.fingers, ours, xpos, xmat, xanchor, xaxis,
            our_positional, our_rotational,
        )
        assert np.allclose(ours, centres, rtol=0, atol=1e-12) and np.allclose(our_pads, pads, rtol=0, atol=1e-12)
        assert np.allclose(our_positional, positional, rtol=0, atol=1e-12)
        assert np.allclose(our_rotational, rotational, rtol=0, atol=1e-12)


def test_a_step_moves_the_pose_as_mj_integratepos_does(hand_model):
    model, structure = hand_model.model, hand_model.structure
    chain = kinematic_chain(mujoco, model, structure)
    rng = np.random.default_rng(12)
    active = structure.active_dofs
    for _ in range(20):
        qpos, step = random_pose(hand_model, rng, mujoco), rng.normal(scale=0.3, size=len(active))
        velocity = np.zeros(model.nv)
        velocity[active] = step
        expected = np.array(qpos)
        mujoco.mj_integratePos(model, expected, velocity, 1.0)
        moved = np.empty_like(qpos)
        ik_kernels._integrate(qpos, step, active, chain.dof_qpos, chain.free_qpos, chain.free_dof, moved, np.empty(4), np.empty(4))
        assert np.allclose(moved, expected, rtol=0, atol=1e-14)


def pad_targets(hand_model, rng, data):
    """A reachable pose's fingertip targets and pad normals, and a start away from it (the rest pose, moved)."""
    structure = hand_model.structure
    set_pose(mujoco, hand_model.model, data, random_pose(hand_model, rng, mujoco))
    points, normals = pad_points(structure, data)
    start = np.array(structure.rest_qpos)
    start[structure.free_qpos:structure.free_qpos + 3] += rng.normal(scale=0.02, size=3)
    return start, points - structure.radii[:, None] * normals, normals


def test_a_compiled_run_takes_the_steps_of_the_run_on_mujocos_kinematics(hand_model):
    """Same steps tried, same end, same pose to rounding: the kernel is the loop of ``ik``, moved."""
    from graspscan.hand.bounds import reach_bounds

    solver = IKSolver(mujoco, hand_model, reach_bounds(mujoco, hand_model.model, hand_model.structure).span)
    rng, data, met = np.random.default_rng(13), hand_model.new_data(), 0
    for _ in range(12):
        start, targets, normals = pad_targets(hand_model, rng, data)
        in_mujoco = solver.run_in_mujoco(start, targets, normals, max_iterations=60)
        compiled = solver.run_compiled(start, targets, normals, max_iterations=60)
        assert compiled.iterations == in_mujoco.iterations and compiled.aims_met == in_mujoco.aims_met
        assert np.allclose(compiled.qpos, in_mujoco.qpos, rtol=0, atol=1e-9)
        assert compiled.cost == pytest.approx(in_mujoco.cost, rel=1e-9, abs=1e-15)
        met += compiled.aims_met
    assert met >= 6  # most runs from near the rest pose meet their aims: the comparison covers both ends


def test_the_compiled_run_is_its_python_source(hand_model):
    from graspscan.hand.bounds import reach_bounds

    solver = IKSolver(mujoco, hand_model, reach_bounds(mujoco, hand_model.model, hand_model.structure).span)
    rng, data = np.random.default_rng(14), hand_model.new_data()
    for _ in range(3):
        start, targets, normals = pad_targets(hand_model, rng, data)
        source = solver.run_compiled(start, targets, normals, max_iterations=30, solve_pose=ik_kernels.solve_pose)
        compiled = solver.run_compiled(start, targets, normals, max_iterations=30)
        assert compiled.iterations == source.iterations and compiled.aims_met == source.aims_met
        assert np.allclose(compiled.qpos, source.qpos, rtol=0, atol=1e-12)
