"""``enumerate --quality`` (``run.rated``): the new pair appears whole, with its quality, or not at all."""

from __future__ import annotations

import pyarrow.parquet as pq

from graspscan.io.files import file_sha256
from graspscan.io.paths import contacts_path_for
from graspscan.io.paths import checkpoint_path_for
from tests.common import BOX, invoke


def test_an_interrupt_in_the_quality_phase_left_the_grasps_file_without_quality(tmp_path, monkeypatch):
    """Ctrl-C while rating exited 130 but left the new grasps file, unrated, at the output. Now the old pair stays
    (its sha256 unchanged), nothing staged is left, the finished chunks stay, and --resume completes with quality."""
    from graspscan.analysis import quality_run

    out = tmp_path / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 8, "-o", out, "--workers", 1, "-q").exit_code == 0
    before = {path.name: file_sha256(path) for path in (out, contacts_path_for(out))}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(quality_run, "rate_every_row", interrupted)
    result = invoke("enumerate", BOX, "-n", 10, "--quality", "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 130, result.output
    assert "--resume continues" in result.output
    assert {path.name: file_sha256(path) for path in (out, contacts_path_for(out))} == before
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".box.parquet.checkpoint")) == [
        "box.contacts.parquet", "box.parquet"
    ]
    assert any(checkpoint_path_for(out).glob("chunks-*"))
    monkeypatch.undo()
    result = invoke("enumerate", BOX, "-n", 10, "--quality", "--resume", "-o", out, "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    assert "epsilon_lo" in pq.read_schema(out).names and pq.read_metadata(out).num_rows > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["box.contacts.parquet", "box.parquet"]
    assert invoke("info", out).exit_code == 0


def test_the_summary_between_the_phases_says_nothing_is_written_yet(tmp_path, monkeypatch):
    """Regression: an interrupt while rating printed "wrote box.parquet and box.contacts.parquet" (the summary between
    the phases) and then "no output written"; the files appear only when the rating ends."""
    from graspscan.analysis import quality_run

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(quality_run, "rate_every_row", interrupted)
    out = tmp_path / "box.parquet"
    result = invoke("enumerate", BOX, "-n", 10, "--quality", "-o", out, "--workers", 1)
    assert result.exit_code == 130 and "force closure" in result.output and "rating them" in result.output
    assert "wrote" not in result.output and not out.exists()
    monkeypatch.undo()
    result = invoke("enumerate", BOX, "-n", 10, "--quality", "--resume", "-o", out, "--workers", 1)
    assert result.exit_code == 0 and result.output.count("wrote") == 1 and out.exists()
