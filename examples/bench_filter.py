"""Filter benchmark: the compiled filter over every grasp of the box, one core.

    python examples/bench_filter.py [--contacts 100] [--chunk 50000] [--seed 0] [--no-compile-times]

Samples contacts on the bundled box with the paper's facet scheme and runs the
positive-span filter on EVERY grasp (all C(n, 4) ranks, 3.9 M at n = 100),
chunk by chunk as a worker does, and prints "filter incl. unrank and gather,
one core, grasps/s" for graspscan.filter.reasons_of_ranks (one compiled pass
per grasp) and survivors_of_ranks (the same, compacting the survivors), wall
and CPU time (the CPU figure is the one to quote on a shared machine). The
two must count the same passing and rejected grasps. Then, twice in a fresh
process: the first calls of the four chunk functions (the compiled module
loaded and checked against its sources).

Measured on the version whose kernels compiled on first use, 2026-12-16 18:01 UTC on an AMD EPYC (lscpu model name; 2 cores
shared with other jobs), python 3.11.7, numpy 2.4.6, numba 0.68.1,
``python examples/bench_filter.py``: reasons_of_ranks 5.03 M grasps/s CPU
(survivors_of_ranks 5.04 M); compile 18.8 s CPU (22.8 s wall), cache load
0.54 s (after a 0.44 s import). The same day, before torque_set and
separating_plane were called instead of inlined: 4.52 M grasps/s CPU and a
28.4 s CPU compile.

Earlier, measured 2026-12-16 17:12 UTC on an AMD EPYC (lscpu model name; 2 cores
shared with other jobs, so quote CPU time), python 3.11.7, numpy 2.4.6,
numba 0.68.1, ``python examples/bench_filter.py``: vectorized 0.80 M
grasps/s, kernel 5.07 M grasps/s (survivors_of_ranks 5.05 M), identical
codes on all 3,921,225 grasps; compile 27 s, cache load 0.6 s (after a
0.4 s import). Runs under load gave 0.69-0.90 M and 4.6-5.1 M grasps/s CPU.
(The vectorized numpy filter has since been removed: the compiled per-grasp
code is the filter's one implementation.)
"""

from __future__ import annotations

import os

