"""The labelled rows that are not force closure, looked at one by one: why none holds, or why one does.

On the runs ``examples/sim_tables.py`` made (WORKDIR), for every labelled row
rejected by the filter or the exact stage that has an equilibrium preload
(the others cannot be squeezed at all):

1. under graspscan's settings those rows all got a squeeze status (``contact
   moved``, ``squeeze moved object``, ...); here they are simulated once more
   with the squeeze's checks off, so that each gets a verdict anyway: how many
   hold, and each one that does, with its filter reason;
2. the rows that held DexGraspBench's test: what graspscan's disturbances
   (forces and torques along the principal axes, 2 cm, 15 degrees) make of
   them, with the squeeze's checks off: the disturbance that moves each most.

    python examples/sim_explain.py WORKDIR [--objects box ...]
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from graspscan.codes import Reason, Verdict
from graspscan.sim.run import prepare_run
from graspscan.sim.scene import Scene
from graspscan.sim.settings import sim_settings
from graspscan.sim.trial import simulate_row

UNITS = {"random_001": "cm", "random_002": "cm"}
NAMES = {int(r): r.name.lower() for r in Reason}


def rejected(table: dict) -> np.ndarray:
    verdict, reason = np.array(table["verdict"]), np.array(table["reason"])
    filtered = (verdict == Verdict.NOT_COMPUTED) & (reason >= Reason.FORCE) & (reason <= Reason.TORQUE_ABOUT_4)
    return filtered | np.isin(verdict, (Verdict.NOT_FORCE_CLOSURE, Verdict.UNDECIDED))


def resimulate(work: Path, name: str, rows: np.ndarray) -> list:
    """The rows (indices into NAME.all.parquet) under graspscan's settings with the squeeze's checks off."""
    settings = sim_settings(units=UNITS.get(name, "m"), squeeze_checks=False)
    run = prepare_run(work / f"{name}.all.parquet", settings)
    table = run.grasps.read()
    scene = Scene(run.model, run.settings)
    found = []
    for r in rows:
        record = table.slice(int(r), 1)
        record = pa.RecordBatch.from_pydict(record.to_pydict(), schema=record.schema)
        found.append(simulate_row(scene, run.tasks(run.grasps.ids(record), record)[0]))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("work", type=Path)
    parser.add_argument("--objects", nargs="+")
    args = parser.parse_args()
    names = args.objects or sorted(p.name.split(".")[0] for p in args.work.glob("*.all.parquet"))
    ours, theirs = Counter(), Counter()
    for name in names:
        mine = pq.read_table(args.work / f"{name}.all.graspscan.sim.parquet").to_pydict()
        status = np.array(mine["sim_status"])
        candidates = np.flatnonzero(rejected(mine) & ~np.isin(status, ["no equilibrium preload", "fingertips overlap", "contact off the collision shape"]))
        for r, result in zip(candidates, resimulate(args.work, name, candidates)):
            ours[("held" if result.held else "failed" if result.held is False else result.status, NAMES[mine["reason"][r]])] += 1
            if result.held:
                ids = [mine[c][r] for c in "ijkl"]
                print(f"graspscan, held with the squeeze's checks off: {name} {ids} reason {NAMES[mine['reason'][r]]}, "
                      f"verdict {mine['verdict'][r]}, status before {status[r]}, max load {result.max_load}, shift {1e3 * result.shift:.2f} mm")
        dgb = pq.read_table(args.work / f"{name}.all.dexgraspbench.sim.parquet").to_pydict()
        held = np.flatnonzero(rejected(dgb) & (np.array(dgb["sim_held"], dtype=object) == True))  # noqa: E712
        for r, result in zip(held, resimulate(args.work, name, held)):
            outcome = "holds graspscan's test too" if result.held else f"fails graspscan's at {result.worst}" if result.held is False else result.status
            theirs[(outcome.split(" at ")[0] + (" (torque)" if result.worst and result.worst.startswith("torque") else " (force)") if result.held is False else outcome, NAMES[dgb["reason"][r]])] += 1
            if result.held:
                print(f"dexgraspbench-held and graspscan-held: {name} {[dgb[c][r] for c in 'ijkl']} reason {NAMES[dgb['reason'][r]]}")
    print("\n| graspscan, squeeze checks off: outcome | filter reason / verdict | rows |\n|---|---|---:|")
    for (outcome, reason), count in sorted(ours.items()):
        print(f"| {outcome} | {reason} | {count:,} |")
    print("\n| held DexGraspBench's test: under graspscan's | filter reason / verdict | rows |\n|---|---|---:|")
    for (outcome, reason), count in sorted(theirs.items()):
        print(f"| {outcome} | {reason} | {count:,} |")


if __name__ == "__main__":
    main()
