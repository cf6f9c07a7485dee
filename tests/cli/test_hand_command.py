"""``graspscan hand``: rows chosen, the hand columns written, the same bytes for any workers, parts, show."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from tests.common import interrupted_command_leaves_nothing, invoke, needs_sim, one_error_line
from tests.hand.common import write_test_hand

pytestmark = needs_sim


@pytest.fixture(scope="module")
def hand(tmp_path_factory):
    return write_test_hand(tmp_path_factory.mktemp("hand"))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 5 x 3 x 3 cm box (metres), 9 contacts: a few force-closure grasps."""
    folder = tmp_path_factory.mktemp("box")
    trimesh.creation.box((0.05, 0.03, 0.03)).export(folder / "box.stl")
    path = folder / "box.parquet"
    assert invoke("enumerate", folder / "box.stl", "-n", 9, "-o", path, "--workers", 1, "-q").exit_code == 0
    return path


def read(path):
    from graspscan.io.metadata import read_run_metadata

    return pq.read_table(path), read_run_metadata(path)


def test_the_top_rows_get_the_hand_columns_and_a_summary(cli, run, hand, tmp_path):
    out = tmp_path / "box.hand.parquet"
    result = cli("hand", run, "--hand", hand, "--top", 2, "--starts", 1, "-o", out, "--workers", 1)
    assert result.exit_code == 0, result.output
    assert "hand test_hand: " in result.output and " of 2 grasps (the top by margin) reached in " in result.output
    table, metadata = read(out)
    from graspscan.hand.run import HAND_COLUMNS

    assert table.num_rows == 2 and table.column_names[-len(HAND_COLUMNS):] == list(HAND_COLUMNS)
    entry = metadata["hand"]
    assert entry["joints"] == [f"f{k}_j{j}" for k in range(3) for j in (1, 2, 3)] + ["thumb_j1", "thumb_j2", "thumb_j3"]
    assert table.schema.field("qpos").type.list_size == 12
    assert sum(entry["statuses"].values()) == 2 and entry["collision"]["pieces"] == 1
    assert (out.parent / "box.hand.contacts.parquet").exists()
    assert invoke("info", out).exit_code == 0  # a reader takes it as a run of its own


def rows_bytes(path) -> bytes:
    """The file's rows as Arrow IPC bytes, without its metadata: equal bytes, equal values (NaN too)."""
    import pyarrow as pa

    table = pq.read_table(path).replace_schema_metadata(None)
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue().to_pybytes()


def test_the_same_rows_for_one_and_two_workers(run, hand, tmp_path):
    """Eight rows: two tasks, so two workers really share them."""
    assert pq.read_metadata(run).num_rows >= 8
    written = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}.parquet"
        assert invoke("hand", run, "--hand", hand, "--top", 8, "--starts", 1, "-o", out, "--workers", workers, "-q").exit_code == 0
        written.append(rows_bytes(out))
    assert written[0] == written[1]


def test_the_output_may_not_be_an_input(cli, run, hand):
    one_error_line(cli("hand", run, "--hand", hand, "--top", 1, "-o", run), "input")


@pytest.mark.filterwarnings("always::graspscan.errors.MeshWarning")  # shown by the CLI, as outside the tests
def test_a_mesh_other_than_the_runs_is_refused_unless_allowed(run, hand, tmp_path):
    """The hand loads the run's object where every command does (``physics.object_model.load_run_mesh``), so a
    mesh whose sha256 is not the run's is refused, and taken with ``--allow-changed-mesh``, its digest recorded."""
    other = tmp_path / "other.stl"
    trimesh.creation.box((0.05, 0.03, 0.031)).export(other)
    out = tmp_path / "o.parquet"
    one_error_line(invoke("hand", run, "--hand", hand, "--top", 1, "--starts", 1, "--mesh", other, "-o", out), "--allow-changed-mesh")
    assert not out.exists()
    result = invoke("hand", run, "--hand", hand, "--top", 1, "--starts", 1, "--mesh", other, "--allow-changed-mesh", "-o", out, "-q")
    assert result.exit_code == 0 and "not the mesh the run used" in result.output
    from graspscan.surface.mesh import mesh_sha256

    assert read(out)[1]["hand"]["mesh_sha256"] == mesh_sha256(other)


