"""What researchers take out of a run: quality columns and per-finger exports.

``run_quality`` reads a grasps Parquet (``graspscan enumerate``'s output),
computes the Ferrari-Canny bracket (``quality``) of all or some of its grasps
and writes them, with the columns of ``quality.QUALITY_COLUMNS`` added, to a
new Parquet (and a copy of the contacts beside it). ``export_grasps`` writes
one row per grasp with the four fingers' positions and inward normals:
``i, j, k, l, p0_x .. p3_z, n0_x .. n3_z, margin`` and whatever other
columns the file has (quality, labels), as wide Parquet, JSON Lines or npz.

Every file is written under a temporary name beside its path and renamed
when complete; an output that is one of the input files is refused.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..ranks import FINGERS
from ..contacts import Contacts, _write_atomically, read_contacts
from ..errors import InvalidInputError, MeshError, OutputError
from ..io.output import METADATA_KEY, check_contacts_pair, check_output_path, contacts_path_for, read_run_metadata
from .quality import QUALITY_COLUMNS, STATUS_NAMES, grasp_qualities, torque_frame
from ..validation import check_extension

__all__ = [
    "EXPORT_FORMATS",
    "QualitySummary",
    "default_quality_path",
    "export_columns",
    "export_grasps",
    "run_quality",
]

EXPORT_FORMATS = ("wide", "jsonl", "npz")

#: The file names each export format may have.
EXPORT_SUFFIXES = {"wide": (".parquet",), "jsonl": (".jsonl", ".json"), "npz": (".npz",)}

_AXES = "xyz"


def _same_file(a: Path, b: Path) -> bool:
    """Whether two paths name one file (resolved paths, or the same inode when both exist)."""
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _refuse_inputs(output: Path, inputs: list[Path]) -> None:
    for source in inputs:
        if _same_file(output, source):
            raise OutputError(f"refusing to write {output}: it is the input file {source}")


def _read_grasps(path: Path) -> tuple[pa.Table, dict]:
    metadata = read_run_metadata(path)  # also: exists, is Parquet, is graspscan's
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as error:
        raise OutputError(f"cannot read the grasps of {path}: {' '.join(str(error).split())}") from None
    return table, metadata


def _grasp_ids(table: pa.Table, contacts: Contacts, path: Path) -> np.ndarray:
    """(K, 4) int64 contact ids of the table's rows, checked against the contacts."""
    ids = np.column_stack([table.column(c).to_numpy().astype(np.int64) for c in "ijkl"]).reshape(-1, FINGERS)
    if ids.size and ids.max() >= len(contacts):
        raise OutputError(f"{path} refers to contact {ids.max()}, but its contacts file holds {len(contacts)} contacts")
    return ids


# --------------------------------------------------------------------------
# quality


@dataclass(frozen=True)
class QualitySummary:
    """A finished ``run_quality``: rows written, the torque frame, the widest bracket."""

    output: Path
    rows: int
    origin: tuple[float, float, float]
    length: float
    widest: float
    elapsed_s: float
    statuses: dict


def default_quality_path(path: Path) -> Path:
    """``box.parquet`` -> ``box.quality.parquet`` beside it."""
    stem = path.name[: -len(".parquet")] if path.name.endswith(".parquet") else path.name
    return path.with_name(stem + ".quality.parquet")


def _select(margins: np.ndarray, top: int | None, min_margin: float | None) -> np.ndarray:
    """Row indices, ascending: the ``top`` largest margins (ties in row order) or those >= ``min_margin``."""
    if top is not None and min_margin is not None:
        raise InvalidInputError("give --top or --min-margin, not both")
    if top is not None:
        if top < 1:
            raise InvalidInputError(f"--top must be >= 1, got {top}")
        return np.sort(np.argsort(-margins, kind="stable")[:top])
    if min_margin is not None:
        if not math.isfinite(min_margin):
            raise InvalidInputError(f"--min-margin must be a finite number, got {min_margin}")
        return np.flatnonzero(margins >= min_margin)
    return np.arange(len(margins))


def _object_mesh(metadata: dict, mesh: Path | None):
    """The object's mesh for the torque frame: the one given, the recorded one, or None (contacts only)."""
    from ..surface.mesh import load_mesh

    if mesh is not None:
        return load_mesh(mesh)
    recorded = metadata.get("mesh")
    if not recorded or metadata.get("object") == "cloud":  # a point cloud has no mesh: the contacts' centroid
        return None
    if not Path(recorded).exists():
        raise MeshError(f"the run's mesh {recorded} is not there: give --mesh PATH (or --torque-origin X Y Z)")
    return load_mesh(recorded)


