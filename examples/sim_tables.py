"""The docs' simulation tables: held shares, and which analytic measure predicts holding.

For each object (the bundled meshes and external ones given with --external):

1. ``graspscan enumerate MESH -n N --friction-angle A --finger-radius R --certificates --critical-friction``
   (the force-closure rows, with mu_min), then ``graspscan quality`` (epsilon_lo) and
   ``graspscan quality --robust 100`` (p_fc) of them;
2. ``graspscan enumerate ... --all-grasps --certificates`` (every grasp, labelled: the same contacts);
3. ``graspscan simulate ALL --rows all --units U [--protocol P]``.

Then, per object, the held share of the force-closure rows and of the labelled
non-force-closure rows (those with a verdict), and, pooled over the objects, for
each of margin, epsilon_lo, p_fc and mu_min the AUC for sim_held and the Spearman
correlation with sim_max_load, each with a 95% bootstrap interval (1,000
resamples, seed 0) and its n (force-closure rows with a verdict). Prints Markdown
and writes a JSON with every figure and every labelled non-force-closure row that
held (so each can be explained).

    python examples/sim_tables.py WORKDIR --external ../shared/meshes-external [--protocol graspscan|dexgraspbench]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from graspscan.analysis.prediction import MEASURES, auc, bootstrap, oriented, spearman
from graspscan.analysis.robust import wilson_interval
from graspscan.codes import Reason, Verdict
from graspscan.run.paper_table import bundled_objects

#: External meshes: file, the units its coordinates are in, as pybullet_data ships them.
EXTERNAL = (
    ("domino.obj", "m"), ("franka_hand_collision.obj", "m"), ("wsg50_110.stl", "m"), ("duck_vhacd.obj", "m"),
    ("random_001.obj", "cm"), ("random_002.obj", "cm"), ("stone.obj", "m"),
)
FINGER_RADIUS_M = 0.008
UNIT_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def graspscan(*args) -> None:
    """Run one graspscan command (printed, as the docs give it)."""
    command = [sys.executable, "-m", "graspscan", *[str(a) for a in args]]
    print("$ graspscan " + " ".join(str(a) for a in args), file=sys.stderr, flush=True)
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)


def objects(external: Path | None) -> list[tuple[str, Path, str]]:
    found = [(item.name, item.path, "m") for item in bundled_objects()]
    if external is not None:
        found += [(Path(name).stem, external / name, units) for name, units in EXTERNAL]
    return found


def prepare(name: str, mesh: Path, units: str, work: Path, n: int, angle: float, workers: int) -> None:
    """The runs of one object (skipped when already there)."""
    radius = FINGER_RADIUS_M / UNIT_M[units]  # the fingertips' radius in the mesh's units
    common = ["-n", n, "--friction-angle", angle, "--finger-radius", f"{radius:g}", "--workers", workers, "-q"]
    fc, rated = work / f"{name}.fc.parquet", work / f"{name}.q.parquet"
    if not rated.exists():
        graspscan("enumerate", mesh, *common, "--certificates", "--critical-friction", "-o", fc)
        graspscan("quality", fc, "-o", work / f"{name}.eps.parquet", "--workers", workers, "-q")
        graspscan("quality", work / f"{name}.eps.parquet", "--robust", 100, "-o", rated, "--workers", workers, "-q")
    labelled = work / f"{name}.all.parquet"
    if not labelled.exists():
        graspscan("enumerate", mesh, *common, "--all-grasps", "--certificates", "-o", labelled)


def simulate(name: str, units: str, work: Path, protocol: str, workers: int, extra: list) -> Path:
    out = work / f"{name}.all.{protocol}.sim.parquet"
    if not out.exists():
        graspscan("simulate", work / f"{name}.all.parquet", "--rows", "all", "--units", units, "--protocol", protocol,
                  "--workers", workers, "-q", *extra, "-o", out)
    return out


def rows_of(path: Path) -> dict:
    table = pq.read_table(path).to_pydict()
    table["key"] = list(zip(table["i"], table["j"], table["k"], table["l"]))
    return table


def share(k: int, n: int) -> str:
    if not n:
        return "-"
    low, high = wilson_interval(k, n)
    return f"{k / n:.1%} [{float(low):.1%}, {float(high):.1%}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("work", type=Path)
    parser.add_argument("--external", type=Path)
    parser.add_argument("--protocol", default="graspscan", choices=("graspscan", "dexgraspbench"))
    parser.add_argument("-n", type=int, default=14)
    parser.add_argument("--friction-angle", type=float, default=30.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path)
    args, extra = parser.parse_known_args()
    args.work.mkdir(parents=True, exist_ok=True)
    started = time.time()
    per_object, pooled, non_fc_held = [], {m: [] for m in MEASURES}, []
    held_all, loads_all = [], []
    for name, mesh, units in objects(args.external):
        prepare(name, mesh, units, args.work, args.n, args.friction_angle, args.workers)
        sim = rows_of(simulate(name, units, args.work, args.protocol, args.workers, extra))
        quality = rows_of(args.work / f"{name}.q.parquet")
        by_key = {key: r for r, key in enumerate(quality["key"])}
        verdict = np.array(sim["verdict"])
        status = np.array(sim["sim_status"])
        held = np.array([bool(h) for h in sim["sim_held"]])
        ok = status == "ok"
        reason = np.array(sim["reason"])
        fc = verdict == Verdict.FORCE_CLOSURE
        filtered = (verdict == Verdict.NOT_COMPUTED) & (reason >= Reason.FORCE) & (reason <= Reason.TORQUE_ABOUT_4)
        refuted = np.isin(verdict, (Verdict.NOT_FORCE_CLOSURE, Verdict.UNDECIDED))
        non_fc = filtered | refuted  # rejected by the filter or the exact stage (rows whose fingertips overlap were never tested)
        statuses = {s: int(((status == s) & fc).sum()) for s in sorted(set(status[fc])) if s != "ok"}
        entry = {
            "object": name, "units": units, "grasps": len(verdict), "force_closure": int(fc.sum()),
            "fc_verdicts": int((fc & ok).sum()), "fc_held": int((fc & ok & held).sum()), "fc_statuses": statuses,
            "non_fc": int(non_fc.sum()), "non_fc_verdicts": int((non_fc & ok).sum()), "non_fc_held": int((non_fc & ok & held).sum()),
            "non_fc_statuses": {s: int(((status == s) & non_fc).sum()) for s in sorted(set(status[non_fc])) if s != "ok"},
            "filtered_verdicts": int((filtered & ok).sum()), "filtered_held": int((filtered & ok & held).sum()),
            "refuted_verdicts": int((refuted & ok).sum()), "refuted_held": int((refuted & ok & held).sum()),
            "untested": int((reason == Reason.FINGERS).sum()),
        }
        per_object.append(entry)
        for r in np.flatnonzero(non_fc & ok & held):
            non_fc_held.append({
                "object": name, "ids": sim["key"][r], "reason": int(sim["reason"][r]), "verdict": int(verdict[r]),
                "sim_max_load": sim["sim_max_load"][r], "sim_shift": sim["sim_shift"][r], "sim_turn": sim["sim_turn"][r],
                "sim_residual": sim["sim_residual"][r],
            })
        for r in np.flatnonzero(fc & ok):
            q = by_key[sim["key"][r]]
            held_all.append(bool(held[r]))
            loads_all.append(float(sim["sim_max_load"][r]))
            for m in MEASURES:
                pooled[m].append(float(quality[m][q]) if quality[m][q] is not None else np.nan)
    held_all, loads_all = np.array(held_all), np.array(loads_all)
    print(f"\n### Held shares ({args.protocol}, friction angle {args.friction_angle:g} deg, n = {args.n})\n")
    print("| object | units | grasps | force closure: with a verdict, held | filter-rejected: with a verdict, held "
          "| exact-rejected: with a verdict, held | fingertips overlap | no verdict (force closure) |")
    print("|---|---|---:|---|---|---|---:|---|")
    for e in per_object:
        statuses = ", ".join(f"{v} {k}" for k, v in e["fc_statuses"].items()) or "-"
        print(f"| {e['object']} | {e['units']} | {e['grasps']:,} | {e['fc_verdicts']:,} of {e['force_closure']:,}: "
              f"{share(e['fc_held'], e['fc_verdicts'])} | {e['filtered_verdicts']:,}: {e['filtered_held']} "
              f"| {e['refuted_verdicts']:,}: {e['refuted_held']} | {e['untested']:,} | {statuses} |")
    total = {k: sum(e[k] for e in per_object) for k in ("fc_verdicts", "fc_held", "non_fc_verdicts", "non_fc_held", "force_closure", "non_fc")}
    print(f"| all | | | {total['fc_verdicts']:,} of {total['force_closure']:,}: {share(total['fc_held'], total['fc_verdicts'])} "
          f"| labelled not force closure: {total['non_fc_verdicts']:,} of {total['non_fc']:,} with a verdict, "
          f"{share(total['non_fc_held'], total['non_fc_verdicts'])} held | | | |")
    print("\n### Why the labelled rows that are not force closure have no verdict\n")
    names = sorted({k for e in per_object for k in e["non_fc_statuses"]})
    print("| object | rejected by the filter or the exact stage | " + " | ".join(names) + " |")
    print("|---|---:|" + "---:|" * len(names))
    for e in per_object:
        print(f"| {e['object']} | {e['non_fc']:,} | " + " | ".join(f"{e['non_fc_statuses'].get(k, 0):,}" for k in names) + " |")
    print(f"| all | {total['non_fc']:,} | " + " | ".join(f"{sum(e['non_fc_statuses'].get(k, 0) for e in per_object):,}" for k in names) + " |")
    print("\n### Which measure predicts holding (force-closure rows with a verdict, pooled)\n")
    print("| measure | n | AUC for sim_held [95% bootstrap] | Spearman with sim_max_load [95% bootstrap] |")
    print("|---|---:|---|---|")
    figures = {}
    for m in MEASURES:
        values = np.array(pooled[m], dtype=np.float64)
        finite = np.isfinite(values)
        scores, labels, loads = oriented(values[finite], m), held_all[finite], loads_all[finite]
        a, a_ci = auc(scores, labels), bootstrap(auc, scores, labels)
        s, s_ci = spearman(scores, loads), bootstrap(spearman, scores, loads)
        figures[m] = {"n": int(finite.sum()), "auc": a, "auc_ci": a_ci, "spearman": s, "spearman_ci": s_ci}
        sign = " (of -mu_min)" if m == "mu_min" else ""
        print(f"| {m}{sign} | {finite.sum():,} | {a:.3f} [{a_ci[0]:.3f}, {a_ci[1]:.3f}] | {s:.3f} [{s_ci[0]:.3f}, {s_ci[1]:.3f}] |")
    print(f"\n{len(non_fc_held)} labelled non-force-closure rows held; {time.time() - started:.0f} s", file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps({
            "protocol": args.protocol, "n": args.n, "friction_angle": args.friction_angle, "objects": per_object,
            "measures": figures, "non_fc_held": non_fc_held, "extra": extra,
        }, indent=1, default=str))


if __name__ == "__main__":
    main()
