"""What ``enumerate --critical-friction`` costs: mu_min per grasp against the exact stage's margin.

    PYTHONPATH=. python examples/critical_friction_cost.py [N=40] [ANGLE=20]

Samples N contacts on the bundled box (seed 0), keeps the grasps that pass
the filter at the friction angle ANGLE (the survivors), and times on one
core, best of three: the exact stage with margins on the survivors (what
every run pays), the same on the force-closure ones, and ``critical_frictions``
on the force-closure ones (what --critical-friction adds, starting from the
stage's proofs). Prints the costs per grasp, their ratio, how many solves the
compiled search spent, and how many grasps went to Clarabel or need no friction.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

import graspscan
from graspscan.codes import Verdict
from graspscan.constants import CRITICAL_FRICTION_FLOOR
from graspscan.exact import ExactStage
from graspscan.exact.critical import critical_frictions
from graspscan.filter import survivors_of_ranks
from graspscan.ranks import grasp_count
from graspscan.run.chunk import ChunkEvaluator
from graspscan.compiled.loader import compiled_kernels
from graspscan.record import ObjectSource, SamplingOptions
from graspscan.run.object_contacts import sample_contacts_on

BOX = Path(graspscan.__file__).resolve().parent / "meshes" / "box.stl"


def best_of(count: int, call) -> tuple[float, object]:
    times, result = [], None
    for _ in range(count):
        started = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - started)
    return min(times), result


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    angle = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
    mu = math.tan(math.radians(angle))
    compiled_kernels()  # the compiled module loaded before the timings
    contacts = sample_contacts_on(ObjectSource(mesh=BOX, sampling=SamplingOptions(n=n, seed=0))).contacts
    worker = ChunkEvaluator(contacts, mu)
    combos = survivors_of_ranks(worker.points, worker.normals, 0, grasp_count(n), worker.theta, *worker.tolerances)[0]
    points, normals = worker.points[combos], worker.normals[combos]
    stage = ExactStage(mu)
    margin_s, decided = best_of(3, lambda: stage.decide(points, normals))
    closure = decided.verdict == Verdict.FORCE_CLOSURE
    p, q, proofs = points[closure], normals[closure], decided[closure]
    closure_s, _ = best_of(3, lambda: stage.decide(p, q))
    critical_s, found = best_of(3, lambda: critical_frictions(p, q, mu, proofs.forces, proofs.t_lo))
    survivors, rows = len(combos), int(closure.sum())
    margin_us, closure_us, critical_us = 1e6 * margin_s / survivors, 1e6 * closure_s / rows, 1e6 * critical_s / rows
    floored = int(np.count_nonzero(found.mu_min <= CRITICAL_FRICTION_FLOOR))
    print(f"box, n = {n}, {angle:g} degrees: {survivors:,} survivors, {rows:,} force closure")
    print(f"exact stage with margins: {margin_us:.1f} us per survivor, {closure_us:.1f} us per force-closure grasp")
    print(f"mu_min: {critical_us:.1f} us per force-closure grasp = {critical_us / margin_us:.1f}x the margin per survivor, "
          f"{critical_us / closure_us:.1f}x on the same grasps")
    print(f"solves of the compiled search: median {np.median(found.solves):.0f}, mean {found.solves.mean():.1f}, "
          f"max {found.solves.max()}; to Clarabel {int(found.by_clarabel.sum())}; "
          f"bracketed {int(found.bracketed.sum()):,}, need no friction (<= {CRITICAL_FRICTION_FLOOR:g}) {floored:,}")


if __name__ == "__main__":
    main()
