"""Time per grasp of ``graspscan simulate`` at the pinned settings, and a whole box run on two workers.

1. ``graspscan enumerate meshes/box.stl -n 30`` (the force-closure rows);
2. the ROWS best by margin simulated on one core (``--workers 1``): wall
   and CPU milliseconds per grasp, overall and for the held ones (they go
   through the graded loads too);
3. with ``--all``: every row on two workers, with the progress bar
   (``graspscan simulate box30.parquet --rows all --workers 2``), timed.

    python examples/bench_simulate.py WORKDIR [--rows 200] [--all]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from graspscan.sim.run import simulate_grasps

BOX = Path(__file__).resolve().parent.parent / "meshes" / "box.stl"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("work", type=Path)
    parser.add_argument("--rows", type=int, default=200)
    parser.add_argument("--all", action="store_true")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    run = args.work / "box30.parquet"
    if not run.exists():
        subprocess.run([sys.executable, "-m", "graspscan", "enumerate", str(BOX), "-n", "30", "-o", str(run), "-q"], check=True)
    out = args.work / "box30.top.sim.parquet"
    started, cpu = time.perf_counter(), time.process_time()
    summary = simulate_grasps(run, out, top=args.rows, workers=1)
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    statuses = np.array(pq.read_table(out, columns=["sim_status"]).column(0).to_pylist())
    print(f"{summary.rows} grasps on one core: {1e3 * wall / summary.rows:.1f} ms wall, {1e3 * cpu / summary.rows:.1f} ms CPU a grasp "
          f"({summary.held} held, {summary.failed} failed, {int((statuses != 'ok').sum())} without a verdict)")
    if args.all:
        total = pq.read_metadata(run).num_rows
        command = ["graspscan", "simulate", str(run), "--rows", "all", "--workers", "2", "-o", str(args.work / "box30.sim.parquet")]
        print("$ " + " ".join(command), flush=True)
        started = time.perf_counter()
        subprocess.run([sys.executable, "-m", *command], check=True)
        wall = time.perf_counter() - started
        print(f"all {total:,} rows on 2 workers: {wall:.1f} s wall, {1e3 * wall / total:.1f} ms a grasp")


if __name__ == "__main__":
    main()
