"""The start-up and speed figures of one graspscan install: every row of the compiled-at-install targets.

    python examples/bench_install.py [--rows ROW,ROW] [--repeats 3] [--source DIR] [--json out.json]

Run it with the interpreter of the install to measure (``/path/to/venv/bin/python
examples/bench_install.py``): the commands run are that venv's ``graspscan`` and
``python``, so two installs (say one whose kernels compile on first use, one
built ahead of time) are measured by the same script, one after the other, on
the same machine in the same hour. Rows (``--rows``, default all but the two
that build or install):

  first      ``graspscan enumerate meshes/box.stl`` right after install (a fresh,
             empty NUMBA_CACHE_DIR: what a kernel cache of a new install holds),
             then a second run with that cache; wall seconds and their ratio
  install    ``pip install SOURCE`` into a fresh venv (packages from pip's cache), wall (needs --source)
  n40        ``graspscan enumerate meshes/box.stl -n 40``, wall (median)
  check      ``graspscan check FILE I J K L`` on that run's file, wall (median), and
             the first check with an empty NUMBA_CACHE_DIR
  margins    ``graspscan enumerate meshes/box.stl --workers 2``, wall (median)
  no-margin  the same with ``--no-margin``
  filter     ``graspscan.positive_span_filter`` on 400,000 gathered grasps, one core, grasps/s (best)
  exact      ``graspscan.decide`` (margins) on those grasps' filter survivors, one core, us a survivor (best)
  memory     the driver's peak resident memory (VmHWM) during the ``margins`` run, MB
  suite      the default test suite in a fresh clone of SOURCE (a git repository): clone,
             ``pip install -e CLONE[test]`` into a fresh venv, ``python -m pytest -q``; pytest's wall (needs --source)

Every figure wants a quiet machine: the script prints the load average before
and after, the CPU, and the versions, and the table it prints carries them.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BOX = HERE.parent / "meshes" / "box.stl"
BIN = Path(sys.executable).parent
GRASPSCAN = str(BIN / "graspscan")
ROWS = ("first", "install", "n40", "check", "margins", "no-margin", "filter", "exact", "memory", "suite")
DEFAULT_ROWS = tuple(row for row in ROWS if row not in ("install", "suite"))

# One core, one thread: the library rows run in a child pinned to CPU 0 (taskset) with BLAS threads at 1.
ONE_CORE = """
import json, sys, time
import numpy as np
import graspscan
from graspscan.ranks import combinations_from_ranks, grasp_count
mesh = graspscan.load_mesh(sys.argv[1])
contacts = graspscan.sample_contacts(mesh, 100, rng=0)
mu, repeats = 0.17632698070846498, int(sys.argv[2])
ranks = np.sort(np.random.default_rng(0).choice(grasp_count(100), 400_000, replace=False))
combos = combinations_from_ranks(ranks, 100)
points, normals = contacts.points[combos], contacts.normals[combos]
def best(function):
    times = []
    for _ in range(repeats):
        started = time.perf_counter(); function(); times.append(time.perf_counter() - started)
    return min(times)
graspscan.positive_span_filter(points[:100], normals[:100], mu)  # the first call loads (or compiles) the kernels
filter_s = best(lambda: graspscan.positive_span_filter(points, normals, mu))
passed = graspscan.positive_span_filter(points, normals, mu)
survivors = points[passed], normals[passed]
graspscan.decide(survivors[0][:50], survivors[1][:50], mu)
exact_s = best(lambda: graspscan.decide(*survivors, mu))
print(json.dumps({"filter_grasps_per_s": len(points) / filter_s, "exact_us_per_survivor": 1e6 * exact_s / int(passed.sum()),
                  "survivors": int(passed.sum())}))
