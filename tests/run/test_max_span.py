"""``enumerate --max-span D``: the grasps whose fingertip centres are farther apart than D are skipped, and counted.

The oracle is brute force over all C(n, 4) grasps of a small run: the six
distances between the fingertip centres p - R n of each grasp, computed here
with ``np.linalg.norm`` from the contacts file. A grasp is skipped for its
span exactly when its fingertips do not overlap (every centre distance >= 2R)
and its largest distance exceeds D; the run's force-closure rows are the
rows of the same run without the bound whose span is at most D; the counts
add up (grasps = every rejection + the exact checks) in the metadata, in
``info``, and ``check``, ``verify`` and ``info`` refuse a file whose
rejected_span is forged.
"""

from __future__ import annotations

import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.codes import Reason
from graspscan.io.contacts_file import read_contacts
from graspscan.io.paths import contacts_path_for
from graspscan.ranks import combinations_from_ranks, grasp_count
from tests.common import BOX, invoke, one_error_line

N, SEED, RADIUS = 14, 3, 0.05
# the box is 2 x 1.4 x 1: each bound skips some force-closure grasps and keeps others (the centres are R out)
SPAN, SPAN_NO_RADIUS = 2.2, 1.6


def metadata_of(path: Path) -> dict:
    return json.loads(pq.ParquetFile(path).metadata.metadata[b"graspscan"])


def ids_of(path: Path) -> np.ndarray:
    table = pq.read_table(path)
    return np.stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1)


def brute_force(contacts_path: Path, radius: float | None, span: float):
    """(every grasp (C(n, 4), 4) in rank order, overlapping (bool), too wide (bool), span (float)), by a loop over pairs."""
    contacts = read_contacts(contacts_path)
    n = len(contacts)
    grasps = combinations_from_ranks(np.arange(grasp_count(n)), n)
    centres = contacts.points - (0.0 if radius is None else radius) * contacts.normals
    distances = np.stack([np.linalg.norm(centres[grasps[:, a]] - centres[grasps[:, b]], axis=1)
                          for a, b in itertools.combinations(range(4), 2)], axis=1)
    overlapping = (distances < 2 * radius).any(axis=1) if radius is not None else np.zeros(len(grasps), bool)
    widest = distances.max(axis=1)
    return grasps, overlapping, ~overlapping & (widest > span), widest


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """The same box contacts (n = 14) with and without the bound, with and without a radius, and a labelled run."""
    folder = tmp_path_factory.mktemp("span")
    shutil.copy(BOX, folder / "box.stl")
    cases = {
        "plain": ["--finger-radius", RADIUS],
        "span": ["--finger-radius", RADIUS, "--max-span", SPAN],
        "span_no_radius": ["--max-span", SPAN_NO_RADIUS],
        "no_radius": [],
        "labelled": ["--finger-radius", RADIUS, "--max-span", SPAN, "--all-grasps"],
    }
    made = {}
    for name, extra in cases.items():
        out = folder / f"{name}.parquet"
        result = invoke("enumerate", folder / "box.stl", "-n", N, "--seed", SEED, "--certificates", "-o", out, "-q",
                        "--workers", 1, *extra)
        assert result.exit_code == 0, result.output
        made[name] = out
    return made


@pytest.mark.parametrize("with_span, without, radius, span", [("span", "plain", RADIUS, SPAN),
                                                               ("span_no_radius", "no_radius", None, SPAN_NO_RADIUS)])
def test_the_bound_skips_exactly_the_grasps_wider_than_it(runs, with_span, without, radius, span):
    """Brute force over the C(14, 4) grasps: rejected_span is the count of wider grasps; the rows are the others' rows."""
    grasps, overlapping, too_wide, widest = brute_force(contacts_path_for(runs[with_span]), radius, span)
    assert 0 < too_wide.sum() < (~overlapping).sum()  # the bound skips some grasps and keeps others
    counts = metadata_of(runs[with_span])["counts"]
    assert counts["rejected_span"] == int(too_wide.sum())
    assert counts["rejected_fingers"] == int(overlapping.sum())
    assert metadata_of(runs[with_span])["max_span"] == span
    before = ids_of(runs[without])  # the run without the bound: same contacts, every force-closure grasp
    rank_of = {tuple(g): r for r, g in enumerate(grasps.tolist())}
    kept = np.array([not too_wide[rank_of[tuple(row)]] for row in before.tolist()], dtype=bool)
    assert 0 < kept.sum() < len(before)  # the bound removes some force-closure rows and keeps others
    np.testing.assert_array_equal(ids_of(runs[with_span]), before[kept])


