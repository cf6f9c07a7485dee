"""Point clouds as input: readers, normal estimation and orientation, contacts, the commands."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import trimesh

from tests import cloud_shapes
from graspscan import Contacts, enumerate_grasps, load_mesh
from graspscan.cli import app
from graspscan.record import SamplingOptions
from graspscan.surface.cloud import Cloud, check_cloud_points, cloud_kind, prepare_cloud, read_cloud
from graspscan.surface.cloud.estimation import _smallest_eigen, knn, pca_normals, spatial_order
from graspscan.surface.cloud.orientation import orient_consistently
from graspscan.surface.cloud.sampling import farthest_points, sample_cloud_contacts
from graspscan.constants import DEFAULT_MU
from graspscan.errors import CloudError, InvalidInputError
from graspscan.surface.objects import CloudWarning, load_object, object_kind, sample_object
from tests.common import MESHES, VIZ_INSTALLED, runner

BUNDLED = ("box", "triangular_prism", "l_prism", "star_prism", "stepped_cross", "torus")


def one_line_error(result, message: str) -> None:
    assert result.exit_code == 1, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], result.output


@pytest.fixture(scope="module")
def small_sphere():
    points, inward = cloud_shapes.sphere(400, np.random.default_rng(7))
    return points, -inward  # outward normals, as most scanners write them


# --------------------------------------------------------------------------
# readers


def _write_ply(path, points, normals=None, fmt="ascii", dtype="f4"):
    names = ["x", "y", "z"] + (["nx", "ny", "nz"] if normals is not None else [])
    table = points if normals is None else np.hstack((points, normals))
    ply_type = {"f4": "float", "f8": "double"}[dtype]
    header = f"ply\nformat {fmt} 1.0\ncomment written by a test\nelement vertex {len(table)}\n"
    header += "".join(f"property {ply_type} {name}\n" for name in names)
    header += "element face 0\nproperty list uchar int vertex_indices\nend_header\n"
    if fmt == "ascii":
        body = "".join(" ".join(f"{v:.9g}" for v in row) + "\n" for row in table).encode()
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        body = table.astype(order + dtype).tobytes()
    path.write_bytes(header.encode() + body)


def _write_pcd(path, points, normals=None, binary=False):
    fields = ["x", "y", "z"] + (["normal_x", "normal_y", "normal_z"] if normals is not None else [])
    table = points if normals is None else np.hstack((points, normals))
    header = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {' '.join(fields)}\nSIZE {' '.join('4' for _ in fields)}\nTYPE {' '.join('F' for _ in fields)}\n"
        f"COUNT {' '.join('1' for _ in fields)}\nWIDTH {len(table)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {len(table)}\nDATA {'binary' if binary else 'ascii'}\n"
    )
    body = table.astype("<f4").tobytes() if binary else "".join(" ".join(f"{v:.9g}" for v in row) + "\n" for row in table).encode()
    path.write_bytes(header.encode() + body)


WRITERS = {
    "ply_ascii": lambda p, x, n: _write_ply(p, x, n),
    "ply_binary_le": lambda p, x, n: _write_ply(p, x, n, "binary_little_endian"),
    "ply_binary_be_double": lambda p, x, n: _write_ply(p, x, n, "binary_big_endian", "f8"),
    "xyz": lambda p, x, n: np.savetxt(p, x if n is None else np.hstack((x, n))),
    "csv_header": lambda p, x, n: np.savetxt(
        p, x if n is None else np.hstack((x, n)), delimiter=",", comments="",
        header="x,y,z" if n is None else "x,y,z,nx,ny,nz",
    ),
    "npy": lambda p, x, n: np.save(p, x if n is None else np.hstack((x, n))),
    "parquet": lambda p, x, n: pq.write_table(
        pa.table({c: v for c, v in zip(("x", "y", "z", "nx", "ny", "nz"), (x if n is None else np.hstack((x, n))).T)}), p
    ),
    "pcd_ascii": lambda p, x, n: _write_pcd(p, x, n),
    "pcd_binary": lambda p, x, n: _write_pcd(p, x, n, binary=True),
}


@pytest.mark.parametrize("with_normals", [False, True])
@pytest.mark.parametrize("fmt", sorted(WRITERS))
def test_every_format_reads_back_the_points_and_normals(tmp_path, small_sphere, fmt, with_normals):
    """Each format, with and without normals, is recognised by content: the file has a neutral name."""
    points, normals = small_sphere
    path = tmp_path / "scan.dat"
    WRITERS[fmt](path if fmt != "npy" else tmp_path / "scan.npy", points, normals if with_normals else None)
    if fmt == "npy":
        (tmp_path / "scan.npy").rename(path)
    assert cloud_kind(path) is not None and object_kind(path) == "cloud"
    cloud = read_cloud(path)
    assert cloud.points.shape == points.shape
    np.testing.assert_allclose(cloud.points, points, atol=1e-6)
    if with_normals:
        np.testing.assert_allclose(cloud.normals, normals, atol=1e-6)
    else:
        assert cloud.normals is None


def test_meshes_stay_meshes(tmp_path):
    """A PLY with faces, an OFF, an STL are meshes; so load_object returns a mesh for them."""
    ply = tmp_path / "cube.ply"
    trimesh.creation.box().export(ply)
    off = tmp_path / "cube.off"
    trimesh.creation.box().export(off)
    for path in (ply, off, MESHES / "box.stl"):
        assert cloud_kind(path) is None and object_kind(path) == "mesh"
        assert isinstance(load_object(path), trimesh.Trimesh)


def _bad_clouds(tmp_path):
    rng = np.random.default_rng(3)
    good, _ = cloud_shapes.sphere(200, rng)
    nan = good.copy()
    nan[17, 1] = np.nan
    duplicated = np.vstack((good, good[5]))
    plane = np.column_stack((rng.uniform(size=(200, 2)), np.zeros(200)))
    line = np.outer(rng.uniform(size=200), [1.0, 2.0, 3.0])
    files = {
        "nan": (nan, "point 17 has a non-finite coordinate"),
        "three": (good[:3], "holds 3 point(s); at least 4"),
        "duplicated": (duplicated, "points 5 and 200 are the same point"),
        "plane": (plane, "all points lie on one plane"),
        "line": (line, "all points lie on one line"),
    }
    out = {}
    for name, (points, message) in files.items():
        path = tmp_path / f"{name}.xyz"
        np.savetxt(path, points)
        out[name] = (path, message)
    columns = tmp_path / "four_columns.csv"
    np.savetxt(columns, np.hstack((good, good[:, :1])), delimiter=",")
    out["columns"] = (columns, "expected 3 (x y z) or 6")
    flipped = good.copy()
    normals = -good.copy()
    normals[::2] *= -1.0  # every other normal the other way
    mixed = tmp_path / "mixed.npy"
    np.save(mixed, np.hstack((flipped, normals)))
    out["inconsistent"] = (mixed, "the given normals are inconsistent")
    return out


@pytest.mark.parametrize("case", ["nan", "three", "duplicated", "plane", "line", "columns", "inconsistent"])
def test_every_bad_cloud_is_one_line_and_exit_1(tmp_path, case):
    path, message = _bad_clouds(tmp_path)[case]
    result = runner.invoke(app, ["enumerate", str(path), "-n", "8", "-o", str(tmp_path / "o.parquet")])
    one_line_error(result, message)
    assert not (tmp_path / "o.parquet").exists()


def test_sampler_and_normal_options_that_do_not_fit_refuse_in_one_line(tmp_path):
    points, _ = cloud_shapes.sphere(300, np.random.default_rng(1))
    cloud = tmp_path / "s.xyz"
    np.savetxt(cloud, points)
    for sampler in ("facet", "area"):
        one_line_error(runner.invoke(app, ["sample", str(cloud), "-n", "5", "--sampler", sampler]), "point cloud takes fps or uniform")
    one_line_error(runner.invoke(app, ["sample", str(MESHES / "box.stl"), "-n", "5", "--sampler", "fps"]), "is for point clouds")
    one_line_error(runner.invoke(app, ["sample", str(MESHES / "box.stl"), "-n", "5", "--normals", "estimate"]), "is for point clouds")
    one_line_error(runner.invoke(app, ["sample", str(cloud), "-n", "5", "--normals", "given"]), "has no normals")


# --------------------------------------------------------------------------
# normals


def test_closed_form_eigen_matches_eigh():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(500, 3, 3))
    a = a @ a.transpose(0, 2, 1)
    a[:100, 2] = a[:100, 1] = 0.0  # rank-1 and
    a[:100, :, 2] = a[:100, :, 1] = 0.0
    values, vectors = np.linalg.eigh(a)
    smallest, vector, trace = _smallest_eigen(a[:, 0, 0], a[:, 1, 1], a[:, 2, 2], a[:, 0, 1], a[:, 1, 2], a[:, 0, 2])
    np.testing.assert_allclose(smallest, np.maximum(values[:, 0], 0.0), atol=1e-12 * values[:, 2].max())
    np.testing.assert_allclose(trace, values.sum(axis=1), rtol=1e-12)
    residual = np.einsum("mij,mj->mi", a, vector) - smallest[:, None] * vector
    assert np.abs(residual).max() < 1e-9 * values[:, 2].max()


def _check_normals(points, inward, keep, within_deg, share, all_inward=True, neighbors=None):
    oriented = prepare_cloud(Cloud(points), "estimate", neighbors)
    angle = cloud_shapes.angles_deg(oriented.normals, inward)
    assert np.mean(angle[keep] < within_deg) >= share, (np.mean(angle[keep] < within_deg), np.median(angle))
    if all_inward:
        assert (angle[keep] < 90.0).all(), np.flatnonzero(angle[keep] >= 90.0)
    return oriented, angle


@pytest.mark.parametrize("shape", ["sphere", "torus", "rounded_box"])
def test_normals_of_smooth_closed_clouds_within_10_degrees_and_all_inward(shape):
    points, inward = getattr(cloud_shapes, shape)(6000, np.random.default_rng(11))
    oriented, angle = _check_normals(points, inward, slice(None), 10.0, 0.95)
    assert (angle < 90.0).all()  # every point of a closed, well-sampled cloud
    assert oriented.normals_source == "estimated" and oriented.neighbors == 16


@pytest.mark.parametrize("name", BUNDLED)
def test_normals_of_bundled_mesh_clouds(name):
    """>= 95% within 10 degrees of the face normal away from sharp edges, >= 99.9% of those inward.

    (Measured, this seed: all inward on four meshes, 1 point of 8,500 outward
    on the triangular prism, a few on the star prism's tips.)
    """
    mesh = load_mesh(MESHES / f"{name}.stl")
    rng = np.random.default_rng(5)
    points, inward, near = cloud_shapes.mesh_cloud(mesh, 10_000, rng, 0.02 * float(np.linalg.norm(mesh.extents)))
    _, angle = _check_normals(points, inward, ~near, 10.0, 0.95, all_inward=False)
    assert np.mean(angle[~near] < 90.0) >= 0.999


@pytest.mark.parametrize("shape", ["sphere", "torus", "rounded_box"])
def test_noise_half_a_percent_keeps_90_percent_within_15_degrees(shape):
    rng = np.random.default_rng(13)
    points, inward = getattr(cloud_shapes, shape)(5000, rng)
    size = float(np.linalg.norm(np.ptp(points, axis=0)))
    noisy = points + rng.normal(size=points.shape) * 0.005 * size
    oriented, _ = _check_normals(noisy, inward, slice(None), 15.0, 0.90, all_inward=False)
    assert oriented.neighbors > 16  # the adaptive K grew for the noise


def test_flat_box_100x_wider_than_thick_orients_inward():
    """Each big face all one way, inward (the centroid test alone is unreliable here; the hull test is not).

    The neighbourhoods of the default K reach the far face; the adaptive K
    falls for this thin object. Points within two thicknesses of the rim are
    left out (edges).
    """
    points, inward, near = cloud_shapes.flat_box(100_000, np.random.default_rng(17), width=1.0, thickness=0.01)
    oriented, angle = _check_normals(points, inward, ~near, 10.0, 0.99, all_inward=False)
    assert oriented.neighbors < 16
    assert np.mean(angle[~near] < 90.0) >= 0.999
    for side in (-1.0, 1.0):  # the top and the bottom face each point inward as a whole
        face = ~near & (inward[:, 2] == side)
        assert np.median(angle[face]) < 1.0


def test_spanning_tree_propagation_flips_a_scrambled_sphere_back():
    """Random signs in, one consistent sign out (the MST walk alone, before any inward test)."""
    rng = np.random.default_rng(2)
    points, inward = cloud_shapes.sphere(3000, rng)
    order = spatial_order(points)
    points, inward = points[order], inward[order]
    _, _, indices = knn(points, 16)
    normals, planarity = pca_normals(points, indices)
    normals *= rng.choice([-1.0, 1.0], size=(len(points), 1))
    consistent, labels = orient_consistently(points, normals, indices, planarity >= 0.9)
    agree = np.einsum("ij,ij->i", consistent, inward) > 0.0
    assert labels.max() == 0 and (agree.all() or (~agree).all())


def test_given_normals_outward_are_flipped_with_a_note(small_sphere):
    points, outward = small_sphere
    with pytest.warns(CloudWarning, match="point outward; flipped"):
        cloud = load_object_from_arrays(points, outward)
    assert cloud.normals_source == "given"
    np.testing.assert_allclose(cloud.normals, -outward)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inward_cloud = prepare_cloud(Cloud(points, -outward), "auto")
    assert not inward_cloud.notes and np.array_equal(inward_cloud.normals, -outward)


def load_object_from_arrays(points, normals):
    cloud = prepare_cloud(Cloud(points, normals), "auto")
    for note in cloud.notes:
        warnings.warn(note, CloudWarning)
    return cloud


def test_given_normals_with_a_flipped_half_are_inconsistent(small_sphere):
    points, outward = small_sphere
    normals = -outward.copy()
    normals[points[:, 2] > 0.3] *= -1.0  # a cap pointing out, the rest in
    with pytest.raises(CloudError, match="inconsistent"):
        prepare_cloud(Cloud(points, normals), "auto")


# --------------------------------------------------------------------------
# contacts


def test_fps_is_seeded_spread_and_excludes_edges():
    mesh = load_mesh(MESHES / "box.stl")
    rng = np.random.default_rng(4)
    points, inward, near = cloud_shapes.mesh_cloud(mesh, 8000, rng, 0.02 * float(np.linalg.norm(mesh.extents)))
    cloud = prepare_cloud(Cloud(points), "estimate")
    first = sample_cloud_contacts(cloud, 40, np.random.default_rng(9))
    again = sample_cloud_contacts(cloud, 40, np.random.default_rng(9))
    assert first == again and len(set(first.point_ids.tolist())) == 40
    # every contact's normal is its face's: no contact on or near an edge
    np.testing.assert_allclose(first.normals, inward[first.point_ids], atol=1e-6)
    uniform = sample_cloud_contacts(cloud, 40, np.random.default_rng(9), "uniform")
    spread = [np.min(np.linalg.norm(c.points[:, None] - c.points[None], axis=2) + 9 * np.eye(40)) for c in (first, uniform)]
    assert spread[0] > spread[1]  # farthest-point contacts are further apart
    with pytest.raises(InvalidInputError, match="fps or uniform"):
        sample_object(cloud, SamplingOptions(n=10, seed=0, sampler="facet"))


def test_farthest_points_matches_a_brute_force_loop():
    rng = np.random.default_rng(6)
    points = rng.normal(size=(300, 3))
    chosen = farthest_points(points, 12, np.random.default_rng(1))
    expected = [int(np.random.default_rng(1).integers(300))]
    for _ in range(11):
        d = np.min(np.linalg.norm(points[:, None] - points[expected][None], axis=2), axis=1)
        expected.append(int(np.argmax(d)))
    assert chosen.tolist() == expected


def _force_closure_set(contacts):
    rows = [np.column_stack([b.column(c).to_numpy().astype(np.int64) for c in "ijkl"]) for b in enumerate_grasps(contacts, DEFAULT_MU, workers=1)]
    return set(map(tuple, np.concatenate(rows)))


def test_sphere_cloud_gives_the_force_closure_set_of_the_true_normals(tmp_path):
    """Estimated normals (no normals in the file) against the true radial ones at the same contacts, at 10 degrees."""
    points, _ = cloud_shapes.sphere(6000, np.random.default_rng(8))
    np.save(tmp_path / "sphere.npy", points)
    cloud = load_object(tmp_path / "sphere.npy")
    estimated = sample_object(cloud, SamplingOptions(n=20, seed=0))
    true = Contacts(estimated.points, -estimated.points / np.linalg.norm(estimated.points, axis=1, keepdims=True))
    a, b = _force_closure_set(estimated), _force_closure_set(true)
    differ = np.array(sorted(a ^ b), dtype=np.int64).reshape(-1, 4)
    from graspscan import force_closure_margin

    margins = force_closure_margin(true.points[differ], true.normals[differ], DEFAULT_MU) if len(differ) else np.zeros(0)
    assert len(a) > 500 and (margins <= 1e-3 + 1e-6).all(), (len(differ), margins.max(initial=0))


@pytest.mark.parametrize("n, grasps", [(20, 4_845), pytest.param(60, 487_635, marks=[pytest.mark.long, pytest.mark.subprocess])])
def test_enumerate_cloud_ply_without_normals(tmp_path, n, grasps):
    """`graspscan enumerate cloud.ply -n 60` on a PLY cloud with no normals from a mesh's surface.

    n = 60 (about 10 s here) runs with -m long; the default run does the same with n = 20.
    """
    points, _ = trimesh.sample.sample_surface(load_mesh(MESHES / "torus.stl"), 4000, seed=3)
    ply = tmp_path / "cloud.ply"
    _write_ply(ply, points, fmt="binary_little_endian")
    out = tmp_path / "cloud.parquet"
    result = runner.invoke(app, ["enumerate", str(ply), "-n", str(n), "-o", str(out)], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    metadata = json.loads(pq.ParquetFile(out).metadata.metadata[b"graspscan"])
    assert metadata["object"] == "cloud" and metadata["sampler"] == "fps" and metadata["normals"] == "estimated"
    assert metadata["counts"]["grasps"] == grasps and metadata["counts"]["force_closure"] > 0
    contacts = pq.read_table(tmp_path / "cloud.contacts.parquet")
    assert "point" in contacts.column_names and "face" not in contacts.column_names
    ids = contacts.column("point").to_numpy()
    np.testing.assert_allclose(np.column_stack([contacts.column(c).to_numpy() for c in "xyz"]), points[ids])
    # show without a mesh: the cloud's points in the scene (and its pictures, with the viz extra)
    scene = tmp_path / "cloud.glb"
    picture, summary = tmp_path / "grasp.png", tmp_path / "summary.png"
    pictures = ["--png", str(picture), "--summary-png", str(summary)] if VIZ_INSTALLED else []
    shown = runner.invoke(app, ["show", str(out), "-o", str(scene), *pictures], catch_exceptions=False)
    assert shown.exit_code == 0, shown.output
    if VIZ_INSTALLED:
        assert picture.read_bytes().startswith(b"\x89PNG") and summary.read_bytes().startswith(b"\x89PNG")
    loaded = trimesh.load(scene)
    assert "points" in loaded.geometry and len(loaded.geometry["points"].vertices) == 4000
    assert "mesh" not in loaded.geometry


# --------------------------------------------------------------------------
# small and odd clouds


def _cube_corners() -> np.ndarray:
    return np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])


@pytest.mark.parametrize("count", [4, 8, 30])
def test_a_cloud_of_4_to_30_points_spanning_3d_gives_contacts(tmp_path, count):
    """Few points: no hull of an empty subset ("No points given"), no negative planarity threshold."""
    path = tmp_path / f"k{count}.xyz"
    np.savetxt(path, np.random.default_rng(0).normal(size=(count, 3)))
    out = tmp_path / "c.parquet"
    result = runner.invoke(app, ["sample", str(path), "-n", "4", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert pq.read_table(out).num_rows == 4


def test_the_8_corners_of_a_cube_give_contacts_and_a_run(tmp_path):
    path = tmp_path / "cube.xyz"
    np.savetxt(path, _cube_corners())
    contacts = sample_object(load_object(path), SamplingOptions(n=8, seed=0))
    assert len(contacts) == 8 and np.allclose(np.linalg.norm(contacts.normals, axis=1), 1.0)
    result = runner.invoke(app, ["enumerate", str(path), "-n", "8", "-o", str(tmp_path / "g.parquet")])
    assert result.exit_code == 0, result.output


def _write_odd(tmp_path, case):
    rng = np.random.default_rng(0)
    if case == "header_and_blank_line":
        path = tmp_path / "header.xyz"
        path.write_text("x y z\n\n")
        return path
    if case == "pcd_points_without_value":
        path = tmp_path / "nopoints.pcd"
        rows = "".join(" ".join(f"{v:.6g}" for v in row) + "\n" for row in rng.normal(size=(5, 3)))
        path.write_text("VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 5\nHEIGHT 1\n"
                        "POINTS\nDATA ascii\n" + rows)
        return path
    path = tmp_path / f"{case}.npy"
    points = {
        "huge": lambda: rng.normal(size=(2000, 3)) * 1e200,
        "identical": lambda: np.ones((50, 3)),
        "tiny": lambda: rng.normal(size=(2000, 3)) * 1e-300,
    }[case]()
    np.save(path, points)
    return path


@pytest.mark.parametrize(
    "case, message",
    [
        ("header_and_blank_line", "holds no points"),
        ("pcd_points_without_value", "the PCD POINTS line has no value"),
        ("huge", "graspscan takes coordinates up to 1e+30"),
        ("identical", "all 50 points coincide"),
        ("tiny", "too small to compute with"),
    ],
)
def test_an_odd_cloud_file_is_one_line_not_a_traceback(tmp_path, case, message):
    path = _write_odd(tmp_path, case)
    one_line_error(runner.invoke(app, ["sample", str(path), "-n", "4", "-o", str(tmp_path / "c.parquet")]), message)


def test_a_cloud_of_huge_coordinates_is_one_line_in_bench_too(tmp_path):
    path = _write_odd(tmp_path, "huge")
    one_line_error(runner.invoke(app, ["bench", str(path), "-n", "8", "--grasps", "10", "--workers", "1"]),
                   "graspscan takes coordinates up to 1e+30")


@pytest.mark.parametrize("factor", [1e300, 1e-300])
def test_normals_of_extreme_length_are_normalised_not_called_zero(factor):
    points, inward = cloud_shapes.sphere(200, np.random.default_rng(5))
    cloud = check_cloud_points(points, inward * factor)
    np.testing.assert_allclose(cloud.normals, inward, atol=1e-15)


def test_a_cloud_just_above_the_smallest_extent_is_read_and_told_flat_or_not():
    """At MIN_CLOUD_EXTENT the flatness test still tells a sphere from a disc."""
    from graspscan.constants import MIN_CLOUD_EXTENT

    points, _ = cloud_shapes.sphere(200, np.random.default_rng(5))
    assert len(check_cloud_points(points * MIN_CLOUD_EXTENT)) == 200
    with pytest.raises(CloudError, match="all points lie on one plane"):
        check_cloud_points(np.column_stack((points[:, :2], np.zeros(200))) * MIN_CLOUD_EXTENT)


@pytest.mark.parametrize("noise, extra", [(0.2, []), (0.0, ["--neighbors", "499"])])
def test_a_computed_planarity_threshold_is_valid_and_never_reported_as_given(tmp_path, noise, extra):
    """On a noisy cloud, or with neighbourhoods of the whole cloud, the default threshold is clamped to [0, 1]."""
    from graspscan.surface.cloud.sampling import default_min_planarity

    points, _ = cloud_shapes.sphere(500, np.random.default_rng(3))
    points += np.random.default_rng(4).normal(size=points.shape) * noise
    path = tmp_path / "noisy.xyz"
    np.savetxt(path, points)
    result = runner.invoke(app, ["sample", str(path), "-n", "4", "-o", str(tmp_path / "c.parquet"), *extra])
    assert "--min-planarity must be" not in result.output
    assert result.exit_code == 0, result.output
    cloud = load_object(path, neighbors=int(extra[1]) if extra else None)
    assert default_min_planarity(cloud) == 0.0


def test_a_given_planarity_threshold_out_of_range_is_named_as_given(tmp_path):
    path = tmp_path / "k30.xyz"
    np.savetxt(path, np.random.default_rng(1).normal(size=(30, 3)))
    one_line_error(runner.invoke(app, ["sample", str(path), "-n", "4", "--min-planarity", "-0.5"]),
                   "--min-planarity must be in [0, 1], got -0.5")
