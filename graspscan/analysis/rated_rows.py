"""A run's rows written out with a rating command's columns added, streamed a block at a time.

What ``quality`` and ``simulate`` share once their rows are chosen:
``write_rated_rows`` takes the rows as blocks (record batches with their
contact ids), turns each block into tasks, has the worker pool rate them
(results in the tasks' order, ``batch_pool.BatchPool``), and appends each
block, with the rating's columns, to the output as soon as all its rows are
rated: memory is bounded by a few blocks, whatever the run's size. The
output is written under a temporary name and switched in only when complete
(``io.files`` / ``io.writer.write_pair``, with the contacts' very bytes
copied beside it), the metadata added last (what only the end knows: the
statuses, the widest bracket), so an interrupt or a failure leaves nothing
half-written.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..io.files import write_atomically
from ..io.metadata import METADATA_KEY
from ..io.pair import check_contacts_pair
from ..io.writer import write_pair

__all__ = ["output_schema", "write_rated_rows"]


def output_schema(source: pa.Schema, columns: dict[str, pa.DataType]) -> pa.Schema:
    """The input's columns (less any of ``columns``) and then ``columns``, without the input's metadata."""
    kept = [field for field in source if field.name not in columns]
    return pa.schema(kept + [pa.field(name, kind) for name, kind in columns.items()])


def write_rated_rows(
    source: Path,
    output: Path,
    schema: pa.Schema,
    *,
    columns: dict[str, pa.DataType],
    blocks: Iterable[tuple[pa.RecordBatch, np.ndarray]],
    tasks: Callable[[np.ndarray, pa.RecordBatch], Iterable],
    rate: Callable[[Iterable], Iterator],
    rows_in: Callable[[object], int],
    block_columns: Callable[[list], dict[str, pa.Array]],
    metadata: Callable[[], dict],
    on_progress: Callable[[int], None] | None = None,
    replace_input: bool = False,
) -> int:
    """Write the rows of ``blocks`` with ``columns`` added to ``output`` (module docstring); return the rows written.

    Parameters
    ----------
    source : Path
        The grasps file the rows come from (its contacts are copied beside ``output``).
    schema : pa.Schema
        The source's Arrow schema.
    columns : dict
        The added columns' names and Arrow types, in order.
    blocks : iterable of (RecordBatch, (B, 4) int ids)
        The rows, in the order they are written.
    tasks : callable
        ``tasks(ids, block)``: the tasks of one block's rows, in order.
    rate : callable
        ``rate(tasks)``: each task's result, in order (a pool's ``rate``).
    rows_in : callable
        How many rows a task's result holds.
    block_columns : callable
        ``block_columns(results)``: one block's added columns from its tasks' results.
    metadata : callable
        The output's whole metadata, asked for once every row is written.
    on_progress : callable, optional
        ``on_progress(rows rated so far)`` after each task.
    replace_input : bool
        ``output`` is ``source`` (``enumerate --quality``): written beside it
        and switched in, its contacts file left as it is.
    """
    schema = output_schema(schema, columns)
    written = [0]

    def write_grasps(handle) -> None:
        waiting: deque = deque()  # blocks read, with their rated parts so far

        def all_tasks():
            for record, ids in blocks:
                waiting.append([record, [], 0])
                yield from tasks(ids, record)

        writer = pq.ParquetWriter(handle, schema)
        try:
            def flush() -> None:  # write the blocks whose rows are all rated, in order
                while waiting and waiting[0][2] == waiting[0][0].num_rows:
                    record, parts, _ = waiting.popleft()
                    added = block_columns(parts)
                    arrays = [record.column(f.name) if f.name not in columns else added[f.name] for f in schema]
                    writer.write_batch(pa.RecordBatch.from_arrays(arrays, schema=schema))
                    written[0] += record.num_rows

            done = 0
            for result in rate(all_tasks()):
                flush()  # blocks with no rows
                count = rows_in(result)
                waiting[0][1].append(result)
                waiting[0][2] += count
                done += count
                flush()
                if on_progress:
                    on_progress(done)
            flush()
            writer.add_key_value_metadata({METADATA_KEY: json.dumps(metadata(), sort_keys=True)})
        finally:
            writer.close()

    if replace_input:  # enumerate --quality: the contacts beside it stay, and the digest still names them
        write_atomically(output, write_grasps)
    else:  # the contacts' very bytes: the metadata's contacts digest then names the copy too
        contacts = check_contacts_pair(source).read_bytes()
        write_pair(output, write_grasps, lambda handle: handle.write(contacts))
    return written[0]
