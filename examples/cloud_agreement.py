"""Force-closure sets from estimated normals against those from the true normals.

    python examples/cloud_agreement.py [--points 20000] [-n 30]

For a unit sphere and each bundled mesh: a cloud of uniform surface points
(no normals), n contacts picked by graspscan (fps, planarity >= 0.9), then
every grasp of them enumerated twice at the default 10 degree cone: with the
normals graspscan estimated, and with the true normals at the same points
(the sphere's and the analytic torus's, the mesh face's: on the bundled
torus, a tessellation, the face normals are not the smooth surface's). Prints the contact normals'
errors, both force-closure counts, the grasps in one set only, and the
largest true margin among those (0 = the sets agree).
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from graspscan import Contacts, enumerate_grasps, force_closure_margin, load_mesh  # noqa: E402
from graspscan.surface.cloud import Cloud, prepare_cloud  # noqa: E402
from graspscan.surface.cloud.sampling import sample_cloud_contacts  # noqa: E402
from graspscan.constants import DEFAULT_MU  # noqa: E402


def force_closure_set(contacts):
    rows = [np.column_stack([b.column(c).to_numpy().astype(np.int64) for c in "ijkl"]) for b in enumerate_grasps(contacts, DEFAULT_MU, workers=1)]
    return set(map(tuple, np.concatenate(rows))) if rows else set()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=20_000)
    parser.add_argument("-n", type=int, default=30)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    objects = [("sphere", None), ("torus (analytic)", None)] + [(name, ROOT / "meshes" / f"{name}.stl") for name in
               ("box", "triangular_prism", "l_prism", "star_prism", "stepped_cross", "torus")]
    print(f"{'object':18} {'median':>7} {'max':>6} {'fc est':>7} {'fc true':>7} {'differ':>6} {'max margin':>10}")
    for name, path in objects:
        if name == "sphere":
            points = rng.normal(size=(args.points, 3))
            points /= np.linalg.norm(points, axis=1, keepdims=True)
            truth = -points
        elif path is None:  # major radius 1, minor 0.35, about z
            u, v = rng.uniform(0, 2 * np.pi, (2, 4 * args.points))
            keep = rng.uniform(0, 1.35, len(u)) < 1 + 0.35 * np.cos(v)
            u, v = u[keep][: args.points], v[keep][: args.points]
            outward = np.column_stack((np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)))
            points = np.column_stack((np.cos(u), np.sin(u), np.zeros(len(u)))) + 0.35 * outward
            truth = -outward
        else:
            mesh = load_mesh(path)
            points, faces = trimesh.sample.sample_surface(mesh, args.points, seed=1)
            truth = -np.asarray(mesh.face_normals)[faces]
        oriented = prepare_cloud(Cloud(points), "estimate")
        estimated = sample_cloud_contacts(oriented, args.n, np.random.default_rng(0))
        true = Contacts(estimated.points, truth[estimated.point_ids])
        error = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", estimated.normals, true.normals), -1, 1)))
        a, b = force_closure_set(estimated), force_closure_set(true)
        differ = np.array(sorted(a ^ b), dtype=np.int64).reshape(-1, 4)
        margin = force_closure_margin(true.points[differ], true.normals[differ], DEFAULT_MU) if len(differ) else np.zeros(1)
        print(f"{name:18} {np.median(error):7.4f} {error.max():6.3f} {len(a):7d} {len(b):7d} {len(differ):6d} {margin.max():10.2e}", flush=True)


if __name__ == "__main__":
    main()
