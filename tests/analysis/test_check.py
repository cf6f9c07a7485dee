"""graspscan check knows the run's friction and reads grasps files; --contacts refuses sampling options."""

from __future__ import annotations

import json
import re

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.cli import app
from graspscan.ranks import combinations_from_ranks
from graspscan.io.contacts_file import read_contacts_metadata
from tests.common import BOX, invoke, runner


def margin_of(output: str) -> float:
    return float(re.search(r"exact margin (\S+);", output).group(1))


@pytest.fixture(scope="module")
def mu03_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("mu03") / "mu03.parquet"
    result = invoke("enumerate", BOX, "-n", 12, "--seed", 4, "--mu", 0.3, "-o", out, "--workers", 1, "--quiet")
    assert result.exit_code == 0, result.output
    return out


def test_the_contacts_file_records_the_runs_parameters(mu03_run):
    recorded = read_contacts_metadata(mu03_run.with_name("mu03.contacts.parquet"))
    assert recorded["mu"] == 0.3 and recorded["n"] == 12 and recorded["seed"] == 4 and recorded["sampler"] == "facet"
    assert "counts" not in recorded and "elapsed_s" not in recorded  # the same file for a repeated run


def test_check_on_the_contacts_file_uses_the_runs_friction(mu03_run):
    """Regression: check used 10 degrees on the contacts of a --mu 0.3 run."""
    contacts = mu03_run.with_name("mu03.contacts.parquet")
    rows = pq.read_table(mu03_run)
    low = int(np.argmin(rows.column("margin").to_numpy()))  # a grasp that needs the run's friction most
    ids = [rows.column(c)[low].as_py() for c in "ijkl"]
    result = invoke("check", contacts, *ids)
    assert result.exit_code == 0, result.output
    assert "mu = 0.3 (the run's)" in result.output and "note:" not in result.output
    assert margin_of(result.output) == pytest.approx(rows.column("margin")[low].as_py(), abs=1e-6)
    overridden = invoke("check", contacts, *ids, "--mu", 0.1)
    assert overridden.exit_code == 0
    assert "note: mu = 0.1 differs from the run's mu = 0.3" in overridden.output


def test_check_takes_the_grasps_file_by_best_and_by_rank(mu03_run):
    rows = pq.read_table(mu03_run)
    margins = rows.column("margin").to_numpy()
    best = invoke("check", mu03_run, "--best", 0)
    assert best.exit_code == 0, best.output
    top = int(np.argmax(margins))
    assert f"grasp {[rows.column(c)[top].as_py() for c in 'ijkl']}" in best.output
    assert margin_of(best.output) == pytest.approx(margins[top], abs=1e-6)
    rank = 200
    by_rank = invoke("check", mu03_run, "--rank", rank)
    assert by_rank.exit_code == 0, by_rank.output
    assert f"grasp {combinations_from_ranks(np.array([rank]), 12)[0].tolist()}" in by_rank.output


@pytest.mark.parametrize(
    "extra, message",
    [
        ([], "one of them"),
        (["--rank", 0, "--best", 0], "one of them"),
        (["--rank", 495], "rank 495 is out of range"),
        ([0, 1, 2], "4 distinct ids"),
    ],
)
def test_check_names_exactly_one_grasp(mu03_run, extra, message):
    result = runner.invoke(app, ["check", str(mu03_run), *map(str, extra)])
    lines = result.output.strip().splitlines()
    assert result.exit_code == 1 and len(lines) == 1 and message in lines[0], result.output


def test_check_best_on_a_contacts_file_is_refused(mu03_run):
    result = runner.invoke(app, ["check", str(mu03_run.with_name("mu03.contacts.parquet")), "--best", "0"])
    assert result.exit_code == 1 and "needs a grasps file" in result.output


@pytest.mark.parametrize("option", [["-n", "10"], ["--seed", "3"], ["--sampler", "area"], ["--normals", "smooth"]])
def test_contacts_with_a_sampling_option_is_refused_in_one_line(mu03_run, tmp_path, option):
    """Regression: --contacts silently ignored -n, --seed, --sampler and --normals."""
    out = tmp_path / "again.parquet"
    result = runner.invoke(app, ["enumerate", "--contacts", str(mu03_run.with_name("mu03.contacts.parquet")), *option, "-o", str(out)])
    lines = result.output.strip().splitlines()
    assert result.exit_code == 2 and len(lines) == 1 and option[0] in lines[0] and "--contacts" in lines[0]
    assert not out.exists()


def test_enumerate_from_contacts_records_no_sampling_values(mu03_run, tmp_path):
    out = tmp_path / "again.parquet"
    contacts = mu03_run.with_name("mu03.contacts.parquet")
    assert invoke("enumerate", "--contacts", contacts, "-o", out, "--workers", 1, "--quiet").exit_code == 0
    meta = json.loads(pq.ParquetFile(out).metadata.metadata[b"graspscan"])
    assert meta["n"] == 12 and meta["seed"] is None and meta["sampler"] is None and meta["normals"] is None


def test_check_says_when_the_runs_fingertips_would_overlap(tmp_path):
    """A grasp with two fingertip centres closer than twice the run's fingertip radius is one the run skips."""
    from scipy.spatial import cKDTree

    from graspscan.io.contacts_file import read_contacts

    out = tmp_path / "fingers.parquet"
    radius = 0.15
    result = invoke("enumerate", BOX, "-n", 12, "--seed", 4, "--finger-radius", radius, "-o", out, "--workers", 1, "--quiet")
    assert result.exit_code == 0, result.output
    contacts = read_contacts(out.with_name("fingers.contacts.parquet"))
    centres = contacts.points - radius * contacts.normals
    a, b = sorted(cKDTree(centres).query_pairs(2 * radius))[0]
    others = [c for c in range(12) if c not in (a, b)][:2]
    close = invoke("check", out, a, b, *others)
    assert close.exit_code == 0, close.output
    distance = np.linalg.norm(centres[a] - centres[b])
    assert f"fingertips of radius {radius:.6g} overlap" in close.output
    assert f"contacts {a} and {b} (centres {distance:.6g} apart)" in close.output and "rejected_fingers" in close.output
    best = invoke("check", out, "--best", 0)  # a grasp of the file: its fingertips fit
    assert best.exit_code == 0 and "overlap" not in best.output


def test_checks_title_is_one_line_whatever_the_tables_width(tmp_path):
    """Regression: off a terminal the title wrapped at the (narrower) table's width: "... (the" / "run's)"."""
    out = tmp_path / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 30, "-o", out, "--workers", 1, "--quiet").exit_code == 0
    result = invoke("check", out, 10, 21, 23, 27)
    assert result.exit_code == 0, result.output
    assert result.output.splitlines()[0] == "grasp [10, 21, 23, 27], mu = 0.176327 (the run's)"
