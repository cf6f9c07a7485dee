"""The run record: made once from options, written into a file's metadata and read back, and what identifies a run."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from graspscan.errors import OptionConflictError, OptionNotApplicableError, OutputError
from graspscan.io.metadata import COUNT_NAMES, read_run_metadata, run_metadata_problem
from graspscan.io.paths import checkpoint_path_for
from graspscan.record import (
    RECORDED_TYPES, Counts, RunRecord, SamplingOptions, common_record, record_from_metadata, record_identity,
    record_metadata, run_record,
)
from graspscan.run.driver import run_enumerate
from graspscan.validation import Length
from tests.common import BOX, ROOT, invoke, one_error_line

PREVIOUS = ROOT / "tests" / "data" / "previous"

#: The parts a grasps file records (where the run ran, and where it wrote, are the run's own).
RECORDED_PARTS = ("source", "friction", "work", "rows")


def recorded_parts(record: RunRecord) -> tuple:
    return tuple(getattr(record, name) for name in RECORDED_PARTS)


def applied(record: RunRecord, **sampling) -> RunRecord:
    """``record`` as a run applies it: paths absolute, the sampling's choices made."""
    source = record.source
    paths = {name: getattr(source, name).resolve() for name in ("mesh", "contacts") if getattr(source, name) is not None}
    return replace(record, source=replace(source, sampling=replace(source.sampling, **sampling), **paths))


@pytest.mark.parametrize("record", [
    applied(run_record(mesh=BOX, n=20, seed=3, finger_radius="0.05", approach_length="0.01", edge_clearance="0.02",
                       edge_angle=30.0, certificates=True), sampler="facet"),
    applied(run_record(mesh=BOX, labelled=0.25, seed=7, margin=False, exact_method="clarabel", scale=2.5, ranks=(10, 400)),
            sampler="area"),
    applied(run_record(mesh=BOX, critical_friction=True, friction_angle=20.0, use_filter=False, object_name="box"),
            sampler="facet"),
    applied(run_record(contacts=BOX.with_suffix(".contacts.parquet"), finger_radius="0.1", labelled=1.0, seed=2), n=30),
    applied(run_record(mesh=BOX), sampler="fps", normals="estimate", neighbors=16, min_planarity=0.9),
], ids=["fingertips", "labelled", "critical", "contacts file", "cloud"])
def test_a_record_written_into_metadata_reads_back_the_same(record):
    metadata = record_metadata(record)
    assert recorded_parts(record_from_metadata(metadata)) == recorded_parts(record)
    assert record_metadata(record_from_metadata(metadata)) == metadata
    assert all(RECORDED_TYPES[key] for key in metadata if key != "version")  # every key it writes has a schema entry


def test_a_length_as_a_share_of_the_object_is_resolved_before_it_is_recorded():
    with pytest.raises(ValueError, match="resolved"):
        record_metadata(run_record(mesh=BOX, finger_radius="3%"))


def test_a_file_this_version_wrote_reads_back_into_the_record_it_records(tmp_path):
    """The record read from a run's file writes the same keys and values the file holds: lengths in units, the sampler chosen."""
    out = tmp_path / "box.parquet"
    run_enumerate(run_record(output=out, mesh=BOX, n=14, seed=2, finger_radius="4%", edge_clearance="3%", workers=1))
    metadata = read_run_metadata(out)
    record = record_from_metadata(metadata, out)
    written = record_metadata(record)
    assert {key: metadata[key] for key in written} == written
    sampling = record.sampling
    assert sampling.sampler == "facet" and sampling.finger_radius == Length(metadata["finger_radius"]) and sampling.n == 14
    assert record.output.path == out


def test_a_file_of_the_previous_version_is_read():
    """A pair 0.1.0 wrote before the record: read back, verified, described."""
    grasps = PREVIOUS / "box12.parquet"
    record = record_from_metadata(read_run_metadata(grasps), grasps)
    assert record.work.certificates and record.sampling.seed == 1 and record.sampling.n == 12
    assert record.sampling.finger_radius.value == pytest.approx(0.02 * 2.638181179, rel=1e-6)  # 2% of the box's size
    assert invoke("verify", grasps).exit_code == 0
    assert invoke("info", grasps, "--json").exit_code == 0


def test_a_file_of_a_later_version_is_refused_in_one_line(tmp_path):
    metadata = {**read_run_metadata(PREVIOUS / "box12.parquet"), "version": "9.0.0"}
    with pytest.raises(OutputError, match="written by graspscan 9.0.0"):
        record_from_metadata(metadata, tmp_path / "later.parquet")


