"""Write a point cloud without normals: uniform points on a mesh's surface, as a binary PLY.

    python examples/make_cloud.py meshes/star_prism.stl star_cloud.ply [--points 20000] [--seed 0] [--noise 0.0]

``--noise`` adds Gaussian noise of that share of the mesh's bounding-box
diagonal (a scanner's error). The file holds vertices only (x, y, z as
float32), like a range scan graspscan reads with no other hint.
"""

import argparse

import numpy as np
import trimesh


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("mesh")
    parser.add_argument("output")
    parser.add_argument("--points", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise", type=float, default=0.0)
    args = parser.parse_args()
    mesh = trimesh.load_mesh(args.mesh)
    points, _ = trimesh.sample.sample_surface(mesh, args.points, seed=args.seed)
    rng = np.random.default_rng(args.seed)
    points = points + rng.normal(size=points.shape) * args.noise * float(np.linalg.norm(mesh.extents))
    header = (
        f"ply\nformat binary_little_endian 1.0\ncomment {args.points} points of {args.mesh}, no normals\n"
        f"element vertex {len(points)}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    with open(args.output, "wb") as handle:
        handle.write(header.encode("ascii") + points.astype("<f4").tobytes())
    print(f"wrote {len(points)} points to {args.output}")


if __name__ == "__main__":
    main()
