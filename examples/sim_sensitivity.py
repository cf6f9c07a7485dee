"""The docs' sensitivity study: how much sim_held moves when one setting changes.

On the force-closure rows of the runs ``examples/sim_tables.py`` made (its
WORKDIR; ``NAME.fc.parquet``), each object is simulated at the pinned
settings and with one setting changed: timestep 1 ms (of 2), impratio 100
(of 10), solref 0.0025 (of 0.005; both at timestep 1 ms, since MuJoCo
raises a time constant under twice the timestep), stiffness and grip times
0.5 and 2. For each change: the rows with a verdict in both, and the share
on which sim_held agrees; the rows whose status changed.

    python examples/sim_sensitivity.py WORKDIR [--objects box l_prism ...] [--workers 2]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

#: (label, the baseline's options, the changed options)
CHANGES = (
    ("timestep 2 -> 1 ms", [], ["--timestep", "0.001"]),
    ("impratio 10 -> 100", [], ["--impratio", "100"]),
    ("solref 0.005 -> 0.0025 (timestep 1 ms)", ["--timestep", "0.001"], ["--timestep", "0.001", "--solref", "0.0025", "1"]),
    ("stiffness x0.5 (400 N/m)", [], ["--stiffness", "400"]),
    ("stiffness x2 (1600 N/m)", [], ["--stiffness", "1600"]),
    ("grip x0.5 (5 N)", [], ["--grip", "5"]),
    ("grip x2 (20 N)", [], ["--grip", "20"]),
)
UNITS = {"random_001": "cm", "random_002": "cm"}


def simulated(run: Path, options: list, workers: int) -> np.ndarray:
    """sim_held (None without a verdict) of every row of ``run`` with ``options``; cached beside it."""
    label = "-".join(o.replace(".", "p") for o in options) or "pinned"
    out = run.with_name(f"{run.name[:-len('.parquet')]}.sens-{label}.sim.parquet")
    if not out.exists():
        name = run.name.split(".")[0]
        command = ["simulate", str(run), "--rows", "all", "--units", UNITS.get(name, "m"), "--workers", str(workers), "-q", *options, "-o", str(out)]
        print("$ graspscan " + " ".join(command), file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "graspscan", *command], check=True, stdout=subprocess.DEVNULL)
    return np.array(pq.read_table(out, columns=["sim_held"]).column(0).to_pylist(), dtype=object)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("work", type=Path)
    parser.add_argument("--objects", nargs="+", default=["box", "triangular_prism", "l_prism", "stepped_cross", "domino", "random_001"])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    runs = [args.work / f"{name}.fc.parquet" for name in args.objects]
    print(f"objects: {', '.join(args.objects)} (their force-closure rows, {sum(pq.read_metadata(r).num_rows for r in runs):,} in all)\n")
    print("| change | rows with a verdict in both | sim_held agrees | held before -> after | status changed |")
    print("|---|---:|---:|---|---:|")
    for label, base, changed in CHANGES:
        before = np.concatenate([simulated(r, base, args.workers) for r in runs])
        after = np.concatenate([simulated(r, changed, args.workers) for r in runs])
        both = np.array([a is not None and b is not None for a, b in zip(before, after)])
        agree = int(np.count_nonzero(before[both] == after[both]))
        status = int(np.count_nonzero((before == None) != (after == None)))  # noqa: E711 - elementwise on objects
        print(f"| {label} | {both.sum():,} | {agree / max(both.sum(), 1):.1%} | "
              f"{int(np.count_nonzero(before[both] == True)):,} -> {int(np.count_nonzero(after[both] == True)):,} | {status:,} |", flush=True)  # noqa: E712


if __name__ == "__main__":
    main()
