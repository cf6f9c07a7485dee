"""Edge clearance, fingertip radius and the automatic sampler in a run: its lines, metadata, resume and ``info``."""

from __future__ import annotations

import pytest
import trimesh

from graspscan.constants import DEFAULT_MU
from graspscan.errors import CheckpointError, OptionNotApplicableError
from graspscan.io.readers import GraspFile
from graspscan.io.paths import checkpoint_path_for
from graspscan.record import ObjectSource, RunRecord, SamplingOptions, run_record
from graspscan.run.driver import run_enumerate
from graspscan.run.wording import sampling_lines
from tests.common import BOX, interrupt_after, invoke


def request(out, **changes) -> RunRecord:
    return run_record(output=out, mu=DEFAULT_MU, mesh=BOX, n=24, seed=4, chunk_size=1000, workers=1, **changes)


def test_the_metadata_records_the_sampler_used_the_lengths_and_the_rejected_candidates(tmp_path):
    out = tmp_path / "box.parquet"
    lines = []
    run_enumerate(request(out, edge_clearance="2%", finger_radius="1%"), on_sampled=lines.extend)
    metadata = GraspFile(out).metadata
    size = metadata["object_size"]
    assert metadata["sampler"] == "facet" and metadata["facet_area_spread"] == pytest.approx(2.0)
    assert metadata["edge_clearance"] == pytest.approx(0.02 * size) and metadata["edge_angle_deg"] == 20.0
    assert metadata["finger_radius"] == pytest.approx(0.01 * size) and metadata["approach_length"] == 0.0
    rejected = metadata["rejected_candidates"]
    assert rejected["edge"] > 0 and rejected["reach"] == 0
    assert lines == [
        f"object: 2 x 1.4 x 1 (its bounding box, in the file's units); size {size:.6g} (the largest distance between two of "
        "its points: what D% lengths are of)",
        "sampler: facet (largest facet 2x the smallest)",
        f"{rejected['edge']:,} candidate{'s' if rejected['edge'] > 1 else ''} rejected: {rejected['edge']:,} near an edge",
    ]


def test_a_plain_run_records_no_length_and_says_only_the_objects_bounding_box(tmp_path):
    out = tmp_path / "box.parquet"
    lines = []
    run_enumerate(request(out, sampler="facet"), on_sampled=lines.extend)
    metadata = GraspFile(out).metadata
    assert lines == ["object: 2 x 1.4 x 1 (its bounding box, in the file's units)"]
    assert metadata["sampler"] == "facet" and metadata["object_extents"] == pytest.approx([2, 1.4, 1])
    assert "object_size" not in metadata  # what D% lengths are of: found only for them
    assert not {"edge_clearance", "rejected_candidates", "facet_area_spread"} & set(metadata)
    assert metadata.get("finger_radius") is None


@pytest.mark.parametrize(
    ("first", "then", "key"),
    [
        ({"edge_clearance": "2%"}, {"edge_clearance": "3%"}, "edge_clearance"),
        ({"edge_clearance": "2%"}, {"edge_clearance": "2%", "edge_angle": 30.0}, "edge_angle_deg"),
        ({"finger_radius": "1%"}, {"finger_radius": "1%", "approach_length": "5%"}, "approach_length"),
    ],
)
def test_resume_with_other_clearances_is_refused(tmp_path, first, then, key):
    out = tmp_path / "box.parquet"
    with pytest.raises(KeyboardInterrupt):
        run_enumerate(request(out, **first), on_chunk=interrupt_after(2))
    assert checkpoint_path_for(out).is_dir()
    with pytest.raises(CheckpointError, match=key):
        run_enumerate(request(out, resume=True, **then))
    summary = run_enumerate(request(out, resume=True, **first))
    assert summary.resumed > 0


def test_a_percent_radius_needs_an_object(tmp_path):
    contacts = tmp_path / "c.parquet"
    assert invoke("sample", BOX, "-n", 10, "-o", contacts).exit_code == 0
    with pytest.raises(OptionNotApplicableError, match="contacts' units"):
        run_record(output=tmp_path / "g.parquet", mu=DEFAULT_MU, contacts=contacts, finger_radius="1%")
    in_units = run_record(output=tmp_path / "g.parquet", mu=DEFAULT_MU, contacts=contacts, finger_radius="0.05")
    assert in_units.sampling.finger_radius.value == 0.05  # the fingertips' overlap still applies to contacts read from a file


def test_the_lines_for_a_cloud_and_for_the_area_sampler():
    cloud = ObjectSource(sampling=SamplingOptions(sampler="fps", normals="estimate", neighbors=16, min_planarity=0.9))
    facts = {"object": "cloud", "cloud_points": 20000, "cloud_candidates": 14210}
    assert sampling_lines(cloud, facts) == [
        "cloud: 20,000 points, normals estimated with K=16, planarity >= 0.9: 14,210 candidates kept"
    ]
    given = ObjectSource(sampling=SamplingOptions(sampler="fps", normals="given", neighbors=16, min_planarity=0.9,
                                                  finger_radius=0.1))
    assert sampling_lines(given, {**facts, "rejected_candidates": {"reach": 1234}}) == [
        "cloud: 20,000 points, normals from the file, planarity >= 0.9: 14,210 candidates kept",
        "1,234 candidates rejected: 1,234 unreachable",
    ]
    mesh = ObjectSource(sampling=SamplingOptions(sampler="area", edge_clearance=0.1, finger_radius=0.2))
    facts = {"object": "mesh", "facet_area_spread": 3400.2, "rejected_candidates": {"edge": 0, "reach": 0}}
    assert sampling_lines(mesh, facts) == [
        "sampler: area (largest facet 3,400x the smallest)", "no candidate rejected (edge clearance, fingertip)",
    ]


def test_enumerate_prints_the_sampling_lines_and_info_shows_the_options(tmp_path):
    bar = tmp_path / "bar.stl"
    trimesh.creation.box(extents=(200.0, 1.0, 1.0)).export(bar)
    out = tmp_path / "bar.parquet"
    result = invoke("enumerate", bar, "-n", 8, "--workers", 1, "-o", out, "--edge-clearance", "0.1", "--finger-radius", "0.05")
    assert result.exit_code == 0, result.output
    assert "sampler: area (largest facet 200x the smallest)" in result.stderr
    assert "rejected:" in result.stderr and "near an edge" in result.stderr and "advice" not in result.stderr
    shown = invoke("info", out)
    for key in ("edge_clearance", "finger_radius", "rejected_candidates: edge", "sampler", "object_size"):
        assert key in shown.output, shown.output
    quiet = invoke("enumerate", bar, "-n", 8, "--workers", 1, "-o", out, "--sampler", "area", "-q")
    assert quiet.exit_code == 0 and quiet.stderr.strip() == ""
    sample = invoke("sample", bar, "-n", 8, "-o", tmp_path / "c.parquet", "--edge-clearance", "0.1%")
    assert sample.exit_code == 0 and "sampler: area" in sample.stderr
    cloud = invoke("enumerate", BOX, "-n", 8, "--contacts", tmp_path / "c.parquet", "--edge-clearance", "1%", "-o", tmp_path / "x.parquet")
    assert cloud.exit_code == 2 and "--edge-clearance" in cloud.output