def test_a_dataset_part_is_reached_like_a_file(run, hand, tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    (folder / "box.stl").write_bytes((run.parent / "box.stl").read_bytes())
    dataset = tmp_path / "grasps"
    assert invoke("enumerate", folder, "-n", 9, "-o", dataset, "--workers", 1, "-q").exit_code == 0
    out = tmp_path / "part.hand.parquet"
    result = invoke("hand", dataset / "object=box" / "part-00000.parquet", "--hand", hand, "--top", 1, "--starts", 1, "-o", out, "-q")
    assert result.exit_code == 0, result.output
    assert pq.read_table(out).num_rows == 1


def test_show_draws_the_hand_on_a_grasp_it_reaches(cli, hand, tmp_path):
    """Contacts where a posed test hand's pads touch: hand reaches them, show draws the hand there."""
    import mujoco

    from graspscan.hand.handfile import read_hand_file
    from graspscan.hand.kinematics import pad_points, set_pose
    from graspscan.hand.model import build_hand_model

    model = build_hand_model(read_hand_file(hand))
    s = model.structure
    qpos = np.array(s.rest_qpos)
    qpos[s.joint_qpos] = [0.6, 0.5, 0.4, 0.7, 0.5, 0.5, 0.5, 0.6, 0.4, 0.4, 0.5, 0.3]
    data = model.new_data()
    set_pose(mujoco, model.model, data, qpos)
    points, normals = pad_points(s, data)
    contacts = tmp_path / "pose.txt"
    contacts.write_text("\n".join(" ".join(f"{v:.12g}" for v in (*p, *n)) for p, n in zip(points, normals)) + "\n")
    run = tmp_path / "pose.parquet"
    assert invoke("enumerate", "--contacts", contacts, "--all-grasps", "-o", run, "--workers", 1, "-q").exit_code == 0
    out = tmp_path / "pose.hand.parquet"
    result = cli("hand", run, "--hand", hand, "-o", out, "--workers", 1)
    assert result.exit_code == 0 and "1 of 1 grasps reached" in result.output and "object collisions not checked" in result.output
    scene, picture = tmp_path / "pose.glb", tmp_path / "pose.png"
    result = cli("show", out, "--grasp", 0, 1, 2, 3, "-o", scene, "--png", picture)
    assert result.exit_code == 0, result.output
    assert "hand: reached" in result.output
    drawn = trimesh.load(scene)
    assert sum(name.startswith("hand_") for name in drawn.geometry) == 13  # the palm and twelve links
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.subprocess
def test_ctrl_c_stops_the_workers_and_leaves_nothing(run, hand, tmp_path):
    out = tmp_path / "out" / "o.parquet"
    out.parent.mkdir()
    # every row at 16 starts: far longer than the wait
    interrupted_command_leaves_nothing(["hand", run, "--hand", hand, "-o", out, "--workers", 2, "-q"], out)


def test_a_scaled_run_is_reached_on_its_scaled_object(hand, tmp_path):
    """enumerate --scale 0.025 puts the box's contacts in a 5 x 3.5 x 2.5 cm box: so must the collision shape be
    (the unscaled 2 m box would hold every fingertip)."""
    from tests.common import BOX

    run = tmp_path / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 10, "--scale", 0.025, "-o", run, "--workers", 1, "-q").exit_code == 0
    out = tmp_path / "box.hand.parquet"
    assert invoke("hand", run, "--hand", hand, "--top", 2, "--starts", 1, "-o", out, "-q").exit_code == 0
    table, metadata = read(out)
    assert table.num_rows == 2
    assert "fingertip inside the object" not in table.column("hand_status").to_pylist()
    assert metadata["hand"]["collision"]["scale"] == 0.025


def test_export_writes_the_hand_columns_an_npz_reads_without_pickle(run, hand, tmp_path):
    out, npz = tmp_path / "box.hand.parquet", tmp_path / "box.npz"
    assert invoke("hand", run, "--hand", hand, "--top", 2, "--starts", 1, "-o", out, "-q").exit_code == 0
    assert invoke("export", out, "--format", "npz", "-o", npz).exit_code == 0
    with np.load(npz, allow_pickle=False) as arrays:  # hand_status is text: a unicode array, not objects
        assert arrays["qpos"].shape == (2, 12) and arrays["finger_of"].shape == (2, 4)
        assert list(arrays["hand_status"]) == pq.read_table(out).column("hand_status").to_pylist()
