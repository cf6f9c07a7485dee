"""Fingertip centres, approach directions and span in every output that shows a grasp's contacts.

Each is held to a direct computation on the box's contacts: the centre of
finger f is its contact minus R times its inward normal (the contact itself
without a radius), its direction is the normal, and the span is the largest
of the six distances between centres, computed here with ``np.linalg.norm``.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.fingertips import grasp_fingertips
from graspscan.io.contacts_file import read_contacts
from tests.common import BOX, exported_columns, invoke

#: The box's runs: without a fingertip radius, and with one (0.05 in the box's units).
RADII = {"none": (), "radius": ("--finger-radius", "0.05")}


@pytest.fixture(scope="module", params=sorted(RADII))
def box_run(request, tmp_path_factory) -> tuple[Path, float | None]:
    """A small box run (n = 10) and its fingertip radius (None without one)."""
    out = tmp_path_factory.mktemp(f"tips-{request.param}") / "box.parquet"
    result = invoke("enumerate", BOX, "-n", 10, "--seed", 4, "-o", out, "--workers", 1, "--quiet", *RADII[request.param])
    assert result.exit_code == 0, result.output
    return out, (None if request.param == "none" else 0.05)


def direct(run: Path, radius: float | None):
    """(ids (K, 4), centres (K, 4, 3), directions (K, 4, 3), span (K,)), computed here from the run's two files."""
    table = pq.read_table(run)
    ids = np.stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1)
    contacts = read_contacts(run.with_name("box.contacts.parquet"))
    points, normals = contacts.points[ids], contacts.normals[ids]
    centres = points - (0.0 if radius is None else radius) * normals
    span = np.array([max(np.linalg.norm(c[a] - c[b]) for a, b in itertools.combinations(range(4), 2)) for c in centres])
    return ids, centres, normals, span


def test_grasp_fingertips_is_the_direct_computation(box_run):
    run, radius = box_run
    ids, centres, directions, span = direct(run, radius)
    contacts = read_contacts(run.with_name("box.contacts.parquet"))
    tips = grasp_fingertips(contacts.points[ids], contacts.normals[ids], radius)
    assert tips.centres.shape == tips.directions.shape == (len(ids), 4, 3) and tips.span.shape == (len(ids),)
    np.testing.assert_allclose(tips.centres, centres, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(tips.directions, directions)
    np.testing.assert_allclose(tips.span, span, rtol=1e-15)
    if radius is None:
        np.testing.assert_array_equal(tips.centres, contacts.points[ids])  # no radius: the contacts themselves


@pytest.mark.parametrize("fmt", ["wide", "jsonl", "npz"])
def test_export_carries_the_fingertip_centres_directions_and_span(box_run, tmp_path, fmt):
    """Every format: c{f}_{axis} centres, n{f}_{axis} directions and span (npz: centres, normals, span arrays)."""
    run, radius = box_run
    ids, centres, directions, span = direct(run, radius)
    out = tmp_path / ("grasps." + {"wide": "parquet"}.get(fmt, fmt))
    result = invoke("export", run, "--format", fmt, "-o", out)
    assert result.exit_code == 0, result.output
    if fmt == "npz":
        with np.load(out) as data:
            got_centres, got_directions, got_span = data["centres"], data["normals"], data["span"]
    else:
        rows = exported_columns(out, fmt)

        def gathered(kind):
            return np.stack([[rows[f"{kind}{f}_{a}"] for a in "xyz"] for f in range(4)]).transpose(2, 0, 1)

        got_centres, got_directions, got_span = gathered("c"), gathered("n"), rows["span"]
    assert len(ids) > 0
    np.testing.assert_allclose(got_centres, centres, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(got_directions, directions)
    np.testing.assert_allclose(got_span, span, rtol=1e-15)


def test_check_and_show_say_the_centres_directions_and_span(box_run, tmp_path):
    run, radius = box_run
    ids, centres, directions, span = direct(run, radius)
    order = np.argsort(-pq.read_table(run).column("margin").to_numpy(), kind="stable")
    best = int(order[0])
    checked = invoke("check", run, "--best", 0)
    assert checked.exit_code == 0, checked.output
    for f in range(4):
        centre = ", ".join(f"{v + 0.0:.6g}" for v in centres[best, f])
        direction = ", ".join(f"{v + 0.0:.6g}" for v in directions[best, f])
        assert f"finger {f} (contact {ids[best, f]}): centre ({centre}), approach direction ({direction})" in checked.output
    assert f"span {span[best]:.6g} between" in checked.output
    shown = invoke("show", run, "--best", 0, "-o", tmp_path / "best.glb")
    assert shown.exit_code == 0, shown.output
    assert f"span {span[best]:.6g} between" in shown.output
