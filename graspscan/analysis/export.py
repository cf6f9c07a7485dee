"""Every grasp of a run with its four fingers: ``export_grasps``.

One row per grasp with the four fingers' positions, inward normals (each
finger's approach direction) and fingertip centres, and the grasp's span:
``i, j, k, l, p0_x .. p3_z, n0_x .. n3_z, c0_x .. c3_z, span, margin`` and
whatever other columns the file has (quality, labels), as wide Parquet,
JSON Lines or npz. The centres ``p - R n`` (R the run's ``finger_radius``;
the contacts themselves when it had none) and the span (the largest
distance between two of them) are ``fingertips.grasp_fingertips``'.
Rows keep the file's (rank) order, or with ``by`` go best first by that
numeric column (``io.order``: largest first, ``mu_min`` smallest first; ties
in rank order, NaN last).
Each says which object and which friction its grasps are of: the wide
Parquet keeps the run's metadata, a JSON line has ``object`` and ``mu``
fields, an npz ``object`` (a 0-d string array) and ``mu`` (0-d float64).
The file is written under a temporary name beside its path and renamed when
complete (``io.files``); an output that is one of the input files, or a file
of any run's pair (its grasps or its contacts file), is refused.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import InvalidInputError
from ..fingertips import grasp_fingertips
from ..io.files import write_atomically
from ..io.lock import OutputLock
from ..io.metadata import METADATA_KEY
from ..io.order import best_first, order_column
from ..io.paths import check_not_a_contacts_file, contacts_path_for, stem_of
from ..io.readers import GraspFile
from ..io.writer import RowGroups, check_lone_output
from ..ranks import FINGERS
from ..validation import check_extension

__all__ = ["EXPORT_FORMATS", "EXPORT_SUFFIXES", "export_columns", "export_grasps", "object_name"]

EXPORT_FORMATS = ("wide", "jsonl", "npz")

#: The file names each export format may have.
EXPORT_SUFFIXES = {"wide": (".parquet",), "jsonl": (".jsonl", ".json"), "npz": (".npz",)}

_AXES = "xyz"


#: The per-finger columns' letters: the contact's position, its inward normal (the approach direction), the fingertip's centre.
_FINGER_KINDS = "pnc"


def export_columns() -> list[str]:
    """The columns after i, j, k, l: p0_x .. p3_z, n0_x .. n3_z, c0_x .. c3_z, then span."""
    return [f"{kind}{f}_{axis}" for kind in _FINGER_KINDS for f in range(FINGERS) for axis in _AXES] + ["span"]


def _recorded_radius(metadata: dict) -> float | None:
    """The run's fingertip radius (object units), None when it had none."""
    radius = metadata.get("finger_radius")
    return None if radius is None else float(radius)


def object_name(metadata: dict, path: Path) -> str:
    """The name of the object a grasps file is of.

    The metadata's ``object_name`` when it records one; else the partition's
    name of a file in a dataset folder ``object=NAME/``; else the stem of
    the mesh or contacts file the run read; else the grasps file's stem.
    """
    recorded = metadata.get("object_name")
    if isinstance(recorded, str) and recorded:
        return recorded
    if path.parent.name.startswith("object=") and len(path.parent.name) > len("object="):
        return path.parent.name[len("object="):]
    source = metadata.get("mesh") or metadata.get("contacts_file")
    if isinstance(source, str) and source:
        return Path(source).stem
    return stem_of(path)


def _wide_batch(batch: pa.RecordBatch, grasps: GraspFile, ids: np.ndarray | None = None) -> pa.RecordBatch:
    """A batch of ``grasps`` (its contact ids ``ids``, if read) with ``export_columns`` after i, j, k, l."""
    ids, contacts = (grasps.ids(batch) if ids is None else ids), grasps.contacts
    points = contacts.points[ids]  # (K, 4, 3)
    tips = grasp_fingertips(points, contacts.normals[ids], _recorded_radius(grasps.metadata))
    names = list("ijkl")
    arrays = [batch.column(c) for c in names]
    for kind, gathered in zip(_FINGER_KINDS, (points, tips.directions, tips.centres)):
        for f in range(FINGERS):
            for a, axis in enumerate(_AXES):
                names.append(f"{kind}{f}_{axis}")
                arrays.append(pa.array(gathered[:, f, a]))
    names.append("span")
    arrays.append(pa.array(tips.span))
    for name in batch.schema.names:
        if name not in "ijkl":
            names.append(name)
            arrays.append(batch.column(name))
    return pa.RecordBatch.from_arrays(arrays, names=names)


def _npz_array(column: pa.ChunkedArray) -> np.ndarray:
    """A column as a numpy array: (K,) for scalars, (K, size) for a fixed-size list (``forces``: (K, 12) float64),
    a fixed-width unicode array for text (``hand_status``; a null is "").

    Never an object array, which ``np.load`` reads only with ``allow_pickle``.
    """
    column = column.combine_chunks()
    if pa.types.is_string(column.type) or pa.types.is_large_string(column.type):
        return np.array(["" if item is None else item for item in column.to_pylist()], dtype=str)
    if pa.types.is_fixed_size_list(column.type):
        size = column.type.list_size
        if column.null_count:
            rows = [[math.nan] * size if item is None else item for item in column.to_pylist()]
            return np.array(rows, dtype=np.float64).reshape(-1, size)
        return column.flatten().to_numpy(zero_copy_only=False).reshape(-1, size)
    return column.to_numpy(zero_copy_only=False)