def run_quality(
    path: str | os.PathLike,
    output: str | os.PathLike | None = None,
    *,
    top: int | None = None,
    min_margin: float | None = None,
    torque_origin=None,
    mesh: str | os.PathLike | None = None,
    workers: int = 1,
    on_start: Callable[[int], None] | None = None,
    on_progress: Callable[[int], None] | None = None,
    replace_input: bool = False,
) -> QualitySummary:
    """Ferrari-Canny brackets of a run's grasps, written as a new grasps Parquet.

    Parameters
    ----------
    path : path-like
        A grasps Parquet with its ``.contacts.parquet`` beside it.
    output : path-like, optional
        Default ``STEM.quality.parquet`` beside ``path``; its contacts file
        is written beside it too. Refused when it is ``path`` or its
        contacts file (unless ``replace_input``).
    top, min_margin
        Only the ``top`` grasps of largest margin, or those with margin >=
        ``min_margin``; the rows keep the file's (rank) order.
    torque_origin : (3,) float, optional
        Torque reference point; default the closed mesh's centre of mass,
        else the contacts' centroid (``quality.torque_frame``).
    mesh : path-like, optional
        The object's mesh instead of the one the run recorded.
    workers : int
        Worker processes.
    on_start, on_progress
        ``on_start(rows)`` once the rows are chosen, ``on_progress(done)``
        after each batch.
    replace_input : bool
        Allow ``output == path`` (``enumerate --quality``): the grasps are
        read whole first and the file is replaced atomically.

    Raises
    ------
    OutputError, ContactsError, MeshError, InvalidInputError
    """
    import time

    started = time.perf_counter()
    path = Path(path)
    output = Path(output) if output is not None else default_quality_path(path)
    check_output_path(output)
    inputs = [contacts_path_for(path)] + ([] if replace_input else [path])
    _refuse_inputs(output, inputs)
    if not replace_input:
        _refuse_inputs(contacts_path_for(output), [path])
    table, metadata = _read_grasps(path)
    contacts = read_contacts(check_contacts_pair(path, metadata))
    ids = _grasp_ids(table, contacts, path)
    if "margin" in table.column_names:
        margins = table.column("margin").to_numpy().astype(np.float64)
    elif top is not None or min_margin is not None:
        raise OutputError(f"{path} has no margins (a --no-margin run): --top and --min-margin need them")
    else:
        margins = np.zeros(len(ids))  # all rows, in file order
    rows = _select(margins, top, min_margin)
    solid = _object_mesh(metadata, Path(mesh) if mesh else None)
    origin, length = torque_frame(contacts.points, solid, torque_origin)
    if torque_origin is not None:
        origin_from = "given"
    elif solid is not None and solid.is_watertight:
        origin_from = "mesh centre of mass"
    else:
        origin_from = "contacts centroid"
    if on_start:
        on_start(len(rows))
    chosen = ids[rows]
    columns = grasp_qualities(
        contacts.points[chosen], contacts.normals[chosen], float(metadata["mu"]), origin, length,
        workers=workers, on_progress=on_progress,
    )
    kept = table.drop_columns([c for c in QUALITY_COLUMNS if c in table.column_names]).take(pa.array(rows))
    for name in QUALITY_COLUMNS:
        kept = kept.append_column(name, pa.array(columns[name]))
    statuses = {STATUS_NAMES[s]: int(np.count_nonzero(columns["quality_status"] == s)) for s in STATUS_NAMES}
    widest = float(np.nanmax(columns["epsilon_width"])) if len(rows) else 0.0
    metadata.pop("rows", None)
    metadata["quality"] = {
        "source": str(path.resolve()),
        "selection": {"top": top, "min_margin": min_margin, "rows": int(len(rows)), "of": int(table.num_rows)},
        "torque_origin": [float(x) for x in origin],
        "torque_origin_from": origin_from,
        "length": length,
        "widest_epsilon_width": widest,
        "statuses": statuses,
    }
    kept = kept.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
    if not replace_input:  # the contacts' very bytes: the metadata's contacts digest then names the copy too
        source = check_contacts_pair(path, metadata).read_bytes()
        _write_atomically(contacts_path_for(output), lambda handle: handle.write(source))
    _write_atomically(output, lambda handle: pq.write_table(kept, handle))
    return QualitySummary(
        output, len(rows), tuple(float(x) for x in origin), length, widest, time.perf_counter() - started, statuses
    )


