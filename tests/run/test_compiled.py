"""The compiled kernels are compiled once: later processes load them from the cache, workers never compile."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from graspscan.run import compiled
from tests.common import BOX, ROOT

# A fresh process: the kernels, then the worker's every path (ranges, rank arrays, labelled rows,
# margins and verdicts only, no filter) on the box's contacts; then what numba compiled in all.
FRESH_PROCESS = """
import json
import numpy as np
from graspscan.run import compiled
from graspscan.run.chunk import ChunkEvaluator, evaluate_task
from graspscan.run.options import ExactOptions
from graspscan.surface.sampling import sample_contacts
from graspscan.surface.mesh import load_mesh

load = compiled.load_kernels()
contacts = sample_contacts(load_mesh(BOX), 14, rng=0)
for options in (ExactOptions(), ExactOptions(margin=False), ExactOptions(labelled=0.5, certificates=True)):
    for use_filter in (True, False):
        evaluator = ChunkEvaluator(contacts, 0.5, use_filter, options)
        evaluate_task(evaluator, (0, 1001))
        evaluate_task(evaluator, np.arange(3, 900, 7, dtype=np.int64))
missed, hit = compiled._cache_events(compiled._dispatchers())
print(json.dumps({"compiled": list(load.compiled), "loaded": list(load.loaded), "missed_later": sorted(missed)}))
"""


def _fresh(code: str, **env) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False,
        env={**os.environ, "PYTHONPATH": str(ROOT), **env},
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.subprocess
def test_a_fresh_process_against_a_warm_cache_compiles_nothing_on_any_worker_path():
    compiled.load_kernels()  # this process compiles what the cache lacks (a fresh checkout), and stores it
    found = _fresh(f"BOX = {str(BOX)!r}\n" + FRESH_PROCESS)
    assert found["compiled"] == []
    assert "graspscan.exact.kernels.decide_grasps" in found["loaded"]
    assert "graspscan.filter.chunks.survivors_of_ranks" in found["loaded"]
    assert found["missed_later"] == []  # the warm-up covered every signature a worker calls


def test_load_kernels_runs_once_per_process_and_announces_nothing_from_a_warm_cache():
    said = []
    first = compiled.load_kernels()
    again = compiled.load_kernels(lambda text, end="\n": said.append(text))
    assert again is first and said == []


def test_a_compiling_load_says_so_in_one_line_with_its_seconds(monkeypatch):
    said = []
    monkeypatch.setattr(compiled, "_done", None)
    monkeypatch.setattr(compiled, "_dispatchers", lambda: {})
    monkeypatch.setattr(compiled, "_warm_up_steps", lambda stage: [lambda: None] * 3)
    monkeypatch.setattr(compiled, "_cache_events", lambda dispatchers: ({"filter.chunks.survivors_of_ranks"}, set()))
    load = compiled.load_kernels(lambda text, end="\n": said.append(text + end))
    assert "".join(said).count("\n") == 1 and said[0] == compiled.COMPILING
    assert said[1].strip().endswith(" s") and load.compiled == ("filter.chunks.survivors_of_ranks",)
    assert compiled.load_kernels(lambda text, end="\n": said.append(text)) is load and len(said) == 2


def test_the_pool_gets_its_kernels_from_the_driver_before_it_starts(monkeypatch):
    from graspscan.run import executors

    order = []
    monkeypatch.setattr(executors, "load_kernels", lambda: order.append("kernels"))
    monkeypatch.setattr(executors, "ProcessPoolExecutor", lambda *args: order.append("pool"))
    executors.make_executor(None, 0.5, True, workers=2, task_count=2)
    assert order == ["kernels", "pool"]


@pytest.mark.subprocess
def test_a_read_only_install_caches_its_kernels_in_the_user_cache_folder(tmp_path):
    install = tmp_path / "install"
    shutil.copytree(ROOT / "graspscan", install / "graspscan", ignore=shutil.ignore_patterns("__pycache__"))
    for stage in ("filter", "exact"):
        # no folder can be made beside the sources (root writes through permissions: a file takes the name)
        (install / "graspscan" / stage / "__pycache__").write_text("")
    for path in install.rglob("*"):
        path.chmod(0o555 if path.is_dir() else 0o444)
    user_cache = tmp_path / "cache"
    code = (
        "import json\n"
        "from graspscan.filter import chunks as kernels\n"
        "from graspscan.exact import kernels as exact\n"
        "print(json.dumps([kernels.survivors_of_ranks.stats.cache_path, exact.decide_grasps.stats.cache_path]))\n"
    )
    environment = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"}
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=False,
        env={**environment, "PYTHONPATH": str(install), "XDG_CACHE_HOME": str(user_cache)},
    )
    assert done.returncode == 0, done.stderr
    for path in json.loads(done.stdout.strip().splitlines()[-1]):
        assert path.startswith(str(user_cache)), path
    for path in install.rglob("*"):
        path.chmod(0o755 if path.is_dir() else 0o644)  # so that pytest can remove tmp_path
