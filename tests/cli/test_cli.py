"""The real commands on the bundled meshes, their output files and their errors."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.cli import app
from tests.common import BOX, invoke, runner, start_when_ready


def grasp_rows(path: Path) -> np.ndarray:
    table = pq.read_table(path)
    return np.stack([table.column(c).to_numpy() for c in "ijkl"], axis=1)


def test_enumerate_writes_grasps_contacts_and_metadata(tmp_path):
    out = tmp_path / "box.parquet"
    result = invoke("enumerate", BOX, "-n", 16, "--seed", 1, "-o", out, "--workers", 1, "--quiet")
    assert result.exit_code == 0, result.output
    grasps = pq.read_table(out)
    assert grasps.column_names == ["i", "j", "k", "l", "margin"]
    contacts = pq.read_table(tmp_path / "box.contacts.parquet")
    assert contacts.column_names == ["id", "x", "y", "z", "nx", "ny", "nz", "face"]
    meta = json.loads(pq.ParquetFile(out).metadata.metadata[b"graspscan"])
    counts = meta["counts"]
    assert counts["grasps"] == 1820 == counts["rejected_force"] + counts["rejected_torque"] + counts["exact_checks"]
    assert counts["rejected_fingers"] == 0  # no --finger-radius
    assert counts["exact_checks"] >= counts["force_closure"] == grasps.num_rows > 0
    assert meta["n"] == 16 and meta["seed"] == 1 and meta["filter"] is True and len(meta["mesh_sha256"]) == 64
    rows = grasp_rows(out)
    assert (np.diff(rows, axis=1) > 0).all()
    assert [tuple(r) for r in rows] == sorted(tuple(r) for r in rows)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left


def test_enumerate_default_output_is_mesh_stem_in_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = invoke("enumerate", BOX, "-n", 8, "--workers", 1)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "box.parquet").exists() and (tmp_path / "box.contacts.parquet").exists()
    assert "force closure" in result.output and "grasps/s" in result.output


@pytest.mark.subprocess
def test_same_seed_same_rows_for_one_and_two_workers_and_without_filter(tmp_path):
    outputs = {}
    for label, extra in {"w1": ["--workers", 1], "w2": ["--workers", 2], "nofilter": ["--workers", 2, "--no-filter"]}.items():
        outputs[label] = tmp_path / f"{label}.parquet"
        result = invoke("enumerate", BOX, "-n", 18, "--seed", 5, "--chunk-size", 400, "-o", outputs[label], "--quiet", *extra)
        assert result.exit_code == 0, result.output
    tables = {label: pq.read_table(path) for label, path in outputs.items()}
    assert tables["w1"].equals(tables["w2"])  # the same chunks: the same bytes
    # Without the filter the exact stage solves blocks of other grasps: the same rows, margins to the certified 1e-7.
    ids = ["i", "j", "k", "l"]
    assert tables["w1"].select(ids).equals(tables["nofilter"].select(ids))
    difference = np.abs(tables["w1"]["margin"].to_numpy() - tables["nofilter"]["margin"].to_numpy())
    assert difference.max(initial=0.0) <= 1e-7


def test_enumerate_from_a_text_contacts_file(tmp_path):
    text = tmp_path / "cloud.txt"
    sampled = tmp_path / "c.parquet"
    assert invoke("sample", BOX, "-n", 10, "--seed", 2, "-o", sampled).exit_code == 0
    table = pq.read_table(sampled)
    lines = ["# x y z nx ny nz"] + [
        " ".join(f"{table.column(c)[r].as_py():.17g}" for c in ["x", "y", "z", "nx", "ny", "nz"]) for r in range(10)
    ]
    text.write_text("\n".join(lines) + "\n")
    out_text, out_parquet = tmp_path / "from_text.parquet", tmp_path / "from_parquet.parquet"
    assert invoke("enumerate", "--contacts", text, "-o", out_text, "--quiet", "--workers", 1).exit_code == 0
    assert invoke("enumerate", "--contacts", sampled, "-o", out_parquet, "--quiet", "--workers", 1).exit_code == 0
    np.testing.assert_array_equal(grasp_rows(out_text), grasp_rows(out_parquet))


def test_check_reports_five_tests_margin_and_verdict(tmp_path):
    contacts = tmp_path / "c.parquet"
    assert invoke("sample", BOX, "-n", 12, "--seed", 0, "-o", contacts).exit_code == 0
    result = invoke("check", contacts, 0, 1, 2, 3)
    assert result.exit_code == 0, result.output
    assert "force space" in result.output and result.output.count("torque space") == 4
    assert "margin" in result.output and "verdict" in result.output


def test_info_prints_metadata_and_counts(tmp_path):
    out = tmp_path / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 8, "-o", out, "--quiet", "--workers", 1).exit_code == 0
    result = invoke("info", out)
    assert result.exit_code == 0 and "force_closure" in result.output and "mesh_sha256" in result.output


def test_version_and_help():
    assert invoke("--version").output.startswith("graspscan ")
    assert invoke("-h").exit_code == 0 and "enumerate" in invoke("-h").output
    assert invoke("enumerate", "--help").exit_code == 0


@pytest.mark.parametrize(
    "args, message",
    [
        (["enumerate", "missing.stl"], "missing.stl"),
        (["enumerate", "{corrupt}"], "corrupt.stl"),
        (["enumerate", BOX, "-n", 3], "at least 4"),
        (["enumerate", BOX, "--mu", -0.5], "mu"),
        (["enumerate", BOX, "--friction-angle", 95], "friction-angle"),
        (["enumerate", BOX, "-o", "/nonexistent-folder/x.parquet"], "nonexistent-folder"),
        (["enumerate", "--contacts", "{badtext}"], "line 2"),
        (["info", "missing.parquet"], "missing.parquet"),
        (["check", "{badtext}", 0, 1, 2, 3], "line 2"),
    ],
)
def test_bad_input_is_one_line_and_exit_1(tmp_path, args, message):
    corrupt = tmp_path / "corrupt.stl"
    corrupt.write_bytes(b"solid nonsense\nthis is not an stl file\n")
    badtext = tmp_path / "bad.txt"
    badtext.write_text("0 0 0 0 0 1\n0 0 1 nope 0 1\n")
    args = [str(a).replace("{corrupt}", str(corrupt)).replace("{badtext}", str(badtext)) for a in args]
    result = runner.invoke(app, args)
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output and result.exception is None or isinstance(result.exception, SystemExit)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], result.output


def test_usage_errors_exit_2():
    assert runner.invoke(app, ["enumerate", str(BOX), "--mu", "0.2", "--friction-angle", "10"]).exit_code == 2
    assert runner.invoke(app, ["enumerate", str(BOX), "--sampler", "nope"]).exit_code == 2
    assert runner.invoke(app, ["enumerate"]).exit_code == 2


def test_existing_output_survives_a_failed_run(tmp_path):
    out = tmp_path / "keep.parquet"
    out.write_bytes(b"precious")
    result = runner.invoke(app, ["enumerate", str(tmp_path / "missing.stl"), "-o", str(out)])
    assert result.exit_code == 1 and out.read_bytes() == b"precious"


@pytest.mark.parametrize("signum", [signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.long)])
@pytest.mark.subprocess
def test_interrupt_stops_workers_and_leaves_no_output(tmp_path, signum):
    """A long run is signalled part-way, its first chunk back: non-zero exit within seconds, nothing at the output path."""
    out = tmp_path / "big.parquet"
    command = [sys.executable, "-m", "graspscan.cli", "enumerate", str(BOX), "-n", "160", "-o", str(out),
               "--workers", "2", "--no-filter"]
    process = start_when_ready(command, tmp_path / "ready", start_new_session=True)
    os.killpg(process.pid, signum) if signum == signal.SIGINT else process.send_signal(signum)
    started = time.monotonic()
    _, stderr = process.communicate(timeout=30)
    assert time.monotonic() - started < 10
    assert process.returncode == 128 + signum  # the shell's convention: 130 for Ctrl-C, 143 for SIGTERM
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert not out.exists() and not (tmp_path / "big.contacts.parquet").exists()
    left = [p for p in tmp_path.iterdir() if p.name != "ready"]  # at most the checkpoint: no temporary file
    assert left in ([], [tmp_path / ".big.parquet.checkpoint"])
    assert all(p.name == "manifest.json" or p.name.startswith("chunks-") for folder in left for p in folder.iterdir())


def test_output_files_get_the_umask_permissions_not_0600(tmp_path):
    """Regression: the grasps file inherited mkstemp's private 0600 mode."""
    previous = os.umask(0o022)
    try:
        out = tmp_path / "box.parquet"
        assert invoke("enumerate", BOX, "-n", 6, "-o", out, "--quiet", "--workers", 1).exit_code == 0
    finally:
        os.umask(previous)
    assert out.stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "box.contacts.parquet").stat().st_mode & 0o777 == 0o644


def test_output_over_a_fifo_is_refused(tmp_path):
    fifo = tmp_path / "pipe.parquet"
    os.mkfifo(fifo)
    result = runner.invoke(app, ["enumerate", str(BOX), "-n", "6", "-o", str(fifo), "--workers", "1"])
    assert result.exit_code == 1 and "not a regular file" in result.output and fifo.is_fifo()
