"""Kernel benchmark: the vectorized filter and the exact test on one core.

    python examples/bench_kernels.py [--grasps 200000] [--contacts 100] [--seed 0]

Samples contacts on the bundled box with the paper's facet scheme, draws
distinct random four-finger grasps, and prints
  - filter throughput (grasps per second, one core),
  - exact-stage cost (microseconds per grasp, one core, setup included), on
    all the random grasps (--exact) and on the filter's survivors alone for
    each method (auto: the batched interior-point method, Clarabel for what
    it leaves; clarabel: Clarabel for every grasp), with margins and verdicts
    only (--no-margin), wall and CPU time, how many grasps went to Clarabel
    and how many were undecided; the two methods' verdicts must agree and
    their margins differ by at most 1e-7,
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
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import graspscan  # noqa: E402
from graspscan.run.bench import machine_info  # noqa: E402
from graspscan.exact import FORCE_CLOSURE, UNDECIDED, ExactStage, clarabel_socp  # noqa: E402
from graspscan.ranks import combinations_from_ranks, grasp_count  # noqa: E402
from graspscan.filter import PASSED, friction_half_angle, reasons_of  # noqa: E402

BOX = Path(__file__).resolve().parent.parent / "meshes" / "box.stl"


def best_of(repeats: int, function, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        started = clock()
        function()
        times.append(clock() - started)
    return min(times)


class ClarabelCounter:
    """Counts the grasps handed to Clarabel while active (the batched method's leftovers)."""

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=200_000)
    parser.add_argument("--contacts", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--friction-angle", type=float, default=10.0)
    parser.add_argument("--exact", choices=["auto", "clarabel"], default="auto")
    parser.add_argument("--repeats", type=int, default=3)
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
    verdicts = np.empty(len(points), dtype=np.int8)
    block = 20_000
    for start in range(0, len(points), block):
        stop = min(start + block, len(points))
        started = time.perf_counter()
        verdicts[start:stop] = ExactStage(mu, method=args.exact).decide(points[start:stop], normals[start:stop]).verdict
        exact_seconds += time.perf_counter() - started

    closure = verdicts == FORCE_CLOSURE
    passed = reasons == PASSED
    survivor_count = max(np.count_nonzero(passed), 1)
    survivors = {}
    for method in ("auto", "clarabel"):
        for want_margin in (True, False):
            stage = ExactStage(mu, want_margin=want_margin, method=method)
            run = lambda: stage.decide(points[passed], normals[passed])  # noqa: E731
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
        raise SystemExit(f"batched and Clarabel margins differ by {margin_difference:.2e} > 1e-7")
    non_closure = ~closure
    specificity = np.count_nonzero(~passed & non_closure) / max(np.count_nonzero(non_closure), 1)
    unsound = np.count_nonzero(closure & ~passed)

    machine = machine_info(workers=1)
    print(f"machine: {machine['cpu']}, {machine['cores']} cores visible, benchmark pinned to 1 core")
    print(f"python {machine['python']}, numpy {machine['numpy']}, clarabel {machine['clarabel']}, graspscan {machine['graspscan']}")
    print(f"{args.grasps:,} random grasps of {args.contacts} facet-sampled contacts on {BOX.name}, "
          f"mu = tan({args.friction_angle:g} deg)")
    print(f"filter:      {args.grasps / filter_seconds:,.0f} grasps/s  ({filter_seconds:.3f} s, best of 3)")
    print(f"exact stage: {exact_seconds / args.grasps * 1e6:.1f} us/grasp on all grasps  (--exact {args.exact}, setup "
          f"included, {exact_seconds:.1f} s; undecided {np.count_nonzero(verdicts == UNDECIDED)})")
    print(f"exact stage per filter survivor ({np.count_nonzero(passed):,} survivors, best of {args.repeats}):")
    for (method, want_margin), (wall, cpu, sent, decided) in survivors.items():
        mode = "margins" if want_margin else "verdicts only (--no-margin)"
        print(f"  --exact {method:8s} {mode:28s} {wall * 1e6:6.1f} us wall, {cpu * 1e6:6.1f} us CPU; "
              f"to Clarabel {sent / survivor_count:6.1%}; undecided {np.count_nonzero(decided.verdict == UNDECIDED)}")
    print(f"  largest margin difference, auto vs clarabel: {margin_difference:.1e}")
    print(f"specificity: {specificity:.4f}  (force closure {np.count_nonzero(closure):,}, "
          f"passed filter {np.count_nonzero(passed):,}, false positives {np.count_nonzero(passed & non_closure):,})")
    print(f"rejected by force test {np.count_nonzero(reasons == 1):,}, by torque tests {np.count_nonzero(reasons >= 2):,}")
    print(f"soundness: {unsound} force-closure grasps rejected by the filter")
    if unsound:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