def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN: a margin never computed (labelled runs) is null
    return value


def export_grasps(
    path: str | os.PathLike, fmt: str, output: str | os.PathLike, batch_rows: int = 65_536, by: str | None = None
) -> int:
    """One row per grasp with its four fingers: wide Parquet, JSON Lines or npz.

    Parameters
    ----------
    path : path-like
        A grasps Parquet with its ``.contacts.parquet`` beside it.
    fmt : {"wide", "jsonl", "npz"}
        wide: Parquet with ``i, j, k, l`` and ``export_columns`` (positions,
        normals, fingertip centres, span), then the file's other columns
        (``margin``, quality, labels), its run metadata kept. jsonl: one
        JSON object a line with the same keys (NaN written as null), then
        ``object`` (the object's name, ``object_name``) and ``mu``. npz:
        ``object`` (0-d string), ``mu`` (0-d float64), ``ids (K, 4)``,
        ``points (K, 4, 3)``, ``normals (K, 4, 3)``, ``centres (K, 4, 3)``,
        ``span (K,)``, ``margin (K,)`` and one (K,) array per other column.
    output : path-like
        The file to write (refused when it is the grasps or contacts file).
    by : str, optional
        Write the rows best first by this numeric column of the file
        (best first: largest, ``mu_min`` smallest; ties in rank order)
        instead of in rank order. The
        file is then read whole.

    Returns
    -------
    int
        Rows written.
    """
    path = Path(path)
    if fmt not in EXPORT_FORMATS:
        raise InvalidInputError(f"format must be one of {', '.join(EXPORT_FORMATS)}, got {fmt!r}")
    grasps = GraspFile(path)  # the input first: a missing one is said as missing, whatever the output
    # no input, no file of a run's pair (its grasps or its contacts): the pair would break
    output = check_lone_output(output, {"grasps file": path, "contacts file": contacts_path_for(path)}, "export")
    check_not_a_contacts_file(output)
    check_extension(output, "-o", f"--format {fmt}", EXPORT_SUFFIXES[fmt])  # a name promising another format misleads
    metadata, contacts, parquet = grasps.metadata, grasps.contacts, grasps.parquet
    metadata.pop("rows", None)
    called, mu = object_name(metadata, path), float(metadata["mu"])
    rows = 0
    column = None if by is None else order_column(parquet.schema_arrow, by, path.name)

    def ordered():
        """The file's rows and their contact ids, whole, best first by ``column``."""
        table = parquet.read()
        ids = grasps.ids(table)  # rank order checked before the rows are moved
        order = best_first(table.column(column), column)
        return table.take(pa.array(order)), ids[order]

    def batches():
        nonlocal rows
        if column is not None:
            table, ids = ordered()
            for batch in table.combine_chunks().to_batches(max_chunksize=batch_rows):
                part = ids[rows:rows + batch.num_rows]
                rows += batch.num_rows
                yield _wide_batch(batch, grasps, part)
            return
        previous = None
        for batch in grasps.batches(batch_rows):
            ids = grasps.ids(batch, previous, rows)  # rank order, across batches too
            previous = ids[-1] if len(ids) else previous
            rows += batch.num_rows
            yield _wide_batch(batch, grasps, ids)

    if fmt == "wide":
        def write(handle):  # row groups of about a million rows, as a run's (``RowGroups``)
            writer = groups = None
            for batch in batches():
                if writer is None:
                    schema = batch.schema.with_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
                    writer = pq.ParquetWriter(handle, schema)
                    groups = RowGroups(writer, batch.schema)
                groups.add(batch)
            if writer is None:  # no rows: still a file with the columns
                empty = _wide_batch(pa.RecordBatch.from_pylist([], schema=parquet.schema_arrow), grasps)
                writer = pq.ParquetWriter(handle, empty.schema.with_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)}))
            else:
                groups.flush()
            writer.close()
    elif fmt == "jsonl":
        def write(handle):
            for batch in batches():
                names = batch.schema.names
                columns = [batch.column(n).to_pylist() for n in names]
                lines = [
                    json.dumps(
                        {**{n: _json_value(v) for n, v in zip(names, values)}, "object": called, "mu": mu},
                        separators=(",", ":"),
                    )
                    for values in zip(*columns)
                ]
                if lines:
                    handle.write(("\n".join(lines) + "\n").encode())
    else:
        def write(handle):
            table, ids = ordered() if column is not None else (parquet.read(), None)
            ids = grasps.ids(table) if ids is None else ids
            tips = grasp_fingertips(contacts.points[ids], contacts.normals[ids], _recorded_radius(metadata))
            arrays = {
                "object": np.array(called), "mu": np.array(mu, dtype=np.float64), "ids": ids,
                "points": contacts.points[ids], "normals": tips.directions, "centres": tips.centres, "span": tips.span,
            }
            for name in table.column_names:
                if name not in "ijkl":
                    arrays[name] = _npz_array(table.column(name))
            nonlocal rows
            rows = len(ids)
            np.savez(handle, **arrays)

    with OutputLock(output):  # one writer per output
        write_atomically(output, write)
    return rows
