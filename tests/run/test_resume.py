"""Resumable runs: a killed or interrupted enumerate continues from its checkpoint."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from graspscan.io.paths import checkpoint_path_for
from graspscan.run.checkpoint import CheckpointWarning
from graspscan.cli import app
from graspscan.constants import DEFAULT_MU
from graspscan.io.lock import OutputLock
from graspscan.record import RunRecord, run_record
from graspscan.run.driver import run_enumerate
from tests.common import BOX, MESHES, interrupt_after, invoke, runner


#: A run of about 150 chunks that takes a few seconds: long enough to be
#: stopped part-way, short enough for the default test run.
RUN = ["-n", "45", "--seed", "4", "--chunk-size", "1000"]
CHUNKS = 149  # ceil(C(45, 4) / 1000)


def metadata(path: Path) -> dict:
    return json.loads(pq.ParquetFile(path).metadata.metadata[b"graspscan"])


def segments(output: Path) -> list[Path]:
    return sorted(checkpoint_path_for(output).glob("chunks-*.parquet"))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    """The reference: the same run, never interrupted."""
    out = tmp_path_factory.mktemp("reference") / "box.parquet"
    result = invoke("enumerate", BOX, *RUN, "-o", out, "--workers", 2, "--quiet")
    assert result.exit_code == 0, result.output
    assert not checkpoint_path_for(out).exists()
    return out


def assert_same_run(path: Path, reference: Path) -> None:
    """Same rows, same row groups, same counts."""
    assert pq.read_table(path).equals(pq.read_table(reference))
    assert pq.ParquetFile(path).num_row_groups == pq.ParquetFile(reference).num_row_groups
    counts = metadata(path)["counts"]
    assert counts == metadata(reference)["counts"]
    assert counts["grasps"] == counts["rejected_fingers"] + counts["rejected_force"] + counts["rejected_torque"] + counts["exact_checks"]


def interrupted_request(out: Path, mesh: Path = BOX, chunks: int = 5, **changes) -> RunRecord:
    """Run part-way in this process, stopped by a Ctrl-C after ``chunks`` chunks; return the request."""
    request = run_record(output=out, mu=DEFAULT_MU, mesh=mesh, n=45, seed=4, chunk_size=1000, workers=1, **changes)
    with pytest.raises(KeyboardInterrupt):
        run_enumerate(request, on_chunk=interrupt_after(chunks))
    return request


@pytest.mark.subprocess
@pytest.mark.long  # the default run kills a run with rows gathered for a row group and resumes it
def test_sigkill_of_the_process_group_then_resume_gives_the_uninterrupted_file(tmp_path, uninterrupted):
    """SIGKILL part-way (after some chunks are checkpointed); --resume finishes it; no checkpoint remains."""
    out = tmp_path / "box.parquet"
    command = [sys.executable, "-m", "graspscan.cli", "enumerate", str(BOX), *RUN, "-o", str(out),
               "--workers", "2", "--checkpoint-interval", "0", "--quiet"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 60
    while len(segments(out)) < 3 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert process.poll() is None, process.communicate()  # still running: the kill is part-way
    os.killpg(process.pid, signal.SIGKILL)  # the driver and its pool workers, with no chance to clean up
    process.communicate(timeout=30)
    assert process.returncode == -signal.SIGKILL
    kept = segments(out)
    assert 3 <= len(kept) < CHUNKS and not out.exists()

    result = invoke("enumerate", BOX, *RUN, "-o", out, "--workers", 2, "--resume")
    assert result.exit_code == 0, result.output
    assert "from the checkpoint" in result.output
    assert_same_run(out, uninterrupted)
    assert 0 < metadata(out)["resumed_grasps"] < metadata(out)["counts"]["grasps"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["box.contacts.parquet", "box.parquet"]


@pytest.mark.subprocess
def test_ctrl_c_keeps_the_finished_chunks_and_resume_completes_the_run(tmp_path, uninterrupted):
    out = tmp_path / "box.parquet"
    request = interrupted_request(out, chunks=7)
    assert not out.exists()
    folder = checkpoint_path_for(out)
    run_id = json.loads((folder / "manifest.json").read_text())["run_id"]
    assert sorted(p.name for p in folder.iterdir()) == [f"chunks-{run_id}-000000000-000000007.parquet", "manifest.json"]
    summary = run_enumerate(request.changed(resume=True))
    assert summary.resumed == 7000
    assert_same_run(out, uninterrupted)
    assert not folder.exists()


def test_resume_with_a_different_mu_is_refused_and_keeps_the_checkpoint(tmp_path):
    out = tmp_path / "box.parquet"
    interrupted_request(out)
    before = sorted(p.name for p in checkpoint_path_for(out).iterdir())
    result = invoke("enumerate", BOX, *RUN, "-o", out, "--mu", 0.3, "--resume")
    assert result.exit_code == 1
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: cannot resume") and "mu" in lines[0], result.output
    assert "without --resume" in lines[0]
    assert sorted(p.name for p in checkpoint_path_for(out).iterdir()) == before and not out.exists()


def test_resume_after_the_mesh_changed_is_refused(tmp_path):
    mesh = tmp_path / "object.stl"
    mesh.write_bytes(BOX.read_bytes())
    out = tmp_path / "object.parquet"
    interrupted_request(out, mesh=mesh)
    mesh.write_bytes((MESHES / "triangular_prism.stl").read_bytes())  # same path, other bytes
    result = invoke("enumerate", mesh, *RUN, "-o", out, "--workers", 1, "--resume")
    assert result.exit_code == 1
    assert "cannot resume" in result.output and "mesh_sha256" in result.output, result.output


@pytest.mark.subprocess
def test_resume_with_no_checkpoint_starts_fresh(tmp_path, uninterrupted):
    out = tmp_path / "box.parquet"
    result = invoke("enumerate", BOX, *RUN, "-o", out, "--workers", 2, "--resume", "--quiet")
    assert result.exit_code == 0, result.output
    assert_same_run(out, uninterrupted)
    assert metadata(out)["resumed_grasps"] == 0


@pytest.mark.subprocess
def test_a_run_without_resume_replaces_a_stale_checkpoint_with_a_warning(tmp_path, uninterrupted):
    out = tmp_path / "box.parquet"
    request = interrupted_request(out)
    with pytest.warns(CheckpointWarning, match="5,000 of 148,995 grasps"):
        summary = run_enumerate(request)
    assert summary.resumed == 0
    assert_same_run(out, uninterrupted)
    assert not checkpoint_path_for(out).exists()


@pytest.mark.subprocess
def test_a_damaged_last_segment_is_recomputed(tmp_path, uninterrupted):
    """A segment that cannot be read (e.g. a disk fault) and those after it are dropped and evaluated again, and a
    warning says so (it was silent)."""
    out = tmp_path / "box.parquet"
    request = interrupted_request(out, chunks=6, checkpoint_interval_s=0.0)
    kept = segments(out)
    assert len(kept) == 6
    kept[-2].write_bytes(kept[-2].read_bytes()[:100])
    with pytest.warns(CheckpointWarning, match=r"\(chunks 4 to 4\) is damaged or cut short: it and 1 segment\(s\) after it"):
        summary = run_enumerate(request.changed(resume=True))
    assert summary.resumed == 4000
    assert_same_run(out, uninterrupted)


@pytest.mark.subprocess
def test_no_checkpoint_writes_no_folder(tmp_path, uninterrupted):
    out = tmp_path / "box.parquet"
    request = run_record(output=out, mu=DEFAULT_MU, mesh=BOX, n=45, seed=4, chunk_size=1000, workers=1, checkpoint=False)
    with pytest.raises(KeyboardInterrupt):
        run_enumerate(request, on_chunk=interrupt_after(5))
    assert list(tmp_path.iterdir()) == []
    assert invoke("enumerate", BOX, *RUN, "-o", out, "--no-checkpoint", "--resume").exit_code == 2  # contradictory


@pytest.mark.subprocess
def test_a_second_run_on_a_live_output_is_refused_naming_the_holder_and_resume_refuses_its_rows(tmp_path):
    """One writer per output, with real processes: run A (seed 1) is working on
    out.parquet; run B (seed 4) on the same output exits 1 in one line naming A's pid and leaves A's
    checkpoint alone; A is SIGKILLed and the kernel drops its lock (the next run may take it); B's
    --resume refuses A's checkpoint, naming the seed, instead of writing A's rows as its own."""
    out = tmp_path / "out.parquet"
    a = subprocess.Popen(
        [sys.executable, "-m", "graspscan.cli", "enumerate", str(BOX), *RUN, "--seed", "1", "-o", str(out),
         "--workers", "1", "--checkpoint-interval", "0", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while len(segments(out)) < 2 and a.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert a.poll() is None, a.communicate()  # A is working
        b = runner.invoke(app, ["enumerate", str(BOX), *RUN, "-o", str(out), "--workers", "1", "--checkpoint-interval", "0"])
        lines = [line for line in b.output.splitlines() if line.strip()]
        assert b.exit_code == 1 and len(lines) == 1, b.output
        assert f"being written by another graspscan run (pid {a.pid})" in lines[0]
        assert a.poll() is None and len(segments(out)) >= 2  # A's checkpoint is still there, A still running
    finally:
        os.killpg(a.pid, signal.SIGKILL)
        a.communicate(timeout=30)
    kept = segments(out)
    OutputLock(out).acquire().release()  # A's lock died with A
    resumed = invoke("enumerate", BOX, *RUN, "-o", out, "--workers", 1, "--resume")
    assert resumed.exit_code == 1 and "seed 1 then, 4 now" in resumed.output, resumed.output  # A's rows are not B's
    assert segments(out) == kept and not out.exists()


#: Rows per row group in the tests below: a run of RUN's ~17,000 rows makes about 25 groups, so a
#: kill falls with some groups written to the unfinished output and the rest still gathered.
SMALL_GROUP_ROWS = 700


def group_sizes(path: Path) -> list[int]:
    metadata = pq.ParquetFile(path).metadata
    return [metadata.row_group(g).num_rows for g in range(metadata.num_row_groups)]


@pytest.mark.subprocess
def test_sigkill_with_rows_gathered_for_a_row_group_then_resume_gives_the_uninterrupted_file(tmp_path, monkeypatch):
    """Row groups span chunks: a SIGKILL loses the gathered rows with the unfinished output, and --resume
    rebuilds them from the checkpoint into the same row groups an uninterrupted run writes."""
    import graspscan.io.writer as writer_module

    monkeypatch.setattr(writer_module, "ROW_GROUP_ROWS", SMALL_GROUP_ROWS)
    reference = tmp_path / "reference" / "box.parquet"
    reference.parent.mkdir()
    run_enumerate(run_record(output=reference, mu=DEFAULT_MU, mesh=BOX, n=45, seed=4, chunk_size=1000, workers=1))
    sizes = group_sizes(reference)
    assert len(sizes) > 5 and set(sizes[:-1]) == {SMALL_GROUP_ROWS}

    out = tmp_path / "box.parquet"
    program = (
        f"import graspscan.io.writer as w; w.ROW_GROUP_ROWS = {SMALL_GROUP_ROWS}\n"
        "from graspscan.cli import app; app(prog_name='graspscan')"
    )
    command = [sys.executable, "-c", program, "enumerate", str(BOX), *RUN, "-o", str(out), "--workers", "1",
               "--checkpoint-interval", "0", "--quiet"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 120
    while len(segments(out)) < 40 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert process.poll() is None, process.communicate()
    os.killpg(process.pid, signal.SIGKILL)
    process.communicate(timeout=30)
    assert 40 <= len(segments(out)) < CHUNKS and not out.exists()

    summary = run_enumerate(run_record(
        output=out, mu=DEFAULT_MU, mesh=BOX, n=45, seed=4, chunk_size=1000, workers=1, resume=True
    ))
    assert summary.resumed >= 40_000
    assert_same_run(out, reference)
    assert group_sizes(out) == sizes
