"""Filter agreement check: compiled == uncompiled, and verdicts under all 24 contact orders.

    python examples/filter_agreement.py [--grasps 2000] [--seed 0] [--angles 5 10 20]
                                        [--soundness]

Draws grasps from the ill-conditioned families of tests/grasp_families.py
(and the regular and degenerate ones with --all), and counts, per family and
friction angle,
  - grasps whose pass/reject verdict differs between ``filter_reasons`` and
    ``filter_reasons_reference`` (the same code run uncompiled, ~4,000
    grasps/s) (and whose reason codes differ),
  - grasps whose verdict changes under one of the 24 orders of the contacts,
  - with --soundness: grasps with force_closure_margin > 1e-4 that the filter
    rejects ("rejected margin>1e-4"; the exact test on every grasp), and those
    of them that a primal certificate (tests/certified.py) proves force closure
    ("unsound"). Only "unsound" is an error: today's exact stage reports
    margins near 1 on some grasps whose sigma_min / sigma_max ~ 1e-9 leaves
    no proof.
Exits 1 if any count but "rejected margin>1e-4" is non-zero.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]  # this checkout's graspscan and test families

import grasp_families  # noqa: E402
from certified import certified_margins  # noqa: E402

from graspscan.exact import force_closure_margin  # noqa: E402
from graspscan.filter import filter_reasons, filter_reasons_reference  # noqa: E402

PROVED_MARGIN = 1e-4  # "comfortably force closure" for the soundness count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grasps", type=int, default=2_000, help="grasps per family and angle")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--angles", type=float, nargs="+", default=[5.0, 10.0, 20.0])
    parser.add_argument("--all", action="store_true", help="also the regular and degenerate families")
    parser.add_argument("--soundness", action="store_true")
    args = parser.parse_args()
    families = dict(grasp_families.ILL_CONDITIONED)
    if args.all:
        families = {**grasp_families.ALL, **families}
    totals = {"grasps": 0, "verdict differs": 0, "reason differs": 0, "order dependent": 0,
              "rejected margin>1e-4": 0, "unsound": 0}
    for angle in args.angles:
        mu = math.tan(math.radians(angle))
        for name, family in families.items():
            rng = np.random.default_rng(zlib.crc32(name.encode()) + args.seed + int(angle * 1000))
            points, normals = family(rng, args.grasps)
            fast = filter_reasons(points, normals, mu)
            reference = filter_reasons_reference(points, normals, mu)
            verdict = fast == 0
            order_dependent = np.zeros(len(points), dtype=bool)
            for order in itertools.permutations(range(4)):
                o = list(order)
                order_dependent |= (filter_reasons(points[:, o], normals[:, o], mu) == 0) != verdict
            row = {
                "grasps": len(points),
                "verdict differs": int(((reference == 0) != verdict).sum()),
                "reason differs": int((reference != fast).sum()),
                "order dependent": int(order_dependent.sum()),
                "rejected margin>1e-4": 0,
                "unsound": 0,
            }
            if args.soundness:
                margins = force_closure_margin(points, normals, mu)
                suspects = np.flatnonzero((margins > PROVED_MARGIN) & ~verdict)
                row["rejected margin>1e-4"] = int(suspects.size)
                if suspects.size:
                    row["unsound"] = int((certified_margins(points[suspects], normals[suspects], mu) > 0).sum())
            for key in totals:
                totals[key] += row[key]
            print(f"{angle:5.1f} deg  {name:26s} " + "  ".join(f"{k} {v}" for k, v in row.items() if k != "grasps"),
                  f"(passed {int(verdict.sum())} of {len(points)})", flush=True)
    print("total: " + ", ".join(f"{k} {v:,}" for k, v in totals.items()))
    if any(v for k, v in totals.items() if k not in ("grasps", "rejected margin>1e-4")):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
