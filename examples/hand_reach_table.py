"""The share of force-closure grasps the Shadow hand reaches: the top 100 by epsilon and by margin, per object.

    python examples/hand_reach_table.py [--starts 16] [-n 30] [--workers 1] [--folder hand_table] [--only box]

Needs the sim extra and gymnasium-robotics. The objects, in metres: the bundled box scaled to
8 x 6 x 5 cm, and from /work/shared/meshes-external/ (``--external FOLDER``; pybullet_data's
meshes) the duck's convex decomposition and ``random_004`` scaled to 8 cm along their longest
side, and the WSG 50 gripper body as it is (14.6 cm). For each: ``graspscan enumerate`` (n
contacts), ``graspscan quality`` (epsilon of every force-closure grasp), then ``graspscan hand
--hand shadow_hand --top 100 --by epsilon_lo`` and ``--top 100`` (by margin). Prints a Markdown
table of the shares reached and the seconds per grasp (the latter depend on the machine's load:
publish only figures measured on a quiet machine), and writes it as JSON beside the runs.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
from scaled_mesh import scaled_copy  # examples/scaled_mesh.py, beside this script

ROOT = Path(__file__).resolve().parent.parent
BOX = ROOT / "graspscan" / "meshes" / "box.stl"


def objects(external: Path) -> list[tuple[str, Path, dict]]:
    """(name, source mesh, how it is scaled: ``scaled_copy``'s extents or longest side, in metres; none: as is)."""
    return [
        ("box 8 x 6 x 5 cm", BOX, {"extents": (0.08, 0.06, 0.05)}),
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


def reached(path: Path) -> tuple[int, int, dict]:
    table = pq.read_table(path, columns=["hand_ok", "hand_status"]).to_pydict()
    statuses: dict = {}
    for status in table["hand_status"]:
        statuses[status] = statuses.get(status, 0) + 1
    return sum(table["hand_ok"]), len(table["hand_ok"]), statuses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=16)
    parser.add_argument("-n", type=int, default=30)
    parser.add_argument("--top", type=int, default=100)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--folder", type=Path, default=Path("hand_table"))
    parser.add_argument("--external", type=Path, default=Path("/work/shared/meshes-external"))
    parser.add_argument("--only", default="", help="Only the objects whose name holds this text (box, duck, ...).")
    arguments = parser.parse_args()
    folder = arguments.folder
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, source, scale in objects(arguments.external):
        if arguments.only not in name:
            continue
        stem = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
        mesh = scaled_copy(source, folder / f"{stem}.stl", **scale)
        run, rated = folder / f"{stem}.parquet", folder / f"{stem}.quality.parquet"
        graspscan("enumerate", mesh, "-n", arguments.n, "-o", run, "--workers", arguments.workers, "-q")
        graspscan("quality", run, "-o", rated, "--workers", arguments.workers, "-q")
        closure = pq.read_metadata(run).num_rows
        row = {"object": name, "n": arguments.n, "force_closure": closure, "starts": arguments.starts}
        for by in ("epsilon_lo", "margin"):
            out = folder / f"{stem}.hand-{by}-{arguments.starts}.parquet"
            started = time.perf_counter()
            graspscan(
                "hand", rated, "--hand", "shadow_hand", "--top", arguments.top, "--by", by, "--starts", arguments.starts,
                "-o", out, "--workers", arguments.workers, "-q",
            )
            seconds = time.perf_counter() - started
            hits, total, statuses = reached(out)
            row[by] = {"reached": hits, "of": total, "statuses": statuses, "seconds_per_grasp": seconds / max(total, 1)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    (folder / f"table-{arguments.starts}.json").write_text(json.dumps(rows, indent=2))
    print(f"\n| object | force-closure grasps (n = {arguments.n}) | top {arguments.top} by epsilon reached | top {arguments.top} by margin reached | s per grasp |")
    print("|---|---|---|---|---|")
    for row in rows:
        eps, mar = row["epsilon_lo"], row["margin"]
        seconds = (eps["seconds_per_grasp"] + mar["seconds_per_grasp"]) / 2
        print(f"| {row['object']} | {row['force_closure']:,} | {eps['reached']} of {eps['of']} | {mar['reached']} of {mar['of']} | {seconds:.2f} |")


if __name__ == "__main__":
    main()
