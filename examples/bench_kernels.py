"""Kernel benchmark: the compiled filter and the exact stage on one core.

    python examples/bench_kernels.py [--grasps 200000] [--contacts 100] [--seed 0] [--survivors 0]

Samples contacts on the bundled box with the paper's facet scheme, draws
distinct random four-finger grasps, and prints
  - filter throughput (grasps per second, one core) of the chunk worker's
    compiled filter, from ranks to survivors: unranking, gathering the four
    contacts, the five tests, the survivors' compaction and counts; on a
    rank range (a chunk: ``survivors_of_ranks``), on the random ranks
    (``survivors_of_rank_array``, each unranked afresh), and the range with
    the survivors' (m, 4, 3) gather for the exact stage (the worker's whole
    filter time),
  - exact-stage cost (microseconds per grasp, one core, setup included), on
    all the random grasps (--exact) and on the filter's survivors alone for
    each method (auto: the compiled kernel, Clarabel for what it leaves;
    clarabel: Clarabel for every grasp), with margins and verdicts only
    (--no-margin), wall and CPU time, how many grasps went to Clarabel and
    how many were undecided; the methods' verdicts must agree and their
    margins differ by at most 1e-7,
  - the compiled module's load time in a fresh process (its import and
    the check against its sources, ``compiled.loader.compiled_kernels``),
  - the filter's specificity (non-force-closure grasps it rejects / all
    non-force-closure grasps), from the exact verdict of every grasp,
  - and checks soundness: no force-closure grasp was rejected.
"""

from __future__ import annotations

import os