"""


def wall(command: list[str], env: dict | None = None, cwd: Path | None = None) -> float:
    started = time.perf_counter()
    done = subprocess.run(command, env={**os.environ, **(env or {})}, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    return time.perf_counter() - started


def median_wall(command: list[str], repeats: int, **options) -> float:
    return statistics.median(wall(command, **options) for _ in range(repeats))


def peak_driver_mb(command: list[str]) -> float:
    """The driver's own high-water resident memory (VmHWM of /proc/PID/status, polled), in MB."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    peak = 0
    while process.poll() is None:
        try:
            for line in Path(f"/proc/{process.pid}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    peak = max(peak, int(line.split()[1]))
        except OSError:
            break
        time.sleep(0.02)
    return peak / 1024


def machine() -> dict:
    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() else platform.processor()
    probe = ("import json, importlib.metadata as m\n"
             "def v(name):\n    try:\n        return m.version(name)\n    except m.PackageNotFoundError:\n        return None\n"
             "print(json.dumps({n: v(n) for n in ('graspscan', 'numpy', 'numba', 'clarabel', 'scipy', 'trimesh')}))")
    versions = json.loads(subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout)
    import graspscan

    tree = Path(graspscan.__file__).resolve().parent.parent
    commit = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version(), **versions,
            "graspscan_tree": str(tree), "commit": commit or None, "date_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="minutes")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", default=",".join(DEFAULT_ROWS), help=f"comma-separated, of {', '.join(ROWS)}")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--source", type=Path, help="the source tree for the install and suite rows")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    rows = [row.strip() for row in args.rows.split(",") if row.strip()]
    unknown = set(rows) - set(ROWS)
    if unknown or (set(rows) & {"install", "suite"} and args.source is None):
        parser.error(f"unknown rows {sorted(unknown)}" if unknown else "install and suite need --source")
    found: dict[str, object] = {"machine": machine(), "load_before": os.getloadavg()}
    work = Path(tempfile.mkdtemp(prefix="bench-install-"))
    try:
        out = str(work / "box.parquet")
        run = [GRASPSCAN, "enumerate", str(BOX), "-o", out, "--quiet"]
        if "first" in rows:
            cache = {"NUMBA_CACHE_DIR": str(work / "numba-cache")}
            found["first_s"] = wall(run, env=cache)
            found["second_s"] = wall(run, env=cache)
            found["first_over_second"] = found["first_s"] / found["second_s"]
        if "install" in rows:
            venv = work / "venv"
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
            found["install_s"] = wall([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", str(args.source)])
        small = str(work / "n40.parquet")
        if {"n40", "check"} & set(rows):
            found["n40_s"] = median_wall([GRASPSCAN, "enumerate", str(BOX), "-n", "40", "-o", small, "--quiet"], args.repeats)
        if "check" in rows:
            import pyarrow.parquet as pq

            first = pq.read_table(small, columns=["i", "j", "k", "l"]).slice(0, 1).to_pylist()[0]
            check = [GRASPSCAN, "check", small, *(str(first[c]) for c in "ijkl")]
            found["check_first_s"] = wall(check, env={"NUMBA_CACHE_DIR": str(work / "check-cache")})
            found["check_s"] = median_wall(check, args.repeats)
        if "margins" in rows:
            found["margins_s"] = median_wall([*run, "--workers", "2"], args.repeats)
        if "no-margin" in rows:
            found["no_margin_s"] = median_wall([*run, "--workers", "2", "--no-margin"], args.repeats)
        if {"filter", "exact"} & set(rows):
            pin = ["taskset", "-c", "0"] if shutil.which("taskset") else []
            one = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
            done = subprocess.run([*pin, sys.executable, "-c", ONE_CORE, str(BOX), str(args.repeats)],
                                  env={**os.environ, **one}, capture_output=True, text=True, check=True)
            found.update(json.loads(done.stdout.strip().splitlines()[-1]))
        if "memory" in rows:
            found["driver_peak_mb"] = peak_driver_mb([*run, "--workers", "2"])
        if "suite" in rows:
            clone, venv = work / "clone", work / "suite-venv"
            subprocess.run(["git", "clone", "--quiet", str(args.source), str(clone)], check=True)
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
            python = str(venv / "bin" / "python")
            subprocess.run([python, "-m", "pip", "install", "--quiet", "-e", f"{clone}[test]"], check=True)
            started = time.perf_counter()  # a failing test is a figure too: its summary line is kept, not lost
            done = subprocess.run([python, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=clone, capture_output=True, text=True)
            found["suite_s"] = time.perf_counter() - started
            found["suite_summary"] = (done.stdout.strip().splitlines() or [""])[-1]
            found["suite_passed"] = done.returncode == 0
    finally:
        shutil.rmtree(work, ignore_errors=True)
    found["load_after"] = os.getloadavg()
    print(json.dumps(found, indent=2))
    if args.json:
        args.json.write_text(json.dumps(found, indent=2) + "\n")


if __name__ == "__main__":
    main()
