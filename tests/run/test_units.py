"""Units: every run says its object's size, a length of half of it or more is refused, ``--scale`` rescales the input.

A 20 cm fingertip on a 10 cm object used to write 0 grasps with exit 0.
"""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from graspscan.constants import DEFAULT_MU
from graspscan.errors import CheckpointError
from graspscan.io.contacts_file import read_contacts
from graspscan.io.paths import checkpoint_path_for
from graspscan.record import record_identity
from graspscan.record import run_record
from graspscan.run.driver import run_enumerate
from tests.common import BOX, L_PRISM, interrupt_after, invoke, one_error_line



@pytest.fixture(scope="module")
def cube(tmp_path_factory):
    """A 10 cm cube, in metres."""
    path = tmp_path_factory.mktemp("cube") / "cube.stl"
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(path)
    return path


def metadata_of(path) -> dict:
    return json.loads(pq.ParquetFile(path).metadata.metadata[b"graspscan"])


@pytest.mark.parametrize(
    ("option", "value", "shown"),
    [
        ("--finger-radius", "0.2", "--finger-radius 0.2 is"),
        ("--finger-radius", "200%", "--finger-radius 200% (= 0.34641) is"),  # of its size, 0.1 sqrt(3)
        ("--edge-clearance", "0.06", "--edge-clearance 0.06 is"),
        ("--approach-length", "30%", "--approach-length 30% (= 0.0519615) is"),
    ],
)
def test_a_length_of_half_the_objects_largest_extent_or_more_is_refused_in_one_line_naming_it(cube, tmp_path, option, value, shown):
    """Regression: --finger-radius 0.2 on a 0.1 box wrote 0 grasps ("4,845 with overlapping fingertips"), exit 0."""
    extra = ("--finger-radius", "0.01") if option == "--approach-length" else ()
    result = invoke("enumerate", cube, "-n", 20, option, value, *extra, "-o", tmp_path / "x.parquet", "--workers", 1)
    one_error_line(result, shown, "half the object's largest extent, 0.1 (its bounding box is 0.1 x 0.1 x 0.1)", "--scale")
    assert list(tmp_path.iterdir()) == []


def test_a_contacts_files_fingertip_of_half_its_largest_extent_or_more_is_refused(tmp_path):
    source = tmp_path / "pinch.txt"
    source.write_text("0.015 0 0.003 0 0 -1\n-0.015 0 0.003 0 0 -1\n0.015 0 -0.003 0 0 1\n-0.015 0 -0.003 0 0 1\n")
    result = invoke("enumerate", "--contacts", source, "--finger-radius", 12, "-o", tmp_path / "x.parquet", "--workers", 1)
    one_error_line(result, "--finger-radius 12", "half the contacts' largest extent, 0.03 (their bounding box is 0.03 x 0 x 0.006)")
    millimetres = invoke("enumerate", "--contacts", source, "--scale", 1000, "--finger-radius", 12, "-o", tmp_path / "x.parquet",
                         "--workers", 1)
    assert millimetres.exit_code == 0, millimetres.output
    assert "contacts: 30 x 0 x 6 (their bounding box, in the file's units times --scale 1000)" in millimetres.output
    assert read_contacts(tmp_path / "x.contacts.parquet").points[0].tolist() == [15.0, 0.0, 3.0]


def test_every_run_says_the_objects_size_in_its_first_line(cube, tmp_path):
    """A mesh, a cloud and a contacts file: their bounding box comes first, before the grasps' count."""
    cloud = tmp_path / "cloud.npy"
    points, faces = trimesh.sample.sample_surface_even(trimesh.load(cube), 500, seed=1)
    np.save(cloud, np.column_stack([points, -trimesh.load(cube).face_normals[faces]]))
    mesh_run = invoke("enumerate", cube, "-n", 8, "-o", tmp_path / "m.parquet", "--workers", 1)
    cloud_run = invoke("enumerate", cloud, "-n", 8, "-o", tmp_path / "c.parquet", "--workers", 1)
    file_run = invoke("enumerate", "--contacts", tmp_path / "m.contacts.parquet", "-o", tmp_path / "f.parquet", "--workers", 1)
    for result, line in [
        (mesh_run, "object: 0.1 x 0.1 x 0.1 (its bounding box, in the file's units)"),
        (cloud_run, "object: 0.1"),  # its points come near the faces' edges, not quite to them
        (file_run, "contacts: 0."),
    ]:
        assert result.exit_code == 0, result.output
        assert result.stderr.splitlines()[0].startswith(line), result.stderr
    assert metadata_of(tmp_path / "m.parquet")["object_extents"] == pytest.approx([0.1, 0.1, 0.1])


