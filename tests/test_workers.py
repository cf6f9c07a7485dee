"""``workers.worker_pool``: the one pool set-up, whose workers end quietly when their driver is gone."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.common import BOX, ROOT


def _children(pid: int) -> list[int]:
    try:
        return [int(child) for child in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for its reaper has ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.subprocess
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads the process tree from /proc")
def test_pool_workers_computed_on_and_printed_broken_pipes_after_their_driver_was_killed(tmp_path):
    """SIGKILL of enumerate's driver: its workers finished their chunks and printed BrokenPipeError tracebacks. Now
    they end within a second or two, and print nothing."""
    driver = subprocess.Popen(
        [sys.executable, "-m", "graspscan", "enumerate", str(BOX), "-n", "60", "--workers", "2", "-q", "--no-checkpoint",
         "-o", str(tmp_path / "out.parquet")],
        env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while len(workers := _children(driver.pid)) < 2 and time.monotonic() < deadline and driver.poll() is None:
            time.sleep(0.1)
        assert len(workers) == 2, driver.poll()
        time.sleep(0.5)  # the workers are in their first chunks
        driver.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        driver.wait(timeout=10)
        while any(_alive(worker) for worker in workers) and time.monotonic() - killed < 20:
            time.sleep(0.05)
        gone_after = time.monotonic() - killed
        stderr = driver.stderr.read()  # every writer of the pipe has ended
    finally:
        for worker in _children(driver.pid):
            os.kill(worker, signal.SIGKILL)
        driver.stderr.close()
    assert gone_after < 3, f"workers still computing {gone_after:.1f} s after their driver was killed"
    assert "Traceback" not in stderr and "BrokenPipeError" not in stderr, stderr


def test_every_pool_is_made_by_worker_pool():
    """One set-up for every stage's pool: no other module makes a multiprocessing pool of its own."""
    made_elsewhere = [
        str(path.relative_to(ROOT)) for path in (ROOT / "graspscan").rglob("*.py")
        if path.name != "workers.py" and re.search(r"\.Pool\(|get_context\(", path.read_text())
    ]
    assert made_elsewhere == []
