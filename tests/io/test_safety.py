"""Data safety: no input overwritten, one writer per output, the pair always matches,
checkpoint segments carry their run's identity, untrusted metadata read safely.

Concurrent writers in real processes are tested in ``tests/run/test_resume.py``
(``test_a_second_run_on_a_live_output_is_refused_naming_the_holder_and_resume_refuses_its_rows``).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from graspscan.cli import app
from graspscan.constants import DEFAULT_MU
from graspscan.io.metadata import CONTACTS_DIGEST_KEY
from graspscan.io.paths import contacts_path_for
from graspscan.record import RunRecord, run_record
from graspscan.run.driver import run_enumerate
from tests.common import BOX, ROOT, invoke, one_error_line, runner


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` (hidden ones too) -> its bytes."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    """A finished run of 8 contacts on a copy of the box (so the recorded mesh is in the folder)."""
    folder = tmp_path_factory.mktemp("small_run")
    shutil.copy(BOX, folder / "m.stl")
    out = folder / "box30.parquet"
    result = invoke("enumerate", folder / "m.stl", "-n", 8, "-o", out, "--workers", 1, "--quiet")
    assert result.exit_code == 0, result.output
    return out


# --------------------------------------------------------------------------
# no input is ever overwritten


@pytest.mark.subprocess
def test_no_input_is_overwritten_the_default_contacts_workflow_in_real_processes(tmp_path):
    """sample to ./contacts.parquet, then enumerate --contacts it with the default output."""
    assert invoke("sample", BOX, "-n", 12, "-o", tmp_path / "contacts.parquet").exit_code == 0  # sample's default name
    contacts = (tmp_path / "contacts.parquet").read_bytes()
    done = subprocess.run(
        [sys.executable, "-m", "graspscan", "enumerate", "--contacts", "contacts.parquet", "-q", "--workers", "1"],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "contacts.parquet").read_bytes() == contacts
    assert pq.read_table(tmp_path / "contacts.grasps.parquet").column_names == ["i", "j", "k", "l", "margin"]
    written = pq.read_table(tmp_path / "contacts.grasps.contacts.parquet")  # the same contacts, the run's parameters added
    assert written.replace_schema_metadata(None).equals(pq.read_table(tmp_path / "contacts.parquet").replace_schema_metadata(None))


@pytest.mark.parametrize(
    "args, words",
    [
        (["enumerate", "{m}", "-n", 10, "-q", "-o", "{m}"], ["grasps file", "mesh"]),
        (["enumerate", "{m}", "-n", 10, "-q", "-o", "{hard}"], ["grasps file", "mesh"]),  # a hard link to the mesh
        (["enumerate", "{m}", "-n", 10, "-q", "-o", "{soft}"], ["grasps file", "mesh"]),  # a symbolic link to it
        (["enumerate", "{m}", "-q", "-o", "{d}/m.stl.parquet", "--contacts", "{d}/m.stl.contacts.parquet"],
         ["contacts output", "contacts file"]),
        (["enumerate", "{m}", "-n", 10, "-q", "-o", "{d}/box30.contacts.parquet"], ["contacts file"]),
        (["sample", "{m}", "-o", "{m}"], ["contacts output", "mesh"]),
        (["show", "{d}/box30.parquet", "-o", "{d}/box30.parquet"], ["scene", "grasps file"]),
        (["show", "{d}/box30.parquet", "--png", "{d}/box30.contacts.parquet"], ["picture", "contacts file"]),
        (["show", "{d}/box30.parquet", "-o", "{m}"], ["scene", "mesh"]),  # the mesh the run recorded
    ],
)
def test_no_input_is_overwritten_an_output_equal_to_an_input_is_refused_before_any_work(small_run, args, words):
    folder = small_run.parent
    mesh = folder / "m.stl"
    for name, make in (("hard.stl", os.link), ("soft.stl", os.symlink)):
        if not (folder / name).exists():
            make(mesh, folder / name)
    if not (folder / "m.stl.contacts.parquet").exists():
        shutil.copy(contacts_path_for(small_run), folder / "m.stl.contacts.parquet")
    before = snapshot(folder)
    paths = {"{m}": mesh, "{hard}": folder / "hard.stl", "{soft}": folder / "soft.stl", "{d}": folder}
    for key, value in paths.items():
        args = [str(a).replace(key, str(value)) for a in args]
    one_error_line(invoke(*args), "refusing to write", *words)
    assert snapshot(folder) == before  # nothing written, not even a checkpoint or a lock file


def test_default_output_name_keeps_the_full_stem(tmp_path, monkeypatch):
    """Regression: part.v1.stl and part.v2.stl both wrote ./part.parquet."""
    monkeypatch.chdir(tmp_path)
    shutil.copy(BOX, tmp_path / "part.v1.stl")
    assert invoke("enumerate", "part.v1.stl", "-n", 6, "-q", "--workers", 1).exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part.v1.contacts.parquet", "part.v1.parquet", "part.v1.stl"]


# --------------------------------------------------------------------------
# the grasps/contacts pair always matches


def test_the_pair_always_matches_a_failed_last_rename_leaves_the_old_pair(tmp_path, monkeypatch):
    out = tmp_path / "box.parquet"
    request = run_record(output=out, mu=DEFAULT_MU, mesh=BOX, n=8, seed=1, workers=1)
    run_enumerate(request)
    pair = (out, contacts_path_for(out))
    old = [path.read_bytes() for path in pair]
    replace = os.replace

    def failing_replace(source, target):
        if Path(target) == out:
            raise OSError(errno.EIO, "Input/output error")
        return replace(source, target)

    monkeypatch.setattr(os, "replace", failing_replace)
    result = invoke("enumerate", BOX, "-n", 8, "--seed", 2, "-o", out, "--workers", 1, "-q")
    one_error_line(result, "Input/output error")
    assert [path.read_bytes() for path in pair] == old  # not the new contacts beside the old grasps


def test_the_pair_always_matches_the_grasps_record_their_contacts_digest_and_readers_refuse_another(small_run, tmp_path):
    folder = tmp_path / "run"
    shutil.copytree(small_run.parent, folder)
    grasps, contacts = folder / small_run.name, contacts_path_for(folder / small_run.name)
    recorded = json.loads(pq.ParquetFile(grasps).metadata.metadata[b"graspscan"])[CONTACTS_DIGEST_KEY]
    assert recorded == hashlib.sha256(contacts.read_bytes()).hexdigest()
    assert invoke("info", grasps).exit_code == 0 and invoke("check", contacts, 0, 1, 2, 3).exit_code == 0
    assert invoke("sample", BOX, "-n", 8, "--seed", 9, "-o", tmp_path / "other.parquet").exit_code == 0
    shutil.copy(tmp_path / "other.parquet", contacts)  # another run's contacts (sample itself refuses to write there)
    for args in (["show", grasps, "-o", tmp_path / "s.glb"], ["info", grasps], ["check", contacts, 0, 1, 2, 3]):
        one_error_line(invoke(*args), "does not belong to", grasps.name)
    assert not (tmp_path / "s.glb").exists()


# --------------------------------------------------------------------------
# checkpoint segments carry their run's identity


def test_resume_ignores_segments_another_run_renamed_into_the_checkpoint(tmp_path):
    """A run that lost its checkpoint (a second run deleted it) keeps renaming segments into the
    folder; --resume must not trust them: the file is the uninterrupted run's."""
    settings = dict(mu=DEFAULT_MU, mesh=BOX, n=20, chunk_size=500, workers=1, checkpoint_interval_s=0.0)
    reference = run_enumerate(run_record(output=tmp_path / "ref.parquet", seed=2, checkpoint=False, **{
        k: v for k, v in settings.items() if k != "checkpoint_interval_s"})).output

    def stopped_after(output: Path, seed: int, chunks: int) -> RunRecord:
        request = run_record(output=output, seed=seed, **settings)
        seen = []

        def on_chunk(counts):
            seen.append(1)
            if len(seen) == chunks:
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            run_enumerate(request, on_chunk=on_chunk)
        return request

    ours = stopped_after(tmp_path / "out.parquet", seed=2, chunks=2)
    stopped_after(tmp_path / "other.parquet", seed=1, chunks=8)
    ours_folder, other_folder = (tmp_path / ".out.parquet.checkpoint"), (tmp_path / ".other.parquet.checkpoint")
    for segment in sorted(other_folder.glob("chunks-*"))[2:]:  # the other run's chunks 2..7, under their names
        shutil.copy(segment, ours_folder / segment.name)
    summary = run_enumerate(ours.changed(resume=True))
    assert summary.resumed == 1000
    assert pq.read_table(summary.output).equals(pq.read_table(reference))


