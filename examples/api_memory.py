"""Peak memory of ``graspscan.force_closure_margin`` on K random grasps.

    /usr/bin/time -v python examples/api_memory.py [K=1000000]

Prints the input size, the peak traced by tracemalloc during the call (the
input itself is built before tracing starts) and its ratio to the input.
"""

from __future__ import annotations

import resource
import sys
import time
import tracemalloc

import numpy as np

import graspscan


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    rng = np.random.default_rng(0)
    points = rng.normal(size=(count, 4, 3))
    normals = rng.normal(size=(count, 4, 3))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    size = points.nbytes + normals.nbytes
    tracemalloc.start()
    started = time.perf_counter()
    graspscan.force_closure_margin(points, normals, 0.5)
    _, peak = tracemalloc.get_traced_memory()
    print(f"K = {count:,}: input {size / 1e6:.1f} MB, traced peak {peak / 1e6:.1f} MB ({peak / size:.2f}x the input), "
          f"max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3:.0f} MB, {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
