"""The Shadow hand of gymnasium-robotics (long tests): random poses reached, a box grasp, the two refusals.

Skipped when gymnasium-robotics is not installed (its MJCF is read from the installed package).
"""

from __future__ import annotations

import importlib.util

import mujoco
import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from graspscan.constants import tol_hand
from graspscan.hand.handfile import read_hand_file
from graspscan.hand.model import build_hand_model
from graspscan.hand.reach import BEYOND_REACH, FINGERTIP_INSIDE, REACHED, HandReacher
from tests.common import BOX, ROOT, invoke
from tests.hand.common import recheck
from tests.hand.test_reach import row_of, valid_random_poses

SHADOW = ROOT / "graspscan" / "hand" / "hands" / "shadow_hand.toml"

pytestmark = [
    pytest.mark.long,
    pytest.mark.skipif(importlib.util.find_spec("gymnasium_robotics") is None, reason="needs gymnasium-robotics"),
]


@pytest.fixture(scope="module")
def shadow():
    return build_hand_model(read_hand_file(SHADOW))


def test_random_poses_are_reached_and_survive_a_recheck(shadow):
    """50 seeded poses inside every joint and tendon limit (the little finger at rest), starts at rest: >= 90%."""
    reacher = HandReacher(shadow)
    joints = shadow.structure.joint_names
    reached = 0
    for k, (_, points, normals) in enumerate(valid_random_poses(shadow, 50, seed=3)):
        answer = reacher.reach((0, 1, 2, 3 + k), points, normals)
        if answer.status != REACHED:
            continue
        reached += 1
        again = recheck(mujoco, shadow, row_of(answer, joints), points, normals)
        assert again["limits"] and again["error"] == pytest.approx(answer.error, abs=1e-12)
        assert again["error"] <= tol_hand.centre * shadow.structure.radii.min()
        assert again["pad_angle"] <= tol_hand.pad_angle_deg and again["penetration"] <= tol_hand.penetration_m
    assert reached >= 45, reached


def test_a_grasp_wider_than_the_hand_is_beyond_reach(shadow):
    points = np.array([[0.0, 0, 0], [0.6, 0, 0], [0.0, 0.03, 0], [0.6, 0.03, 0]])
    normals = np.array([[1.0, 0, 0], [-1.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0]])
    assert HandReacher(shadow).reach((0, 1, 2, 3), points, normals).status == BEYOND_REACH


def test_a_grasp_needing_a_fingertip_inside_the_object_is_refused():
    """A contact on a wall of a 6 mm slot: the smallest Shadow fingertip (7 mm) on it sinks into the other wall."""
    from tests.hand.test_reach import slot_object
    from graspscan.hand.object import mesh_object

    pieces = mesh_object(slot_object()).pieces
    points = np.array([[-0.003, 0, 0], [0.043, 0, 0], [-0.02, 0.02, 0], [0.02, -0.02, 0.0]])
    normals = np.array([[-1.0, 0, 0], [-1.0, 0, 0], [0, -1.0, 0], [0, 1.0, 0]])
    answer = HandReacher(build_hand_model(read_hand_file(SHADOW), pieces, 1.0)).reach((0, 1, 2, 3), points, normals)
    assert answer.status == FINGERTIP_INSIDE


def test_a_top_grasp_by_epsilon_of_a_hand_sized_box_is_reached(tmp_path):
    """The bundled box scaled to 8 x 6 x 5 cm: at least one of its 20 best grasps by epsilon is reached, and every
    reached row re-checked from its columns alone agrees with them."""
    from graspscan.hand.object import mesh_object
    from graspscan.surface.mesh import load_mesh

    box = trimesh.load(BOX)
    box.apply_scale([0.04, 0.06 / 1.4, 0.05])
    box.export(tmp_path / "box.stl")
    run, rated, out = tmp_path / "box.parquet", tmp_path / "box.quality.parquet", tmp_path / "box.hand.parquet"
    assert invoke("enumerate", tmp_path / "box.stl", "-n", 24, "-o", run, "-q").exit_code == 0
    assert invoke("quality", run, "-o", rated, "-q").exit_code == 0
    result = invoke("hand", rated, "--hand", "shadow_hand", "--top", 20, "--by", "epsilon_lo", "-o", out)  # the bundled file
    assert result.exit_code == 0, result.output
    table = pq.read_table(out).to_pylist()
    from graspscan.io.metadata import read_run_metadata

    entry = read_run_metadata(out)["hand"]
    contacts = pq.read_table(tmp_path / "box.hand.contacts.parquet").to_pydict()
    points = np.column_stack([contacts[a] for a in "xyz"])
    normals = np.column_stack([contacts[a] for a in ("nx", "ny", "nz")])
    model = build_hand_model(read_hand_file(SHADOW), mesh_object(load_mesh(tmp_path / "box.stl")).pieces, 1.0)
    reached = [row for row in table if row["hand_ok"]]
    assert len(table) == 20 and reached
    for row in reached:
        ids = [row[c] for c in "ijkl"]
        again = recheck(mujoco, model, {**row, "joints": entry["joints"]}, points[ids], normals[ids])
        assert again["limits"]
        assert again["error"] == pytest.approx(row["hand_error"], abs=1e-12)
        assert again["pad_angle"] == pytest.approx(row["hand_pad_angle"], abs=1e-9)
        assert again["penetration"] <= row["hand_penetration"] + 1e-12 <= tol_hand.penetration_m + 1e-12
        assert row["hand_max_grip"] > 0
