"""The test hand reaches what it can, refuses what it provably cannot, and its answers survive a re-check."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import trimesh

from graspscan.constants import tol_hand
from graspscan.hand.checks import check_pose, with_overlaps
from graspscan.hand.collisions import checked_pairs
from graspscan.hand.kinematics import pad_points, set_pose
from graspscan.hand.reach import BEYOND_REACH, FINGERTIP_INSIDE, REACHED, STATUS_NAMES, HandReacher
from graspscan.hand.run import reach_with_hand
from graspscan.hand.starts import align, grasp_rotations, rest_pose
from tests.hand.common import random_pose, recheck

POSES = 50


def valid_random_poses(hand_model, count: int, seed: int):
    """``count`` seeded poses inside every limit whose own hand geoms overlap by at most the tolerance, with the
    contacts their fingertips make (pad points and pad directions)."""
    rng = np.random.default_rng(seed)
    data = hand_model.new_data()
    pairs = checked_pairs(hand_model)
    poses = []
    while len(poses) < count:
        qpos = random_pose(hand_model, rng, mujoco)
        set_pose(mujoco, hand_model.model, data, qpos)
        points, normals = pad_points(hand_model.structure, data)
        centres = points - hand_model.structure.radii[:, None] * normals
        if check_pose(mujoco, hand_model, data, qpos, centres, normals, pairs).ok:
            poses.append((qpos, points, normals))
    return poses


def row_of(reach, joints) -> dict:
    return {
        "root_pos": reach.root_pos, "root_quat": reach.root_quat, "qpos": reach.qpos, "joints": joints,
        "finger_of": reach.finger_of,
    }


@pytest.fixture(scope="module")
def poses(hand_model):
    return valid_random_poses(hand_model, POSES, seed=7)


def test_starts_exclude_the_true_pose(hand_model, poses):
    """No start is the pose the contacts came from: the joints start at rest, the root far from the truth."""
    rest = rest_pose(mujoco, hand_model)
    s = hand_model.structure
    for k, (qpos, points, normals) in enumerate(poses):
        targets = points - s.radii[:, None] * normals
        rotation, translation, _ = align(rest, targets, normals)
        truth = qpos[s.free_qpos + 3:s.free_qpos + 7]
        for turn in grasp_rotations((0, 1, 2, 3 + k), 0, 16):
            placed = np.zeros(4)
            mujoco.mju_mat2Quat(placed, (turn @ rotation).ravel())
            angle = 2 * math.degrees(math.acos(min(1.0, abs(float(placed @ truth)))))
            joints_apart = np.abs(qpos[s.joint_qpos] - s.rest_qpos[s.joint_qpos]).max()
            assert angle > 1.0 or joints_apart > 0.1


def test_random_poses_are_reached_and_survive_a_recheck(hand_model, poses):
    """At least 90% of 50 random poses' contacts are reached; every answer re-checked from its pose agrees.

    Four starts per assignment keep it quick (the long test of the Shadow hand runs sixteen)."""
    reacher = HandReacher(hand_model, starts=4)
    joints = hand_model.structure.joint_names
    reached = 0
    for k, (_, points, normals) in enumerate(poses):
        answer = reacher.reach((0, 1, 2, 3 + k), points, normals)
        if answer.status != REACHED:
            continue
        reached += 1
        again = recheck(mujoco, hand_model, row_of(answer, joints), points, normals)
        assert again["limits"]
        assert again["error"] <= tol_hand.centre * 0.009 and again["error"] == pytest.approx(answer.error, abs=1e-12)
        assert again["pad_angle"] <= tol_hand.pad_angle_deg and again["pad_angle"] == pytest.approx(answer.pad_angle, abs=1e-9)
        assert again["penetration"] <= tol_hand.penetration_m and again["penetration"] <= answer.penetration + 1e-12
        assert sorted(answer.finger_of) == [0, 1, 2, 3]
    assert reached >= 0.9 * len(poses), reached


def test_a_grasp_wider_than_the_hand_is_beyond_reach(hand_model):
    """Contacts half a metre apart: every assignment breaks the reach bound, a proof, and no start is run."""
    points = np.array([[0.0, 0, 0], [0.5, 0, 0], [0.0, 0.02, 0], [0.5, 0.02, 0]])
    normals = np.array([[1.0, 0, 0], [-1.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0]])
    answer = HandReacher(hand_model).reach((0, 1, 2, 3), points, normals)
    assert answer.status == BEYOND_REACH and answer.starts == 0 and np.isnan(answer.error)


def slot_object() -> trimesh.Trimesh:
    """Two 4 cm blocks 6 mm apart: a slot narrower than a fingertip (9 mm radius)."""
    left = trimesh.creation.box((0.04, 0.04, 0.04), trimesh.transformations.translation_matrix((-0.023, 0, 0)))
    right = trimesh.creation.box((0.04, 0.04, 0.04), trimesh.transformations.translation_matrix((0.023, 0, 0)))
    return trimesh.util.concatenate([left, right])


def test_a_grasp_needing_a_fingertip_inside_the_object_is_refused():
    """A contact on a wall of a 6 mm slot: a 9 mm fingertip on it would sink into the other wall, for any finger."""
    from tests.hand.common import write_test_hand

    points = np.array([[-0.003, 0, 0], [0.043, 0, 0], [-0.02, 0.02, 0], [0.02, -0.02, 0.0]])
    normals = np.array([[-1.0, 0, 0], [-1.0, 0, 0], [0, -1.0, 0], [0, 1.0, 0]])
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        hand = write_test_hand(Path(folder))
        answer = reach_with_hand(points[None], normals[None], hand, mesh=slot_object())
    assert answer.columns["hand_status"][0] == STATUS_NAMES[FINGERTIP_INSIDE] and answer.columns["hand_starts"][0] == 0


def test_reach_with_hand_takes_the_positions_as_given(test_hand, hand_model, poses):
    """The validation rescales positions by a power of two for the exact stage; the hand must get them as given."""
    _, points, normals = poses[0]
    answer = reach_with_hand(points[None], normals[None], test_hand, starts=2)
    assert answer.columns["hand_ok"][0] and answer.columns["hand_error"][0] <= tol_hand.centre * 0.009
    assert answer.metadata["statuses"]["reached"] == 1


def test_overlaps_are_measured_whatever_the_collision_flags(tmp_path, hand_model):
    """The same hand with contype 1, conaffinity 0 on every geom (so MuJoCo's own pipeline would report no
    hand-hand contact, as the Shadow hand's): the same depths, and some poses overlap by more than 1 mm."""
    from graspscan.hand.handfile import read_hand_file
    from graspscan.hand.model import build_hand_model
    from tests.hand.common import test_hand_xml, write_test_hand

    hand = write_test_hand(tmp_path)
    xml = test_hand_xml().replace('<compiler angle="radian"/>', '<compiler angle="radian"/>\n  <default><geom contype="1" conaffinity="0"/></default>')
    (tmp_path / "test_hand.xml").write_text(xml)
    silent = build_hand_model(read_hand_file(hand))
    assert not silent.model.geom_conaffinity.any()
    rng = np.random.default_rng(11)
    depths = []
    for _ in range(20):
        qpos = random_pose(hand_model, rng, mujoco)
        centres = np.zeros((4, 3))
        measured = [
            check_pose(mujoco, model, model.new_data(), qpos, centres, np.eye(3)[[0, 0, 0, 0]], checked_pairs(model)).depth
            for model in (hand_model, silent)
        ]
        assert measured[0] == measured[1]
        depths.append(measured[0])
    assert max(depths) > tol_hand.penetration_m


def test_measuring_stops_at_the_first_overlap_deep_enough(hand_model):
    """With ``deep_enough`` the pairs measured are those measured without it up to the first that satisfies it."""
    from graspscan.hand.collisions import pair_distances

    rng, data, pairs, stopped = np.random.default_rng(12), hand_model.new_data(), checked_pairs(hand_model), 0
    for _ in range(20):
        set_pose(mujoco, hand_model.model, data, random_pose(hand_model, rng, mujoco))
        every = pair_distances(mujoco, hand_model.model, data, pairs, 1.0)
        if every.depth == 0.0:
            continue
        enough = 0.5 * every.depth
        some = pair_distances(mujoco, hand_model.model, data, pairs, 1.0, lambda depth: depth >= enough)
        count = len(some.distances)
        assert np.array_equal(some.pairs, every.pairs[:count]) and np.array_equal(some.distances, every.distances[:count])
        assert -some.distances[-1] >= enough and np.all(-some.distances[:-1] < enough)
        stopped += count < len(every.distances)
    assert stopped > 0


def test_an_unreached_grasp_has_the_same_answer_when_hopeless_overlaps_stop_early(hand_model, poses, monkeypatch):
    """Contacts spread 20% wider than the pose they came from are not reached: their closest attempts, statuses and
    every reported measure are those of the same reach measuring every overlap, and the early stop happens."""
    import graspscan.hand.reach as reach_module

    stops, every = [], []

    def counted(mujoco, model, data, check, pairs, deep_enough=None):
        stop = None if deep_enough is None else lambda depth: stops.append(deep_enough(depth)) or stops[-1]
        return with_overlaps(mujoco, model, data, check, pairs, stop)

    def measuring_all(mujoco, model, data, check, pairs, deep_enough=None):
        return with_overlaps(mujoco, model, data, check, pairs)

    for measure in (counted, measuring_all):
        monkeypatch.setattr(reach_module, "with_overlaps", measure)
        reacher = HandReacher(hand_model, starts=2)
        every.append([
            reacher.reach((0, 1, 2, 3 + k), 1.2 * points - 0.2 * points.mean(axis=0), normals)
            for k, (_, points, normals) in enumerate(poses[:4])
        ])
    for early, full in zip(*every):
        assert early.status == full.status != REACHED
        for name in ("finger_of", "root_pos", "root_quat", "qpos", "error", "pad_angle", "penetration", "starts", "iterations"):
            assert np.array_equal(getattr(early, name), getattr(full, name), equal_nan=True), name
    assert any(stops)
