"""The collision shape: a convex body's own hull, CoACD for the rest, cached by the mesh's sha256."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspscan.errors import MeshError, MeshWarning
from graspscan.physics import collision
from graspscan.physics.collision import body_meshes, collision_cache_folder, collision_shape, is_convex_body
from graspscan.surface.mesh import clean_mesh, load_mesh, mesh_sha256
from tests.common import MESHES, needs_sim

pytestmark = needs_sim


def two_overlapping_boxes() -> trimesh.Trimesh:
    """A union of two convex bodies that overlap, in one mesh (as collision meshes ship)."""
    first = trimesh.creation.box(extents=(2.0, 1.0, 1.0))
    second = trimesh.creation.box(extents=(1.0, 2.0, 1.0))
    second.apply_translation((0.5, 0.5, 0.25))  # no vertex shared: two separate closed shells
    with pytest.warns(MeshWarning, match="overlapping bodies"):
        return clean_mesh(trimesh.util.concatenate([first, second]))


@pytest.fixture
def no_coacd(monkeypatch):
    """CoACD made to fail if it is called."""

    def refuse(*args, **kwargs):
        raise AssertionError("CoACD was called")

    monkeypatch.setattr(collision, "_decompose", refuse)


@pytest.fixture
def coacd_calls(monkeypatch, tmp_path) -> list:
    """Each CoACD decomposition, counted, with a cache of the test's own."""
    monkeypatch.setenv("GRASPSCAN_CACHE", str(tmp_path / "cache"))
    calls = []
    decompose = collision._decompose

    def counted(body, threshold, seed):
        calls.append((threshold, seed))
        return decompose(body, threshold, seed)

    monkeypatch.setattr(collision, "_decompose", counted)
    return calls


@pytest.fixture
def fake_coacd_calls(monkeypatch, tmp_path) -> list:
    """Each decomposition counted, the pieces the L prism's two boxes (CoACD's own answer, without its run time),
    with a cache of the test's own."""
    monkeypatch.setenv("GRASPSCAN_CACHE", str(tmp_path / "cache"))
    calls = []

    def two_boxes(body, threshold, seed):
        calls.append((threshold, seed))
        boxes = [trimesh.creation.box(bounds=[(-1, -1, -0.5), (1, -0.2, 0.5)]), trimesh.creation.box(bounds=[(-1, -0.2, -0.5), (-0.2, 1, 0.5)])]
        return [(b.vertices, b.faces) for b in boxes]

    monkeypatch.setattr(collision, "_decompose", two_boxes)
    return calls


def test_a_convex_body_is_its_own_hull(no_coacd):
    shape = collision_shape(load_mesh(MESHES / "box.stl"))
    assert (shape.method, len(shape), shape.convex_bodies, shape.decomposed_bodies) == ("bodies", 1, 1, 0)
    assert len(shape.vertices[0]) == 8


def test_a_union_of_convex_bodies_is_split_into_one_piece_per_body(no_coacd):
    mesh = two_overlapping_boxes()
    assert len(body_meshes(mesh)) == 2
    shape = collision_shape(mesh)
    assert (shape.method, len(shape)) == ("bodies", 2)
    volumes = sorted(trimesh.Trimesh(v, f).volume for v, f in zip(shape.vertices, shape.faces))
    assert volumes == pytest.approx([2.0, 2.0])


def test_convexity_is_the_volume_against_the_hull():
    assert is_convex_body(load_mesh(MESHES / "box.stl"))
    assert not is_convex_body(load_mesh(MESHES / "l_prism.stl"))  # 2.56 of its hull's 3.28


def test_a_non_convex_body_is_decomposed_by_coacd_and_cached(coacd_calls):
    path = MESHES / "l_prism.stl"
    mesh = load_mesh(path)
    shape = collision_shape(mesh, mesh_sha256(path))
    assert shape.method == "coacd" and len(shape) >= 2 and coacd_calls == [(0.05, 0)]
    assert shape.key["sha256"] == mesh_sha256(path)
    assert {"coacd", "threshold", "seed"} <= set(shape.key)
    again = collision_shape(mesh, mesh_sha256(path))  # from the cache: CoACD not run again
    assert coacd_calls == [(0.05, 0)]
    assert all(np.array_equal(a, b) for a, b in zip(shape.vertices, again.vertices))
    cached = list(collision_cache_folder().glob("coacd-*.npz"))
    assert cached and not [p for p in collision_cache_folder().iterdir() if p.suffix != ".npz"]  # no temporary left


def test_the_cache_key_holds_the_threshold_and_the_seed(fake_coacd_calls):
    coacd_calls = fake_coacd_calls
    mesh = load_mesh(MESHES / "l_prism.stl")
    collision_shape(mesh, "a" * 64)
    collision_shape(mesh, "a" * 64, threshold=0.1)
    collision_shape(mesh, "a" * 64, seed=1)
    collision_shape(mesh, "b" * 64)  # another mesh's digest
    assert coacd_calls == [(0.05, 0), (0.1, 0), (0.05, 1), (0.05, 0)]


def test_a_damaged_cache_file_is_rebuilt(fake_coacd_calls):
    coacd_calls = fake_coacd_calls
    mesh = load_mesh(MESHES / "l_prism.stl")
    collision_shape(mesh, "c" * 64)
    path = collision._cache_path(collision_shape(mesh, "c" * 64).key)
    path.write_bytes(b"not an npz")
    shape = collision_shape(mesh, "c" * 64)
    assert len(coacd_calls) == 2 and len(shape) >= 2


def test_one_hull_fills_the_concavity(no_coacd):
    shape = collision_shape(load_mesh(MESHES / "l_prism.stl"), method="hull")
    assert (shape.method, len(shape)) == ("hull", 1)
    assert trimesh.Trimesh(shape.vertices[0], shape.faces[0]).volume == pytest.approx(4.0 - 0.5 * 1.2 * 1.2)


def test_an_open_mesh_has_no_collision_shape():
    box = trimesh.creation.box()
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-2])
    with pytest.raises(MeshError, match="not closed"):
        collision_shape(open_box)


def test_bad_parameters_are_one_line():
    mesh = load_mesh(MESHES / "box.stl")
    for options, words in (({"threshold": 0.0}, "--coacd-threshold"), ({"seed": -1}, "--coacd-seed"), ({"method": "vhacd"}, "method")):
        with pytest.raises(ValueError, match=words):
            collision_shape(mesh, **options)


def test_coacd_keeps_the_meshs_own_surface():
    """Regression: CoACD's manifold preprocessing remeshed the star prism and moved its surface by 1% of its
    size, which put every contact off the collision shape; its pieces now lie on the mesh's faces."""
    from graspscan.physics.distance import surface_distance
    from graspscan.surface.sampling import sample_contacts

    mesh = load_mesh(MESHES / "star_prism.stl")
    shape = collision_shape(mesh)
    contacts = sample_contacts(mesh, 100, rng=0)
    distance, _ = surface_distance(shape.vertices, shape.faces, contacts.points)
    assert np.median(np.abs(distance)) < 1e-4  # 1.1e-2 with the remeshing
