"""A run that cannot write (a full disk, a file-size limit, a name too long) is one line, and the old pair survives."""

from __future__ import annotations

import errno
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from graspscan.run.label_sample import in_label_sample
from tests.common import BOX, ROOT, invoke, one_error_line


def pair_bytes(out: Path) -> list[bytes]:
    return [out.read_bytes(), out.with_name(out.name.replace(".parquet", ".contacts.parquet")).read_bytes()]


@pytest.fixture
def old_pair(tmp_path) -> Path:
    out = tmp_path / "a.parquet"
    assert invoke("enumerate", BOX, "-n", 8, "-o", out, "--workers", 1, "-q").exit_code == 0
    return out


@pytest.mark.parametrize("code", [errno.EFBIG, errno.ENOSPC])
@pytest.mark.parametrize("checkpoint", [[], ["--no-checkpoint"]])
def test_a_write_error_in_enumerate_is_one_line_and_the_old_pair_survives(old_pair, monkeypatch, code, checkpoint):
    """Regression: a full disk or a file-size limit while writing the rows was an OSError traceback."""
    old = pair_bytes(old_pair)
    write_batch = pq.ParquetWriter.write_batch

    def full_disk(self, batch, *args, **kwargs):
        if batch.num_rows and "margin" in batch.schema.names:
            raise OSError(code, f"Error writing bytes to file. Detail: [errno {code}] {os.strerror(code)}")
        return write_batch(self, batch, *args, **kwargs)

    monkeypatch.setattr(pq.ParquetWriter, "write_batch", full_disk)
    result = invoke("enumerate", BOX, "-n", 12, "--seed", 0, "-o", old_pair, "--workers", 1, "-q", *checkpoint)
    one_error_line(result, "cannot write", old_pair.name, os.strerror(code))
    assert pair_bytes(old_pair) == old
    assert sorted(p.name for p in old_pair.parent.iterdir()) == ["a.contacts.parquet", "a.parquet"]


@pytest.mark.subprocess
def test_enumerate_under_a_file_size_limit_is_one_line_and_the_old_pair_survives(old_pair):
    """Regression: (ulimit -f 5; graspscan enumerate box.stl -n 30 -o a.parquet) was an Errno 27 traceback
    (here a 2 KB limit and n = 20)."""
    old = pair_bytes(old_pair)

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (2048, 2048))

    done = subprocess.run(
        [sys.executable, "-m", "graspscan", "enumerate", str(BOX), "-n", "20", "-o", str(old_pair), "--workers", "1", "-q"],
        env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=120, preexec_fn=limit,
    )
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 1 and len(lines) == 1 and lines[0].startswith("error:"), done.stderr
    assert os.strerror(errno.EFBIG) in lines[0]
    assert pair_bytes(old_pair) == old


def test_a_mesh_stem_too_long_for_the_default_output_name_is_one_line(tmp_path, monkeypatch):
    """Regression: a 250-character mesh stem made a default output name past 255 bytes: a traceback."""
    monkeypatch.chdir(tmp_path)
    mesh = tmp_path / ("x" * 250 + ".stl")
    mesh.write_bytes(BOX.read_bytes())
    one_error_line(invoke("enumerate", mesh.name, "-n", 6, "--workers", 1, "-q"), "255 bytes", "-o")
    assert sorted(p.name for p in tmp_path.iterdir()) == [mesh.name]


@pytest.mark.parametrize("length", [240, 246])
def test_a_long_output_name_works_though_its_lock_checkpoint_and_temporary_names_would_pass_name_max(tmp_path, length):
    """Regression: a 240-character -o was a traceback: .NAME.checkpoint, .NAME.lock and the temporary
    files' names passed 255 bytes."""
    out = tmp_path / ("y" * (length - len(".parquet")) + ".parquet")
    result = invoke("enumerate", BOX, "-n", 8, "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, out.name[: -len(".parquet")] + ".contacts.parquet"])
    assert invoke("info", out).exit_code == 0


def test_an_output_whose_contacts_name_would_pass_255_bytes_is_one_line(tmp_path):
    out = tmp_path / ("z" * 245 + ".parquet")  # 253 bytes: its .contacts.parquet is 262
    one_error_line(invoke("enumerate", BOX, "-n", 6, "-o", out, "--workers", 1, "-q"), "255 bytes")
    assert list(tmp_path.iterdir()) == []


def test_sample_rejected_with_seed_0_does_not_always_draw_rank_0():
    """Regression: the hash of rank 0 under seed 0 was 0, so rank 0 was drawn for any fraction > 0."""
    assert not in_label_sample(np.array([0]), 1e-300, 0)[0]
    for seed in (0, 1, 2**64 - 1):
        assert not in_label_sample(np.arange(100_000), 1e-12, seed).any()
        assert in_label_sample(np.arange(100_000), 1.0, seed).all()
