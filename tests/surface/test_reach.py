"""Fingertip reachability (``surface.reach``) on shapes with known answers.

The block is 4 wide (x), 2 high (y) and 2 deep (z), with a slot of width w
cut from its top face (y = 2) down to y = 1, centred on x = 2, through the
whole depth. A sphere of radius R on the slot's floor fits only when w > 2R.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspscan.errors import InvalidInputError
from graspscan.surface.reach import (
    MeshReach,
    reachable_on_cloud,
    reachable_on_mesh,
    segment_triangle_distances,
)
from tests.common import slotted_block

DOWN = (0.0, -1.0, 0.0)  # the inward normal of the top face and of the slot's floor


def floor_and_top():
    """Contacts at the middle of the slot's floor and on the top face far from the slot."""
    points = np.array([(2.0, 1.0, 1.0), (0.5, 2.0, 1.0), (3.5, 2.0, 0.3)])
    return points, np.tile(DOWN, (3, 1))


def block_cloud(mesh: trimesh.Trimesh, count: int = 60_000) -> np.ndarray:
    points, _ = trimesh.sample.sample_surface(mesh, count, seed=0)
    return points


def test_slotted_block_is_a_closed_solid():
    mesh = slotted_block(0.6)
    assert mesh.is_watertight and mesh.volume == pytest.approx(16 - 0.6 * 2)


@pytest.mark.parametrize("length", [0.0, 1.5])
def test_a_slot_narrower_than_the_fingertip_hides_its_floor(length):
    points, normals = floor_and_top()
    # w = 0.6 < 2R = 0.8: the sphere on the floor would cut 0.1 into each wall
    assert reachable_on_mesh(slotted_block(0.6), points, normals, 0.4, length).tolist() == [False, True, True]


@pytest.mark.parametrize("length", [0.0, 1.5])
def test_a_slot_wider_than_the_fingertip_shows_its_floor(length):
    points, normals = floor_and_top()
    # w = 0.8 + 1e-4: far above the touch tolerance (4e-7 here)
    assert reachable_on_mesh(slotted_block(0.8 + 1e-4), points, normals, 0.4, length).all()


def test_the_floor_by_the_wall_is_out_of_reach_in_a_wide_slot():
    mesh = slotted_block(1.0)  # walls at x = 1.5 and 2.5
    points = np.array([(1.55, 1.0, 1.0), (1.95, 1.0, 1.0), (1.9, 1.0, 1.0)])
    # the sphere's centre is 0.05, 0.45 and 0.4 from the wall: the last touches it
    assert reachable_on_mesh(mesh, points, np.tile(DOWN, (3, 1)), 0.4, 0.0).tolist() == [False, True, True]


def test_the_approach_path_counts():
    mesh = slotted_block(1.0)  # walls at x = 1.5 and 2.5, the slot's floor at y = 1
    wall = np.array([(1.5, 1.5, 1.0)])  # on the left wall, facing +x across the slot
    inward = np.array([(-1.0, 0.0, 0.0)])
    # the sphere alone (centre x = 1.8) fits; coming in from 0.5 further (x = 2.3) it hits the far wall
    assert reachable_on_mesh(mesh, wall, inward, 0.3, 0.0).tolist() == [True]
    assert reachable_on_mesh(mesh, wall, inward, 0.3, 0.5).tolist() == [False]


def test_normals_point_into_the_object():
    points, normals = floor_and_top()
    mesh = slotted_block(1.4)  # walls 0.7 from the floor's middle
    assert reachable_on_mesh(mesh, points, normals, 0.6, 0.0).all()
    # taken as outward, the normals put each sphere inside the block, where a face is nearer than R
    assert not reachable_on_mesh(mesh, points, -normals, 0.6, 0.0).any()


def test_a_cloud_of_the_narrow_slot_hides_its_floor():
    points, normals = floor_and_top()
    cloud = np.vstack([block_cloud(slotted_block(0.6)), points])
    assert reachable_on_cloud(cloud, points, normals, 0.4, 1.0).tolist() == [False, True, True]


def test_a_cloud_of_the_wide_slot_shows_its_floor():
    points, normals = floor_and_top()
    cloud = np.vstack([block_cloud(slotted_block(0.8 + 1e-4)), points])
    assert reachable_on_cloud(cloud, points, normals, 0.4, 1.0).all()


def test_a_prepared_mesh_answers_like_the_function():
    mesh = slotted_block(0.6)
    rng = np.random.default_rng(3)
    points, faces = trimesh.sample.sample_surface(mesh, 300, seed=3)
    normals = -mesh.face_normals[faces]
    radius = rng.uniform(0.05, 0.5)
    expected = reachable_on_mesh(mesh, points, normals, radius, 0.7)
    assert np.array_equal(MeshReach(mesh).reachable(points, normals, radius, 0.7), expected)
    assert 0 < expected.sum() < len(expected)


def test_segment_triangle_distances_match_a_dense_search():
    rng = np.random.default_rng(7)
    k = 200
    triangles = rng.normal(size=(k, 3, 3))
    s0 = rng.normal(size=(k, 3)) * 1.5
    s1 = s0 + rng.normal(size=(k, 3)) * rng.choice([0.0, 0.3, 2.0], size=(k, 1))
    exact = segment_triangle_distances(s0, s1, triangles)
    # dense points of each segment and triangle: their least distance is an upper bound within the grid step
    u = np.linspace(0, 1, 41)
    i, j = np.meshgrid(np.arange(41), np.arange(41), indexing="ij")
    keep = i + j <= 40
    bary = np.column_stack((1 - (i[keep] + j[keep]) / 40, i[keep] / 40, j[keep] / 40))
    for row in range(k):
        seg = s0[row] + u[:, None] * (s1[row] - s0[row])
        tri = bary @ triangles[row]
        dense = np.linalg.norm(seg[:, None, :] - tri[None, :, :], axis=2).min()
        step = np.linalg.norm(s1[row] - s0[row]) / 40 + np.ptp(triangles[row], axis=0).max() / 20
        assert exact[row] <= dense + 1e-12
        assert dense - exact[row] <= step


