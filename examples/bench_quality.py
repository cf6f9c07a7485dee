"""Cost and bracket width of the Ferrari-Canny quality on the bundled meshes.

For each bundled object: 100 facet-sampled contacts (smooth normals on the
torus, as graspscan bench), the force-closure grasps among a seeded random
sample of 60,000 grasps, and of those GRASPS (default 100, seeded) the
bracket computed in this process (one core). Prints a Markdown table:
CPU ms per grasp, the brackets' relative widths (median, 95th percentile,
largest), the mean final edges per cone.

    python examples/bench_quality.py [GRASPS]
"""

from __future__ import annotations

import sys
import time

import numpy as np

import graspscan
from graspscan.run.paper_table import bundled_objects
from graspscan.constants import DEFAULT_MU
from graspscan.analysis.quality import grasp_qualities, torque_frame


def main(count: int = 100) -> None:
    print("| object | grasps | CPU ms/grasp | width median | width p95 | width max | edges (mean) | epsilon_hi median |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for item in bundled_objects():
        mesh = graspscan.load_mesh(item.path)
        contacts = graspscan.sample_contacts(mesh, 100, rng=0, normals=item.normals)
        ranks = np.random.default_rng(0).choice(3_921_225, 60_000, replace=False)
        table = graspscan.enumerate_grasps(contacts, DEFAULT_MU, workers=1, ranks=ranks).table()
        ids = np.stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"], axis=1)
        ids = ids[np.sort(np.random.default_rng(1).choice(len(ids), min(count, len(ids)), replace=False))]
        origin, length = torque_frame(contacts.points, mesh)
        started = time.process_time()
        q = grasp_qualities(contacts.points[ids], contacts.normals[ids], DEFAULT_MU, origin, length)
        cost = (time.process_time() - started) / len(ids) * 1e3
        w = q["epsilon_width"]
        print(
            f"| {item.name} | {len(ids)} | {cost:.1f} | {100 * np.median(w):.2f}% | {100 * np.quantile(w, 0.95):.2f}% "
            f"| {100 * w.max():.2f}% | {q['quality_edges'].mean():.1f} | {np.median(q['epsilon_hi']):.4g} |",
            flush=True,
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