# One core, one thread: pin before numpy loads its BLAS.
for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(variable, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import graspscan  # noqa: E402
from graspscan.run.paper_table import machine_info  # noqa: E402
from graspscan.ranks import grasp_count  # noqa: E402
import graspscan.filter as gsfilter  # noqa: E402
from graspscan.compiled.loader import compiled_kernels  # noqa: E402
from graspscan.filter import friction_half_angle  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
BOX = REPO / "meshes" / "box.stl"

#: Run in a fresh process: import, then the first call of each chunk entry point.
FIRST_CALLS = """
import time
started, started_cpu = time.perf_counter(), time.process_time()
import numpy as np
import graspscan.filter as gsfilter
imported, imported_cpu = time.perf_counter(), time.process_time()
p, n = np.ascontiguousarray(np.random.default_rng(0).normal(size=(2, 8, 3)))
args = (0.17, *gsfilter.filter_tolerances())
gsfilter.reasons_of_ranks(p, n, 0, 10, *args)
gsfilter.reasons_of_rank_array(p, n, np.arange(5), *args)
gsfilter.survivors_of_ranks(p, n, 0, 10, *args)
gsfilter.survivors_of_rank_array(p, n, np.arange(5), *args)  # the compiled module: imported and checked here
print(imported - started, time.perf_counter() - imported, time.process_time() - imported_cpu)
"""


def timed(function):
    """(result, wall seconds, CPU seconds) of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def kernel(points, normals, theta, start, stop, chunk):
    reasons = np.empty(stop - start, dtype=np.int8)
    tolerances = gsfilter.filter_tolerances()
    for a in range(start, stop, chunk):
        b = min(a + chunk, stop)
        reasons[a - start : b - start] = gsfilter.reasons_of_ranks(points, normals, a, b, theta, *tolerances)
    return reasons


def survivors(points, normals, theta, start, stop, chunk):
    tolerances = gsfilter.filter_tolerances()
    kept = force = torque = 0
    for a in range(start, stop, chunk):
        combos, _, f, t = gsfilter.survivors_of_ranks(points, normals, a, min(a + chunk, stop), theta, *tolerances)
        kept, force, torque = kept + len(combos), force + f, torque + t
    return kept, force, torque


def first_call_seconds(cache_dir: str) -> tuple[float, float, float]:
    """(import, first calls, their CPU) seconds in a fresh process (``cache_dir``: unused, nothing compiles)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", FIRST_CALLS], env=env, check=True, capture_output=True, text=True)
    imported, calls, calls_cpu = out.stdout.split()
    return float(imported), float(calls), float(calls_cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--contacts", type=int, default=100)
    parser.add_argument("--chunk", type=int, default=50_000, help="grasps per call, as a worker's chunk")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--friction-angle", type=float, default=10.0)
    parser.add_argument("--no-compile-times", action="store_true", help="skip the fresh-process first-call runs")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    theta = friction_half_angle(math.tan(math.radians(args.friction_angle)))
    contacts = graspscan.sample_contacts(graspscan.load_mesh(BOX), args.contacts, rng=args.seed)
    points = np.ascontiguousarray(contacts.points, dtype=np.float64)
    normals = np.ascontiguousarray(contacts.normals, dtype=np.float64)
    total = grasp_count(args.contacts)
    kernel(points, normals, theta, 0, 1_000, args.chunk)  # compile or load outside the timing
    survivors(points, normals, theta, 0, 1_000, args.chunk)

    got, ker_wall, ker_cpu = timed(lambda: kernel(points, normals, theta, 0, total, args.chunk))
    (kept, force, torque), sur_wall, sur_cpu = timed(lambda: survivors(points, normals, theta, 0, total, args.chunk))
    counts = np.bincount(got, minlength=6)

    machine = machine_info(workers=1)
    print(f"date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC")
    print(f"command: python {' '.join(sys.argv)}")
    print(f"machine: {machine['cpu']}, {machine['cores']} cores visible, benchmark pinned to 1 core")
    print(f"python {machine['python']}, numpy {machine['numpy']}, kernels built by numba {compiled_kernels().manifest['numba']}")
    print(f"every grasp: {total:,} of {args.contacts} facet-sampled contacts on {BOX.name}, "
          f"mu = tan({args.friction_angle:g} deg), chunks of {args.chunk:,}")
    print("filter incl. unrank and gather, one core, grasps/s (wall; CPU):")
    for name, wall, cpu in (("reasons_of_ranks", ker_wall, ker_cpu), ("survivors_of_ranks", sur_wall, sur_cpu)):
        print(f"  {name:26s} {total / wall:12,.0f}  ({wall:6.2f} s);  {total / cpu:12,.0f}  ({cpu:6.2f} s CPU)")
    print(f"codes: passed {counts[0]:,}, force {counts[1]:,}, torque {counts[2:].sum():,} "
          f"(about contacts 0..3: {', '.join(f'{c:,}' for c in counts[2:])})")
    if (kept, force, torque) != (counts[0], counts[1], counts[2:].sum()):
        raise SystemExit("survivors_of_ranks counts differ from reasons_of_ranks")
    if not args.no_compile_times:
        with tempfile.TemporaryDirectory() as cache:
            imported, compiled, compiled_cpu = first_call_seconds(cache)
            reimported, loaded, loaded_cpu = first_call_seconds(cache)
        print(f"first calls of the four chunk functions in a fresh process (the compiled module loaded and checked): "
              f"{compiled:.2f} s ({compiled_cpu:.2f} s CPU), after importing graspscan.filter in {imported:.2f} s; "
              f"again {loaded:.2f} s ({loaded_cpu:.2f} s CPU)")


if __name__ == "__main__":
    main()
