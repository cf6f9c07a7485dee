"""Nothing compiles at run time: no command, worker or library call imports numba (the kernels are built with the package)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.common import BOX, ROOT

# Runs graspscan commands in this process, one after the other, then says which compilers got imported.
IN_ONE_PROCESS = """
import json, sys
from graspscan.cli import app

def run(*arguments):
    try:
        app(list(arguments), prog_name="graspscan")
    except SystemExit as done:
        assert done.code in (0, None), (arguments, done.code)

for arguments in COMMANDS:
    run(*arguments)
print(json.dumps(sorted(m for m in ("numba", "llvmlite") if m in sys.modules)))
"""


def imported_compilers(tmp_path, commands) -> list[str]:
    """Run ``commands`` (graspscan argument lists) in one fresh process; the compiler modules it imported."""
    code = f"COMMANDS = {commands!r}\n" + IN_ONE_PROCESS
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.subprocess
def test_enumerate_quality_robust_check_and_verify_in_one_process_import_no_numba(tmp_path):
    """Regression: the first run after install compiled for 38 s, the first quality --robust for 26 s, check for 8 s."""
    box = str(tmp_path / "box.parquet")
    commands = [
        ["enumerate", str(BOX), "-n", "12", "--certificates", "-o", box, "--workers", "2", "--quiet"],
        ["quality", box, "--robust", "4", "--top", "5", "--quiet"],
        ["check", box, "0", "1", "2", "3"],
        ["verify", box],
    ]
    assert imported_compilers(tmp_path, commands) == []


@pytest.mark.subprocess
@pytest.mark.parametrize("options", [["--critical-friction"], ["--finger-radius", "0.05"], ["--all-grasps", "--no-margin"]],
                         ids=["critical-friction", "finger-radius", "labelled"])
def test_each_run_option_in_a_fresh_process_imports_no_numba(tmp_path, options):
    out = str(tmp_path / "box.parquet")
    assert imported_compilers(tmp_path, [["enumerate", str(BOX), "-n", "10", "-o", out, "--workers", "1", "--quiet", *options]]) == []


@pytest.mark.subprocess
def test_a_dask_worker_imports_no_numba():
    """A chunk run on a Dask worker process: the worker never imports numba (nothing to compile there either)."""
    distributed = pytest.importorskip("distributed")
    import numpy as np

    import graspscan
    from graspscan.run.enumeration import enumerate_grasps

    contacts = graspscan.sample_contacts(graspscan.load_mesh(BOX), 10, rng=0)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        run = enumerate_grasps(contacts, 0.5, scheduler=cluster.scheduler_address, chunk_size=60)
        table = run.table()
        with distributed.Client(cluster) as client:
            imported = client.run(lambda: sorted(m for m in ("numba", "llvmlite") if m in sys.modules))
    assert table.num_rows > 0 and run.counts.grasps == 210
    assert list(imported.values()) == [[]]
    assert np.all(np.diff(table.column("i").to_numpy()) >= 0)
