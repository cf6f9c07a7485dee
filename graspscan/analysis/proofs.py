"""Each row's proof of force closure, for the rating commands that push with it (``simulate``, ``hand``).

A force-closure row's proof is a set of equilibrium forces inside the
friction cones (``exact``): the run's ``forces`` column when it kept
certificates, else the exact stage's at the run's friction. A labelled
run's rows that are not force closure have none.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

__all__ = ["force_closure_rows", "row_proofs"]


def force_closure_rows(record: pa.RecordBatch) -> np.ndarray:
    """Which rows are force closure: all of a normal run's, the labelled ones of a labelled run."""
    from ..codes import Verdict

    if "verdict" in record.schema.names:
        return record.column("verdict").to_numpy(zero_copy_only=False) == Verdict.FORCE_CLOSURE
    return np.ones(record.num_rows, dtype=bool)


def row_proofs(record: pa.RecordBatch, points: np.ndarray, normals: np.ndarray, mu: float) -> list:
    """Each row's proof forces (12,) (contact frames, normal first), None for a row that is not force closure.

    The ``forces`` column where the run has it; else the exact stage's proofs
    at the run's friction (``exact.decide``), for the force-closure rows.
    """
    from ..codes import Verdict
    from ..exact import decide

    closure = force_closure_rows(record)
    proofs = [None] * record.num_rows
    missing = np.flatnonzero(closure)
    if "forces" in record.schema.names:
        column = record.column("forces")
        valid = np.asarray(column.is_valid().to_numpy(zero_copy_only=False), dtype=bool)
        values = column.flatten().to_numpy(zero_copy_only=False)
        offsets = np.cumsum(valid) - 1
        for r in missing[valid[missing]]:
            proofs[r] = np.asarray(values[12 * offsets[r] : 12 * offsets[r] + 12], dtype=np.float64)
        missing = missing[~valid[missing]]
    if len(missing):
        result = decide(points[missing], normals[missing], mu)
        for k, r in enumerate(missing):
            if result.verdict[k] == Verdict.FORCE_CLOSURE:
                proofs[r] = np.asarray(result.forces[k], dtype=np.float64)
    return proofs
