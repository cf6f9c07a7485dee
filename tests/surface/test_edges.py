"""Contacts clear of sharp edges, the automatic sampler, and length options, on shapes with known answers."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspscan.errors import InvalidInputError, OptionConflictError, OptionNotApplicableError
from graspscan.record import SamplingOptions
from graspscan.surface.admissible import Admissibility, Rejections
from graspscan.surface.edges import object_size, sharp_edges
from graspscan.surface.mesh import clean_mesh
from graspscan.surface.objects import SamplingReport, sample_object
from graspscan.surface.sampling import auto_sampler, sample_contacts
from graspscan.validation import Length, parse_length
from tests.common import MESHES

EXTENTS = np.array([2.0, 1.4, 1.0])


@pytest.fixture(scope="module")
def box():
    return clean_mesh(trimesh.creation.box(extents=EXTENTS))


def box_edge_distance(points: np.ndarray) -> np.ndarray:
    """Distance from points on the box's surface to its nearest edge (the face's two in-plane margins)."""
    half = EXTENTS / 2.0
    margin = half - np.abs(points)  # 0 along the axis of the face a point lies on
    on_face = np.argmin(margin, axis=1)
    margin[np.arange(len(points)), on_face] = np.inf
    return margin.min(axis=1)


@pytest.mark.parametrize("sampler", ["facet", "area"])
def test_no_contact_within_the_clearance_of_a_box_edge_and_every_face_still_sampled(box, sampler):
    clearance = 0.2
    free = sample_contacts(box, 300, rng=1, sampler=sampler)
    assert (box_edge_distance(free.points) < clearance).sum() > 30  # without the clearance, many are near an edge
    report = SamplingReport()
    contacts = sample_object(box, SamplingOptions(n=300, seed=1, sampler=sampler, edge_clearance=clearance), report=report)
    assert len(contacts) == 300
    assert box_edge_distance(contacts.points).min() >= clearance
    sides = {tuple(normal) for normal in np.round(contacts.normals).tolist()}  # the six faces' inward normals
    assert len(sides) == 6
    assert report.rejections.counts["edge"] > 0 and report.lengths["edge_clearance"] == clearance


def test_a_percentage_is_of_the_largest_distance_between_two_vertices(box):
    report = SamplingReport()
    sample_object(box, SamplingOptions(n=20, seed=0, edge_clearance="5%"), report=report)
    assert report.size == pytest.approx(np.linalg.norm(EXTENTS))
    assert report.lengths["edge_clearance"] == pytest.approx(0.05 * np.linalg.norm(EXTENTS))


def test_a_surface_with_no_admissible_area_is_one_clear_error(box):
    with pytest.raises(InvalidInputError, match=r"could not place 10 contacts.*near an edge\), so \(almost\) none of the surface is admissible"):
        sample_object(box, SamplingOptions(n=10, seed=0, edge_clearance=0.75))  # more than half of every face's shorter side


def test_the_box_has_twelve_sharp_edges_and_a_fine_cylinder_only_its_rims():
    box = clean_mesh(trimesh.creation.box(extents=EXTENTS))
    assert len(sharp_edges(box, 20.0)) == 12  # the faces' diagonals are coplanar, never sharp
    cylinder = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=64)
    edges = sharp_edges(cylinder, 20.0)
    assert len(edges) == 2 * 64  # the two rims; the side's seams meet at 360/64 degrees
    assert np.allclose(np.abs(edges.starts[:, 2]), 1.0) and np.allclose(np.abs(edges.ends[:, 2]), 1.0)
    assert len(sharp_edges(cylinder, 2.0)) > 2 * 64  # below 5.6 degrees the seams count too


def test_the_redraw_hook_applies_any_test_and_counts_its_refusals(box):
    """A test refusing the upper half: every contact is in the lower half, the refusals counted under its key."""
    lower = Admissibility("half", "in the upper half", lambda points, normals: points[:, 2] < 0.0)
    rejections = Rejections()
    contacts = sample_contacts(box, 100, rng=2, admissible=[lower], rejections=rejections)
    assert (contacts.points[:, 2] < 0.0).all()
    assert rejections.counts["half"] > 0 and rejections.drawn == 100 + rejections.counts["half"]
    assert rejections.describe().endswith("in the upper half")


def test_no_test_gives_the_contacts_of_the_plain_sampler(box):
    assert sample_object(box, SamplingOptions(n=50, seed=3, sampler="facet")) == sample_contacts(box, 50, rng=3)


@pytest.mark.parametrize("path", sorted(MESHES.glob("*.stl")), ids=lambda p: p.stem)
def test_auto_picks_the_facet_sampler_on_every_bundled_mesh_with_its_contacts(path):
    from graspscan.surface.mesh import load_mesh

    mesh = load_mesh(path)
    report = SamplingReport()
    contacts = sample_object(mesh, SamplingOptions(n=30, seed=5, sampler="auto"), report=report)
    assert report.sampler == "facet" and report.facet_spread <= 100.0
    assert contacts == sample_object(mesh, SamplingOptions(n=30, seed=5, sampler="facet"))


def test_auto_picks_the_area_sampler_on_a_uv_sphere_with_its_contacts():
    """A UV sphere's pole triangles are tiny beside its equator's quads: facet areas differ over 100-fold."""
    sphere = trimesh.creation.uv_sphere(radius=1.0, count=[200, 16])
    choice, spread = auto_sampler(sphere)
    assert choice == "area" and spread > 100.0
    report = SamplingReport()
    contacts = sample_object(sphere, SamplingOptions(n=30, seed=5, sampler="auto"), report=report)
    assert report.sampler == "area"
    assert contacts == sample_object(sphere, SamplingOptions(n=30, seed=5, sampler="area"))


def test_lengths_parse_units_and_percentages():
    assert parse_length("0.5", "--x") == Length(0.5) and parse_length("2%", "--x") == Length(2.0, percent=True)
    assert parse_length(" 1.5 % ".replace(" %", "%"), "--x").resolve(10.0) == pytest.approx(0.15)
    assert str(Length(2.0, percent=True)) == "2%" and parse_length(None, "--x") is None
    for bad in ("-1", "abc", "1%%", "nan", "inf%"):
        with pytest.raises(InvalidInputError, match="--x"):
            parse_length(bad, "--x")


def test_object_size_is_the_farthest_pair_of_points():
    points = np.random.default_rng(0).normal(size=(500, 3))
    brute = np.sqrt(((points[:, None] - points[None]) ** 2).sum(axis=2)).max()
    assert object_size(points) == pytest.approx(brute)
    flat = points.copy()
    flat[:, 2] = 0.0
    assert object_size(flat) == pytest.approx(np.sqrt(((flat[:, None] - flat[None]) ** 2).sum(axis=2)).max())


def test_edge_options_refused_where_they_do_not_apply(box):
    with pytest.raises(OptionConflictError, match="--edge-angle"):
        sample_object(box, SamplingOptions(n=10, seed=0, edge_angle=30.0))
    with pytest.raises(OptionConflictError, match="--finger-radius"):
        sample_object(box, SamplingOptions(n=10, seed=0, approach_length=0.1))
    with pytest.raises(InvalidInputError, match="--finger-radius must be a finite length > 0"):
        sample_object(box, SamplingOptions(n=10, seed=0, finger_radius="0"))


def test_a_cloud_refuses_the_edge_clearance_and_names_its_planarity_filter(box):
    from graspscan.surface.cloud import Cloud, prepare_cloud

    points = trimesh.sample.sample_surface(box, 2000, seed=0)[0]
    cloud = prepare_cloud(Cloud(points), "estimate", 16)
    with pytest.raises(OptionNotApplicableError, match="--min-planarity"):
        sample_object(cloud, SamplingOptions(n=10, seed=0, edge_clearance="1%"))
    report = SamplingReport()
    sample_object(cloud, SamplingOptions(n=10, seed=0), report=report)
    assert report.sampler == "fps" and 10 <= report.candidates < len(points)
    assert report.min_planarity is not None