# --------------------------------------------------------------------------
# export


def export_columns() -> list[str]:
    """The per-finger columns after i, j, k, l: p0_x .. p3_z, then n0_x .. n3_z."""
    return [f"{kind}{f}_{axis}" for kind in "pn" for f in range(FINGERS) for axis in _AXES]


def _wide_batch(batch: pa.RecordBatch, contacts: Contacts, path: Path) -> pa.RecordBatch:
    """A grasps batch with the fingers' positions and normals inserted after i, j, k, l."""
    table = pa.Table.from_batches([batch])
    ids = _grasp_ids(table, contacts, path)
    names = list("ijkl")
    arrays = [batch.column(c) for c in names]
    for kind, values in (("p", contacts.points), ("n", contacts.normals)):
        gathered = values[ids]  # (K, 4, 3)
        for f in range(FINGERS):
            for a, axis in enumerate(_AXES):
                names.append(f"{kind}{f}_{axis}")
                arrays.append(pa.array(gathered[:, f, a]))
    for name in batch.schema.names:
        if name not in "ijkl":
            names.append(name)
            arrays.append(batch.column(name))
    return pa.RecordBatch.from_arrays(arrays, names=names)


def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no NaN: a margin never computed (labelled runs) is null
    return value


def export_grasps(path: str | os.PathLike, fmt: str, output: str | os.PathLike, batch_rows: int = 65_536) -> int:
    """One row per grasp with its four fingers: wide Parquet, JSON Lines or npz.

    Parameters
    ----------
    path : path-like
        A grasps Parquet with its ``.contacts.parquet`` beside it.
    fmt : {"wide", "jsonl", "npz"}
        wide: Parquet with ``i, j, k, l, p0_x .. p3_z, n0_x .. n3_z`` and
        the file's other columns (``margin``, quality, labels), its run
        metadata kept. jsonl: one JSON object a line with the same keys
        (NaN written as null). npz: ``ids (K, 4)``, ``points (K, 4, 3)``,
        ``normals (K, 4, 3)``, ``margin (K,)`` and one (K,) array per other
        column.
    output : path-like
        The file to write (refused when it is the grasps or contacts file).

    Returns
    -------
    int
        Rows written.
    """
    path = Path(path)
    output = check_output_path(output)
    if fmt not in EXPORT_FORMATS:
        raise InvalidInputError(f"format must be one of {', '.join(EXPORT_FORMATS)}, got {fmt!r}")
    _refuse_inputs(output, [path, contacts_path_for(path)])
    check_extension(output, "-o", f"--format {fmt}", EXPORT_SUFFIXES[fmt])  # a name promising another format misleads
    metadata = read_run_metadata(path)
    contacts = read_contacts(check_contacts_pair(path, metadata))
    try:
        parquet = pq.ParquetFile(path)
    except (OSError, pa.ArrowException) as error:
        raise OutputError(f"cannot read the grasps of {path}: {' '.join(str(error).split())}") from None
    metadata.pop("rows", None)
    rows = 0

    def batches():
        nonlocal rows
        for batch in parquet.iter_batches(batch_size=batch_rows):
            rows += batch.num_rows
            yield _wide_batch(batch, contacts, path)

    if fmt == "wide":
        def write(handle):
            writer = None
            for batch in batches():
                if writer is None:
                    schema = batch.schema.with_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
                    writer = pq.ParquetWriter(handle, schema)
                writer.write_batch(batch)
            if writer is None:  # no rows: still a file with the columns
                empty = _wide_batch(pa.RecordBatch.from_pylist([], schema=parquet.schema_arrow), contacts, path)
                writer = pq.ParquetWriter(handle, empty.schema.with_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)}))
            writer.close()
    elif fmt == "jsonl":
        def write(handle):
            for batch in batches():
                names = batch.schema.names
                columns = [batch.column(n).to_pylist() for n in names]
                lines = [
                    json.dumps({n: _json_value(v) for n, v in zip(names, values)}, separators=(",", ":"))
                    for values in zip(*columns)
                ]
                if lines:
                    handle.write(("\n".join(lines) + "\n").encode())
    else:
        def write(handle):
            table = parquet.read()
            ids = _grasp_ids(table, contacts, path)
            arrays = {"ids": ids, "points": contacts.points[ids], "normals": contacts.normals[ids]}
            for name in table.column_names:
                if name not in "ijkl":
                    arrays[name] = table.column(name).to_numpy()
            nonlocal rows
            rows = len(ids)
            np.savez(handle, **arrays)

    _write_atomically(output, write)
    return rows
