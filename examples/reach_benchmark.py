"""Time the fingertip reachability test: n contacts on a finely triangulated sphere (a UV sphere).

    PYTHONPATH=. python examples/reach_benchmark.py [--faces 100000] [--contacts 1000]
    PYTHONPATH=. python examples/reach_benchmark.py --mesh PART.stl --radius 1% --approach 5%

The sphere has radius 1; the fingertip radius is 5% of it and the approach
length 20% (the capsule reaches well past the contact's neighbourhood).
``--mesh`` times a mesh of yours instead, each face split in four until it
has at least ``--faces`` (lengths with % are of its bounding-box diagonal).
One core: scipy's KD-trees and numpy run single-threaded here.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import trimesh

from graspscan.surface.mesh import load_mesh
from graspscan.surface.reach import MeshReach


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=100_000)
    parser.add_argument("--contacts", type=int, default=1000)
    parser.add_argument("--radius", default="0.05")
    parser.add_argument("--approach", default="0.2")
    parser.add_argument("--mesh", default=None)
    args = parser.parse_args()
    if args.mesh is None:
        # a UV sphere of about the requested faces (thin triangles at its poles, wide ones at its equator)
        side = int(np.ceil(np.sqrt(args.faces / 4)))
        mesh = trimesh.creation.uv_sphere(radius=1.0, count=[side, side])
    else:
        mesh = load_mesh(args.mesh)
        while len(mesh.faces) < args.faces:
            mesh = mesh.subdivide()
    diagonal = float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    args.radius, args.approach = (
        float(v[:-1]) / 100 * diagonal if v.endswith("%") else float(v) for v in (args.radius, args.approach)
    )
    points, faces = trimesh.sample.sample_surface(mesh, args.contacts, seed=0)
    normals = -mesh.face_normals[faces]
    start, cpu = time.perf_counter(), time.process_time()
    prepared = MeshReach(mesh)
    built = time.perf_counter()
    reachable = prepared.reachable(points, normals, args.radius, args.approach)
    done = time.perf_counter()
    print(
        f"{len(mesh.faces):,} faces, {args.contacts:,} contacts, R = {args.radius:.4g}, L = {args.approach:.4g}: "
        f"trees {built - start:.2f} s, test {done - built:.2f} s, total {done - start:.2f} s "
        f"(CPU {time.process_time() - cpu:.2f} s); "
        f"{int(reachable.sum())} reachable"
    )


if __name__ == "__main__":
    main()
