"""``graspscan verify``: re-check every certificate of a grasps file against its contacts.

A file written with ``enumerate --certificates`` carries, for each row, the
12 float64 forces that prove it force closure (``exact.certificate``). This
module reads the rows in record batches (memory bounded by one batch), takes
mu from the file's metadata and the contacts from the contacts file beside
it, and checks each proof with ``exact.verify_certificates`` -- which knows
nothing of how the forces were found.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..errors import OutputError
from ..exact import FORCE_CLOSURE, verify_certificates
from ..io.readers import GraspFile, grasp_ids
from ..ranks import FINGERS

#: Rows checked per record batch.
VERIFY_BATCH_ROWS = 65_536


@dataclass
class Failure:
    """One row whose certificate does not prove force closure."""

    row: int
    ids: tuple[int, int, int, int]
    reason: str


@dataclass
class VerifyReport:
    """What ``verify_file`` found: ``rows`` checked, the ``failures`` among them (first ``limit``), their count.

    ``rows`` counts the rows that claim force closure: all of a grasps file's,
    those with verdict 1 in a labelled (``--all-grasps``) file.
    """

    path: Path
    rows: int = 0
    failed: int = 0
    failures: list[Failure] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.failed == 0


def verify_file(path: str | os.PathLike, limit: int = 20) -> VerifyReport:
    """Re-check every row of a ``--certificates`` grasps file.

    Parameters
    ----------
    path : path-like
        A grasps Parquet written by ``graspscan enumerate --certificates``.
    limit : int
        Failures kept in the report (all are counted).

    Returns
    -------
    VerifyReport

    Raises
    ------
    OutputError
        Not a graspscan file, no ``forces`` column, no ``mu`` in the metadata.
    ContactsError
        The contacts file beside it is missing or malformed.
    """
    path = Path(path)
    grasps = GraspFile(path)
    mu = grasps.metadata.get("mu")
    if not isinstance(mu, (int, float)) or isinstance(mu, bool):
        raise OutputError(f"{path}: the graspscan metadata has no numeric mu")
    if "forces" not in grasps.names:
        raise OutputError(f"{path} holds no certificates (write it with graspscan enumerate --certificates)")
    contacts = grasps.contacts
    report = VerifyReport(path)
    labelled = "verdict" in grasps.names  # --all-grasps: only the rows it calls force closure claim a proof
    columns = ["i", "j", "k", "l", "forces"] + (["verdict"] if labelled else [])
    for batch in grasps.batches(VERIFY_BATCH_ROWS, columns):
        ids = grasp_ids(batch)  # not checked against the contacts: a bad id is a failed row
        forces, reasons = _forces(batch.column("forces")), np.full(len(ids), "", dtype=object)
        bad_ids = (ids < 0).any(axis=1) | (ids >= len(contacts)).any(axis=1) | (np.diff(ids, axis=1) <= 0).any(axis=1)
        reasons[bad_ids] = f"contact ids not increasing in 0..{len(contacts) - 1}"
        claimed = np.ones(len(ids), dtype=bool)
        if labelled:
            claimed = batch.column("verdict").to_numpy(zero_copy_only=False) == FORCE_CLOSURE
        good = np.flatnonzero(~bad_ids & claimed)
        proved = ~claimed & ~bad_ids  # a labelled row that claims no force closure has nothing to prove
        if good.size:
            picked = ids[good]
            proved[good] = verify_certificates(contacts.points[picked], contacts.normals[picked], mu, forces[good])
        reasons[~proved & ~bad_ids] = "the forces do not prove force closure"
        for offset in np.flatnonzero(~proved):
            if len(report.failures) < limit:
                report.failures.append(Failure(report.rows + int(offset), tuple(int(c) for c in ids[offset]), reasons[offset]))
        report.failed += int(np.count_nonzero(~proved))
        report.rows += int(np.count_nonzero(claimed))
    return report


def _forces(column: pa.Array) -> np.ndarray:
    """(m, 12) float64 from the ``forces`` column (NaN rows for nulls)."""
    column = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    values = column.flatten().to_numpy(zero_copy_only=False).astype(np.float64)
    if len(values) != 3 * FINGERS * len(column) or column.null_count:
        forces = np.full((len(column), 12), np.nan)
        for row, item in enumerate(column.to_pylist()):
            if item is not None and len(item) == 12:
                forces[row] = item
        return forces
    return values.reshape(-1, 12)
