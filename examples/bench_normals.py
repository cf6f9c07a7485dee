"""Time normal estimation and orientation of a 1,000,000-point cloud on one core.

    python examples/bench_normals.py [--points 1000000] [--repeat 3] [--noise 0.0]

The cloud: uniform on a unit sphere (seeded), optionally with Gaussian noise
of the given share of its size. The process is pinned to one core; what is
timed is ``graspscan.surface.cloud.prepare_cloud(cloud, "estimate")``: neighbours
(cKDTree), PCA normals and planarity, the spanning-tree orientation and the
inward test. Prints each run's wall and CPU seconds, the best of them, the
machine's load average and the share of normals within 10 degrees of the
truth.
"""

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from graspscan.surface.cloud import Cloud, prepare_cloud  # noqa: E402


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--noise", type=float, default=0.0)
    parser.add_argument("--neighbors", type=int, default=None)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    rng = np.random.default_rng(0)
    points = rng.normal(size=(args.points, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    truth = -points.copy()
    points += rng.normal(size=points.shape) * args.noise * 2.0 * np.sqrt(3.0)
    cloud = Cloud(points)
    best = None
    for run in range(args.repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        oriented = prepare_cloud(cloud, "estimate", args.neighbors)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        best = wall if best is None else min(best, wall)
        within = np.mean(np.einsum("ij,ij->i", oriented.normals, truth) > np.cos(np.radians(10.0)))
        print(f"run {run}: {wall:.2f} s wall, {cpu:.2f} s CPU, K = {oriented.neighbors}, "
              f"{oriented.components} components, {within:.4f} within 10 deg", flush=True)
    print(f"best of {args.repeat}: {best:.2f} s for {args.points:,} points on one core; "
          f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
