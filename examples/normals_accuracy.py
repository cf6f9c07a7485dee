"""Normal estimation accuracy against the true normals, for a range of K.

    python examples/normals_accuracy.py [--points 10000] [--neighbors 10 16 20 30]

Clouds from tests/cloud_shapes.py (sphere, torus, rounded box, the bundled
meshes), noise-free and with Gaussian noise of 0.5% of the bounding-box
diagonal. Prints, per shape and K, the share of points whose estimated inward
normal is within 10 and 15 degrees of the truth (points within 2% of the size
of a sharp edge excluded), the share pointing inward, and the median error.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import cloud_shapes  # noqa: E402

from graspscan import load_mesh  # noqa: E402
from graspscan.surface.cloud import Cloud, prepare_cloud  # noqa: E402


def shapes(n, rng):
    yield "sphere", *cloud_shapes.sphere(n, rng), None
    yield "torus", *cloud_shapes.torus(n, rng), None
    yield "rounded_box", *cloud_shapes.rounded_box(n, rng), None
    for name in ("box", "triangular_prism", "l_prism", "star_prism", "stepped_cross", "torus"):
        mesh = load_mesh(ROOT / "meshes" / f"{name}.stl")
        size = float(np.linalg.norm(mesh.extents))
        points, inward, near = cloud_shapes.mesh_cloud(mesh, n, rng, 0.02 * size)
        if name == "torus":
            name, near = "torus.stl", None  # a fine tessellation: no sharp edges
        yield f"meshes/{name}", points, inward, near


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=10_000)
    parser.add_argument("--neighbors", type=int, nargs="+", default=[10, 16, 20, 30])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"{'shape':24} {'noise':>5} {'K':>3} {'<10deg':>7} {'<15deg':>7} {'inward':>7} {'median':>7} {'s':>5}")
    for name, points, inward, near in shapes(args.points, rng):
        keep = np.ones(len(points), bool) if near is None else ~near
        size = float(np.linalg.norm(np.ptp(points, axis=0)))
        for noise in (0.0, 0.005):
            noisy = points + rng.normal(size=points.shape) * noise * size
            for k in args.neighbors:
                k = None if k == 0 else k
                started = time.perf_counter()
                oriented = prepare_cloud(Cloud(noisy), "estimate", k)
                seconds = time.perf_counter() - started
                angle = cloud_shapes.angles_deg(oriented.normals, inward)[keep]
                print(
                    f"{name:24} {noise:5.3f} {oriented.neighbors:3d} {np.mean(angle < 10):7.4f} {np.mean(angle < 15):7.4f} "
                    f"{np.mean(angle < 90):7.4f} {np.median(angle):7.2f} {seconds:5.2f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
