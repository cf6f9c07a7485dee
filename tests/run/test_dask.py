"""``--scheduler``: chunks on a real Dask cluster (a LocalCluster on 127.0.0.1) give the local rows."""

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
from tests.common import BOX

pytestmark = pytest.mark.subprocess  # every test here starts processes: the CLI, a Dask cluster

RUN = ["-n", "40", "--seed", "3", "--chunk-size", "1000"]  # 92 chunks, a few seconds on two workers


def enumerate_command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "graspscan.cli", "enumerate", str(BOX), *RUN, "-o", str(out), "--quiet", *extra]


def run(command: list[str], **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, timeout=120, env={**os.environ, **env})


def assert_same_run(path: Path, reference: Path) -> None:
    """Rows identical (values and row groups) and counts identical."""
    assert pq.read_table(path).equals(pq.read_table(reference))
    assert pq.ParquetFile(path).num_row_groups == pq.ParquetFile(reference).num_row_groups
    counts = json.loads(pq.ParquetFile(path).metadata.metadata[b"graspscan"])["counts"]
    assert counts == json.loads(pq.ParquetFile(reference).metadata.metadata[b"graspscan"])["counts"]
    assert counts["grasps"] == counts["rejected_fingers"] + counts["rejected_force"] + counts["rejected_torque"] + counts["exact_checks"]


@pytest.fixture(scope="module")
def local_output(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local") / "box.parquet"
    result = run(enumerate_command(out, "--workers", "2"))
    assert result.returncode == 0, result.stderr
    return out


@pytest.fixture(scope="module")
def cluster():
    """A scheduler and two single-threaded worker processes, on loopback only."""
    distributed = pytest.importorskip("distributed", reason="the dask extra is not installed: pip install 'graspscan[dask]'")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0"
    ) as local_cluster, distributed.Client(local_cluster) as client:
        yield local_cluster, client


def test_scheduler_output_equals_the_local_pool_for_the_same_seed(tmp_path, cluster, local_output):
    local_cluster, _ = cluster
    out = tmp_path / "box.parquet"
    result = run(enumerate_command(out, "--scheduler", local_cluster.scheduler_address))
    assert result.returncode == 0, result.stderr
    assert_same_run(out, local_output)
    assert not checkpoint_path_for(out).exists()


@pytest.mark.long
def test_a_worker_killed_mid_run_has_its_chunks_recomputed(tmp_path, cluster, local_output):
    """SIGKILL one worker process part-way: the scheduler reruns its chunks elsewhere; no row is missing."""
    local_cluster, client = cluster
    client.wait_for_workers(2, timeout=60)
    out = tmp_path / "box.parquet"
    process = subprocess.Popen(
        enumerate_command(out, "--scheduler", local_cluster.scheduler_address, "--checkpoint-interval", "0"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while not list(checkpoint_path_for(out).glob("chunks-*")) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)  # wait until chunks come back from the cluster
    assert process.poll() is None, process.communicate()
    victim = next(iter(client.run(os.getpid).values()))
    os.kill(victim, signal.SIGKILL)  # the worker's nanny starts a new one; its tasks are rescheduled
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    assert_same_run(out, local_output)


@pytest.mark.long
def test_scheduler_and_workers_together_is_a_usage_error():
    result = run(enumerate_command(Path("never.parquet"), "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"))
    assert result.returncode == 2 and "not both" in result.stderr


@pytest.mark.long
def test_an_unreachable_scheduler_is_one_line_and_exit_1(tmp_path):
    pytest.importorskip("distributed", reason="the dask extra is not installed: pip install 'graspscan[dask]'")
    out = tmp_path / "box.parquet"
    result = run(enumerate_command(out, "--scheduler", "tcp://127.0.0.1:9"), DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="1s")
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines[0].startswith("error: cannot reach the Dask scheduler at tcp://127.0.0.1:9"), result.stderr
    assert len(lines) == 1 and "Exception ignored" not in result.stderr, result.stderr  # nothing from Client.__del__
    assert "Traceback" not in result.stderr and list(tmp_path.iterdir()) == []


def test_without_the_dask_extra_the_error_names_the_install_command(tmp_path):
    """distributed made unimportable: one line naming pip install 'graspscan[dask]', exit 1."""
    out = tmp_path / "box.parquet"
    script = (
        "import sys; sys.modules['distributed'] = None; "  # importing it now raises ImportError
        "from graspscan.cli import app; "
        f"app(['enumerate', {str(BOX)!r}, '-n', '8', '-o', {str(out)!r}, '--scheduler', 'tcp://127.0.0.1:8786'])"
    )
    result = run([sys.executable, "-c", script])
    assert result.returncode == 1
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "pip install 'graspscan[dask]'" in lines[0], result.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_core_package_never_imports_dask():
    script = (
        "import sys, graspscan, graspscan.cli, graspscan.run.driver, graspscan.run.chunk, graspscan.run.checkpoint; "
        "graspscan.cli.app(['enumerate', '--help'], standalone_mode=False); "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    )
    result = run([sys.executable, "-c", script])
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"
