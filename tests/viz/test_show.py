"""graspscan show: the glTF scene of a grasp, its picture, the summary picture, bad input."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from graspscan.cli import app
from graspscan.exact import force_closure_margin
from graspscan.contacts import Contacts
from graspscan.io.contacts_file import read_contacts
from graspscan.errors import InvalidInputError, MeshChangedError
from graspscan.surface.mesh import MeshWarning, load_mesh
from graspscan.io.readers import GraspRun
from graspscan.viz.scene import CONE_HEIGHT_FRACTION, SPHERE_RADIUS_FRACTION, friction_cones
from graspscan.viz.view import read_shown_run as read_grasp_run
from graspscan.viz.view import select_grasp
from tests.common import BOX, MESHES, invoke, runner

#: GLB stores float32 positions: agreement to about 1e-7 of the object's size.
FLOAT32 = 1e-6
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def assert_one_line_error(result, message: str) -> None:
    assert result.exit_code == 1, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], result.output


@pytest.fixture(scope="module")
def box_run(tmp_path_factory) -> Path:
    """A finished run on the bundled box: 16 contacts, mu = 0.3."""
    out = tmp_path_factory.mktemp("run") / "box.parquet"
    result = invoke("enumerate", BOX, "-n", 16, "--seed", 1, "--mu", 0.3, "-o", out, "--workers", 1, "--quiet")
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def contacts_run(tmp_path_factory) -> Path:
    """A run whose contacts came from a file: it records no mesh."""
    folder = tmp_path_factory.mktemp("contacts_run")
    assert invoke("sample", BOX, "-n", 16, "--seed", 1, "-o", folder / "c.parquet").exit_code == 0
    out = folder / "run.parquet"
    assert invoke("enumerate", "--contacts", folder / "c.parquet", "-o", out, "--workers", 1, "--quiet").exit_code == 0
    return out


def file_grasps(path: Path) -> tuple[np.ndarray, np.ndarray]:
    table = pq.read_table(path)
    return np.stack([table.column(c).to_numpy() for c in "ijkl"], axis=1), table.column("margin").to_numpy()


def printed_ids(output: str) -> tuple[int, ...]:
    return tuple(int(c) for c in re.search(r"grasp \(([\d, ]+)\)", output).group(1).split(", "))


def load_scene(path: Path) -> trimesh.Scene:
    return trimesh.load_scene(str(path), process=False)


def test_glb_holds_mesh_four_spheres_and_four_cones_along_the_inward_normals(box_run, tmp_path):
    """Loaded back from the GLB: each cone's apex is its contact, its axis the inward normal's
    line (body outside, along -normal), its half angle arctan(mu), its height 15% of the diagonal."""
    scene_path = tmp_path / "scene.glb"
    result = invoke("show", box_run, "--best", 0, "-o", scene_path)
    assert result.exit_code == 0, result.output
    scene = load_scene(scene_path)
    assert sorted(scene.geometry) == sorted(["mesh"] + [f"contact_{f}" for f in range(4)] + [f"cone_{f}" for f in range(4)])
    assert sorted(scene.graph.nodes_geometry) == sorted(scene.geometry)
    for node in scene.graph.nodes_geometry:
        assert np.allclose(scene.graph[node][0], np.eye(4))  # parts are in world coordinates

    mesh = load_mesh(BOX)
    diagonal = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    assert np.allclose(scene.geometry["mesh"].bounds, mesh.bounds)
    assert scene.geometry["mesh"].visual.material.alphaMode == "BLEND"

    ids = printed_ids(result.output)
    contacts = read_contacts(box_run.with_name("box.contacts.parquet"))
    theta = math.atan(0.3)
    colors = set()
    for finger, contact in enumerate(ids):
        point, normal = contacts.points[contact], contacts.normals[contact]
        sphere = np.asarray(scene.geometry[f"contact_{finger}"].vertices)
        assert np.allclose(sphere.mean(axis=0), point, atol=FLOAT32 * diagonal)
        assert np.allclose(np.linalg.norm(sphere - point, axis=1), SPHERE_RADIUS_FRACTION * diagonal, rtol=FLOAT32)

        cone = np.asarray(scene.geometry[f"cone_{finger}"].vertices)
        apex = cone[np.argmin(np.linalg.norm(cone - point, axis=1))]
        assert np.allclose(apex, point, atol=FLOAT32 * diagonal)
        others = cone[np.linalg.norm(cone - apex, axis=1) > 0.0]
        axis = others.mean(axis=0) - apex  # the base centre: the rim is symmetric about it
        axis /= np.linalg.norm(axis)
        assert np.dot(axis, normal) == pytest.approx(-1.0, abs=FLOAT32)  # on the normal's line, outside
        offsets = others - apex
        along = offsets @ axis
        angles = np.arctan2(np.linalg.norm(np.cross(offsets, axis), axis=1), along)
        assert angles.max() == pytest.approx(theta, abs=FLOAT32)
        assert angles.min() == pytest.approx(0.0, abs=FLOAT32)  # the base centre, on the axis
        assert along.max() == pytest.approx(CONE_HEIGHT_FRACTION * diagonal, rel=FLOAT32)
        assert scene.geometry[f"cone_{finger}"].volume > 0.0  # closed and wound outward
        colors.add(tuple(scene.geometry[f"cone_{finger}"].visual.material.baseColorFactor))
    assert len(colors) == 4
    assert scene.metadata["graspscan"]["ids"] == list(ids)


def test_friction_cones_match_a_loop_over_single_cones():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(4, 3))
    normals = rng.normal(size=(4, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    vertices, faces = friction_cones(points, normals, 0.2, 0.5, sections=12)
    assert vertices.shape == (4, 14, 3) and faces.shape == (24, 3)
    for c in range(4):
        one, one_faces = friction_cones(points[c], normals[c], 0.2, 0.5, sections=12)
        assert np.array_equal(one[0], vertices[c]) and np.array_equal(one_faces, faces)


def test_best_0_is_the_largest_margin(box_run, tmp_path):
    rows, margins = file_grasps(box_run)
    result = invoke("show", box_run, "--best", 0, "-o", tmp_path / "s.glb")
    assert result.exit_code == 0, result.output
    assert printed_ids(result.output) == tuple(rows[np.argmax(margins)])
    assert f"best 0 of {len(rows)} by margin" in result.output


def test_show_rank_is_refused_with_the_new_name(box_run, tmp_path):
    """Regression: "rank" meant margin order in show and lexicographic rank elsewhere."""
    result = invoke("show", box_run, "--rank", 0, "-o", tmp_path / "s.glb")
    assert result.exit_code == 2 and "--best" in result.output and not (tmp_path / "s.glb").exists()


def test_best_orders_by_margin_descending_ties_in_row_order():
    contacts = Contacts(np.eye(8, 3) + np.arange(8)[:, None], np.tile([0.0, 0.0, 1.0], (8, 1)))
    ids = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [0, 1, 2, 5], [0, 1, 2, 6]])
    run = GraspRun(Path("x.parquet"), {"mu": 0.2}, ids, np.array([0.5, 0.9, 0.9, 0.1]), contacts, None)
    assert [select_grasp(run, best=r).ids[3] for r in range(4)] == [4, 5, 3, 6]
    assert select_grasp(run).best == 0 and select_grasp(run, ids=[5, 2, 0, 1]).best == 1
    with pytest.raises(InvalidInputError, match="not both"):
        select_grasp(run, best=0, ids=[0, 1, 2, 3])


def test_grasp_in_the_file_given_in_any_order_is_found_with_its_place(box_run, tmp_path):
    rows, margins = file_grasps(box_run)
    order = np.argsort(-margins, kind="stable")
    wanted = rows[order[5]]
    result = invoke("show", box_run, "--grasp", *wanted[::-1], "-o", tmp_path / "s.glb")
    assert result.exit_code == 0, result.output
    assert printed_ids(result.output) == tuple(wanted) and f"best 5 of {len(rows)}" in result.output


def test_grasp_not_in_the_file_renders_with_its_computed_margin(box_run, tmp_path, monkeypatch):
    rows, _ = file_grasps(box_run)
    present = {tuple(r) for r in rows}
    missing = next(g for g in ((0, 1, 2, k) for k in range(3, 16)) if g not in present)
    monkeypatch.chdir(tmp_path)
    result = invoke("show", box_run, "--grasp", *missing)
    assert result.exit_code == 0, result.output
    contacts = read_contacts(box_run.with_name("box.contacts.parquet"))
    margin = float(force_closure_margin(contacts.points[list(missing)], contacts.normals[list(missing)], 0.3))
    assert "not in the file" in result.output and f"computed margin {margin:.4g}" in result.output
    scene = load_scene(tmp_path / f"box.grasp-{'-'.join(map(str, missing))}.glb")  # the default path
    assert scene.metadata["graspscan"]["in_file"] is False and len(scene.geometry) == 9


def test_png_and_summary_png_are_png_images(box_run, contacts_run, tmp_path):
    pytest.importorskip("matplotlib", reason="pictures need the viz extra: pip install 'graspscan[viz]'")
    from matplotlib.image import imread

    result = invoke("show", box_run, "--png", tmp_path / "g.png", "--summary-png", tmp_path / "s.png")
    assert result.exit_code == 0, result.output
    assert not list(tmp_path.glob("*.glb"))  # a picture was asked for: no default scene
    for name in ("g.png", "s.png"):
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000
        image = imread(tmp_path / name)
        assert image.ndim == 3 and image.shape[0] > 300 and image[..., :3].std() > 0.05  # not blank
    # a run with no mesh still gets its summary: the contacts as a bare scatter
    result = invoke("show", contacts_run, "--summary-png", tmp_path / "bare.png")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "bare.png").read_bytes().startswith(PNG_SIGNATURE)


def test_missing_viz_extra_is_one_line_naming_the_install_command(box_run, tmp_path, monkeypatch):
    for name in ["matplotlib", "mpl_toolkits", *sys.modules]:
        if name.split(".")[0] in ("matplotlib", "mpl_toolkits"):
            monkeypatch.setitem(sys.modules, name, None)  # importing it now raises ImportError
    result = invoke("show", box_run, "-o", tmp_path / "s.glb", "--png", tmp_path / "g.png")
    assert_one_line_error(result, "pip install 'graspscan[viz]'")
    assert list(tmp_path.iterdir()) == []  # failed before writing anything


@pytest.mark.subprocess
def test_importing_graspscan_never_imports_matplotlib():
    code = "import sys, graspscan, graspscan.cli, graspscan.viz.show; sys.exit('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_a_run_from_contacts_renders_with_mesh_given(contacts_run, tmp_path):
    result = invoke("show", contacts_run, "--mesh", BOX, "-o", tmp_path / "s.glb")
    assert result.exit_code == 0, result.output
    assert len(load_scene(tmp_path / "s.glb").geometry) == 9


def test_a_run_from_contacts_without_mesh_draws_its_contacts_as_points(contacts_run, tmp_path):
    """No mesh recorded or given: the contacts stand in for the object instead of an error."""
    result = invoke("show", contacts_run, "-o", tmp_path / "s.glb")
    assert result.exit_code == 0, result.output
    scene = load_scene(tmp_path / "s.glb")
    assert "mesh" not in scene.geometry and len(scene.geometry["points"].vertices) == 16


@pytest.mark.parametrize(
    "args, message",
    [
        (["missing.parquet"], "no such file"),
        (["RUN", "--best", 10**6], "--best 1000000 is out of range"),
        (["RUN", "--best", -1], "--best -1 is out of range"),
        (["RUN", "--best", 0, "--grasp", 0, 1, 2, 3], "not both"),
        (["RUN", "--grasp", 0, 1, 2, 2], "4 distinct ids in 0..15"),
        (["RUN", "--grasp", 0, 1, 2, 16], "4 distinct ids in 0..15"),
        (["RUN", "--mesh", "missing.stl"], "missing.stl"),
    ],
)
def test_bad_input_is_one_line_and_exit_1(box_run, contacts_run, tmp_path, args, message):
    args = [box_run if a == "RUN" else contacts_run if a == "CONTACTS_RUN" else a for a in args]
    args = [tmp_path / a if isinstance(a, str) and a.startswith("missing") else a for a in args]
    assert_one_line_error(runner.invoke(app, ["show", *map(str, args), "-o", str(tmp_path / "s.glb")]), message)
    assert not (tmp_path / "s.glb").exists()


def test_recorded_mesh_gone_says_give_mesh(tmp_path):
    mesh = tmp_path / "box.stl"
    shutil.copyfile(BOX, mesh)
    out = tmp_path / "box.parquet"
    assert invoke("enumerate", mesh, "-n", 16, "--seed", 1, "-o", out, "--workers", 1, "--quiet").exit_code == 0
    mesh.unlink()
    assert_one_line_error(runner.invoke(app, ["show", str(out)]), "is not there: give --mesh PATH")
    result = invoke("show", out, "--mesh", BOX, "-o", tmp_path / "s.glb")
    assert result.exit_code == 0, result.output


def test_recorded_mesh_changed_since_the_run_is_refused_unless_allowed(tmp_path):
    mesh = tmp_path / "box.stl"
    shutil.copyfile(BOX, mesh)
    out = tmp_path / "box.parquet"
    assert invoke("enumerate", mesh, "-n", 16, "--seed", 1, "-o", out, "--workers", 1, "--quiet").exit_code == 0
    shutil.copyfile(MESHES / "l_prism.stl", mesh)
    with pytest.raises(MeshChangedError, match="is not the mesh the run used .* --allow-changed-mesh"):
        read_grasp_run(out).mesh
    with pytest.warns(MeshWarning, match="is not the mesh the run used"):
        read_grasp_run(out, allow_changed_mesh=True).mesh
