"""Progress in a log: plain lines every few seconds when stderr is no terminal, never a control character."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from graspscan.cli import progress
from graspscan.cli.progress import StatusLines, status_line
from tests.common import BOX, ROOT


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_status_lines_come_once_an_interval_and_a_last_line_at_the_end(capsys):
    clock = Clock()
    with StatusLines("grasps", interval_s=5.0, clock=clock) as lines:
        lines.start(1000)
        for done in range(100, 1001, 100):
            clock.now += 1.0
            lines.advance(done, "force closure 3")
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "grasps 500/1,000 (50.0%), force closure 3; 100/s, elapsed 0:00:05, ETA 0:00:05",
        "grasps 1,000/1,000 (100.0%), force closure 3; 100/s, elapsed 0:00:10, done",
    ]


def test_grasps_resumed_from_a_checkpoint_are_counted_but_not_in_the_rate(capsys):
    clock = Clock()
    lines = StatusLines("grasps", interval_s=1.0, clock=clock)
    lines.start(1000)
    lines.resume(600)
    clock.now += 2.0
    lines.advance(800)
    assert capsys.readouterr().err == "grasps 800/1,000 (80.0%); 100/s, elapsed 0:00:02, ETA 0:00:02\n"


def test_no_last_line_when_the_run_fails(capsys):
    with pytest.raises(RuntimeError):
        with StatusLines("grasps", interval_s=5.0, clock=Clock()) as lines:
            lines.start(10)
            raise RuntimeError
    assert capsys.readouterr().err == ""


def test_a_status_line_is_one_plain_line_whatever_it_quotes(capsys, monkeypatch):
    """A name from a file (an object, a path) cannot move the cursor or colour the log."""
    monkeypatch.setattr(progress, "stderr_is_terminal", lambda: False)
    status_line("object \x1b[31mred\x1b[0m\rback\nnext: done")
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and not re.search(r"[\x00-\x09\x0b-\x1f\x7f]", err), repr(err)
    assert "object" in err and "next: done" in err


@pytest.mark.subprocess
def test_enumerate_with_stderr_to_a_file_writes_periodic_plain_lines(tmp_path):
    """stderr redirected to a file (a batch job's log): lines of done/total, rate and ETA, then a last one; no \\r, no ANSI."""
    out, log = tmp_path / "box.parquet", tmp_path / "job.log"
    program = (
        "import graspscan.cli.progress as p; p.PLAIN_INTERVAL_S = 0.02\n"
        "from graspscan.cli import app; app(prog_name='graspscan')"
    )
    command = [sys.executable, "-c", program, "enumerate", str(BOX), "-n", "40", "--seed", "3", "--chunk-size", "300",
               "-o", str(out), "--workers", "1"]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "FORCE_COLOR": "1"}  # colour asked for: still none in a log
    with open(log, "wb") as stderr:
        done = subprocess.run(command, stdout=subprocess.PIPE, stderr=stderr, env=env, timeout=600)
    assert done.returncode == 0, log.read_text()
    text = log.read_bytes()
    assert not re.search(rb"[\x00-\x09\x0b-\x1f\x7f]", text), text[:400]
    lines = text.decode().splitlines()
    counted = [line for line in lines if line.startswith("grasps ")]
    assert len(counted) >= 3, lines
    assert all(re.fullmatch(r"grasps [\d,]+/91,390 \([\d.]+%\), force closure [\d,]+; [\d,]+/s, elapsed \d:\d\d:\d\d, "
                            r"ETA \d:\d\d:\d\d", line) for line in counted[:-1]), counted
    assert counted[-1].startswith("grasps 91,390/91,390 (100.0%)") and counted[-1].endswith(", done")
    done_so_far = [int(line.split()[1].split("/")[0].replace(",", "")) for line in counted]
    assert done_so_far == sorted(done_so_far)
    assert b"wrote" in done.stdout  # the summary stays on stdout