def test_a_labelled_run_labels_the_wide_grasps_and_never_tests_them(runs):
    _, overlapping, too_wide, _ = brute_force(contacts_path_for(runs["labelled"]), RADIUS, SPAN)
    table = pq.read_table(runs["labelled"])
    reasons, verdicts = table.column("reason").to_numpy(), table.column("verdict").to_numpy()
    np.testing.assert_array_equal(reasons == Reason.SPAN, too_wide)
    np.testing.assert_array_equal(reasons == Reason.FINGERS, overlapping)
    assert (verdicts[too_wide] == -1).all()  # never reached the exact stage
    assert metadata_of(runs["labelled"])["counts"]["rejected_span"] == int(too_wide.sum())


@pytest.mark.parametrize("name", ["span", "span_no_radius", "labelled", "plain"])
def test_the_counts_add_up_in_the_metadata_and_info(runs, name):
    counts = metadata_of(runs[name])["counts"]
    rejections = ("rejected_fingers", "rejected_span", "rejected_force", "rejected_torque")
    assert counts["grasps"] == grasp_count(N) == sum(counts.get(r, 0) for r in rejections) + counts["exact_checks"]
    assert ("rejected_span" in counts) == (name != "plain")  # a run without the bound writes the counts it always did
    shown = invoke("info", runs[name])
    assert shown.exit_code == 0, shown.output
    lines = [line for line in shown.output.splitlines() if "count: rejected_span" in line]
    if name != "plain":
        assert len(lines) == 1 and f" {counts['rejected_span']:,} " in lines[0], shown.output
    else:
        assert lines == []
    assert invoke("verify", runs[name]).exit_code == 0


def forge(source: Path, folder: Path, **counts) -> Path:
    """``source``'s rows and metadata, with counts changed (its contacts file copied beside it)."""
    metadata = metadata_of(source)
    metadata["counts"].update(counts)
    path = folder / "forged.parquet"
    pq.write_table(pq.read_table(source).replace_schema_metadata({b"graspscan": json.dumps(metadata)}), path)
    shutil.copy(contacts_path_for(source), contacts_path_for(path))
    return path


@pytest.mark.parametrize("source, change, words", [
    ("plain", lambda c: {"rejected_span": 5, "rejected_force": c["rejected_force"] - 5},
     ["counts.rejected_span is 5 but the run records no max_span"]),
    ("span", lambda c: {"rejected_span": c["rejected_span"] + 1},
     ["but rejected_fingers + rejected_span + rejected_force + rejected_torque + exact_checks is"]),
    ("span", lambda c: {"rejected_span": -1}, ["counts.rejected_span must be an integer >= 0"]),
])
def test_a_forged_rejected_span_is_refused_by_every_reader(runs, tmp_path, source, change, words):
    forged = forge(runs[source], tmp_path, **change(metadata_of(runs[source])["counts"]))
    for args in (["info", forged], ["verify", forged], ["check", forged, "--best", 0],
                 ["export", forged, "--format", "npz", "-o", tmp_path / "e.npz"]):
        one_error_line(invoke(*args), "forged.parquet", *words)
    assert not (tmp_path / "e.npz").exists()


def test_check_says_when_the_run_skips_a_grasp_for_its_span(runs):
    grasps, _, too_wide, widest = brute_force(contacts_path_for(runs["span"]), RADIUS, SPAN)
    wide, narrow = grasps[np.flatnonzero(too_wide)[0]], grasps[np.flatnonzero(~too_wide)[0]]
    said = invoke("check", runs["span"], *wide)
    assert said.exit_code == 0
    assert f"the run skips this grasp (rejected_span): its fingertips span more than --max-span ({SPAN:g})" in said.output
    assert "rejected_span" not in invoke("check", runs["span"], *narrow).output


@pytest.mark.parametrize("value, words", [
    ("-1", ["--max-span must be a finite length > 0, got '-1'"]),
    ("0", ["--max-span must be a finite length > 0, got '0'"]),
    ("nan", ["--max-span must be a finite length > 0"]),
    ("wide", ["--max-span takes a length (D, or D% of the object's size), got 'wide'"]),
    ("500", ["--max-span 500 is at least 100 times the object's largest extent, 2"]),
    ("0.09", ["--max-span 0.09 is less than twice --finger-radius (0.1)"]),
])
def test_a_bad_bound_is_one_line(tmp_path, value, words):
    out = tmp_path / "bad.parquet"
    one_error_line(invoke("enumerate", BOX, "-n", 8, "--finger-radius", RADIUS, "--max-span", value, "-o", out, "-q"), *words)
    assert list(tmp_path.iterdir()) == []


