"""Per-grasp cost and bracket width of the Ferrari-Canny quality on a run's grasps, one core.

Reads a grasps file (``graspscan enumerate``'s output), draws GRASPS of its
rows (seeded; all of them when there are fewer), and computes their brackets
in this process. CPU time, so the figure depends little on the machine's
other load. Prints the median CPU ms per grasp (over the grasps, each timed
alone), the brackets' relative widths (median, 95th percentile, largest) and
the statuses.

    graspscan enumerate meshes/box.stl -n 30 -o box30.parquet
    python examples/epsilon_cost.py box30.parquet [GRASPS] [--volume]

With ``--volume`` the volume bracket is computed too.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from graspscan.analysis.quality import STATUS_NAMES, grasp_quality, torque_frame
from graspscan.io.readers import GraspFile
from graspscan.surface.mesh import load_mesh


def main(path: str, count: int = 500, volume: bool = False) -> None:
    grasps = GraspFile(path)
    table, metadata, contacts = grasps.read(), grasps.metadata, grasps.contacts
    ids = grasps.ids(table)
    ids = ids[np.sort(np.random.default_rng(0).choice(len(ids), min(count, len(ids)), replace=False))]
    mesh = load_mesh(metadata["mesh"]) if metadata.get("mesh") else None
    origin, length = torque_frame(contacts.points, mesh)
    mu = float(metadata["mu"])
    grasp_quality(contacts.points[ids[0]], contacts.normals[ids[0]], mu, origin, length)  # warm-up (compiled code)
    costs, widths, statuses = [], [], []
    started = time.process_time()
    for grasp in ids:
        before = time.process_time()
        q = grasp_quality(contacts.points[grasp], contacts.normals[grasp], mu, origin, length, volume=volume)
        costs.append(time.process_time() - before)
        widths.append(q.width)
        statuses.append(q.status)
    total = time.process_time() - started
    w = np.asarray(widths)
    print(f"{len(ids)} grasps of {path} (mu {mu:g}), one core{', with the volume bracket' if volume else ''}")
    print(f"CPU per grasp: median {1e3 * np.median(costs):.2f} ms, mean {1e3 * total / len(ids):.2f} ms")
    print(f"width: median {100 * np.median(w):.3f}%, p95 {100 * np.quantile(w, 0.95):.3f}%, max {100 * w.max():.3f}%")
    print("statuses: " + ", ".join(f"{STATUS_NAMES[s]} {statuses.count(s)}" for s in STATUS_NAMES if statuses.count(s)))


if __name__ == "__main__":
    arguments = [a for a in sys.argv[1:] if a != "--volume"]
    main(arguments[0], int(arguments[1]) if len(arguments) > 1 else 500, "--volume" in sys.argv)
