"""``enumerate --min-spacing D``: the grasps two of whose fingertip centres are closer than D are skipped, and counted.

The option is one field of the record (``SamplingOptions.min_spacing`` and
its ``LengthRule``), its typer option and its docs line: these tests hold
it to what that field promises. The oracle is brute force over all C(n, 4)
grasps of a small run: the six distances between the fingertip centres
p - R n of each grasp, from the run's contacts file. A grasp is skipped
exactly when one of them is below max(2R, D); the run's force-closure rows
are those of the run without the option whose centres are all at least D
apart; the file records the spacing (only when given), reads back into the
same record, and its readers accept its counts.
"""

from __future__ import annotations

import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.io.contacts_file import read_contacts
from graspscan.io.paths import contacts_path_for
from graspscan.ranks import combinations_from_ranks, grasp_count
from graspscan.record import record_from_metadata
from tests.common import BOX, invoke, one_error_line

N, SEED, RADIUS = 14, 3, 0.05
SPACING = 0.9  # on the 2 x 1.4 x 1 box: skips some force-closure grasps of n = 14 and keeps others


def metadata_of(path: Path) -> dict:
    return json.loads(pq.ParquetFile(path).metadata.metadata[b"graspscan"])


def ids_of(path: Path) -> set[tuple[int, ...]]:
    table = pq.read_table(path)
    return {tuple(row) for row in np.stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1).tolist()}


def closest_centres(contacts_path: Path, radius: float | None) -> dict[tuple[int, ...], float]:
    """Every grasp (in rank order) -> the least distance between two of its fingertip centres, by a loop over pairs."""
    contacts = read_contacts(contacts_path)
    grasps = combinations_from_ranks(np.arange(grasp_count(len(contacts))), len(contacts))
    centres = contacts.points - (0.0 if radius is None else radius) * contacts.normals
    distances = np.stack([np.linalg.norm(centres[grasps[:, a]] - centres[grasps[:, b]], axis=1)
                          for a, b in itertools.combinations(range(4), 2)], axis=1)
    return dict(zip(map(tuple, grasps.tolist()), distances.min(axis=1)))


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("spacing")
    shutil.copy(BOX, folder / "box.stl")
    cases = {"plain": [], "spaced": ["--min-spacing", SPACING],
             "radius": ["--finger-radius", RADIUS], "radius_spaced": ["--finger-radius", RADIUS, "--min-spacing", SPACING]}
    made = {}
    for name, extra in cases.items():
        out = folder / f"{name}.parquet"
        result = invoke("enumerate", folder / "box.stl", "-n", N, "--seed", SEED, "-o", out, "-q", "--workers", 1, *extra)
        assert result.exit_code == 0, result.output
        made[name] = out
    return made


@pytest.mark.parametrize("spaced, plain, radius", [("spaced", "plain", None), ("radius_spaced", "radius", RADIUS)])
def test_the_spacing_skips_exactly_the_grasps_with_two_centres_closer_than_it(runs, spaced, plain, radius):
    closest = closest_centres(contacts_path_for(runs[spaced]), radius)
    least = SPACING if radius is None else max(SPACING, 2 * radius)
    kept, without = ids_of(runs[spaced]), ids_of(runs[plain])
    assert kept == {grasp for grasp in without if closest[grasp] >= least}
    assert 0 < len(kept) < len(without)
    counts = metadata_of(runs[spaced])["counts"]
    assert counts["rejected_fingers"] == sum(distance < least for distance in closest.values())
    assert counts["grasps"] == (counts["rejected_fingers"] + counts.get("rejected_span", 0) + counts["rejected_force"]
                                + counts["rejected_torque"] + counts["exact_checks"])


def test_the_file_records_the_spacing_only_when_given_and_reads_back(runs):
    spaced, plain = metadata_of(runs["spaced"]), metadata_of(runs["plain"])
    assert spaced["min_spacing"] == SPACING and "min_spacing" not in plain
    assert set(spaced) - set(plain) == {"min_spacing", "object_size"}  # the size a D% would be of
    assert record_from_metadata(spaced).sampling.min_spacing.value == SPACING
    for command in (["info"], ["check", "--best", 1]):  # the readers accept rejected_fingers without a finger radius
        result = invoke(command[0], runs["spaced"], *command[1:])
        assert result.exit_code == 0, result.output


def test_a_contacts_file_run_takes_it_in_the_contacts_units(runs, tmp_path):
    contacts = contacts_path_for(runs["plain"])
    out = tmp_path / "again.parquet"
    result = invoke("enumerate", "--contacts", contacts, "--min-spacing", SPACING, "-o", out, "--workers", 1)
    assert result.exit_code == 0, result.output
    assert "with fingertips closer than --min-spacing" in result.output
    assert ids_of(out) == ids_of(runs["spaced"])
    refused = invoke("enumerate", "--contacts", contacts, "--min-spacing", "10%", "-o", tmp_path / "x.parquet")
    assert refused.exit_code == 2 and "--min-spacing 10% is a share of the object's size" in refused.output  # a usage error


@pytest.mark.parametrize("options, words", [
    (["--min-spacing", "0.06", "--finger-radius", RADIUS], "less than twice --finger-radius"),
    (["--min-spacing", "1.5"], "at least half the object's largest extent"),
    (["--min-spacing", "0"], "> 0"),
])
def test_a_spacing_that_does_nothing_or_is_in_other_units_is_refused(tmp_path, options, words):
    result = invoke("enumerate", BOX, "-n", 8, "-o", tmp_path / "r.parquet", *options)
    assert result.exit_code == 1 and words in one_error_line(result), result.output
    assert not (tmp_path / "r.parquet").exists()


def test_check_says_when_the_run_skips_a_grasp_for_its_spacing(tmp_path):
    """``check`` names every length that skips a grasp, this one included, from the length's own rule."""
    out = tmp_path / "spaced.parquet"
    assert invoke("enumerate", BOX, "-n", 12, "--min-spacing", "0.5", "-o", out, "--workers", 1, "-q").exit_code == 0
    points = read_contacts(out.with_name("spaced.contacts.parquet")).points
    closest = {ids: min(np.linalg.norm(points[a] - points[b]) for a, b in itertools.combinations(ids, 2))
               for ids in itertools.combinations(range(12), 4)}
    near = next(ids for ids, d in closest.items() if d < 0.5)
    far = next(ids for ids, d in closest.items() if d >= 0.5)
    said = invoke("check", out, *near)
    assert said.exit_code == 0
    assert "the run skips this grasp (rejected_fingers): two of its fingertips are closer than --min-spacing (0.5)" in said.output
    assert "skips" not in invoke("check", out, *far).output
