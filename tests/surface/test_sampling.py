"""Contact sampling: the paper's facet scheme, the area sampler, normals, randomness."""

from __future__ import annotations

import gc

import numpy as np
import pytest
import trimesh

from graspscan import constants
from graspscan.surface import facet_table as facets, sampling
from graspscan.contacts import Contacts
from graspscan.errors import InvalidInputError
from graspscan.surface.mesh import load_mesh
from graspscan.surface.mesh_surface import MeshSurface
from graspscan.surface.sampling import sample_contacts
from tests.common import MESHES

POLYHEDRA = [
    "box.stl", "triangular_prism.stl", "l_prism.stl", "star_prism.stl", "stepped_cross.stl"
]
ALL_MESHES = [*POLYHEDRA, "torus.stl"]

_CACHE: dict[str, trimesh.Trimesh] = {}


def bundled(name: str) -> trimesh.Trimesh:
    if name not in _CACHE:
        _CACHE[name] = load_mesh(MESHES / name)
    return _CACHE[name]


def facet_table(mesh: trimesh.Trimesh):
    return facets.FacetTable.from_surface(MeshSurface.from_mesh(mesh))


def chi_square(counts: np.ndarray, expected: np.ndarray) -> float:
    return float(((counts - expected) ** 2 / expected).sum())


def generous_bound(dof: int) -> float:
    """About six standard deviations above the mean of a chi-square with ``dof``."""
    return dof + 6.0 * np.sqrt(2.0 * dof)


