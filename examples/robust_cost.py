"""Cost of robust force closure (``quality --robust``) on the bundled meshes, one core.

For each bundled object: 100 facet-sampled contacts (smooth normals on the
torus, as graspscan bench), the force-closure grasps among a seeded random
sample of 60,000 grasps, and of those GRASPS (default 100, seeded) p_fc with
S copies each (default 100) at the default noise (1% of the object's size,
5 degrees, friction spread 0.1), computed in this process. Prints a Markdown
table: CPU ms per grasp in all, of it the copies (draws and projection onto
the surface) and the exact stage's verdicts, the median p_fc and the
undecided copies.

    python examples/robust_cost.py [GRASPS] [S]
"""

from __future__ import annotations

import sys
import time

import numpy as np

import graspscan
from graspscan.analysis.robust import MeshSurface, RobustNoise, perturbed_copies, robust_columns
from graspscan.constants import (
    DEFAULT_MU, ROBUST_FRICTION_NOISE, ROBUST_NORMAL_NOISE_DEG, ROBUST_POSITION_NOISE, ROBUST_SEED,
)
from graspscan.run.paper_table import bundled_objects


def main(count: int = 100, samples: int = 100) -> None:
    print("| object | grasps | S | CPU ms/grasp | copies ms/grasp | verdicts ms/grasp | p_fc median | undecided copies |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for item in bundled_objects():
        mesh = graspscan.load_mesh(item.path)
        contacts = graspscan.sample_contacts(mesh, 100, rng=0, normals=item.normals)
        ranks = np.random.default_rng(0).choice(3_921_225, 60_000, replace=False)
        table = graspscan.enumerate_grasps(contacts, DEFAULT_MU, workers=1, ranks=ranks).table()
        ids = np.stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1)
        ids = ids[np.sort(np.random.default_rng(1).choice(len(ids), min(count, len(ids)), replace=False))]
        surface = MeshSurface(mesh)
        noise = RobustNoise(samples, ROBUST_POSITION_NOISE * surface.size, ROBUST_NORMAL_NOISE_DEG, ROBUST_FRICTION_NOISE, ROBUST_SEED)
        points, normals = contacts.points[ids], contacts.normals[ids]
        robust_columns(ids[:1], points[:1], normals[:1], DEFAULT_MU, surface, noise)  # kernels loaded
        started = time.process_time()
        columns = robust_columns(ids, points, normals, DEFAULT_MU, surface, noise)
        cost = (time.process_time() - started) / len(ids) * 1e3
        started = time.process_time()
        for a in range(0, len(ids), 32):  # the copies alone, in robust_columns' batches
            perturbed_copies(ids[a:a + 32], points[a:a + 32], normals[a:a + 32], DEFAULT_MU, surface, noise)
        copies = (time.process_time() - started) / len(ids) * 1e3
        print(
            f"| {item.name} | {len(ids)} | {samples} | {cost:.2f} | {copies:.2f} | {cost - copies:.2f} "
            f"| {np.median(columns['p_fc']):.2f} | {int(columns['p_fc_undecided'].sum())} |",
            flush=True,
        )


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
