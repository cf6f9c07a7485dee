"""Mesh loading: every format, scenes, cleaning, orientation, clear errors, bundled meshes."""

from __future__ import annotations

import hashlib
import importlib.util
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from graspscan.errors import GraspscanError, MeshError
from graspscan.surface.mesh import MESH_FORMATS, MeshWarning, clean_mesh, load_mesh, mesh_sha256
from tests.common import MESHES, ROOT


#: The bundled meshes: (triangles, planar facets). Facets count groups of
#: coplanar adjacent faces plus the faces in no group, as the facet sampler does.
BUNDLED = {
    "box.stl": (12, 6),
    "triangular_prism.stl": (8, 5),
    "l_prism.stl": (20, 8),
    "star_prism.stl": (36, 12),
    "stepped_cross.stl": (412, 40),
    "torus.stl": (4096, 2048),
}


def long_box() -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(2.0, 1.4, 1.0))


def write_export(mesh_or_scene, path: Path) -> Path:
    """Export with trimesh to bytes and write them ourselves (trimesh's own file
    export leaves a handle open for some formats)."""
    data = mesh_or_scene.export(file_type=path.suffix.lstrip("."))
    if isinstance(data, dict):  # gltf: the json plus its buffers
        for name, blob in data.items():
            (path.parent / name).write_bytes(blob)
        (path.parent / "model.gltf").rename(path)
    else:
        path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def assert_outward_box(mesh: trimesh.Trimesh, extents=(2.0, 1.4, 1.0), centre=(0.0, 0.0, 0.0)):
    """A closed box around ``centre`` whose face normals all point away from it."""
    assert len(mesh.faces) == 12
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(np.prod(extents), rel=1e-6)
    outward = np.einsum("ij,ij->i", mesh.triangles_center - np.asarray(centre), mesh.face_normals)
    assert (outward > 0).all()


def obj_text(mesh: trimesh.Trimesh) -> str:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces.tolist()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------
# formats


@pytest.mark.parametrize("extension", MESH_FORMATS)
def test_every_format_loads_the_box_back(tmp_path, extension):
    """STL, OBJ, PLY, OFF, GLB and GLTF written by trimesh load as the same closed box."""
    path = write_export(long_box(), tmp_path / f"box.{extension}")
    mesh = load_mesh(path)
    assert_outward_box(mesh)
    assert mesh.metadata["graspscan"]["closed"]
    assert mesh.vertices.dtype == np.float64 and len(mesh.vertices) == 8


def test_extension_is_case_insensitive(tmp_path):
    path = write_export(long_box(), tmp_path / "box.stl").rename(tmp_path / "BOX.STL")
    assert_outward_box(load_mesh(path))


def test_obj_with_missing_material_library_loads_geometry(tmp_path):
    """An OBJ whose mtllib does not exist loads as plain geometry."""
    path = tmp_path / "box.obj"
    path.write_text("mtllib nowhere.mtl\nusemtl painted\n" + obj_text(long_box()))
    assert_outward_box(load_mesh(path))


def textured_obj(directory: Path) -> Path:
    """A box OBJ with texture coordinates, a material and a (bogus) texture image."""
    box = long_box()
    (directory / "skin.png").write_bytes(b"\x89PNG\r\n\x1a\n not really an image")
    (directory / "box.mtl").write_text(
        "newmtl skin\nKd 1 1 1\nmap_Kd skin.png\nmap_Bump missing.png\n"
    )
    lines = ["mtllib box.mtl", "usemtl skin"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in box.vertices.tolist()]
    lines += ["vt 0 0", "vt 1 0", "vt 0 1"]
    # each face corner gets its own texture coordinate, so a loader that keeps
    # UVs splits the vertices at every seam: the geometry must still be closed
    lines += [f"f {a + 1}/1 {b + 1}/2 {c + 1}/3" for a, b, c in box.faces.tolist()]
    path = directory / "box.obj"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_obj_with_material_and_texture_loads_geometry(tmp_path):
    assert_outward_box(load_mesh(textured_obj(tmp_path)))