def test_a_segment_through_a_triangle_is_at_distance_zero():
    triangle = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    through = segment_triangle_distances(np.array([[0.2, 0.2, -1]]), np.array([[0.2, 0.2, 1]]), triangle)
    past = segment_triangle_distances(np.array([[0.8, 0.8, -1]]), np.array([[0.8, 0.8, 1]]), triangle)
    assert through[0] == 0.0 and past[0] == pytest.approx(np.sqrt(0.18))


@pytest.mark.parametrize(("radius", "length"), [(0.0, 1.0), (-1.0, 1.0), (np.nan, 1.0), (1.0, -0.5)])
def test_a_bad_radius_or_length_is_refused(radius, length):
    points, normals = floor_and_top()
    with pytest.raises(InvalidInputError):
        reachable_on_mesh(slotted_block(0.6), points, normals, radius, length)


@pytest.mark.parametrize("name", ["l_prism.stl", "stepped_cross.stl", "star_prism.stl"])
def test_the_candidate_search_misses_no_triangle(name):
    """Against every contact's distance to every triangle: the KD-tree search only saves work."""
    from graspscan.surface.mesh import load_mesh
    from graspscan.surface.reach import reach_tolerance
    from tests.common import MESHES

    mesh = load_mesh(MESHES / name)
    points, faces = trimesh.sample.sample_surface(mesh, 80, seed=1)
    normals = -mesh.face_normals[faces]
    triangles = np.asarray(mesh.triangles)
    diagonal = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    for radius, length in ((0.02 * diagonal, 0.0), (0.08 * diagonal, 0.3 * diagonal), (0.2 * diagonal, 0.1 * diagonal)):
        s0 = points - radius * normals
        s1 = s0 - length * normals
        pairs = len(points) * len(triangles)
        every = segment_triangle_distances(
            np.repeat(s0, len(triangles), axis=0), np.repeat(s1, len(triangles), axis=0),
            np.broadcast_to(triangles, (len(points), *triangles.shape)).reshape(pairs, 3, 3),
        ).reshape(len(points), len(triangles)).min(axis=1)
        expected = every >= radius - reach_tolerance(radius, diagonal)
        assert np.array_equal(MeshReach(mesh).reachable(points, normals, radius, length), expected)


def test_smooth_normals_rest_the_fingertip_on_the_contacts_face():
    """Interpolated normals tilt from their face; the sphere still rests on the face, as with face normals."""
    from graspscan.surface.mesh import load_mesh
    from graspscan.surface.sampling import sample_contacts
    from tests.common import MESHES

    mesh = load_mesh(MESHES / "torus.stl")
    face = sample_contacts(mesh, 200, rng=4, normals="face")
    smooth = sample_contacts(mesh, 200, rng=4, normals="smooth")
    assert np.array_equal(face.points, smooth.points) and not np.allclose(face.normals, smooth.normals, atol=1e-3)
    diagonal = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    prepared = MeshReach(mesh)
    expected = prepared.reachable(face.points, face.normals, 0.02 * diagonal, 0.05 * diagonal)
    assert expected.mean() > 0.9  # the torus's hole is out of reach only near its inner rim
    assert np.array_equal(prepared.reachable(smooth.points, smooth.normals, 0.02 * diagonal, 0.05 * diagonal), expected)
    assert np.allclose(prepared.resting_normals(smooth.points, smooth.normals), face.normals, atol=1e-6)


def test_a_contact_off_the_surface_keeps_its_normal():
    mesh = slotted_block(1.0)
    off = np.array([(0.5, 2.5, 1.0)])  # half a unit above the top face
    tilted = np.array([(0.6, -0.8, 0.0)])
    assert np.allclose(MeshReach(mesh).resting_normals(off, tilted), tilted)


def test_the_touch_tolerance_is_where_a_wall_starts_to_count():
    """Walls cutting into the sphere by half the tolerance are ignored, by twice the tolerance they are not."""
    from graspscan.surface.reach import reach_tolerance

    points, normals = floor_and_top()
    radius = 0.4
    tol = reach_tolerance(radius, float(np.linalg.norm([4.0, 2.0, 2.0])))
    shallow = slotted_block(2 * radius - tol)  # each wall tol / 2 into the sphere
    deep = slotted_block(2 * radius - 4 * tol)  # each wall 2 tol into it
    assert reachable_on_mesh(shallow, points, normals, radius, 0.0).tolist() == [True, True, True]
    assert reachable_on_mesh(deep, points, normals, radius, 0.0).tolist() == [False, True, True]


def test_an_approach_far_past_the_object_answers_as_one_across_it():
    """The path past the object's diagonal meets nothing: a huge approach is refused nowhere and costs no more."""
    block = slotted_block(1.2)
    points, normals = floor_and_top()
    diagonal = float(np.linalg.norm(np.ptp(block.vertices, axis=0)))
    across = reachable_on_mesh(block, points, normals, 0.4, diagonal)
    assert reachable_on_mesh(block, points, normals, 0.4, 1e300).tolist() == across.tolist()
    cloud = block_cloud(block, 5_000)
    assert (reachable_on_cloud(cloud, points, normals, 0.4, 1e300)
            == reachable_on_cloud(cloud, points, normals, 0.4, diagonal)).all()
