"""Kernel benchmark: the vectorized filter and the exact test on one core.

    python examples/bench_kernels.py [--grasps 200000] [--contacts 100] [--seed 0]

Samples contacts on the bundled box with the paper's facet scheme, draws
distinct random four-finger grasps, and prints
  - filter throughput (grasps per second, one core),
  - exact-test cost (microseconds per grasp, one core, setup included),
  - the filter's specificity (non-force-closure grasps it rejects / all
    non-force-closure grasps), from the exact verdict of every grasp,
  - the exact stage per method on the filter survivors (full rank): Clarabel,
    the batched interior-point method with margins and verdicts only (best of
    3, one core), how many it settles, and its largest margin difference from
    Clarabel on the settled ones,
  - and checks soundness: no force-closure grasp was rejected.
"""

from __future__ import annotations

import os

# One core, one thread: pin before numpy loads its BLAS.
for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(variable, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import graspscan  # noqa: E402
from graspscan.bench import machine_info  # noqa: E402
from graspscan.batched_socp import solve_batch  # noqa: E402
from graspscan.closure import MarginSolver, full_rank, grasp_matrices, margins_of, normalized_positions  # noqa: E402
from graspscan.combinations import combinations_from_ranks, grasp_count  # noqa: E402
from graspscan.constants import tol  # noqa: E402
from graspscan.span import PASSED, friction_half_angle, reasons_of  # noqa: E402

BOX = Path(__file__).resolve().parent.parent / "meshes" / "box.stl"


def best_of(repeats: int, function, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        started = clock()
        function()
        times.append(clock() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=200_000)
    parser.add_argument("--contacts", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--friction-angle", type=float, default=10.0)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    mu = math.tan(math.radians(args.friction_angle))
    theta = friction_half_angle(mu)
    rng = np.random.default_rng(args.seed)
    contacts = graspscan.sample_contacts(graspscan.load_mesh(BOX), args.contacts, rng=rng)
    ranks = np.sort(rng.choice(grasp_count(args.contacts), size=args.grasps, replace=False))
    combos = combinations_from_ranks(ranks, args.contacts)
    points, normals = contacts.points[combos], contacts.normals[combos]

    filter_seconds = best_of(3, lambda: reasons_of(points, normals, theta))
    reasons = reasons_of(points, normals, theta)

    exact_seconds = 0.0
    margins = np.empty(len(points))
    block = 20_000
    for start in range(0, len(points), block):
        stop = min(start + block, len(points))
        started = time.perf_counter()
        margins[start:stop] = margins_of(points[start:stop], normals[start:stop], MarginSolver(mu))
        exact_seconds += time.perf_counter() - started

    closure = margins > tol.margin
    passed = reasons == PASSED

    survivors = grasp_matrices(normalized_positions(points[passed]), normals[passed])
    survivors = survivors[full_rank(survivors)]
    # Wall and CPU seconds: on a shared machine the CPU time is the stable figure.
    clarabel = [
        best_of(1, lambda: np.concatenate([MarginSolver(mu).solve(survivors[a : a + block]) for a in range(0, len(survivors), block)]), clock)
        for clock in (time.perf_counter, time.process_time)
    ]
    reference = np.concatenate([MarginSolver(mu).solve(survivors[a : a + block]) for a in range(0, len(survivors), block)])
    batched_seconds = [best_of(3, lambda: solve_batch(survivors, mu), clock) for clock in (time.perf_counter, time.process_time)]
    verdict_seconds = [
        best_of(3, lambda: solve_batch(survivors, mu, want_margin=False), clock) for clock in (time.perf_counter, time.process_time)
    ]
    batched = solve_batch(survivors, mu)
    verdicts = solve_batch(survivors, mu, want_margin=False)
    difference = np.abs(batched.margin - reference)[batched.settled]
    non_closure = ~closure
    specificity = np.count_nonzero(~passed & non_closure) / max(np.count_nonzero(non_closure), 1)
    unsound = np.count_nonzero(closure & ~passed)

    machine = machine_info(workers=1)
    print(f"machine: {machine['cpu']}, {machine['cores']} cores visible, benchmark pinned to 1 core")
    print(f"python {machine['python']}, numpy {machine['numpy']}, clarabel {machine['clarabel']}, graspscan {machine['graspscan']}")
    print(f"{args.grasps:,} random grasps of {args.contacts} facet-sampled contacts on {BOX.name}, "
          f"mu = tan({args.friction_angle:g} deg)")
    print(f"filter:      {args.grasps / filter_seconds:,.0f} grasps/s  ({filter_seconds:.3f} s, best of 3)")
    print(f"exact test:  {exact_seconds / args.grasps * 1e6:.1f} us/grasp  (setup included, {exact_seconds:.1f} s)")
    print(f"specificity: {specificity:.4f}  (force closure {np.count_nonzero(closure):,}, "
          f"passed filter {np.count_nonzero(passed):,}, false positives {np.count_nonzero(passed & non_closure):,})")
    print(f"rejected by force test {np.count_nonzero(reasons == 1):,}, by torque tests {np.count_nonzero(reasons >= 2):,}")
    per_survivor = 1e6 / max(len(survivors), 1)
    print(f"exact stage on {len(survivors):,} filter survivors (full rank), us/grasp on one core, wall / CPU:")
    print(f"  clarabel:         {clarabel[0] * per_survivor:6.1f} / {clarabel[1] * per_survivor:6.1f}")
    print(f"  batched, margin:  {batched_seconds[0] * per_survivor:6.1f} / {batched_seconds[1] * per_survivor:6.1f}  "
          f"(best of 3; settled {batched.settled.mean():.2%}, mean {batched.iterations.mean():.1f} iterations, "
          f"max |margin - clarabel| {difference.max(initial=0.0):.1e})")
    print(f"  batched, verdict: {verdict_seconds[0] * per_survivor:6.1f} / {verdict_seconds[1] * per_survivor:6.1f}  "
          f"(best of 3; settled {verdicts.settled.mean():.2%}, mean {verdicts.iterations.mean():.1f} iterations)")
    print(f"soundness: {unsound} force-closure grasps rejected by the filter")
    if unsound:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