def test_a_contacts_file_takes_the_bound_in_its_units_only(runs, tmp_path):
    contacts = contacts_path_for(runs["plain"])
    refused = invoke("enumerate", "--contacts", contacts, "--max-span", "50%", "-o", tmp_path / "a.parquet")
    assert refused.exit_code == 2 and refused.output.strip().splitlines() == [  # a usage error, as --finger-radius 3%
        "error: --max-span 50% is a share of the object's size; with --contacts give it in the contacts' units"]
    out = tmp_path / "b.parquet"
    result = invoke("enumerate", "--contacts", contacts, "--finger-radius", RADIUS, "--max-span", SPAN, "-o", out, "-q",
                    "--workers", 1, "--certificates")
    assert result.exit_code == 0, result.output
    np.testing.assert_array_equal(ids_of(out), ids_of(runs["span"]))
    assert metadata_of(out)["counts"] == metadata_of(runs["span"])["counts"]


def test_a_share_of_the_size_is_resolved_and_recorded_in_the_objects_units(runs, tmp_path):
    size = metadata_of(runs["span"]).get("object_size")
    out = tmp_path / "share.parquet"
    result = invoke("enumerate", BOX, "-n", N, "--seed", SEED, "--finger-radius", RADIUS, "--max-span", "80%", "-o", out,
                    "-q", "--workers", 1)
    assert result.exit_code == 0, result.output
    recorded = metadata_of(out)
    assert recorded["max_span"] == pytest.approx(0.8 * recorded["object_size"], rel=1e-15) and size == recorded["object_size"]
    _, _, too_wide, _ = brute_force(contacts_path_for(out), RADIUS, recorded["max_span"])
    assert recorded["counts"]["rejected_span"] == int(too_wide.sum()) > 0


def test_a_dataset_records_rejected_span_per_object_and_the_counts_add_up(tmp_path):
    out = tmp_path / "dataset"
    result = invoke("enumerate", BOX, BOX.with_name("l_prism.stl"), "-n", 10, "--max-span", "70%", "-o", f"{out}/",
                    "-q", "--workers", 1)
    assert result.exit_code == 0, result.output
    rows = pq.read_table(out / "_objects.parquet").to_pylist()
    assert len(rows) == 2 and all(row["rejected_span"] > 0 for row in rows)
    for row in rows:
        rejected = row["rejected_fingers"] + row["rejected_span"] + row["rejected_force"] + row["rejected_torque"]
        assert row["grasps"] == rejected + row["exact_checks"]
        part = out / f"object={row['name']}" / "part-00000.parquet"
        assert metadata_of(part)["counts"]["rejected_span"] == row["rejected_span"]
    plain = tmp_path / "plain"
    assert invoke("enumerate", BOX, "-n", 10, "-o", f"{plain}/", "-q", "--workers", 1).exit_code == 0
    assert "rejected_span" not in pq.read_schema(plain / "_objects.parquet").names  # the table it always had


def test_a_run_resumes_only_under_the_same_bound(tmp_path):
    out = tmp_path / "r.parquet"
    base = ["enumerate", BOX, "-n", 16, "--seed", 2, "--chunk-size", 300, "--checkpoint-interval", 0, "--workers", 1,
            "-q", "-o", out]
    reference = tmp_path / "reference.parquet"
    assert invoke(*base[:-1], reference, "--max-span", "2.1").exit_code == 0
    from graspscan.record import run_record
    from graspscan.run.driver import run_enumerate
    from tests.common import interrupt_after

    record = run_record(mesh=BOX, n=16, seed=2, chunk_size=300, checkpoint_interval_s=0, workers=1, output=out,
                        max_span="2.1")
    with pytest.raises(KeyboardInterrupt):
        run_enumerate(record, on_chunk=interrupt_after(2))
    refused = invoke(*base, "--max-span", "2.2", "--resume")
    assert refused.exit_code == 1 and "max_span" in refused.output, refused.output
    resumed = invoke(*base, "--max-span", "2.1", "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert metadata_of(out)["resumed_grasps"] > 0
    assert pq.read_table(out).equals(pq.read_table(reference))
    assert metadata_of(out)["counts"] == metadata_of(reference)["counts"]