# --------------------------------------------------------------------------
# untrusted metadata


def forged(folder: Path, raw: bytes, name: str = "forged.parquet") -> Path:
    """A grasps-shaped Parquet file whose ``graspscan`` metadata is ``raw``."""
    table = pa.table({c: pa.array([k], pa.uint16()) for k, c in enumerate("ijkl")} | {"margin": pa.array([0.5], pa.float32())})
    path = folder / name
    pq.write_table(table.replace_schema_metadata({b"graspscan": raw}), path)
    return path


GOOD_METADATA = {
    "version": "0.1.0", "mu": 0.2, "n": 8, "mesh": None,
    "counts": {"grasps": 70, "rejected_force": 1, "rejected_torque": 2, "exact_checks": 67, "force_closure": 1},
}


@pytest.mark.parametrize(
    "raw, problem",
    [
        (b"{not json", "not JSON"),
        (b"[1, 2, 3]", "expected a JSON object, got a list"),
        (b"42", "expected a JSON object, got a number"),
        (json.dumps({**GOOD_METADATA, "counts": {k: str(v) for k, v in GOOD_METADATA["counts"].items()}}).encode(), "counts"),
        (json.dumps({k: v for k, v in GOOD_METADATA.items() if k != "mu"}).encode(), "'mu' is missing"),
        (json.dumps({**GOOD_METADATA, "mu": "0.2"}).encode(), "'mu' must be a number"),
        (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    ],
)
def test_forged_metadata_is_one_line_for_info_and_show(tmp_path, raw, problem):
    path = forged(tmp_path, raw)
    for args in (["info", path], ["show", path, "-o", tmp_path / "s.glb"]):
        line = one_error_line(invoke(*args), "forged.parquet: graspscan metadata is not valid:", problem)
        assert len(line) < 300


def test_info_prints_metadata_as_plain_text_with_control_characters_escaped(tmp_path):
    hostile = "[red]boom[/red] \x1b[31mred\x1b[0m \x1b]8;;http://evil.example\x1b\\link\x1b]8;;\x1b\\ \u202eevil"
    counts = {**GOOD_METADATA["counts"], "later_count": "[blink]\x1b[5m"}  # a count this version does not know
    path = forged(tmp_path, json.dumps({**GOOD_METADATA, "mesh": hostile, "sampler": "[bold]x", "counts": counts}).encode())
    result = runner.invoke(app, ["info", str(path)], color=True)  # piped: no terminal
    assert result.exit_code == 0, result.output
    assert "\x1b" not in result.output and "\u202e" not in result.output
    assert "[red]boom[/red]" in result.output and "[bold]x" in result.output
    assert "\\x1b[31mred" in result.output and "\\u202eevil" in result.output and "[blink]\\x1b[5m" in result.output
