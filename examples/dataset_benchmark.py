"""A dataset run of 100 objects against the same objects run one by one, and on a Dask LocalCluster.

    PYTHONPATH=. python examples/dataset_benchmark.py /work/shared/meshes-external [--objects 100] [--n 40]
        [--workers 2] [--no-dask]

The objects: every mesh in the given folder (not copied anywhere), the
bundled meshes, then generated ones to make up the count (boxes, cylinders,
capsules, icospheres and tori of varied proportions as STL, and sphere,
ellipsoid and box point clouds with their normals as XYZ), all in a temporary
folder. Prints

- ``alone``: each object run by itself in this process (``run_enumerate``,
  one worker, no checkpoint, kernels already loaded): the sum of these is
  the objects' compute;
- ``dataset``: one ``run_dataset`` of all of them on a pool of ``--workers``
  processes: its wall time, its ratio to the sum above, and the overhead per
  object, (workers x wall - sum) / objects (worker-seconds spent on anything
  but the objects' own runs);
- ``dask``: the same dataset on a LocalCluster of ``--workers`` single-threaded
  worker processes, its wall time, and how many objects have the pool's rows.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import trimesh

import graspscan
from graspscan.constants import DEFAULT_MU
from graspscan.io.dataset import part_path
from graspscan.io.dataset_store import read_objects
from graspscan.compiled.loader import compiled_kernels
from graspscan.run.dataset import dataset_sources, run_dataset
from graspscan.record import common_record
from graspscan.run.driver import run_enumerate

BUNDLED = Path(graspscan.__file__).resolve().parent / "meshes"


def generated_meshes(folder: Path, count: int, rng: np.random.Generator) -> list[Path]:
    """``count`` closed meshes of varied shape and proportion, written as STL."""
    makers = [
        lambda: trimesh.creation.box(extents=rng.uniform(0.3, 2.0, 3)),
        lambda: trimesh.creation.cylinder(radius=rng.uniform(0.2, 1.0), height=rng.uniform(0.3, 2.0), sections=int(rng.integers(6, 20))),
        lambda: trimesh.creation.capsule(radius=rng.uniform(0.2, 0.6), height=rng.uniform(0.3, 1.5), count=[8, 8]),
        lambda: trimesh.creation.icosphere(subdivisions=int(rng.integers(1, 3)), radius=rng.uniform(0.5, 1.5)),
        lambda: trimesh.creation.torus(major_radius=1.0, minor_radius=rng.uniform(0.2, 0.5), major_sections=16, minor_sections=8),
    ]
    paths = []
    for index in range(count):
        mesh = makers[index % len(makers)]()
        path = folder / f"shape_{index:03d}.stl"
        mesh.export(path)
        paths.append(path)
    return paths


def generated_clouds(folder: Path, count: int, rng: np.random.Generator) -> list[Path]:
    """``count`` point clouds (x y z nx ny nz, outward normals): spheres, ellipsoids and boxes."""
    paths = []
    for index in range(count):
        kind = index % 3
        if kind == 2:  # a box: points on its six faces
            half = rng.uniform(0.3, 1.0, 3)
            mesh = trimesh.creation.box(extents=2 * half)
            points, faces = trimesh.sample.sample_surface_even(mesh, 1500, seed=int(rng.integers(1 << 31)))
            normals = mesh.face_normals[faces]
        else:  # a sphere or an ellipsoid
            axes = np.ones(3) if kind == 0 else rng.uniform(0.5, 1.5, 3)
            unit = rng.normal(size=(1500, 3))
            unit /= np.linalg.norm(unit, axis=1, keepdims=True)
            points = unit * axes
            normals = unit / axes
            normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        path = folder / f"cloud_{index:03d}.xyz"
        np.savetxt(path, np.hstack((points, normals)))
        paths.append(path)
    return paths


def children_cpu() -> float:
    """CPU seconds of this process's ended (waited-for) children."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def build_objects(external: Path, folder: Path, total: int) -> list[Path]:
    objects = dataset_sources([external]) + sorted(BUNDLED.glob("*.stl"))
    missing = max(total - len(objects), 0)
    rng = np.random.default_rng(0)
    clouds = missing // 4
    objects += generated_meshes(folder, missing - clouds, rng) + generated_clouds(folder, clouds, rng)
    return objects[:total]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("external", type=Path, help="a folder of meshes (e.g. /work/shared/meshes-external)")
    parser.add_argument("--objects", type=int, default=100)
    parser.add_argument("--n", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-dask", action="store_true")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # sampling advice and open-mesh warnings: the objects table says what failed
    compiled_kernels()  # the compiled module loaded before the timings
    with tempfile.TemporaryDirectory(prefix="graspscan-dataset-benchmark-") as scratch:
        scratch = Path(scratch)
        (scratch / "objects").mkdir()
        objects = build_objects(args.external, scratch / "objects", args.objects)
        common = common_record(mu=DEFAULT_MU, n=args.n, seed=0)
        print(f"{len(objects)} objects at n = {args.n} ({len(dataset_sources([args.external]))} from {args.external}, "
              f"{len(list(BUNDLED.glob('*.stl')))} bundled, the rest generated)")

        alone = 0.0
        alone_cpu = time.process_time()
        (scratch / "alone").mkdir()
        for index, source in enumerate(objects):
            record = common.changed(mesh=source, output=scratch / "alone" / f"{index}.parquet", workers=1, checkpoint=False)
            started = time.perf_counter()
            try:
                run_enumerate(record)
            except graspscan.errors.GraspscanError:
                pass  # a failing object costs its time alone too
            alone += time.perf_counter() - started
        alone_cpu = time.process_time() - alone_cpu
        print(f"alone: sum of the {len(objects)} objects' runs {alone:.1f} s wall, {alone_cpu:.1f} s CPU "
              f"({alone / len(objects) * 1e3:.0f} ms an object)")

        started, cpu = time.perf_counter(), time.process_time() + children_cpu()
        pool = run_dataset(objects, common.changed(output=scratch / "pool", workers=args.workers))
        wall = time.perf_counter() - started
        cpu = time.process_time() + children_cpu() - cpu  # the driver's and the (ended) pool workers'
        overhead = (args.workers * wall - alone) / len(objects)
        print(f"dataset: {len(pool.objects)} objects ({len(pool.failed)} failed) on {args.workers} workers in {wall:.1f} s: "
              f"{wall / alone:.2f}x the sum alone, ideal {alone / args.workers:.1f} s, overhead {overhead * 1e3:.0f} ms an object")
        print(f"dataset CPU (driver + workers) {cpu:.1f} s: {cpu / alone_cpu:.2f}x the CPU alone, "
              f"overhead {(cpu - alone_cpu) / len(objects) * 1e3:.0f} ms CPU an object")
        for record in pool.failed:
            print(f"  {record.name}: {record.status}")

        if not args.no_dask:
            from distributed import LocalCluster

            with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=":0") as cluster:
                started = time.perf_counter()
                run_dataset(objects, common.changed(output=scratch / "dask", scheduler=cluster.scheduler_address))
                dask_wall = time.perf_counter() - started
            rows = {row["name"]: row for row in read_objects(scratch / "pool")}
            same = sum(
                rows[row["name"]]["status"] == row["status"]
                and (row["status"] != "done" or pq.read_table(part_path(scratch / "dask", row["name"])).equals(
                    pq.read_table(part_path(scratch / "pool", row["name"]))))
                for row in read_objects(scratch / "dask")
            )
            print(f"dask: LocalCluster of {args.workers} single-threaded workers in {dask_wall:.1f} s; "
                  f"{same} of {len(rows)} objects with the pool's status and rows")


if __name__ == "__main__":
    main()