# One core, one thread: pin before numpy loads its BLAS.
for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(variable, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import math  # noqa: E402
import shlex  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import graspscan  # noqa: E402
from graspscan.run.paper_table import machine_info  # noqa: E402
from graspscan.exact import ExactStage, clarabel_socp  # noqa: E402
from graspscan.ranks import combinations_from_ranks, grasp_count  # noqa: E402
from graspscan.filter import (  # noqa: E402
    filter_tolerances,
    friction_half_angle,
    reasons_of_rank_array,
    survivors_of_rank_array,
    survivors_of_ranks,
)
from graspscan.codes import Reason  # noqa: E402
from graspscan.codes import Verdict

BOX = Path(__file__).resolve().parent.parent / "meshes" / "box.stl"


def best_of(repeats: int, function, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        started = clock()
        function()
        times.append(clock() - started)
    return min(times)


class ClarabelCounter:
    """Counts Clarabel's solves while active, a grasp a solve (a retried grasp counts twice)."""

    def __init__(self):
        self.grasps = 0
        self._solve = clarabel_socp.ClarabelSOCP.solve

    def __enter__(self):
        counter = self

        def counting(solver, grasp_matrix):
            counter.grasps += len(grasp_matrix)
            return counter._solve(solver, grasp_matrix)

        clarabel_socp.ClarabelSOCP.solve = counting
        return self

    def __exit__(self, *exc):
        clarabel_socp.ClarabelSOCP.solve = self._solve


FIRST_CALL = """
import time
started = time.perf_counter()
from graspscan.compiled.loader import compiled_kernels
imported = time.perf_counter()
compiled_kernels()
print(imported - started, time.perf_counter() - imported)
"""


def first_call_seconds() -> tuple[float, float]:
    """(import seconds, ``compiled_kernels()`` seconds) in a fresh interpreter."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", FIRST_CALL], env=env, check=True, capture_output=True, text=True)
    imported, first = (float(x) for x in out.stdout.split())
    return imported, first


def cpu_model() -> str:
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=200_000)
    parser.add_argument("--contacts", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--friction-angle", type=float, default=10.0)
    parser.add_argument("--exact", choices=["auto", "clarabel"], default="auto")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--survivors", type=int, default=0, help="time the exact stage on this many survivors (0: all)")
    parser.add_argument("--no-compile-time", action="store_true", help="skip the fresh-process load measurement")
    args = parser.parse_args()
    command = "python " + " ".join(shlex.quote(a) for a in sys.argv)
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    if not args.no_compile_time:
        load_import, load_first = first_call_seconds()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    mu = math.tan(math.radians(args.friction_angle))
    theta = friction_half_angle(mu)
    rng = np.random.default_rng(args.seed)
    contacts = graspscan.sample_contacts(graspscan.load_mesh(BOX), args.contacts, rng=rng)
    ranks = np.sort(rng.choice(grasp_count(args.contacts), size=args.grasps, replace=False))
    combos = combinations_from_ranks(ranks, args.contacts)
    points, normals = contacts.points[combos], contacts.normals[combos]

    tolerances = filter_tolerances()
    points_n, normals_n = (np.require(a, np.float64, ("C", "W")) for a in (contacts.points, contacts.normals))
    first = (grasp_count(args.contacts) - args.grasps) // 2  # a chunk from the middle of the rank space
    survivors_of_ranks(points_n, normals_n, first, first + 10, theta, *tolerances)  # load the kernels first
    survivors_of_rank_array(points_n, normals_n, ranks[:10], theta, *tolerances)

    def range_and_gather():
        combos_kept = survivors_of_ranks(points_n, normals_n, first, first + args.grasps, theta, *tolerances)[0]
        return points_n[combos_kept], normals_n[combos_kept]

    filter_seconds = best_of(3, lambda: survivors_of_ranks(points_n, normals_n, first, first + args.grasps, theta, *tolerances))
    array_seconds = best_of(3, lambda: survivors_of_rank_array(points_n, normals_n, ranks, theta, *tolerances))
    gather_seconds = best_of(3, range_and_gather)
    reasons = reasons_of_rank_array(points_n, normals_n, ranks, theta, *tolerances)

    exact_seconds = 0.0
    verdicts = np.empty(len(points), dtype=np.int8)
    block = 20_000
    for start in range(0, len(points), block):
        stop = min(start + block, len(points))
        started = time.perf_counter()
        verdicts[start:stop] = ExactStage(mu, method=args.exact).decide(points[start:stop], normals[start:stop]).verdict
        exact_seconds += time.perf_counter() - started

    closure = verdicts == Verdict.FORCE_CLOSURE
    passed = reasons == Reason.PASSED
    timed = np.flatnonzero(passed)
    if 0 < args.survivors < timed.size:
        timed = np.sort(np.random.default_rng(args.seed).choice(timed, args.survivors, replace=False))
    survivor_points, survivor_normals = points[timed], normals[timed]
    survivor_count = max(timed.size, 1)
    survivors = {}
    for method in ("auto", "clarabel"):
        for want_margin in (True, False):
            stage = ExactStage(mu, want_margin=want_margin, method=method)
            stage.decide(survivor_points[:8], survivor_normals[:8])  # load the compiled kernel first
            run = lambda: stage.decide(survivor_points, survivor_normals)  # noqa: E731
            wall = best_of(args.repeats, run) / survivor_count
            cpu = best_of(args.repeats, run, time.process_time) / survivor_count
            with ClarabelCounter() as sent:
                decided = run()
            survivors[method, want_margin] = wall, cpu, sent.grasps, decided
    reference = survivors["clarabel", True][3]
    for key, (_, _, _, decided) in survivors.items():
        if not np.array_equal(decided.verdict, reference.verdict):
            raise SystemExit(f"verdicts of {key} differ from Clarabel's with margins")
    margin_difference = np.abs(survivors["auto", True][3].margin - reference.margin).max(initial=0.0)
    if margin_difference > 1e-7:
        raise SystemExit(f"auto and Clarabel margins differ by {margin_difference:.2e} > 1e-7")
    non_closure = ~closure
    specificity = np.count_nonzero(~passed & non_closure) / max(np.count_nonzero(non_closure), 1)
    unsound = np.count_nonzero(closure & ~passed)

    machine = machine_info(workers=1)
    from graspscan.compiled.loader import compiled_kernels

    print(f"command: {command}")
    print(f"date: {date}")
    print(f"machine: {cpu_model()} (lscpu), {machine['cores']} cores visible, benchmark pinned to 1 core")
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"python {machine['python']}, numpy {machine['numpy']}, kernels built by numba {compiled_kernels().manifest['numba']}, clarabel {machine['clarabel']}, "
          f"graspscan {machine['graspscan']}")
    if not args.no_compile_time:
        print(f"compiled module: loaded and checked in {load_first:.3f} s in a fresh process (import {load_import:.2f} s)")
    print(f"{args.grasps:,} random grasps of {args.contacts} facet-sampled contacts on {BOX.name}, "
          f"mu = tan({args.friction_angle:g} deg)")
    print(f"filter, a rank range of {args.grasps:,}: {args.grasps / filter_seconds:,.0f} grasps/s  "
          f"({filter_seconds:.3f} s, best of 3; unrank, gather, five tests, compaction)")
    print(f"filter, the same plus the survivors' gather: {args.grasps / gather_seconds:,.0f} grasps/s  ({gather_seconds:.3f} s)")
    print(f"filter, the random ranks (each unranked): {args.grasps / array_seconds:,.0f} grasps/s  ({array_seconds:.3f} s)")
    print(f"exact stage: {exact_seconds / args.grasps * 1e6:.1f} us/grasp on all grasps  (--exact {args.exact}, setup "
          f"included, {exact_seconds:.1f} s; undecided {np.count_nonzero(verdicts == Verdict.UNDECIDED)})")
    print(f"exact stage per filter survivor ({timed.size:,} of {np.count_nonzero(passed):,} survivors, best of {args.repeats}):")
    for (method, want_margin), (wall, cpu, sent, decided) in survivors.items():
        mode = "margins" if want_margin else "verdicts only (--no-margin)"
        print(f"  --exact {method:8s} {mode:28s} {wall * 1e6:6.1f} us wall, {cpu * 1e6:6.1f} us CPU; "
              f"Clarabel solves per survivor {sent / survivor_count:5.3f}; undecided {np.count_nonzero(decided.verdict == Verdict.UNDECIDED)}")
    print(f"  largest margin difference, auto vs clarabel: {margin_difference:.1e}")
    print(f"specificity: {specificity:.4f}  (force closure {np.count_nonzero(closure):,}, "
          f"passed filter {np.count_nonzero(passed):,}, false positives {np.count_nonzero(passed & non_closure):,})")
    print(f"rejected by force test {np.count_nonzero(reasons == 1):,}, by torque tests {np.count_nonzero(reasons >= 2):,}")
    print(f"soundness: {unsound} force-closure grasps rejected by the filter")
    if unsound:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
