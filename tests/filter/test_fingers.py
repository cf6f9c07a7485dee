"""Fingertips that overlap are judged by the fingertip spheres: centres p - R n closer than 2R.

Judging by the contacts instead is wrong both ways: a pinch across a plate
thinner than 2R has its contacts close and its fingertips far apart, and
two contacts in a concave corner can be far apart while their fingertips
meet. These tests pin the sphere rule on both, and on two meshes with thin
walls and concave corners they hold a run with a radius to a run without it
minus exactly the grasps a direct computation of the centres finds.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.constants import DEFAULT_MU
from graspscan.filter.fingers import close_pairs
from graspscan.record.parts import fingertip_limits_of
from graspscan.run.chunk import ChunkEvaluator
from graspscan.surface.mesh import load_mesh
from graspscan.surface.sampling import sample_contacts
from tests.common import L_PRISM, invoke, slotted_block

RADIUS = 0.012  # a 12 mm fingertip, the objects in metres

#: Two fingers above and two below a 6 mm plate, 30 mm apart along x.
PINCH = "0.015 0 0.003 0 0 -1\n-0.015 0 0.003 0 0 -1\n0.015 0 -0.003 0 0 1\n-0.015 0 -0.003 0 0 1\n"
#: Contacts 0 and 1 on the two faces of a concave corner, 28.3 mm apart, their fingertip centres 11.3 mm apart.
CORNER = "0.020 0 0 0 0 -1\n0 0 0.020 -1 0 0\n0.1 0.05 0.03 0 -1 0\n0.1 -0.05 0.03 0 1 0\n"


def centres_too_close(points: np.ndarray, normals: np.ndarray, grasp, radius: float) -> bool:
    """The direct computation: two of the grasp's fingertip centres p - R n closer than 2R."""
    centres = [points[c] - radius * normals[c] for c in grasp]
    return any(np.linalg.norm(a - b) < 2 * radius for a, b in itertools.combinations(centres, 2))


def contacts_too_close(points: np.ndarray, grasp, radius: float) -> bool:
    """The contacts themselves closer than 2R (not the rule: what it must not be mistaken for)."""
    return any(np.linalg.norm(points[a] - points[b]) < 2 * radius for a, b in itertools.combinations(grasp, 2))


def run_contacts(tmp_path, text: str, *radius) -> dict:
    """``enumerate --contacts`` of the text contacts (with ``--finger-radius`` if given): its rows and counts."""
    source = tmp_path / "contacts.txt"
    source.write_text(text)
    out = tmp_path / ("with.parquet" if radius else "without.parquet")
    options = ("--finger-radius", radius[0]) if radius else ()
    result = invoke("enumerate", "--contacts", source, *options, "-o", out, "--workers", 1, "--quiet")
    assert result.exit_code == 0, result.output
    metadata = json.loads(pq.ParquetFile(out).metadata.metadata[b"graspscan"])
    return {"rows": pq.read_table(out).num_rows, "counts": metadata["counts"], "out": out}


def test_a_pinch_across_a_plate_thinner_than_two_radii_keeps_its_force_closure_row(tmp_path):
    """The contacts are 6 mm apart across the plate, the fingertip centres 30 mm: they fit."""
    without = run_contacts(tmp_path, PINCH)
    pinched = run_contacts(tmp_path, PINCH, RADIUS)
    assert without["rows"] == 1
    assert pinched["rows"] == 1 and pinched["counts"]["rejected_fingers"] == 0
    check = invoke("check", pinched["out"], 0, 1, 2, 3)
    assert check.exit_code == 0 and "overlap" not in check.output


@pytest.mark.filterwarnings("always::graspscan.errors.GraspscanWarning")  # shown by the CLI, as outside the tests
def test_fingertips_that_meet_in_a_concave_corner_are_skipped_and_check_names_them(tmp_path):
    """Contacts 0 and 1 are 28.3 mm apart, but their fingertips' centres only 11.3 mm."""
    assert run_contacts(tmp_path, CORNER)["rows"] == 1
    cornered = run_contacts(tmp_path, CORNER, RADIUS)  # its one grasp skipped: the CLI warns so
    assert cornered["rows"] == 0 and cornered["counts"]["rejected_fingers"] == 1
    check = invoke("check", cornered["out"], 0, 1, 2, 3)
    assert check.exit_code == 0, check.output
    assert "contacts 0 and 1 (centres 0.0113137 apart)" in check.output and "rejected_fingers" in check.output


def test_close_pairs_are_the_pairs_of_fingertip_centres_closer_than_two_radii():
    points = np.array([[0.015, 0, 0.003], [0.015, 0, -0.003], [0.02, 0, 0], [0, 0, 0.02]])
    normals = np.array([[0, 0, -1.0], [0, 0, 1], [0, 0, -1], [-1, 0, 0]])
    offsets, neighbours = close_pairs(points, normals, RADIUS)
    found = {(a, int(b)) for a in range(4) for b in neighbours[offsets[a]:offsets[a + 1]]}
    assert found == {(a, b) for a, b in itertools.combinations(range(4), 2) if centres_too_close(points, normals, (a, b), RADIUS)}
    assert (0, 1) not in found and (2, 3) in found  # across the plate: apart; in the corner: together


def test_fingertip_centres_exactly_two_radii_apart_fit():
    """Two fingertips pinching a sheet of no thickness from either side: centres at -R and +R, touching."""
    points = np.array([[0.0, 0, 0], [0.0, 0, 0], [5, 0, 0]])
    normals = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 0, 1]])
    offsets, neighbours = close_pairs(points, normals, 0.25)
    assert neighbours.size == 0 and offsets.tolist() == [0, 0, 0, 0]


@pytest.mark.parametrize(
    ("mesh", "radius"),
    [
        pytest.param(lambda: load_mesh(L_PRISM), 0.5, id="L prism: legs 0.8 thick, one concave corner"),
        pytest.param(lambda: slotted_block(3.2), 0.4, id="slotted block: walls 0.4 thick, two concave corners"),
    ],
)
def test_a_radius_removes_exactly_the_grasps_whose_fingertip_centres_are_closer_than_two_radii(mesh, radius):
    """The same contacts with and without a radius: the rows differ only in grasps with two centres closer than 2R."""
    contacts = sample_contacts(mesh(), 24, rng=3, sampler="area")
    points, normals = contacts.points, contacts.normals
    total = 10626  # C(24, 4)
    without = ChunkEvaluator(contacts, DEFAULT_MU)(0, total)
    radius_run = ChunkEvaluator(contacts, DEFAULT_MU, fingertips=fingertip_limits_of(finger_radius=radius))(0, total)
    rows = [tuple(map(int, row)) for row in without.combinations.tolist()]
    expected = [row for row in rows if not centres_too_close(points, normals, row, radius)]
    assert [tuple(map(int, row)) for row in radius_run.combinations.tolist()] == expected
    # the margins of the rows kept are those of the run without a radius
    kept = set(expected)
    assert np.array_equal(radius_run.margins, without.margins[[row in kept for row in rows]])
    removed = sum(centres_too_close(points, normals, grasp, radius) for grasp in itertools.combinations(range(24), 4))
    assert radius_run.counts.rejected_fingers == removed
    # both ways the contacts' own distance is the wrong rule: force-closure rows that tell them apart
    thin = [row for row in expected if contacts_too_close(points, row, radius)]
    cornered = [row for row in rows if row not in expected and not contacts_too_close(points, row, radius)]
    assert thin and cornered