def winding_numbers(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of a closed mesh at each point: 1 inside, 0 outside.

    The sum of the solid angles the triangles subtend (Van Oosterom and
    Strackee), over 4 pi: an oracle that needs no ray-casting library.
    """
    triangles = np.asarray(mesh.triangles)
    result = []
    for start in range(0, len(points), 64):
        a = triangles[None] - points[start : start + 64, None, None, :]  # (P, F, 3, 3)
        length = np.linalg.norm(a, axis=3)
        det = np.einsum("pfk,pfk->pf", a[:, :, 0], np.cross(a[:, :, 1], a[:, :, 2]))
        dot = lambda i, j: np.einsum("pfk,pfk->pf", a[:, :, i], a[:, :, j])  # noqa: E731
        denominator = (
            length[..., 0] * length[..., 1] * length[..., 2]
            + dot(0, 1) * length[..., 2]
            + dot(1, 2) * length[..., 0]
            + dot(2, 0) * length[..., 1]
        )
        result.append(2.0 * np.arctan2(det, denominator).sum(axis=1) / (4.0 * np.pi))
    return np.concatenate(result)


def assert_on_their_faces(mesh: trimesh.Trimesh, contacts: Contacts):
    """Each contact lies in the triangle its face id names (so on the surface)."""
    scale = np.linalg.norm(np.ptp(mesh.vertices, axis=0))
    tri = mesh.triangles[contacts.faces]
    normal = mesh.face_normals[contacts.faces]
    offset = contacts.points - tri[:, 0]
    assert np.abs(np.einsum("ij,ij->i", offset, normal)).max() <= 1e-9 * scale
    # barycentric coordinates by least squares in the face's plane
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    gram = np.stack(
        (
            np.stack((np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e1, e2)), axis=1),
            np.stack((np.einsum("ij,ij->i", e2, e1), np.einsum("ij,ij->i", e2, e2)), axis=1),
        ),
        axis=1,
    )
    rhs = np.stack((np.einsum("ij,ij->i", offset, e1), np.einsum("ij,ij->i", offset, e2)), axis=1)
    w12 = np.linalg.solve(gram, rhs[..., None])[..., 0]
    weights = np.column_stack((1.0 - w12.sum(axis=1), w12))
    assert weights.min() >= -1e-9


# --------------------------------------------------------------------------
# the facet sampler against the area sampler, on the long box


BOX_FACE_AREAS = {  # inward normal -> area of that side of the 2 x 1.4 x 1 box
    (1, 0, 0): 1.4, (-1, 0, 0): 1.4,
    (0, 1, 0): 2.0, (0, -1, 0): 2.0,
    (0, 0, 1): 2.8, (0, 0, -1): 2.8,
}


def box_side_counts(contacts: Contacts) -> tuple[np.ndarray, np.ndarray]:
    keys = [tuple(k) for k in np.rint(contacts.normals).astype(int).tolist()]
    sides = list(BOX_FACE_AREAS)
    counts = np.array([keys.count(side) for side in sides], dtype=float)
    areas = np.array([BOX_FACE_AREAS[side] for side in sides])
    return counts, areas


def test_facet_sampler_puts_the_same_number_of_contacts_on_each_box_side():
    """Paper §7.2: a facet is chosen uniformly, whatever its area."""
    contacts = sample_contacts(bundled("box.stl"), 6000, rng=20240601)
    counts, areas = box_side_counts(contacts)
    assert counts.sum() == 6000
    assert chi_square(counts, np.full(6, 1000.0)) < generous_bound(5)
    # and clearly not in proportion to area (that statistic is near 470)
    assert chi_square(counts, 6000 * areas / areas.sum()) > 100


def test_area_sampler_puts_contacts_on_box_sides_by_area():
    contacts = sample_contacts(bundled("box.stl"), 6000, rng=20240601, sampler="area")
    counts, areas = box_side_counts(contacts)
    assert chi_square(counts, 6000 * areas / areas.sum()) < generous_bound(5)
    assert chi_square(counts, np.full(6, 1000.0)) > 100


def test_facet_sampler_is_uniform_within_a_box_side():
    """Within one facet the contact is uniform: each quarter of the side gets a quarter."""
    contacts = sample_contacts(bundled("box.stl"), 6000, rng=5)
    top = contacts.points[np.rint(contacts.normals[:, 2]) == -1]
    quarter = (top[:, 0] > 0).astype(int) * 2 + (top[:, 1] > 0).astype(int)
    counts = np.bincount(quarter, minlength=4).astype(float)
    assert chi_square(counts, np.full(4, len(top) / 4)) < generous_bound(3)


@pytest.mark.parametrize(
    ("name", "select"),
    [
        # the L's top cap: four triangles of a non-convex facet
        ("l_prism.stl", lambda p: np.isclose(p[:, 2], 0.5)),
        # the star's top cap: eight triangles of a non-convex facet
        ("star_prism.stl", lambda p: np.isclose(p[:, 2], 0.25)),
        # the ziggurat's lowest step: a ring-shaped facet with a hole
        ("stepped_cross.stl", lambda p: np.isclose(p[:, 2], -0.2)),
    ],
)
def test_facet_sampler_is_uniform_over_a_non_convex_facet(name, select):
    """Contacts in a many-triangle facet land in its triangles in proportion to their areas."""
    mesh = bundled(name)
    facet_count = len(facet_table(mesh).row_count)
    contacts = sample_contacts(mesh, 400 * facet_count, rng=11)
    faces = contacts.faces[select(contacts.points)]
    assert len(faces) > 250
    used = np.unique(faces)
    counts = np.array([(faces == f).sum() for f in used], dtype=float)
    areas = mesh.area_faces[used]
    all_faces = np.flatnonzero(select(mesh.triangles_center))
    assert set(used) <= set(all_faces)
    assert mesh.area_faces[np.setdiff1d(all_faces, used)].sum() < 0.01  # no triangle left out
    assert chi_square(counts, len(faces) * areas / areas.sum()) < generous_bound(len(used) - 1)


@pytest.mark.parametrize("rounds", [0, 1])
def test_direct_fallback_draws_the_same_distribution(monkeypatch, rounds):
    """With the rejection rounds cut short, the direct draw is still uniform per facet."""
    monkeypatch.setattr(constants, "FACET_REJECTION_ROUNDS", rounds)
    mesh = bundled("box.stl")
    contacts = sample_contacts(mesh, 6000, rng=3)
    counts, _ = box_side_counts(contacts)
    assert chi_square(counts, np.full(6, 1000.0)) < generous_bound(5)
    assert_on_their_faces(mesh, contacts)
    top = contacts.points[np.rint(contacts.normals[:, 2]) == -1]
    quarter = (top[:, 0] > 0).astype(int) * 2 + (top[:, 1] > 0).astype(int)
    counts = np.bincount(quarter, minlength=4).astype(float)
    assert chi_square(counts, np.full(4, len(top) / 4)) < generous_bound(3)


def test_chunked_point_location_gives_the_same_contacts(monkeypatch):
    """Testing points against facet triangles in small chunks changes nothing."""
    mesh = bundled("stepped_cross.stl")
    whole = sample_contacts(mesh, 500, rng=8)
    monkeypatch.setattr(facets, "_PAIR_CHUNK", 7)
    assert sample_contacts(mesh, 500, rng=8) == whole


def test_facet_counts_of_the_bundled_meshes():
    expected = {"box.stl": 6, "triangular_prism.stl": 5, "l_prism.stl": 8, "star_prism.stl": 12,
                "stepped_cross.stl": 40, "torus.stl": 2048}
    for name, count in expected.items():
        assert len(facet_table(bundled(name)).row_count) == count, name


# --------------------------------------------------------------------------
# every contact on the surface, normals unit and inward


@pytest.mark.parametrize("sampler", sampling.SAMPLERS)
@pytest.mark.parametrize("name", ALL_MESHES)
def test_contacts_lie_on_the_surface_in_their_face(name, sampler):
    mesh = bundled(name)
    contacts = sample_contacts(mesh, 2000, rng=1, sampler=sampler)
    assert len(contacts) == 2000
    assert contacts.points.dtype == np.float64 and contacts.faces.dtype == np.int64
    assert_on_their_faces(mesh, contacts)


@pytest.mark.parametrize("sampler", sampling.SAMPLERS)
@pytest.mark.parametrize("name", POLYHEDRA)
def test_face_normals_are_unit_and_point_inward(name, sampler):
    """A small step along the normal lands inside the object; one against it, outside."""
    mesh = bundled(name)
    contacts = sample_contacts(mesh, 300, rng=2, sampler=sampler)
    assert np.allclose(np.linalg.norm(contacts.normals, axis=1), 1.0, rtol=0, atol=1e-12)
    # a planar facet's normal is minus the outward normal of the face the point is in
    assert np.allclose(contacts.normals, -mesh.face_normals[contacts.faces], atol=1e-6)
    step = 1e-6 * np.linalg.norm(np.ptp(mesh.vertices, axis=0))
    inside = winding_numbers(mesh, contacts.points + step * contacts.normals)
    outside = winding_numbers(mesh, contacts.points - step * contacts.normals)
    assert (np.abs(inside - 1.0) < 1e-6).all()
    assert (np.abs(outside) < 1e-6).all()


def test_smooth_normals_on_the_torus_follow_the_true_surface():
    """Interpolated vertex normals are within a degree of the exact torus normal."""
    mesh = bundled("torus.stl")
    smooth = sample_contacts(mesh, 3000, rng=4, normals="smooth")
    flat = sample_contacts(mesh, 3000, rng=4, normals="face")
    assert np.array_equal(smooth.points, flat.points)  # the mode changes normals only

    def degrees_off(contacts: Contacts) -> np.ndarray:
        p = contacts.points
        centre = p * [1.0, 1.0, 0.0]
        centre /= np.linalg.norm(centre, axis=1, keepdims=True)  # nearest point of the unit circle
        exact_inward = (centre - p) / np.linalg.norm(centre - p, axis=1, keepdims=True)
        cos = np.clip(np.einsum("ij,ij->i", contacts.normals, exact_inward), -1.0, 1.0)
        return np.degrees(np.arccos(cos))

    assert np.allclose(np.linalg.norm(smooth.normals, axis=1), 1.0, rtol=0, atol=1e-12)
    assert degrees_off(smooth).max() < 1.0
    assert degrees_off(flat).mean() > 2.0  # the facets alone are visibly coarser
    step = 1e-4
    sample = slice(0, 200)
    inside = winding_numbers(mesh, smooth.points[sample] + step * smooth.normals[sample])
    assert (np.abs(inside - 1.0) < 1e-6).all()


def test_facet_normals_on_a_fine_torus_are_its_face_normals():
    """No bent pseudo-facets: every facet normal is the normal of the face hit."""
    torus = trimesh.creation.torus(1.0, 0.4, major_sections=128, minor_sections=64)
    contacts = sample_contacts(torus, 2000, rng=5)
    inward = -torus.face_normals[contacts.faces]
    assert np.einsum("ij,ij->i", contacts.normals, inward).min() > 1 - 1e-12


def test_smooth_normals_with_the_area_sampler():
    mesh = bundled("torus.stl")
    contacts = sample_contacts(mesh, 500, rng=6, sampler="area", normals="smooth")
    assert_on_their_faces(mesh, contacts)
    inward = -mesh.face_normals[contacts.faces]
    assert (np.einsum("ij,ij->i", contacts.normals, inward) > 0.99).all()


# --------------------------------------------------------------------------
# randomness


@pytest.mark.parametrize("sampler", sampling.SAMPLERS)
def test_same_seed_same_contacts(sampler):
    mesh = bundled("star_prism.stl")
    first = sample_contacts(mesh, 300, rng=42, sampler=sampler)
    assert sample_contacts(mesh, 300, rng=42, sampler=sampler) == first
    assert sample_contacts(mesh, 300, rng=np.random.default_rng(42), sampler=sampler) == first
    assert sample_contacts(mesh, 300, rng=np.int64(42), sampler=sampler) == first
    assert sample_contacts(mesh, 300, rng=43, sampler=sampler) != first


def test_a_generator_is_used_and_advanced_not_the_global_state():
    mesh = bundled("box.stl")
    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    generator = np.random.default_rng(9)
    first = sample_contacts(mesh, 50, rng=generator)
    second = sample_contacts(mesh, 50, rng=generator)
    assert first != second
    assert np.array_equal(np.random.get_state()[1], before)
    assert sample_contacts(mesh, 50, rng=None) != sample_contacts(mesh, 50, rng=None)


def test_the_same_mesh_loaded_twice_gives_the_same_contacts():
    a = load_mesh(MESHES / "stepped_cross.stl")
    b = load_mesh(MESHES / "stepped_cross.stl")
    assert sample_contacts(a, 200, rng=1) == sample_contacts(b, 200, rng=1)


def test_facet_geometry_is_computed_once_per_mesh(monkeypatch):
    """A second sampling of the same mesh reuses its facet table; a changed mesh does not."""
    built = []
    original = facets.FacetTable.from_surface.__func__

    def counting(cls, surface):
        built.append(len(surface.faces))  # not the surface: it would keep the mesh alive
        return original(cls, surface)

    monkeypatch.setattr(facets.FacetTable, "from_surface", classmethod(counting))
    mesh = trimesh.creation.box(extents=(2.0, 1.4, 1.0))
    first = sample_contacts(mesh, 100, rng=1)
    assert sample_contacts(mesh, 100, rng=1) == first
    sample_contacts(mesh, 50, rng=2, sampler="area")
    assert len(built) == 1
    mesh.vertices = mesh.vertices * 2.0
    moved = sample_contacts(mesh, 100, rng=1)
    assert len(built) == 2
    assert np.allclose(moved.points, 2.0 * first.points)
    key = id(mesh)
    del mesh
    gc.collect()
    assert key not in facets._TABLES  # the cache does not outlive its mesh


def test_a_single_contact():
    contacts = sample_contacts(bundled("box.stl"), 1, rng=0)
    assert len(contacts) == 1


# --------------------------------------------------------------------------
# arguments


@pytest.mark.parametrize("n", [0, -3, 2.5, 4.0, "10", None, True])
def test_bad_contact_count(n):
    with pytest.raises(InvalidInputError, match="n \\(number of contacts\\)"):
        sample_contacts(bundled("box.stl"), n, rng=0)


def test_numpy_integer_count():
    assert len(sample_contacts(bundled("box.stl"), np.int32(5), rng=0)) == 5


@pytest.mark.parametrize("rng", [1.5, "seed", -1, True, np.random.RandomState(0)])
def test_bad_rng(rng):
    with pytest.raises(InvalidInputError, match="rng"):
        sample_contacts(bundled("box.stl"), 5, rng=rng)


def test_bad_sampler_and_normals():
    with pytest.raises(InvalidInputError, match="sampler must be one of facet, area"):
        sample_contacts(bundled("box.stl"), 5, sampler="volume")
    with pytest.raises(InvalidInputError, match="normals must be one of face, smooth"):
        sample_contacts(bundled("box.stl"), 5, normals="vertex")


def test_not_a_mesh():
    with pytest.raises(InvalidInputError, match="trimesh.Trimesh"):
        sample_contacts(np.zeros((3, 3)), 5)


def test_degenerate_faces_of_an_uncleaned_mesh_are_never_sampled():
    box = trimesh.creation.box(extents=(2.0, 1.4, 1.0))
    faces = np.vstack((box.faces, [[0, 0, 1]]))
    mesh = trimesh.Trimesh(box.vertices, faces, process=False)
    for sampler in sampling.SAMPLERS:
        contacts = sample_contacts(mesh, 2000, rng=0, sampler=sampler)
        assert (contacts.faces < 12).all()


def test_mesh_of_only_degenerate_faces():
    mesh = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], process=False)
    with pytest.raises(InvalidInputError, match="no face of positive area"):
        sample_contacts(mesh, 5)