def test_scale_multiplies_the_meshs_coordinates_before_anything_else(tmp_path):
    """--scale 0.5 on the box is the box halved: the same contacts halved, the same grasps; the metadata records it."""
    halved = tmp_path / "half.stl"
    trimesh.load(BOX).apply_scale(0.5).export(halved)
    scaled = tmp_path / "scaled.parquet"
    assert invoke("enumerate", BOX, "-n", 12, "--scale", 0.5, "--finger-radius", "10%", "-o", scaled, "--workers", 1, "-q").exit_code == 0
    assert invoke("enumerate", halved, "-n", 12, "--finger-radius", "10%", "-o", tmp_path / "h.parquet", "--workers", 1, "-q").exit_code == 0
    mine, theirs = read_contacts(tmp_path / "scaled.contacts.parquet"), read_contacts(tmp_path / "h.contacts.parquet")
    np.testing.assert_allclose(mine.points, theirs.points, atol=1e-12)
    assert pq.read_table(scaled).select(["i", "j", "k", "l"]).equals(pq.read_table(tmp_path / "h.parquet").select(["i", "j", "k", "l"]))
    metadata = metadata_of(scaled)
    assert metadata["scale"] == 0.5 and metadata["object_size"] == pytest.approx(0.5 * 6.96**0.5)
    assert metadata["object_extents"] == pytest.approx([1.0, 0.7, 0.5])
    assert metadata["mesh"] == str(BOX.resolve()) and metadata_of(tmp_path / "h.parquet")["scale"] == 1.0


def test_a_scaled_runs_quality_robust_copies_and_picture_use_the_scaled_object(tmp_path):
    """The torque frame is the scaled L prism's centre of mass; copies slid a nanometre stay force closure; show scales it."""
    out = tmp_path / "l.parquet"
    assert invoke("enumerate", L_PRISM, "-n", 10, "--scale", 3, "-o", out, "--workers", 1, "-q").exit_code == 0
    rated = tmp_path / "q.parquet"
    assert invoke("quality", out, "--top", 2, "-o", rated, "--workers", 1, "-q").exit_code == 0
    origin = metadata_of(rated)["quality"]["torque_origin"]
    np.testing.assert_allclose(origin, 3 * trimesh.load(L_PRISM).center_mass, atol=1e-9)
    robust = tmp_path / "r.parquet"
    result = invoke("quality", out, "--robust", 3, "--position-noise", "1e-9", "--normal-noise", 0, "--friction-noise", 0,
                    "-o", robust, "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    assert (pq.read_table(robust).column("p_fc").to_numpy() == 1.0).all()
    assert metadata_of(robust)["robust"]["object_size"] == pytest.approx(9.0)  # the L prism's 3, times 3
    from graspscan.viz.view import read_shown_run

    np.testing.assert_allclose(read_shown_run(out).mesh.bounds, 3 * trimesh.load(L_PRISM).bounds)  # show draws it scaled


def test_show_draws_a_scaled_clouds_points_in_the_contacts_units(tmp_path):
    from graspscan.viz.view import read_shown_run, run_drawable

    cloud = tmp_path / "cloud.npy"
    points, faces = trimesh.sample.sample_surface_even(trimesh.load(BOX), 400, seed=2)
    np.save(cloud, np.column_stack([points, -trimesh.load(BOX).face_normals[faces]]))
    out = tmp_path / "c.parquet"
    assert invoke("enumerate", cloud, "-n", 8, "--scale", 0.1, "-o", out, "--workers", 1, "-q").exit_code == 0
    drawn = run_drawable(read_shown_run(out))
    np.testing.assert_allclose(np.abs(drawn).max(axis=0), 0.1 * np.abs(points).max(axis=0))


def test_a_run_resumes_and_a_dataset_skips_an_object_only_under_the_same_scale(tmp_path):
    out = tmp_path / "box.parquet"
    request = run_record(output=out, mu=DEFAULT_MU, mesh=BOX, n=14, seed=2, chunk_size=100, workers=1,
                         scale=2.0, checkpoint_interval_s=0)
    with pytest.raises(KeyboardInterrupt):
        run_enumerate(request, on_chunk=interrupt_after(3))
    assert json.loads((checkpoint_path_for(out) / "manifest.json").read_text())["parameters"]["scale"] == 2.0
    with pytest.raises(CheckpointError, match="scale"):
        run_enumerate(request.changed(resume=True, scale=3.0))
    assert run_enumerate(request.changed(resume=True)).resumed > 0
    assert record_identity(request)["scale"] == 2.0 and record_identity(run_record(output=out, mesh=BOX))["scale"] == 1.0


@pytest.mark.parametrize(
    ("scale", "said"), [("0", "> 0"), ("-1", "> 0"), ("nan", "> 0"), ("inf", "> 0"), ("1e300", "beyond 1e+30")]
)
def test_a_bad_scale_is_one_line(cube, tmp_path, scale, said):
    one_error_line(invoke("enumerate", cube, "--scale", scale, "-o", tmp_path / "x.parquet"), "--scale", said)
    assert list(tmp_path.iterdir()) == []
