"""Sampling only reachable contacts (``--finger-radius``), end to end, on a block with a slot.

The block is 4 wide (x), 2 high (y) and 2 deep (z), with a slot of width w cut
from its top face (y = 2) down to y = 1, centred on x = 2, through the whole
depth. A fingertip sphere of radius R fits in the slot only when w > 2R; then
the middle of its floor, x in [2 - w/2 + R, 2 + w/2 - R], is reachable.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from graspscan.record import SamplingOptions
from graspscan.surface.cloud import Cloud, prepare_cloud
from graspscan.surface.objects import SamplingReport, sample_object
from tests.common import slotted_block

RADIUS = 0.4
EPS = 1e-9


def in_slot(points: np.ndarray, width: float) -> np.ndarray:
    """On the slot's floor or walls."""
    a, b = 2 - width / 2, 2 + width / 2
    x, y = points[:, 0], points[:, 1]
    return (x > a - EPS) & (x < b + EPS) & (y > 1 - EPS) & (y < 2 - EPS)


def on_floor(points: np.ndarray, width: float) -> np.ndarray:
    a, b = 2 - width / 2, 2 + width / 2
    return (np.abs(points[:, 1] - 1.0) < EPS) & (points[:, 0] > a + EPS) & (points[:, 0] < b - EPS)


def block_cloud(width: float, count: int = 8000):
    """Points uniform on the block's surface, with planarity estimated and the faces' true inward normals.

    The true normals keep the test about reach alone, whatever the normal
    estimator makes of a slot's two close walls.
    """
    mesh = slotted_block(width)
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=1)
    cloud = prepare_cloud(Cloud(points), "estimate", 16)
    return dataclasses.replace(cloud, normals=-np.asarray(mesh.face_normals)[faces], normals_source="given")


@pytest.mark.parametrize("sampler", ["facet", "area"])
def test_a_slot_narrower_than_the_fingertip_gets_no_contact(sampler):
    block = slotted_block(0.6)
    free = sample_object(block, SamplingOptions(n=200, seed=0, sampler=sampler))
    assert in_slot(free.points, 0.6).sum() > 5
    report = SamplingReport()
    contacts = sample_object(block, SamplingOptions(n=200, seed=0, sampler=sampler, finger_radius=RADIUS), report=report)
    assert len(contacts) == 200 and not in_slot(contacts.points, 0.6).any()
    assert report.rejections.counts["reach"] > 0 and report.lengths["finger_radius"] == RADIUS


def test_the_floor_of_a_slot_wider_than_the_fingertip_is_reachable_in_its_middle():
    width = 1.2  # 2R + 0.4
    contacts = sample_object(slotted_block(width), SamplingOptions(n=300, seed=0, sampler="facet", finger_radius=RADIUS))
    floor = contacts.points[on_floor(contacts.points, width)]
    assert len(floor) > 0
    margin = floor[:, 0] - (2 - width / 2)
    assert (margin >= RADIUS - 1e-6).all() and (margin <= width - RADIUS + 1e-6).all()


def test_an_approach_length_keeps_contacts_under_an_overhang_out():
    """The slot walls of a wide slot: the sphere fits beside them, but an approach along the normal crosses the far wall."""
    width = 1.2
    block = slotted_block(width)
    walls = lambda c: in_slot(c.points, width) & ~on_floor(c.points, width)  # noqa: E731
    short = sample_object(block, SamplingOptions(n=300, seed=0, sampler="facet", finger_radius=RADIUS))
    long = sample_object(block, SamplingOptions(n=300, seed=0, sampler="facet", finger_radius=RADIUS, approach_length=1.5))  # under half the block's 4: longer is refused
    assert walls(short).sum() > 0 and walls(long).sum() == 0


def test_a_cloud_of_the_narrow_slot_block_gets_no_contact_in_the_slot():
    cloud = block_cloud(0.6)
    free = sample_object(cloud, SamplingOptions(n=150, seed=0))
    assert in_slot(free.points, 0.6).sum() > 3
    report = SamplingReport()
    contacts = sample_object(cloud, SamplingOptions(n=150, seed=0, finger_radius=RADIUS), report=report)
    assert len(contacts) == 150 and not in_slot(contacts.points, 0.6).any()
    assert report.rejections.counts["reach"] > 0
    uniform = sample_object(cloud, SamplingOptions(n=150, seed=0, sampler="uniform", finger_radius=RADIUS))
    assert not in_slot(uniform.points, 0.6).any()


def test_a_cloud_of_the_wide_slot_block_has_its_floor_reachable():
    width = 1.2
    contacts = sample_object(block_cloud(width), SamplingOptions(n=300, seed=0, sampler="uniform", finger_radius=RADIUS))
    floor = contacts.points[np.abs(contacts.points[:, 1] - 1.0) < 1e-9]
    floor = floor[(floor[:, 0] > 2 - width / 2) & (floor[:, 0] < 2 + width / 2)]
    assert len(floor) > 0
    assert (np.abs(floor[:, 0] - 2.0) <= width / 2 - RADIUS + 1e-6).all()


@pytest.mark.parametrize("radius", [1e300, "1e9%", 2.0, "45%"])
def test_a_fingertip_of_half_the_objects_largest_extent_or_more_is_one_error(radius):
    """Regression: a fingertip larger than the object left 0 grasps, exit 0. The block is 4 x 2 x 2 (size 4.9)."""
    from graspscan.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match=r"at least half the object's largest extent, 4 \(its bounding box is 4 x 2 x 2\)"):
        sample_object(slotted_block(1.2), SamplingOptions(n=10, seed=0, finger_radius=radius))
    with pytest.raises(InvalidInputError, match="at least half the object's largest extent"):
        sample_object(block_cloud(1.2, 500), SamplingOptions(n=10, seed=0, finger_radius=radius))


@pytest.mark.parametrize("width", [0.3, 0.6, 1.2])
def test_the_walls_of_a_slot_get_inward_normals_on_a_cloud(width):
    """Both walls of a slot face each other: a ray out of one crosses the other and leaves the block (two crossings).

    Counting only whether a ray meets the cloud, both rays from a wall meet it,
    and the centroid test (the centre lies across the slot) turned the walls
    outward: estimated normals pointed the wrong way and the true normals were
    refused as inconsistent.
    """
    mesh = slotted_block(width)
    points, faces = trimesh.sample.sample_surface(mesh, 8000, seed=1)
    true = -np.asarray(mesh.face_normals)[faces]
    walls = in_slot(points, width) & (np.abs(points[:, 1] - 1.0) > 1e-9)
    estimated = prepare_cloud(Cloud(points), "estimate", 16)
    agree = np.einsum("ij,ij->i", estimated.normals, true)
    assert (agree[walls] > 0).mean() > 0.99 and (agree > 0).mean() > 0.99
    given = prepare_cloud(Cloud(points, true), "given", 16)
    assert np.array_equal(given.normals, true)
