"""A whole run rated: the Ferrari-Canny bracket of every row of a grasps file, streamed.

``rate_every_row`` reads the grasps ``QUALITY_ROWS_PER_BLOCK`` rows at a
time, has the worker pool (``quality.QualityPool``) rate them in tasks of
``QUALITY_BATCH`` grasps, and appends each block, with its quality columns,
to the output as soon as all its grasps are rated: memory is bounded by a
few blocks, whatever the run's size. The output is written under a
temporary name and switched in only when complete (``io.files`` /
``io.writer.write_pair``), the metadata added last (the statuses and the
widest bracket are known only then), so an interrupt or a failure leaves
nothing half-written (``rated_rows.write_rated_rows``). The rows are the
``--top`` path's for the same grasps: the same computation, in the file's
order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..constants import QUALITY_BATCH, QUALITY_ROWS_PER_BLOCK
from ..io.readers import GraspFile
from .quality import QUALITY_COLUMNS, STATUS_NAMES, QualityPool, as_columns
from .rated_rows import write_rated_rows

__all__ = ["RatedRun", "file_blocks", "rate_every_row"]

#: The quality columns' Arrow types (as ``pa.array`` gives them for ``quality.as_columns``).
_TYPES = {
    "epsilon_lo": pa.float64(), "epsilon_hi": pa.float64(), "epsilon_width": pa.float64(), "volume_lo": pa.float64(),
    "volume_hi": pa.float64(), "quality_edges": pa.int16(), "quality_status": pa.int8(),
}


@dataclass(frozen=True)
class RatedRun:
    """What ``rate_every_row`` wrote: rows, the widest bracket, the count of each status."""

    rows: int
    widest: float
    statuses: dict


def file_blocks(grasps: GraspFile, rows_per_block: int):
    """Every row of ``grasps``, ``rows_per_block`` at a time, with their contact ids (rank order checked)."""
    previous, first = None, 0
    for record in grasps.batches(rows_per_block):
        ids = grasps.ids(record, previous, first)
        if len(ids):
            previous, first = ids[-1:], first + len(ids)
        yield record, ids


def rate_every_row(
    grasps: GraspFile,
    output: Path,
    metadata: dict,
    quality: dict,
    *,
    origin,
    length: float,
    workers: int,
    volume: bool,
    on_start: Callable[[int], None] | None,
    on_progress: Callable[[int], None] | None,
    replace_input: bool,
    rows_per_block: int = QUALITY_ROWS_PER_BLOCK,
) -> RatedRun:
    """Rate every row of ``grasps`` and write them, quality columns added, to ``output`` (module docstring).

    Parameters
    ----------
    grasps : GraspFile
        The run's grasps, opened (its metadata and contacts checked).
    metadata : dict
        The run's metadata, for the output (without ``rows``).
    quality : dict
        The ``quality`` metadata entry, less what only the end knows (the
        widest bracket and the statuses, added here).
    origin, length
        The torque frame (``quality.torque_frame``).
    workers, volume
        Worker processes; bracket the volume too.
    on_start, on_progress
        ``on_start(rows)`` first, ``on_progress(done)`` after each task.
    replace_input : bool
        ``output`` is the input (``enumerate --quality``): written beside it
        and switched in, its contacts file left as it is.

    Raises
    ------
    OutputError, ContactsError
    """
    total = grasps.parquet.metadata.num_rows
    contacts = grasps.contacts
    if on_start:
        on_start(total)
    counts = np.zeros(len(STATUS_NAMES), dtype=np.int64)
    widest = [0.0]

    def tasks(ids, record):
        points, normals = contacts.points[ids], contacts.normals[ids]
        for a in range(0, len(ids), QUALITY_BATCH):
            yield points[a : a + QUALITY_BATCH], normals[a : a + QUALITY_BATCH]

    def block_columns(parts) -> dict:  # one block's quality columns; its statuses counted, its widest bracket noted
        columns = as_columns(np.concatenate(parts) if parts else np.empty((0, len(QUALITY_COLUMNS))))
        counts[:] += np.bincount(columns["quality_status"], minlength=len(counts))[: len(counts)]
        if len(columns["epsilon_width"]):
            widest[0] = max(widest[0], float(np.nanmax(columns["epsilon_width"])))
        return {name: pa.array(columns[name], type=_TYPES[name]) for name in QUALITY_COLUMNS}

    def statuses() -> dict:
        return {STATUS_NAMES[s]: int(counts[s]) for s in STATUS_NAMES}

    with QualityPool(float(metadata["mu"]), origin, length, workers=workers, volume=volume) as pool:
        write_rated_rows(
            grasps.path, output, grasps.parquet.schema_arrow, columns=_TYPES, blocks=file_blocks(grasps, rows_per_block),
            tasks=tasks, rate=pool.rate, rows_in=len, block_columns=block_columns,
            metadata=lambda: {**metadata, "quality": {**quality, "widest_epsilon_width": widest[0], "statuses": statuses()}},
            on_progress=on_progress, replace_input=replace_input,
        )
    return RatedRun(total, widest[0], statuses())
