"""The one consistency check of a grasps file (``io.metadata.check_run_consistency``), and what it lets through.

Every kind of file graspscan writes agrees with itself (labelled, ranked,
quality and exported files have their own relations between rows and
counts); a checkpoint segment whose counts contradict its rows is not resumed
from.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from graspscan.constants import DEFAULT_MU
from graspscan.errors import CheckpointWarning, printable
from graspscan.io.metadata import counts_problem, run_consistency_problem
from graspscan.io.readers import GraspFile, grasp_columns_problem, rank_order_problem
from graspscan.io.schema import grasp_schema
from graspscan.run.checkpoint import SEGMENT_METADATA_KEY
from graspscan.record import run_record
from graspscan.run.driver import run_enumerate
from tests.common import BOX, invoke

COUNTS = {"grasps": 70, "rejected_force": 10, "rejected_torque": 20, "exact_checks": 40, "force_closure": 30, "undecided": 2}


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict[str, Path]:
    """One file of each kind graspscan writes, from 12 box contacts."""
    folder = tmp_path_factory.mktemp("kinds")
    runs = {
        "plain": ["--certificates"],
        "no_margin": ["--no-margin"],
        "no_filter": ["--no-filter"],
        "ranks": ["--ranks", "100:300"],
        "all_grasps": ["--all-grasps", "--certificates"],
        "sample_rejected": ["--sample-rejected", 0.3, "--no-margin"],
        "ranked_labelled": ["--sample-rejected", 0.5, "--ranks", "50:400"],
        "none_rejected": ["--sample-rejected", 1e-300],
    }
    made = {}
    for name, extra in runs.items():
        out = folder / f"{name}.parquet"
        result = invoke("enumerate", BOX, "-n", 12, "-o", out, "-q", "--workers", 1, *extra)
        assert result.exit_code == 0, (name, result.output)
        made[name] = out
    for name, extra in (("quality_top", ["--top", 3]), ("quality_all", [])):
        out = folder / f"{name}.parquet"
        assert invoke("quality", made["plain"], "-o", out, "-q", *extra).exit_code == 0
        made[name] = out
    made["quality_of_quality"] = folder / "qq.parquet"
    assert invoke("quality", made["quality_top"], "--top", 2, "-o", made["quality_of_quality"], "-q").exit_code == 0
    made["wide"] = folder / "wide.parquet"
    assert invoke("export", made["all_grasps"], "--format", "wide", "-o", made["wide"]).exit_code == 0
    shutil.copy(folder / "all_grasps.contacts.parquet", folder / "wide.contacts.parquet")
    return made


@pytest.mark.parametrize(
    "kind",
    ["plain", "no_margin", "no_filter", "ranks", "all_grasps", "sample_rejected", "ranked_labelled", "none_rejected",
     "quality_top", "quality_all", "quality_of_quality", "wide"],
)
def test_every_kind_of_file_graspscan_writes_agrees_with_itself(written, kind):
    grasps = GraspFile(written[kind])  # raises if it does not
    assert grasps.ids(grasps.read()).shape == (grasps.metadata["rows"], 4)
    assert invoke("info", written[kind]).exit_code == 0


def test_counts_problem_knows_the_rows_of_plain_labelled_and_selected_files():
    assert counts_problem(COUNTS, 30) == ""
    assert "counts.force_closure is 30 but the file holds 31 rows" in counts_problem(COUNTS, 31)
    assert counts_problem(COUNTS, 29, subset=True) == "" and counts_problem(COUNTS, 31, subset=True) != ""
    assert counts_problem(COUNTS, 40, labelled=True, fraction=0.5) == ""  # the exact test's rows, none rejected drawn
    assert counts_problem(COUNTS, 70, labelled=True, fraction=0.5) == ""
    assert "counts give 40 to 70 labelled rows but the file holds 39 rows" in counts_problem(COUNTS, 39, labelled=True, fraction=0.5)
    assert counts_problem(COUNTS, 70, labelled=True, fraction=1.0) == "" and counts_problem(COUNTS, 69, labelled=True, fraction=1.0)
    assert counts_problem(COUNTS, 40, labelled=True, fraction=0.0) == "" and counts_problem(COUNTS, 41, labelled=True, fraction=0.0)
    assert "exact_checks is 40, fewer than force_closure + undecided (41)" in counts_problem({**COUNTS, "undecided": 11}, 30)
    assert "counts.force_closure must be an integer >= 0, got a string" in counts_problem({**COUNTS, "force_closure": "30"}, 30)


def test_run_consistency_problem_compares_the_friction_three_ways():
    metadata = {"mu": DEFAULT_MU, "friction_angle_deg": 10.0, "n": 8, "counts": COUNTS}
    assert run_consistency_problem(metadata, rows=30, contacts_rows=8, contacts_metadata={"mu": DEFAULT_MU}) == ""
    assert run_consistency_problem(metadata, rows=30, contacts_metadata={}) == ""  # contacts that sample wrote: no mu
    assert "mu 0.2 and friction_angle_deg 10.0 disagree" in run_consistency_problem({**metadata, "mu": 0.2}, rows=30)
    problem = run_consistency_problem(metadata, rows=30, contacts_metadata={"mu": 0.2})
    assert "its contacts file records mu 0.2" in problem
    problem = run_consistency_problem(metadata, rows=30, contacts_metadata={"mu": "\x1b[31m"})
    assert "\x1b" not in problem and 'records mu "\\u001b[31m"' in problem  # a string, quoted and escaped


def test_run_consistency_problem_refuses_fingertip_rejections_without_a_finger_radius():
    counts = {**COUNTS, "rejected_force": 5, "rejected_fingers": 5}
    metadata = {"mu": DEFAULT_MU, "friction_angle_deg": 10.0, "n": 8, "counts": counts, "finger_radius": 0.1}
    assert run_consistency_problem(metadata, rows=30) == ""
    problem = run_consistency_problem({**metadata, "finger_radius": None}, rows=30)
    assert "counts.rejected_fingers is 5 but the run records no finger_radius" in problem
    assert run_consistency_problem({**metadata, "counts": COUNTS, "finger_radius": None}, rows=30) == ""


def test_grasp_columns_problem_holds_the_critical_friction_columns_to_their_types():
    run = {"n": 8, "margin": True, "critical_friction": True}
    good = grasp_schema(8, critical_friction=True)
    assert grasp_columns_problem(good, run) == ""
    assert "it has no column mu_min, mu_min_bracketed" in grasp_columns_problem(grasp_schema(8), run)
    wrong = good.set(good.get_field_index("mu_min"), pa.field("mu_min", pa.string()))
    assert "column mu_min must be float" in grasp_columns_problem(wrong, run)
    assert grasp_columns_problem(grasp_schema(8), {**run, "critical_friction": False}) == ""


def test_rank_order_problem_names_the_file_rows():
    ids = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [0, 1, 2, 4]])
    assert rank_order_problem(ids[:2]) == ""
    assert rank_order_problem(ids, first_row=10) == "rows 11 and 12 are the same grasp (0, 1, 2, 4): a file holds each grasp once"
    assert "row 5 (0, 1, 2, 3) comes before row 4 (0, 1, 2, 4)" in rank_order_problem(ids[:1], previous=ids[1], first_row=5)
    assert rank_order_problem(ids[1:2], previous=ids[0], first_row=1) == ""


def test_printable_is_the_librarys_and_escapes_what_a_terminal_would_obey():
    assert printable("a\x1b[31mb\u202ec\nd\u2028") == "a\\x1b[31mb\\u202ec\\nd\\u2028"
    assert printable("box … ü.stl") == "box … ü.stl"


def test_resume_trusted_a_segment_whose_counts_contradict_its_rows(tmp_path):
    """A segment with counts.force_closure forged: --resume recomputes its chunks, and the file is the uninterrupted run's."""
    settings = dict(mu=DEFAULT_MU, mesh=BOX, n=16, seed=3, chunk_size=300, workers=1)
    reference = run_enumerate(run_record(output=tmp_path / "ref.parquet", checkpoint=False, **settings)).output
    request = run_record(output=tmp_path / "out.parquet", checkpoint_interval_s=0.0, **settings)
    seen = []

    def stop_after_two(counts):
        seen.append(1)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_enumerate(request, on_chunk=stop_after_two)
    segments = sorted((tmp_path / ".out.parquet.checkpoint").glob("chunks-*.parquet"))
    assert segments
    for segment in segments:
        parquet = pq.ParquetFile(segment)
        metadata = dict(parquet.metadata.metadata)
        record = json.loads(metadata[SEGMENT_METADATA_KEY.encode()])
        record["counts"]["force_closure"] += 1
        metadata[SEGMENT_METADATA_KEY.encode()] = json.dumps(record).encode()
        table = parquet.read()
        pq.write_table(table.replace_schema_metadata(metadata), segment)
    with pytest.warns(CheckpointWarning, match="dropped; the chunks from 0 on are computed again"):
        summary = run_enumerate(request.changed(resume=True))
    assert summary.resumed == 0
    written = json.loads(pq.ParquetFile(summary.output).metadata.metadata[b"graspscan"])["counts"]
    assert written == json.loads(pq.ParquetFile(reference).metadata.metadata[b"graspscan"])["counts"]
    assert pq.read_table(summary.output).equals(pq.read_table(reference))