@pytest.mark.subprocess
def test_textured_obj_loads_without_pillow(tmp_path):
    """With Pillow unimportable (as in a bare install) a textured OBJ still loads."""
    path = textured_obj(tmp_path)
    script = (
        "import sys; sys.modules['PIL'] = None\n"  # any `import PIL` now fails
        "import warnings; warnings.simplefilter('error')\n"
        "from graspscan.surface.mesh import load_mesh\n"
        f"mesh = load_mesh({str(path)!r})\n"
        "print(len(mesh.faces), mesh.is_watertight)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=False, cwd=ROOT
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["12", "True"]


def test_scene_of_several_geometries_merges_with_transforms(tmp_path):
    """A GLB scene holding two boxes, one moved and one mirrored, becomes one mesh of both."""
    scene = trimesh.Scene()
    moved = trimesh.transformations.translation_matrix([5, 0, 0])
    scene.add_geometry(long_box(), node_name="a", transform=moved)
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    mirror[:3, 3] = [0, -4, 0]
    scene.add_geometry(trimesh.creation.box(extents=(1, 1, 1)), node_name="b", transform=mirror)
    mesh = load_mesh(write_export(scene, tmp_path / "two.glb"))
    assert len(mesh.faces) == 24
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(2.8 + 1.0, rel=1e-6)
    bodies = mesh.split(only_watertight=True)
    centres = sorted(tuple(np.round(b.bounds.mean(axis=0), 6)) for b in bodies)
    assert centres == [(0.0, -4.0, 0.0), (5.0, 0.0, 0.0)]
    # the mirrored instance had its winding reversed by the transform itself
    assert mesh.metadata["graspscan"]["faces_reoriented"] == 0


# --------------------------------------------------------------------------
# cleaning and orientation


def test_duplicate_and_degenerate_faces_are_dropped(tmp_path):
    box = long_box()
    vertices = np.vstack((box.vertices, box.vertices[[0]] * 0.5 + box.vertices[[1]] * 0.5))
    middle = len(vertices) - 1
    faces = np.vstack(
        (
            box.faces,
            box.faces[:2],  # exact duplicates
            box.faces[2:3, ::-1],  # the same triangle wound the other way
            [[0, 0, 1]],  # a repeated vertex
            [[0, middle, 1]],  # three distinct but collinear vertices
        )
    )
    path = tmp_path / "dirty.obj"
    path.write_text(obj_text(trimesh.Trimesh(vertices, faces, process=False)))
    mesh = load_mesh(path)
    assert_outward_box(mesh)
    assert len(mesh.vertices) == 8  # the sliver's extra vertex went with it
    info = mesh.metadata["graspscan"]
    assert info["duplicate_faces_dropped"] == 3
    assert info["degenerate_faces_dropped"] == 2


def test_degenerate_test_is_relative_to_the_mesh_size():
    """A box a micrometre across is as valid as one a metre across."""
    tiny = trimesh.Trimesh(long_box().vertices * 1e-6, long_box().faces, process=False)
    mesh = clean_mesh(tiny)
    assert len(mesh.faces) == 12 and mesh.metadata["graspscan"]["degenerate_faces_dropped"] == 0


def test_stl_triangle_soup_is_merged_into_a_closed_surface(tmp_path):
    mesh = load_mesh(write_export(long_box(), tmp_path / "box.stl"))
    assert len(mesh.vertices) == 8 and mesh.is_watertight


def test_open_mesh_loads_with_one_warning(tmp_path):
    box = long_box()
    path = tmp_path / "open.obj"
    path.write_text(obj_text(trimesh.Trimesh(box.vertices, box.faces[2:], process=False)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mesh = load_mesh(path)
    assert [w.category for w in caught] == [MeshWarning]
    message = str(caught[0].message)
    assert str(path) in message and "inward normals may be wrong" in message
    assert "\n" not in message
    assert len(mesh.faces) == 10 and not mesh.metadata["graspscan"]["closed"]


def test_open_mesh_keeps_the_files_orientation_when_repairing_winding():
    """A box missing a face, with a few faces reversed: the majority's winding wins."""
    box = long_box()
    faces = box.faces[2:].copy()
    faces[[0, 3]] = faces[[0, 3], ::-1]
    with pytest.warns(MeshWarning):
        mesh = clean_mesh(trimesh.Trimesh(box.vertices, faces, process=False))
    assert mesh.is_winding_consistent
    assert np.array_equal(mesh.faces, box.faces[2:])


def test_inside_out_mesh_is_inverted(tmp_path):
    box = long_box()
    path = tmp_path / "inside_out.obj"
    path.write_text(obj_text(trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)))
    mesh = load_mesh(path)
    assert_outward_box(mesh)
    assert mesh.metadata["graspscan"]["faces_reoriented"] == 12


@pytest.mark.parametrize("flipped", [[1], [0, 4, 7], list(range(0, 12, 2)), list(range(1, 12))])
def test_inconsistent_winding_is_repaired(flipped):
    box = long_box()
    faces = box.faces.copy()
    faces[flipped] = faces[flipped][:, ::-1]
    assert_outward_box(clean_mesh(trimesh.Trimesh(box.vertices, faces, process=False)))


def test_each_closed_shell_is_oriented_on_its_own():
    box = long_box()
    inverted = trimesh.Trimesh(box.vertices + [10.0, 0.0, 0.0], box.faces[:, ::-1], process=False)
    mesh = clean_mesh(trimesh.util.concatenate([box, inverted]))
    for body in mesh.split():
        assert_outward_box(body, centre=body.bounds.mean(axis=0))


def test_mesh_sha256_is_the_digest_of_the_file_bytes(tmp_path):
    path = write_export(long_box(), tmp_path / "box.stl")
    assert mesh_sha256(path) == hashlib.sha256(path.read_bytes()).hexdigest()
    assert mesh_sha256(str(path)) == mesh_sha256(path)


# --------------------------------------------------------------------------
# errors


def assert_mesh_error(path: Path, match: str):
    with pytest.raises(MeshError, match=match) as info:
        load_mesh(path)
    message = str(info.value)
    assert str(path) in message, message
    assert "\n" not in message, message
    assert isinstance(info.value, GraspscanError)


def test_missing_file(tmp_path):
    assert_mesh_error(tmp_path / "nowhere.stl", "no such mesh file")
    with pytest.raises(MeshError, match="no such mesh file"):
        mesh_sha256(tmp_path / "nowhere.stl")


def test_directory_instead_of_file(tmp_path):
    (tmp_path / "dir.stl").mkdir()
    assert_mesh_error(tmp_path / "dir.stl", "directory")


def test_empty_file(tmp_path):
    (tmp_path / "empty.obj").write_bytes(b"")
    assert_mesh_error(tmp_path / "empty.obj", "empty")


def test_unsupported_extension(tmp_path):
    (tmp_path / "box.xyz").write_text("0 0 0\n")
    assert_mesh_error(tmp_path / "box.xyz", "unsupported file type")


@pytest.mark.parametrize(
    ("name", "payload"),
    [
        ("noise.stl", np.random.default_rng(0).bytes(400)),
        ("noise.ply", np.random.default_rng(1).bytes(400)),
        ("noise.glb", np.random.default_rng(2).bytes(400)),
        ("noise.off", np.random.default_rng(3).bytes(400)),
        ("truncated.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n"),
        ("bad_index.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
        ("broken.gltf", b"{ this is not json"),
    ],
)
def test_corrupt_file(tmp_path, name, payload):
    (tmp_path / name).write_bytes(payload)
    assert_mesh_error(tmp_path / name, "cannot read mesh")


def test_truncated_binary_stl(tmp_path):
    data = write_export(long_box(), tmp_path / "box.stl").read_bytes()
    (tmp_path / "cut.stl").write_bytes(data[:300])
    assert_mesh_error(tmp_path / "cut.stl", "cannot read mesh|no triangles")


def test_truncated_glb(tmp_path):
    data = write_export(long_box(), tmp_path / "box.glb").read_bytes()
    (tmp_path / "cut.glb").write_bytes(data[: len(data) // 2])
    assert_mesh_error(tmp_path / "cut.glb", "cannot read mesh|no triangles")


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("comments.obj", "# nothing but a comment\n"),
        ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
        ("header_only.stl", "solid empty\nendsolid empty\n"),
    ],
)
def test_file_without_triangles(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    assert_mesh_error(tmp_path / name, "no triangles")


def test_point_cloud_ply_has_no_triangles(tmp_path):
    cloud = trimesh.PointCloud(np.eye(3))
    assert_mesh_error(write_export(cloud, tmp_path / "cloud.ply"), "no triangles")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_vertex(tmp_path, value):
    path = tmp_path / "nan.obj"
    path.write_text(f"v 0 0 0\nv {value} 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n")
    assert_mesh_error(path, "non-finite")


def test_only_degenerate_triangles(tmp_path):
    path = tmp_path / "flat.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n")
    assert_mesh_error(path, "no non-degenerate triangles")


def test_clean_mesh_rejects_what_is_not_a_mesh():
    with pytest.raises(MeshError, match="trimesh.Trimesh"):
        clean_mesh(np.zeros((3, 3)))


# --------------------------------------------------------------------------
# bundled meshes


@pytest.mark.parametrize(("name", "counts"), BUNDLED.items())
def test_bundled_mesh_is_closed_and_outward(name, counts):
    """Each bundled mesh loads with no warning, closed, consistent, outward, untouched."""
    triangles, facets = counts
    path = MESHES / name
    assert path.stat().st_size < 1_000_000
    mesh = load_mesh(path)  # filterwarnings=error: a MeshWarning would fail here
    assert len(mesh.faces) == triangles
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    info = mesh.metadata["graspscan"]
    assert info["closed"]
    assert info["degenerate_faces_dropped"] == info["duplicate_faces_dropped"] == 0
    assert info["faces_reoriented"] == 0
    grouped = sum(len(group) for group in mesh.facets)
    assert len(mesh.facets) + (len(mesh.faces) - grouped) == facets


def test_bundled_non_convex_meshes_are_non_convex():
    for name in ("l_prism.stl", "star_prism.stl", "stepped_cross.stl", "torus.stl"):
        assert not load_mesh(MESHES / name).is_convex, name
    for name in ("box.stl", "triangular_prism.stl"):
        assert load_mesh(MESHES / name).is_convex, name


def test_make_meshes_regenerates_the_bundled_files_byte_for_byte(tmp_path, capsys):
    script = ROOT / "examples" / "make_meshes.py"
    spec = importlib.util.spec_from_file_location("make_meshes", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main([str(tmp_path / "first")])
    module.main([str(tmp_path / "second")])
    capsys.readouterr()
    assert sorted(p.name for p in (tmp_path / "first").iterdir()) == sorted(BUNDLED)
    for name in BUNDLED:
        fresh = (tmp_path / "first" / name).read_bytes()
        assert fresh == (tmp_path / "second" / name).read_bytes(), name
        assert fresh == (MESHES / name).read_bytes(), f"meshes/{name} is stale: rerun the script"


def test_a_closed_surface_of_zero_thickness_loaded_without_a_warning():
    """A square sheet closed on itself (its two sides triangulated apart): every edge shared, no volume, no inside."""
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    sheet = trimesh.Trimesh(vertices, np.array([[0, 1, 2], [0, 2, 3], [1, 0, 3], [1, 3, 2]]), process=False)
    with pytest.warns(MeshWarning, match="1 closed shell of zero thickness"):
        clean_mesh(sheet)
    thin = trimesh.creation.box(extents=(1.0, 1.0, 1e-3))  # a thin plate has an inside
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        clean_mesh(thin)
