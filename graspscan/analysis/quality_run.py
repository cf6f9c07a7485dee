"""A whole run rated: the Ferrari-Canny bracket of every row of a grasps file, streamed.

``rate_every_row`` reads the grasps ``QUALITY_ROWS_PER_BLOCK`` rows at a
time, has the worker pool (``quality.QualityPool``) rate them in tasks of
``QUALITY_BATCH`` grasps, and appends each block, with its quality columns,
to the output as soon as all its grasps are rated: memory is bounded by a
few blocks, whatever the run's size. The output is written under a
temporary name and switched in only when complete (``io.files`` /
``io.writer.write_pair``), the metadata added last (the statuses and the
widest bracket are known only then), so an interrupt or a failure leaves
nothing half-written. The rows are the ``--top`` path's for the same
grasps: the same computation, in the file's order.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..constants import QUALITY_BATCH, QUALITY_ROWS_PER_BLOCK
from ..io.files import write_atomically
from ..io.metadata import METADATA_KEY, check_contacts_pair
from ..io.readers import GraspFile
from ..io.writer import write_pair
from .quality import QUALITY_COLUMNS, STATUS_NAMES, QualityPool, as_columns

__all__ = ["RatedRun", "rate_every_row"]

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


def _output_schema(source: pa.Schema) -> pa.Schema:
    """The input's columns (less any quality columns) and the quality columns, without the input's metadata."""
    kept = [field for field in source if field.name not in QUALITY_COLUMNS]
    return pa.schema(kept + [pa.field(name, _TYPES[name]) for name in QUALITY_COLUMNS])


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
    schema = _output_schema(grasps.parquet.schema_arrow)
    mu = float(metadata["mu"])
    if on_start:
        on_start(total)
    counts = np.zeros(len(STATUS_NAMES), dtype=np.int64)
    widest = [0.0]

    def write_grasps(handle) -> None:
        waiting: deque = deque()  # blocks read, with the rated parts of each so far
        state = {"previous": None, "first": 0}

        def tasks():
            for record in grasps.batches(rows_per_block):
                ids = grasps.ids(record, state["previous"], state["first"])
                if len(ids):
                    state["previous"], state["first"] = ids[-1:], state["first"] + len(ids)
                waiting.append([record, []])
                points, normals = contacts.points[ids], contacts.normals[ids]
                for a in range(0, len(ids), QUALITY_BATCH):
                    yield points[a : a + QUALITY_BATCH], normals[a : a + QUALITY_BATCH]

        writer = pq.ParquetWriter(handle, schema)
        try:
            done = 0
            with QualityPool(mu, origin, length, workers=workers, volume=volume) as pool:
                def flush() -> None:  # write the blocks whose rows are all rated, in order
                    while waiting and sum(len(r) for r in waiting[0][1]) == waiting[0][0].num_rows:
                        _write_block(writer, schema, *waiting.popleft(), counts, widest)

                for rows in pool.rate(tasks()):
                    flush()
                    done += len(rows)
                    waiting[0][1].append(rows)
                    flush()
                    if on_progress:
                        on_progress(done)
                flush()
            statuses = {STATUS_NAMES[s]: int(counts[s]) for s in STATUS_NAMES}
            entry = {**quality, "widest_epsilon_width": widest[0], "statuses": statuses}
            writer.add_key_value_metadata({METADATA_KEY: json.dumps({**metadata, "quality": entry}, sort_keys=True)})
        finally:
            writer.close()

    if replace_input:  # enumerate --quality: the contacts beside it stay, and the digest still names them
        write_atomically(output, write_grasps)
    else:  # the contacts' very bytes: the metadata's contacts digest then names the copy too
        source = check_contacts_pair(grasps.path, metadata).read_bytes()
        write_pair(output, write_grasps, lambda handle: handle.write(source))
    return RatedRun(total, widest[0], {STATUS_NAMES[s]: int(counts[s]) for s in STATUS_NAMES})


def _write_block(writer, schema, record: pa.RecordBatch, parts: list, counts: np.ndarray, widest: list) -> None:
    """Append one block of rows with its quality columns; count its statuses and note its widest bracket."""
    table = np.concatenate(parts) if parts else np.empty((0, len(QUALITY_COLUMNS)))
    columns = as_columns(table)
    arrays = [record.column(field.name) for field in schema if field.name not in QUALITY_COLUMNS]
    arrays += [pa.array(columns[name], type=_TYPES[name]) for name in QUALITY_COLUMNS]
    writer.write_batch(pa.RecordBatch.from_arrays(arrays, schema=schema))
    counts += np.bincount(columns["quality_status"], minlength=len(counts))[: len(counts)]
    if len(table):
        widest[0] = max(widest[0], float(np.nanmax(columns["epsilon_width"])))
