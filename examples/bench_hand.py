"""Time per grasp of ``graspscan.reach_with_hand`` on the Shadow hand, one core, pruning included.

    python examples/bench_hand.py [--starts 16] [--top 100] [-n 30] [--against 64] [--profile K]

Needs the sim extra and gymnasium-robotics. On the bundled box scaled to 8 x 6 x 5 cm (metres):
enumerate n contacts, rate every force-closure grasp's epsilon, then reach the top grasps by
epsilon with the bundled Shadow hand file in this process (one worker), timing each grasp alone
(``HandReacher.reach``: the reach bound, the fingertip probes, the starts, the checks and the grip;
the model is built once, before the clock starts).
Prints the mean and median seconds per grasp, for the grasps reached and the others, and the
machine's load average before and after (a figure is a quiet machine's only when both are low).
``--profile K``: instead, the first K grasps under cProfile and each part's share of their time.
``--against S``: the same grasps again at S starts, and how many points of the reached share the
extra starts add (counts: load-independent).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from scaled_mesh import scaled_copy  # examples/scaled_mesh.py, beside this script

import graspscan
from graspscan.io.readers import GraspFile

BOX = Path(graspscan.__file__).resolve().parent / "meshes" / "box.stl"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=16)
    parser.add_argument("--top", type=int, default=100)
    parser.add_argument("-n", type=int, default=30)
    parser.add_argument("--against", type=int, default=None, help="Also reach the grasps at this many starts.")
    parser.add_argument("--profile", type=int, default=None, metavar="K",
                        help="Instead: reach the first K grasps under cProfile and print where their time goes.")
    arguments = parser.parse_args()
    from graspscan.cli import app
    from typer.testing import CliRunner

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        scaled_copy(BOX, folder / "box.stl", extents=(0.08, 0.06, 0.05))
        runner = CliRunner()
        for args in (["enumerate", folder / "box.stl", "-n", arguments.n, "-o", folder / "box.parquet", "-q"],
                     ["quality", folder / "box.parquet", "-o", folder / "box.q.parquet", "-q"]):
            assert runner.invoke(app, [str(a) for a in args]).exit_code == 0
        table = pq.read_table(folder / "box.q.parquet")
        order = np.argsort(-table.column("epsilon_lo").to_numpy(), kind="stable")[: arguments.top]
        grasps = GraspFile(folder / "box.q.parquet")
        ids = grasps.ids(table)[np.sort(order)]
        points, normals = grasps.contacts.points[ids], grasps.contacts.normals[ids]
        from graspscan.hand.object import mesh_object

        shape = mesh_object(graspscan.load_mesh(folder / "box.stl"))
        proofs = graspscan.decide(points, normals, float(grasps.metadata["mu"])).forces
        if arguments.profile is not None:
            profiled(shape, points, normals, ids, proofs, arguments.starts, arguments.profile)
            return
        seconds, reached = timed(shape, points, normals, ids, proofs, arguments.starts)
        if arguments.against is not None:
            _, more = timed(shape, points, normals, ids, proofs, arguments.against)
    load_after = os.getloadavg()
    hit = [s for s, r in zip(seconds, reached) if r]
    miss = [s for s, r in zip(seconds, reached) if not r]
    print(f"{len(seconds)} grasps (the top {arguments.top} by epsilon of {arguments.n} contacts on the 8 x 6 x 5 cm box), "
          f"{arguments.starts} starts, one core: {sum(reached)} reached")
    for label, values in (("all", seconds), ("reached", hit), ("not reached", miss)):
        if values:
            print(f"  {label:12s} mean {statistics.mean(values):.3f} s, median {statistics.median(values):.3f} s per grasp ({len(values)})")
    if arguments.against is not None:
        gain = 100.0 * (sum(more) - sum(reached)) / len(reached)
        print(f"{arguments.against} starts: {sum(more)} reached, {gain:+.1f} points of the share over {arguments.starts} starts")
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f}")


def timed(shape, points, normals, ids, proofs, starts: int) -> tuple[list, list]:
    """Each grasp reached alone at ``starts`` starts: its seconds and whether it was reached."""
    from graspscan.hand.run import prepare_hand

    _, reacher = prepare_hand("shadow_hand", shape, "m", points, starts=starts, max_iterations=200, seed=0)
    seconds, reached = [], []
    for k in range(len(ids)):
        started = time.perf_counter()
        answer = reacher.reach(ids[k], points[k], normals[k], proofs[k])
        seconds.append(time.perf_counter() - started)
        reached.append(answer.ok)
    return seconds, reached


#: Where a grasp's time goes: the compiled runs, the runs with the collision term, the acceptance checks.
PARTS = (("solve_pose", "compiled runs towards the centres and pads (ik_kernels.solve_pose)"),
         ("run_in_mujoco", "runs with the collision term, in Python on MuJoCo (IKSolver.run_in_mujoco)"),
         ("check_pose", "acceptance checks (checks.check_pose)"))


def profiled(shape, points, normals, ids, proofs, starts: int, count: int) -> None:
    """The first ``count`` grasps reached under cProfile: each part's share of their time (``PARTS``)."""
    import cProfile
    import pstats

    from graspscan.hand.run import prepare_hand

    _, reacher = prepare_hand("shadow_hand", shape, "m", points, starts=starts, max_iterations=200, seed=0)
    profile = cProfile.Profile()
    profile.enable()
    for k in range(min(count, len(ids))):
        reacher.reach(ids[k], points[k], normals[k], proofs[k])
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = sum(c for (_, _, name), (_, _, _, c, _) in stats.items() if name == "reach")
    print(f"{min(count, len(ids))} grasps under cProfile, {total:.2f} s in all:")
    for function, words in PARTS:
        seconds = sum(c for (_, _, name), (_, _, _, c, _) in stats.items() if function in name)
        print(f"  {100 * seconds / total:4.1f}%  {words}")


if __name__ == "__main__":
    main()
