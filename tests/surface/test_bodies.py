"""Meshes of several overlapping bodies: contacts only on the outer surface, the hidden area reported."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from graspscan.surface.bodies import Bodies, winding_numbers
from graspscan.surface.mesh import MeshWarning, clean_mesh
from graspscan.surface.topology import closed_shell_labels
from graspscan.surface.sampling import sample_contacts

SHIFT = np.array([0.5, 0.3, 0.2])  # the second unit box, moved: they share the block [0, .5] x [-.2, .5] x [-.3, .5]
# each box has 0.7 * 0.8 + 0.5 * 0.8 + 0.5 * 0.7 = 1.31 of its area inside the other, of 6
HIDDEN_FRACTION = 2 * 1.31 / 12


def two_boxes(shift=SHIFT) -> trimesh.Trimesh:
    a = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    b = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    b.apply_translation(shift)
    return trimesh.util.concatenate([a, b])


def strictly_inside_box(points: np.ndarray, centre, margin: float = 1e-9) -> np.ndarray:
    return (np.abs(points - np.asarray(centre)) < 0.5 - margin).all(axis=1)


def test_winding_numbers_are_one_inside_a_box_and_zero_outside():
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    rng = np.random.default_rng(0)
    points = rng.uniform(-2.0, 2.0, size=(500, 3))
    inside = (np.abs(points) < [0.5, 1.0, 1.5]).all(axis=1)
    winding = winding_numbers(points, box.triangles)
    assert np.allclose(winding[inside], 1.0) and np.allclose(winding[~inside], 0.0, atol=1e-9)


@pytest.mark.parametrize("sampler", ["facet", "area"])
def test_no_contact_on_two_overlapping_boxes_lies_inside_the_other_box(sampler):
    """Regression: a multi-body mesh gave contacts inside the other bodies, where no finger reaches."""
    with pytest.warns(MeshWarning, match=r"2 overlapping bodies: about 22% of its surface area") as caught:
        mesh = clean_mesh(two_boxes(), name="two boxes")
    assert len(caught) == 1 and "\n" not in str(caught[0].message)
    contacts = sample_contacts(mesh, 600, rng=3, sampler=sampler)
    in_a, in_b = strictly_inside_box(contacts.points, 0.0), strictly_inside_box(contacts.points, SHIFT)
    assert not in_a.any() and not in_b.any()
    # and every contact is on one of the boxes' surfaces, its normal the face's
    on_a = np.isclose(np.abs(contacts.points).max(axis=1), 0.5)
    on_b = np.isclose(np.abs(contacts.points - SHIFT).max(axis=1), 0.5)
    assert (on_a | on_b).all()
    # the outer surface of the union has area 12 - 2.62; the facet sampler gives each of
    # the 12 sides the same chance, the area sampler the union's area: contacts reach both boxes
    assert on_a.sum() > 100 and on_b.sum() > 100


def test_the_hidden_area_of_two_overlapping_boxes_is_reported():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        mesh = clean_mesh(two_boxes())
    report = mesh.metadata["graspscan"]
    assert report["bodies"] == 2
    assert report["hidden_area_fraction"] == pytest.approx(HIDDEN_FRACTION, abs=0.01)
    assert report["faces_partly_hidden"] > 0


def test_boxes_touching_face_to_face_hide_the_touching_part():
    """The outward step settles points on another body's surface: the touching parts are covered."""
    shift = np.array([1.0, 0.25, 0.0])
    mesh = two_boxes(shift)
    bodies = Bodies.from_arrays(mesh.vertices, mesh.faces, closed_shell_labels(mesh.faces))
    assert bodies.hidden_surface()["area_fraction"] == pytest.approx(2 * 0.75 / 12, abs=0.01)
    touching = np.array([[0.5, 0.2, 0.1], [0.5, -0.4, 0.1]])  # on box a's +x side: in b's contact patch, and not
    faces = [int(np.argmin(np.abs(mesh.triangles_center - [0.5, y, z]).sum(axis=1) + 1e3 * ~np.isclose(mesh.face_normals[:, 0], 1.0))) for _, y, z in touching]
    assert bodies.covered(touching, faces).tolist() == [True, False]


def test_separate_bodies_warn_nothing_and_sample_as_before():
    boxes = two_boxes(np.array([3.0, 0.0, 0.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mesh = clean_mesh(boxes)
    assert mesh.metadata["graspscan"]["bodies"] == 2 and mesh.metadata["graspscan"]["hidden_area_fraction"] == 0.0
    contacts = sample_contacts(mesh, 200, rng=1, sampler="area")
    rng = np.random.default_rng(1)  # the area sampler's own draws, with no redraws
    cumulative = np.cumsum(np.asarray(mesh.area_faces))
    faces = np.clip(np.searchsorted(cumulative, rng.random(200) * cumulative[-1], side="right"), 0, len(mesh.faces) - 1)
    assert np.array_equal(contacts.faces, faces)
