"""The share of force-closure grasps the Shadow hand reaches, per object: a sample of all, the top 100 by epsilon and by margin.

    python examples/hand_reach_table.py --external MESHES [--starts 16] [-n 30] [--sets sample,epsilon_lo,margin] [--only box] [--workers 1]

Needs the sim extra and gymnasium-robotics. The objects, in metres: the bundled box scaled to
8 x 6 x 5 cm, and from ``--external FOLDER`` (pybullet_data's meshes; without it, the box
alone) the duck's convex decomposition and ``random_004`` scaled to 8 cm along their longest
side, and the WSG 50 gripper body as it is (14.6 cm). For each: ``graspscan enumerate`` (n
contacts that a fingertip of the Shadow thumb's radius reaches, ``--finger-radius 0.0092``: a
concave object has places no fingertip fits) and ``graspscan quality`` (epsilon of every force-closure grasp), then the sets of rows:
``sample``, a seeded sample of ``--top`` of all the force-closure grasps (``reach_with_hand`` on
them); ``epsilon_lo`` and ``margin``, ``graspscan hand --hand shadow_hand --top 100 --by COLUMN``.
Each set's result is kept in ``FOLDER/results/`` (a rerun skips what is there), and the Markdown
table of all that are there is printed at the end. The seconds per grasp depend on the machine's
load: publish only figures measured on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from scaled_mesh import scaled_copy  # examples/scaled_mesh.py, beside this script

ROOT = Path(__file__).resolve().parent.parent
BOX = ROOT / "graspscan" / "meshes" / "box.stl"
SETS = ("sample", "epsilon_lo", "margin")


def objects(external: Path | None) -> list[tuple[str, Path, dict]]:
    """(name, source mesh, how it is scaled: ``scaled_copy``'s extents or longest side, in metres; none: as is)."""
    box = [("box 8 x 6 x 5 cm", BOX, {"extents": (0.08, 0.06, 0.05)})]
    if external is None:
        return box
    return box + [
        ("duck_vhacd, 8 cm", external / "duck_vhacd.obj", {"longest": 0.08}),
        ("random_004, 8 cm", external / "random_004.obj", {"longest": 0.08}),
        ("wsg50_110, as is (14.6 cm)", external / "wsg50_110.stl", {}),
    ]


def graspscan(*args) -> str:
    command = [sys.executable, "-m", "graspscan", *map(str, args)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stdout}{done.stderr}")
    return done.stdout


def count(ok, statuses) -> dict:
    tally: dict = {}
    for status in statuses:
        tally[status] = tally.get(status, 0) + 1
    return {"reached": int(np.sum(ok)), "of": len(ok), "statuses": tally}


def sampled(rated: Path, mesh: Path, size: int, starts: int, workers: int) -> dict:
    """A seeded sample of ``size`` of the run's force-closure grasps, reached in this process."""
    import graspscan as library
    from graspscan.io.readers import GraspFile

    grasps = GraspFile(rated)
    table = grasps.read()
    ids = grasps.ids(table)
    rows = np.sort(np.random.default_rng(0).choice(len(ids), size=min(size, len(ids)), replace=False))
    chosen = ids[rows]
    forces = library.decide(grasps.contacts.points[chosen], grasps.contacts.normals[chosen], float(grasps.metadata["mu"])).forces
    answer = library.reach_with_hand(
        grasps.contacts.points[chosen], grasps.contacts.normals[chosen], "shadow_hand", mesh=library.load_mesh(mesh),
        ids=chosen, forces=forces, starts=starts, workers=workers,
    )
    return count(answer.columns["hand_ok"], answer.columns["hand_status"])


def top(rated: Path, out: Path, by: str, size: int, starts: int, workers: int) -> dict:
    graspscan("hand", rated, "--hand", "shadow_hand", "--top", size, "--by", by, "--starts", starts, "-o", out, "--workers", workers, "-q")
    table = pq.read_table(out, columns=["hand_ok", "hand_status"]).to_pydict()
    return count(table["hand_ok"], table["hand_status"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=16)
    parser.add_argument("-n", type=int, default=30)
    parser.add_argument("--finger-radius", default="0.0092", help="enumerate's --finger-radius: contacts a fingertip this size reaches [default: the Shadow thumb's, 9.2 mm].")
    parser.add_argument("--top", type=int, default=100)
    parser.add_argument("--sets", default=",".join(SETS), help=f"Which sets of rows, of {', '.join(SETS)}.")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--folder", type=Path, default=Path("hand_table"))
    parser.add_argument("--external", type=Path, default=None, help="The folder of the external meshes [default: the box alone].")
    parser.add_argument("--only", default="", help="Only the objects whose name holds this text (box, duck, ...).")
    arguments = parser.parse_args()
    folder, results = arguments.folder, arguments.folder / "results"
    results.mkdir(parents=True, exist_ok=True)
    for name, source, scale in objects(arguments.external):
        if arguments.only not in name:
            continue
        stem = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
        mesh, run, rated = folder / f"{stem}.stl", folder / f"{stem}.parquet", folder / f"{stem}.quality.parquet"
        if not rated.exists():
            scaled_copy(source, mesh, **scale)
            graspscan("enumerate", mesh, "-n", arguments.n, "--finger-radius", arguments.finger_radius, "-o", run, "--workers", arguments.workers, "-q")
            graspscan("quality", run, "-o", rated, "--workers", arguments.workers, "-q")
        for chosen in arguments.sets.split(","):
            result = results / f"{stem}.{chosen}.{arguments.starts}.json"
            if result.exists():
                continue
            started = time.perf_counter()
            if chosen == "sample":
                row = sampled(rated, mesh, arguments.top, arguments.starts, arguments.workers)
            else:
                out = folder / f"{stem}.hand-{chosen}-{arguments.starts}.parquet"
                row = top(rated, out, chosen, arguments.top, arguments.starts, arguments.workers)
            row.update(object=name, set=chosen, starts=arguments.starts, n=arguments.n, force_closure=pq.read_metadata(run).num_rows,
                       seconds_per_grasp=(time.perf_counter() - started) / max(row["of"], 1))
            result.write_text(json.dumps(row, indent=2))
            print(json.dumps(row), flush=True)
    print_table(results, arguments.starts)


def print_table(results: Path, starts: int) -> None:
    rows: dict = {}
    for path in sorted(results.glob(f"*.{starts}.json")):
        row = json.loads(path.read_text())
        rows.setdefault(row["object"], {})[row["set"]] = row
    print(f"\n| object | force-closure grasps | a sample of 100 | top 100 by epsilon | top 100 by margin |  ({starts} starts)")
    print("|---|---:|---:|---:|---:|")
    for name, sets in rows.items():
        cells = [f"{sets[s]['reached']} of {sets[s]['of']}" if s in sets else "" for s in SETS]
        closure = next(iter(sets.values()))
        print(f"| {name} (n = {closure['n']}) | {closure['force_closure']:,} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