def copied_checkpoint(out: Path, version: str | None = None) -> None:
    """The checkpoint 0.1.0 left of an interrupted run, beside ``out`` (its version changed to ``version``)."""
    folder = checkpoint_path_for(out)
    shutil.copytree(PREVIOUS / "checkpoint", folder)
    if version is not None:
        manifest = json.loads((folder / "manifest.json").read_text())
        manifest["parameters"]["graspscan_version"] = version
        (folder / "manifest.json").write_text(json.dumps(manifest))


PREVIOUS_RUN = ("enumerate", BOX, "-n", 20, "--seed", 2, "--chunk-size", 200, "--finger-radius", "3%", "--certificates",
                "--workers", 1, "-q")


@pytest.mark.subprocess
def test_the_previous_versions_checkpoint_is_continued(tmp_path):
    """Its three finished chunks are taken, the rest evaluated: the same rows as a run never interrupted."""
    from graspscan import __version__

    out, reference = tmp_path / "resumed.parquet", tmp_path / "reference.parquet"
    copied_checkpoint(out, __version__)  # the parameters 0.1.0 wrote, under this version's number
    assert invoke(*PREVIOUS_RUN, "--resume", "-o", out).exit_code == 0
    assert read_run_metadata(out)["resumed_grasps"] == 600  # its three chunks of 200
    assert invoke(*PREVIOUS_RUN, "-o", reference).exit_code == 0
    assert pq.read_table(out).equals(pq.read_table(reference))
    assert not checkpoint_path_for(out).exists()


def test_a_checkpoint_of_another_version_is_refused_in_one_line_naming_it(tmp_path):
    out = tmp_path / "resumed.parquet"
    copied_checkpoint(out, "0.0.9")
    one_error_line(invoke(*PREVIOUS_RUN, "--resume", "-o", out), "cannot resume", "graspscan_version 0.0.9 then")


def test_options_are_checked_once_where_the_record_is_made(tmp_path):
    contacts = PREVIOUS / "box12.contacts.parquet"
    with pytest.raises(OptionNotApplicableError, match="-n, --sampler only apply to sampling on a MESH"):
        run_record(contacts=contacts, n=10, sampler="area")
    labelled = run_record(contacts=contacts, seed=3, labelled=0.5)  # --seed draws a labelled run's sample
    assert labelled.rows.label_seed == 3 and labelled.sampling.seed is None
    with pytest.raises(OptionNotApplicableError, match="contacts' units"):
        run_record(contacts=contacts, finger_radius="1%")
    with pytest.raises(OptionConflictError, match="give a MESH"):
        run_record(n=10)
    with pytest.raises(OptionConflictError, match="--quality rates force-closure grasps"):
        run_record(mesh=BOX, labelled=1.0, quality=True)
    with pytest.raises(OptionConflictError, match="not a dataset run"):
        common_record(ranks=(0, 10))
    with pytest.raises(TypeError, match="unknown run option"):
        run_record(mesh=BOX, mesh_path=BOX)
    assert run_record(mesh=BOX).output.path == Path.cwd() / "box.parquet"
    assert run_record(mesh=BOX).changed(resume=True, n=30).sampling.n == 30


def test_the_identity_is_what_rows_depend_on_as_given():
    """Lengths as given (a share stays a share, every digit kept), the sampler as asked for; no path, no worker count."""
    identity = record_identity(run_record(mesh=BOX, finger_radius="3%", edge_clearance="0.1234567", workers=2))
    assert identity["finger_radius_given"] == "3%" and identity["edge_clearance"] == "0.1234567"
    assert identity["sampler"] is None and "mesh" not in identity and "workers" not in identity
    assert record_identity(run_record(mesh=BOX, workers=1)) == record_identity(run_record(mesh=BOX.parent / "x.stl"))


def test_the_counts_are_listed_once():
    from graspscan.io.dataset import OBJECTS_SCHEMA

    assert COUNT_NAMES == Counts.required_names() == ("grasps", "rejected_force", "rejected_torque", "exact_checks", "force_closure")
    assert set(Counts.names()) <= set(OBJECTS_SCHEMA.names)
    assert "counts.undecided must be" in run_metadata_problem({**record_metadata(applied(run_record(mesh=BOX), sampler="facet")),
                                                               "counts": {**Counts().as_dict(), "undecided": -1}})


def test_sample_object_takes_the_records_sampling():
    from graspscan.surface.mesh import load_mesh
    from graspscan.surface.objects import SamplingReport, sample_object

    report = SamplingReport()
    contacts = sample_object(load_mesh(BOX), SamplingOptions(n=12, seed=4, finger_radius="5%"), report)
    chosen = report.applied(SamplingOptions(n=12, seed=4, finger_radius="5%"))
    assert len(contacts) == 12 and chosen.sampler == "facet" and not chosen.finger_radius.percent
    assert chosen.finger_radius.value == pytest.approx(0.05 * report.size)
