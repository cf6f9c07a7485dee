"""graspscan quality, enumerate --quality and export: the files they write and the ones they refuse."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.io.contacts_file import read_contacts
from graspscan.analysis.export import export_columns
from graspscan.analysis.quality import QUALITY_COLUMNS
from tests.common import BOX, exported_columns, invoke


@pytest.fixture(scope="module")
def rated_run(tmp_path_factory) -> Path:
    """A small box run with the quality columns added inline (enumerate --quality)."""
    out = tmp_path_factory.mktemp("rated") / "box.parquet"
    result = invoke("enumerate", BOX, "-n", 9, "--seed", 5, "-o", out, "--workers", 1, "--quiet", "--quality")
    assert result.exit_code == 0, result.output
    return out


def ids_of(table) -> np.ndarray:
    return np.stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1)


def test_enumerate_quality_adds_the_bracket_columns_to_every_row(rated_run):
    """enumerate --quality: the force-closure rows, in rank order, with epsilon_lo <= epsilon_hi > 0."""
    table = pq.read_table(rated_run)
    assert table.column_names == ["i", "j", "k", "l", "margin", *QUALITY_COLUMNS]
    meta = json.loads(pq.ParquetFile(rated_run).metadata.metadata[b"graspscan"])
    assert table.num_rows == meta["counts"]["force_closure"] > 0
    lo, hi = table.column("epsilon_lo").to_numpy(), table.column("epsilon_hi").to_numpy()
    assert (lo <= hi).all() and (hi > 0).all()
    assert meta["quality"]["torque_origin_from"] == "mesh centre of mass"
    assert [p.name for p in rated_run.parent.iterdir() if p.name.startswith(".")] == []


def test_quality_top_k_writes_a_new_file_and_leaves_the_input_alone(rated_run, tmp_path):
    """--top 2: the two largest margins in rank order, to STEM.quality.parquet with its contacts; input untouched."""
    source = tmp_path / "run.parquet"
    source.write_bytes(rated_run.read_bytes())
    (tmp_path / "run.contacts.parquet").write_bytes(rated_run.with_name("box.contacts.parquet").read_bytes())
    before = source.read_bytes()
    result = invoke("quality", source, "--top", 2, "--workers", 1, "--torque-origin", 0.1, 0, 0)
    assert result.exit_code == 0, result.output
    assert source.read_bytes() == before
    rated = pq.read_table(tmp_path / "run.quality.parquet")
    margins = pq.read_table(source).column("margin").to_numpy()
    expected = np.sort(np.argsort(-margins, kind="stable")[:2])
    assert ids_of(rated).tolist() == ids_of(pq.read_table(source)).take(expected, axis=0).tolist()
    assert read_contacts(tmp_path / "run.quality.contacts.parquet") == read_contacts(tmp_path / "run.contacts.parquet")
    meta = json.loads(pq.ParquetFile(tmp_path / "run.quality.parquet").metadata.metadata[b"graspscan"])
    assert meta["quality"]["torque_origin"] == [0.1, 0.0, 0.0]
    assert invoke("info", tmp_path / "run.quality.parquet").exit_code == 0  # the new pair reads like any run's


@pytest.mark.parametrize("fmt", ["wide", "jsonl", "npz"])
def test_export_round_trips_the_fingers_of_every_grasp(rated_run, tmp_path, fmt):
    """Positions and normals read back from each format equal the contacts file's rows of each grasp."""
    out = tmp_path / ("grasps." + {"wide": "parquet"}.get(fmt, fmt))
    result = invoke("export", rated_run, "--format", fmt, "-o", out)
    assert result.exit_code == 0, result.output
    grasps = pq.read_table(rated_run)
    ids = ids_of(grasps)
    contacts = read_contacts(rated_run.with_name("box.contacts.parquet"))
    if fmt == "npz":
        with np.load(out) as data:
            got_ids, points, normals, margin = data["ids"], data["points"], data["normals"], data["margin"]
            assert np.array_equal(data["epsilon_lo"], grasps.column("epsilon_lo").to_numpy())
        assert points.shape == normals.shape == (len(ids), 4, 3) and margin.shape == (len(ids),)
    else:
        rows = exported_columns(out, fmt)
        assert list(rows)[:4 + len(export_columns())] == list("ijkl") + export_columns()
        got_ids = np.stack([rows[c] for c in "ijkl"], axis=1)
        points = np.stack([[rows[f"p{f}_{a}"] for a in "xyz"] for f in range(4)]).transpose(2, 0, 1)
        normals = np.stack([[rows[f"n{f}_{a}"] for a in "xyz"] for f in range(4)]).transpose(2, 0, 1)
        margin = rows["margin"]
        assert np.array_equal(rows["epsilon_hi"], grasps.column("epsilon_hi").to_numpy())
    assert np.array_equal(got_ids, ids)
    assert np.array_equal(points, contacts.points[ids]) and np.array_equal(normals, contacts.normals[ids])
    assert np.array_equal(np.asarray(margin, dtype=np.float32), grasps.column("margin").to_numpy())


def test_outputs_that_are_an_input_file_are_refused(rated_run, tmp_path):
    """export and quality refuse to write over the grasps or contacts file, however the path is spelt."""
    before = rated_run.read_bytes()
    other_spelling = rated_run.parent / ".." / rated_run.parent.name / rated_run.name
    link = tmp_path / "link.parquet"
    link.symlink_to(rated_run)
    for args in (
        ("export", rated_run, "--format", "wide", "-o", other_spelling),
        ("export", rated_run, "--format", "npz", "-o", link),
        ("export", rated_run, "--format", "jsonl", "-o", rated_run.with_name("box.contacts.parquet")),
        ("quality", rated_run, "-o", other_spelling, "--workers", 1),
    ):
        result = invoke(*args)
        assert result.exit_code == 1 and "refusing to write" in result.output, result.output
    assert rated_run.read_bytes() == before


@pytest.mark.parametrize("fmt", ["jsonl", "npz"])
def test_export_says_which_object_and_which_friction(rated_run, tmp_path, fmt):
    """An exported file read alone names its object and mu: npz 0-d arrays, a field of every JSON line."""
    out = tmp_path / f"grasps.{fmt}"
    assert invoke("export", rated_run, "--format", fmt, "-o", out).exit_code == 0
    mu = json.loads(pq.ParquetFile(rated_run).metadata.metadata[b"graspscan"])["mu"]
    if fmt == "npz":
        with np.load(out) as data:  # no pickle needed: a string array, not an object array
            assert data["object"].shape == () and str(data["object"]) == "box"
            assert data["mu"].shape == () and data["mu"].dtype == np.float64 and float(data["mu"]) == mu
    else:
        records = [json.loads(line) for line in out.read_text().splitlines()]
        assert records and all(r["object"] == "box" and r["mu"] == mu for r in records)


def test_the_object_name_is_the_recorded_one_the_partition_or_the_source_stem():
    from graspscan.analysis.export import object_name

    assert object_name({"object_name": "mug"}, Path("d/object=cup/part-0.parquet")) == "mug"
    assert object_name({"mesh": "/m/cup.v2.stl"}, Path("d/object=cup/part-0.parquet")) == "cup"
    assert object_name({"mesh": "/m/cup.v2.stl"}, Path("out/run.parquet")) == "cup.v2"
    assert object_name({"contacts_file": "/c/points.txt", "mesh": None}, Path("run.parquet")) == "points"
    assert object_name({}, Path("out/run.parquet")) == "run"
