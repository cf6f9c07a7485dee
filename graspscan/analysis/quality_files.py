"""Quality columns for a run's grasps file: ``run_quality``.

``run_quality`` reads a grasps Parquet (``graspscan enumerate``'s output),
computes the Ferrari-Canny bracket (``quality``) of all or some of its grasps
and writes them, with the columns of ``quality.QUALITY_COLUMNS`` added, to a
new Parquet (and a copy of the contacts beside it).

The output's lock is held while it is written (``io.lock``); the grasps and
the contacts copy are each written under a temporary name beside their paths
and switched in together when both are complete (``io.writer.write_pair``),
so a failure leaves the old pair. An output that is one of the input files,
or a contacts file, is refused.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import InvalidInputError, MeshError, OutputError, printable
from ..io.files import write_atomically
from ..io.lock import OutputLock, pair_locks
from ..io.metadata import METADATA_KEY, parquet_file_problem
from ..io.pair import check_contacts_pair
from ..io.paths import (
    PairPaths, check_not_a_contacts_file, check_not_an_input, check_output_path, check_pair_names_fit, contacts_path_for, stem_of,
)
from ..io.order import best_first, order_column
from ..io.readers import GraspFile
from ..io.writer import check_pair_replaceable, write_pair
from ..validation import check_extension
from .quality import QUALITY_COLUMNS, STATUS_NAMES, grasp_qualities, torque_frame

__all__ = [
    "QualitySummary", "check_rated_output", "chosen_blocks", "chosen_metadata", "chosen_rows", "default_quality_path", "rate_in_place",
    "rated_output", "run_quality",
]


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
    by: str | None = None  # the column the --top grasps were chosen by
    robust: dict | None = None  # --robust: the metadata's "robust" entry


def default_quality_path(path: Path, robust: bool = False) -> Path:
    """``box.parquet`` -> ``box.quality.parquet`` (``box.robust.parquet`` for ``--robust``) beside it."""
    return path.with_name(stem_of(path) + (".robust.parquet" if robust else ".quality.parquet"))


def _select(
    margins: np.ndarray, top: int | None, min_margin: float | None, values: np.ndarray | None = None, column: str | None = None
) -> np.ndarray:
    """Row indices, ascending: the ``top`` best ``values`` of ``column`` (default the largest margins; ties in row
    order, NaN last; ``io.order.best_first``) or those of margin >= ``min_margin``."""
    if top is not None and min_margin is not None:
        raise InvalidInputError("give --top or --min-margin, not both")
    if top is not None:
        if top < 1:
            raise InvalidInputError(f"--top must be >= 1, got {top}")
        return np.sort(best_first(margins if values is None else values, column)[:top])
    if min_margin is not None:
        if not math.isfinite(min_margin):
            raise InvalidInputError(f"--min-margin must be a finite number, got {min_margin}")
        return np.flatnonzero(margins >= min_margin)
    return np.arange(len(margins))


def _object_mesh(metadata: dict, mesh: Path | None, allow_changed_mesh: bool = False):
    """The object's mesh for the torque frame and its sha256: the one given, the recorded one, or (None, None).

    Either is scaled by the run's ``--scale`` (its contacts are in the scaled units).

    Raises
    ------
    MeshError
        ``mesh`` is a point cloud (it has no centre of mass), or the
        recorded mesh is not there.
    MeshChangedError
        The mesh is not the run's (``surface.recorded.check_mesh_matches``).
    """
    from ..surface.mesh import load_mesh
    from ..surface.objects import object_kind, scaled
    from ..surface.recorded import check_mesh_matches

    if mesh is not None:
        if object_kind(mesh) == "cloud":
            raise MeshError(
                f"--mesh {mesh} is a point cloud, and the torque frame needs a mesh (its centre of mass): "
                "give --torque-origin X Y Z, or leave --mesh out for the contacts' centroid"
            )
        sha256 = check_mesh_matches(metadata, mesh, allow_changed_mesh)
        return scaled(load_mesh(mesh), metadata.get("scale")), sha256
    recorded = metadata.get("mesh")
    if not recorded or metadata.get("object") == "cloud":  # a point cloud has no mesh: the contacts' centroid
        return None, None
    if not os.path.exists(recorded):
        raise MeshError(f"the run's mesh {printable(recorded)} is not there: give --mesh PATH (or --torque-origin X Y Z)")
    sha256 = check_mesh_matches(metadata, recorded, allow_changed_mesh)
    return scaled(load_mesh(recorded), metadata.get("scale")), sha256


def _torque_frame_of(
    metadata: dict, contacts, mesh, torque_origin, allow_changed_mesh: bool = False
) -> tuple[np.ndarray, float, str, str | None]:
    """The run's torque origin and length (``quality.torque_frame``), where the origin came from, and the sha256
    of the mesh used (None: none; the length is over its vertices, whatever the origin)."""
    solid, sha256 = _object_mesh(metadata, Path(mesh) if mesh else None, allow_changed_mesh)
    origin, length = torque_frame(contacts.points, solid, torque_origin)
    if torque_origin is not None:
        return origin, length, "given", sha256
    if solid is not None and solid.is_watertight:
        return origin, length, "mesh centre of mass", sha256
    return origin, length, "contacts centroid", sha256


def run_quality(
    path: str | os.PathLike,
    output: str | os.PathLike | None = None,
    *,
    top: int | None = None,
    min_margin: float | None = None,
    by: str | None = None,
    robust: dict | None = None,
    torque_origin=None,
    mesh: str | os.PathLike | None = None,
    workers: int = 1,
    on_start: Callable[[int], None] | None = None,
    on_progress: Callable[[int], None] | None = None,
    replace_input: bool = False,
    volume: bool = False,
    allow_changed_mesh: bool = False,
    on_estimate: Callable[[int, float], None] | None = None,
    source: str | os.PathLike | None = None,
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
    by : str, optional
        With ``top``: the ``top`` grasps of largest value in this numeric
        column of the file instead (``io.order``).
    robust : dict, optional
        Robust force closure instead of the Ferrari-Canny bracket
        (``analysis.robust``): ``samples`` (S), and optionally
        ``position_noise`` (mesh units, or ``"P%"`` of the object's size),
        ``normal_noise`` (degrees), ``friction_noise`` (the lognormal spread)
        and ``seed`` (defaults in ``constants``). Adds ``ROBUST_COLUMNS``;
        the file's other columns (an earlier epsilon bracket) are kept.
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
        Allow ``output == path`` (``enumerate --quality``): the file is
        replaced atomically.
    volume : bool
        Bracket the wrench space's volume too (NaN otherwise).
    allow_changed_mesh : bool
        Go on with a mesh whose sha256 is not the run's
        (``surface.recorded.check_mesh_matches``); the output records the
        sha256 of the mesh used either way.
    on_estimate : callable, optional
        ``--robust``: ``on_estimate(copies, seconds)`` before the copies are
        decided (``robust.robust_columns``).
    source : path-like, optional
        The grasps file the output's ``quality.source`` names (default
        ``path``; ``enumerate --quality`` rates its pair under a staged name).

    With neither ``top`` nor ``min_margin``, every row is rated and the
    file is streamed, a block of rows at a time (``quality_run``).

    Raises
    ------
    OutputError, ContactsError, MeshError, InvalidInputError
    """
    import time

    started = time.perf_counter()
    path = Path(path)
    problem = parquet_file_problem(path)  # a missing input is said as missing, whatever the output
    if problem:
        raise OutputError(problem)
    output = Path(output) if output is not None else default_quality_path(path, robust is not None)
    check_rated_output(path, output, replace_input)
    if by is not None and top is None:
        raise InvalidInputError("--by picks the --top K grasps: give --top K too")
    named = str(Path(source if source is not None else path).resolve())
    pair = PairPaths.of(output)
    with OutputLock(output) if replace_input else pair_locks(pair):  # every file it replaces
        if not replace_input:
            check_pair_replaceable(pair)
        if robust is not None:
            return _rate_robust(
                path, output, started, top, min_margin, by, robust, mesh, workers, on_start, on_progress, replace_input,
                allow_changed_mesh=allow_changed_mesh, on_estimate=on_estimate, source=named,
            )
        return _rate_locked(
            path, output, started, top=top, min_margin=min_margin, by=by, torque_origin=torque_origin, mesh=mesh,
            workers=workers, on_start=on_start, on_progress=on_progress, replace_input=replace_input, volume=volume,
            allow_changed_mesh=allow_changed_mesh, source=named,
        )


def rate_in_place(path: Path, source: Path, workers: int = 1, on_start=None, on_progress=None) -> QualitySummary:
    """``enumerate --quality``'s rating: every row of the run's staged pair ``path``, rated in place.

    The run checked and locked its output (``run.driver``) and ``path`` is
    its own staged name, so nothing here checks or locks it again;
    ``source`` is the output the pair goes to (its ``quality.source``).
    """
    import time

    return _rate_every_row(
        path, path, time.perf_counter(), torque_origin=None, mesh=None, workers=workers, on_start=on_start,
        on_progress=on_progress, replace_input=True, volume=False, source=str(Path(source).resolve()),
    )


@contextmanager
def rated_output(path: Path, output: Path):
    """The prologue of a rating command that writes a new pair (``simulate``, and ``quality`` but for
    ``enumerate --quality``): a missing input said as missing, the output checked before any work
    (``check_rated_output``), both of the output pair's locks held (``io.lock.pair_locks``), and a contacts
    file there that is not the old pair's kept (``io.writer.check_pair_replaceable``).

    Raises
    ------
    OutputError, InvalidInputError
    """
    problem = parquet_file_problem(path)
    if problem:
        raise OutputError(problem)
    check_rated_output(path, output)
    pair = PairPaths.of(output)
    with pair_locks(pair):
        check_pair_replaceable(pair)
        yield


def check_rated_output(path: Path, output: Path, replace_input: bool = False) -> None:
    """Refuse a rating command's output before any work: an unwritable path, an input, a contacts file, not Parquet.

    Raises
    ------
    OutputError, InvalidInputError
    """
    check_output_path(output)
    inputs = [contacts_path_for(path)] + ([] if replace_input else [path])
    check_not_an_input(output, inputs)
    if not replace_input:
        check_pair_names_fit(output)
        check_not_an_input(contacts_path_for(output), [path])
        check_not_a_contacts_file(output)
        check_extension(output, "-o", "Parquet", (".parquet",))


def _rate_locked(
    path: Path, output: Path, started: float, *, top, min_margin, by, torque_origin, mesh, workers, on_start, on_progress,
    replace_input, volume=False, allow_changed_mesh=False, source: str,
) -> QualitySummary:
    """``run_quality`` once its output is locked."""
    import time

    if top is None and min_margin is None:
        return _rate_every_row(
            path, output, started, torque_origin=torque_origin, mesh=mesh, workers=workers, on_start=on_start,
            on_progress=on_progress, replace_input=replace_input, volume=volume, allow_changed_mesh=allow_changed_mesh,
            source=source,
        )
    grasps = GraspFile(path)
    table, metadata = grasps.read(), grasps.metadata
    contacts = grasps.contacts
    ids = grasps.ids(table)
    rows, selection = chosen_rows(table, ids, path, top, min_margin, by)
    origin, length, origin_from, mesh_sha256 = _torque_frame_of(metadata, contacts, mesh, torque_origin, allow_changed_mesh)
    if on_start:
        on_start(len(rows))
    chosen = ids[rows]
    columns = grasp_qualities(
        contacts.points[chosen], contacts.normals[chosen], float(metadata["mu"]), origin, length,
        workers=workers, on_progress=on_progress, volume=volume,
    )
    kept = table.drop_columns([c for c in QUALITY_COLUMNS if c in table.column_names]).take(pa.array(rows))
    for name in QUALITY_COLUMNS:
        kept = kept.append_column(name, pa.array(columns[name]))
    statuses = {STATUS_NAMES[s]: int(np.count_nonzero(columns["quality_status"] == s)) for s in STATUS_NAMES}
    widest = float(np.nanmax(columns["epsilon_width"])) if len(rows) else 0.0
    metadata.pop("rows", None)
    metadata["quality"] = {
        "source": source,
        "selection": selection,
        "torque_origin": [float(x) for x in origin],
        "torque_origin_from": origin_from,
        "length": length,
        "mesh_sha256": mesh_sha256,
        "widest_epsilon_width": widest,
        "statuses": statuses,
        "volume": volume,
    }
    _write(path, output, kept, metadata, replace_input)
    return QualitySummary(
        output, len(rows), tuple(float(x) for x in origin), length, widest, time.perf_counter() - started, statuses,
        by=selection["by"],
    )


def chosen_rows(table: pa.Table, ids: np.ndarray, path: Path, top, min_margin, by) -> tuple[np.ndarray, dict]:
    """The rows to rate (``_select``: all, the ``top`` best by ``by`` or the margin, margin >= ``min_margin``)
    and the metadata's record of them."""
    column = order_column(table.schema, by, path.name) if by is not None else None
    if "margin" in table.column_names:
        margins = table.column("margin").to_numpy().astype(np.float64)
    elif column is None and (top is not None or min_margin is not None):
        raise OutputError(
            f"{path} has no margins (a --no-margin run): --min-margin, and --top without --by, need them "
            "(--top K --by COLUMN picks by another column)"
        )
    else:
        margins = np.zeros(len(ids))  # all rows, in file order
    values = None if column is None else table.column(column).to_numpy(zero_copy_only=False).astype(np.float64)
    rows = _select(margins, top, min_margin, values, column)
    selection = {
        "top": top, "min_margin": min_margin, "by": column or ("margin" if top is not None else None),
        "rows": int(len(rows)), "of": int(table.num_rows),
    }
    return rows, selection


def chosen_metadata(metadata: dict, selection: dict) -> dict:
    """The source's metadata as a rating command's output carries it, for the rows ``chosen_blocks`` chose.

    Without the source's row count (the writer counts the output's); for a subset of the rows, the
    choice in ``quality.selection``, where every reader checks a file's rows against its source's.
    """
    kept = {key: value for key, value in metadata.items() if key != "rows"}
    if selection.get("rows") != "all":
        kept["quality"] = {**(kept.get("quality") or {}), "selection": selection}
    return kept


def chosen_blocks(grasps: GraspFile, path: Path, top, min_margin, by, rows_per_block: int):
    """The rows a rating command rates, as (record batch, (b, 4) ids) blocks in file order, the metadata's
    record of the choice, and how many rows: every row streamed a block at a time when neither ``top`` nor
    ``min_margin`` is given, else the rows ``chosen_rows`` picks."""
    from .quality_run import file_blocks

    total = grasps.parquet.metadata.num_rows
    if top is None and min_margin is None:
        return file_blocks(grasps, rows_per_block), {"rows": "all", "chosen": total, "of": total}, total
    table = grasps.read()
    ids = grasps.ids(table)
    rows, selection = chosen_rows(table, ids, path, top, min_margin, by)
    taken = table.take(pa.array(rows)).combine_chunks()
    blocks, start = [], 0
    for batch in taken.to_batches(max_chunksize=rows_per_block):
        blocks.append((batch, ids[rows][start : start + batch.num_rows]))
        start += batch.num_rows
    return blocks, selection, len(rows)


def _write(path: Path, output: Path, kept: pa.Table, metadata: dict, replace_input: bool = False) -> None:
    """Write ``kept`` with ``metadata`` to ``output`` (with the contacts' copy beside it unless ``replace_input``)."""
    kept = kept.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
    if replace_input:  # enumerate --quality: the contacts beside it stay, and the digest still names them
        write_atomically(output, lambda handle: pq.write_table(kept, handle))
    else:  # the contacts' very bytes: the metadata's contacts digest then names the copy too
        source = check_contacts_pair(path, metadata).read_bytes()
        write_pair(output, lambda handle: pq.write_table(kept, handle), lambda handle: handle.write(source))


def _rate_robust(
    path, output, started, top, min_margin, by, robust, mesh, workers, on_start, on_progress, replace_input, *,
    allow_changed_mesh=False, on_estimate=None, source: str,
) -> QualitySummary:
    """``run_quality --robust`` once its output is locked: p_fc and its interval of the chosen rows, written with
    the file's other columns."""
    import time

    from ..constants import ROBUST_FRICTION_NOISE, ROBUST_NORMAL_NOISE_DEG, ROBUST_POSITION_NOISE, ROBUST_SEED
    from .robust import ROBUST_COLUMNS, RobustNoise, position_noise, robust_columns, run_surface

    grasps = GraspFile(path)
    table, metadata = grasps.read(), grasps.metadata
    contacts = grasps.contacts
    ids = grasps.ids(table)
    rows, selection = chosen_rows(table, ids, path, top, min_margin, by)
    chosen = ids[rows]
    surface = run_surface(metadata, mesh, allow_changed_mesh)
    option = {key: value for key, value in robust.items() if value is not None}
    given = str(option.get("position_noise", f"{100 * ROBUST_POSITION_NOISE:g}%"))
    noise = RobustNoise(
        option["samples"], position_noise(given, surface.size), float(option.get("normal_noise", ROBUST_NORMAL_NOISE_DEG)),
        float(option.get("friction_noise", ROBUST_FRICTION_NOISE)), option.get("seed", ROBUST_SEED),
    )
    if on_start:
        on_start(len(rows))
    columns = robust_columns(
        chosen, contacts.points[chosen], contacts.normals[chosen], float(metadata["mu"]), surface, noise,
        workers=workers, on_progress=on_progress, on_estimate=on_estimate,
    )
    kept = table.drop_columns([c for c in ROBUST_COLUMNS if c in table.column_names]).take(pa.array(rows))
    for name in ROBUST_COLUMNS:
        kept = kept.append_column(name, pa.array(columns[name]))
    metadata.pop("rows", None)
    metadata["quality"] = {"source": source, **(metadata.get("quality") or {}), "selection": selection}
    metadata["robust"] = {
        "samples": noise.samples,
        "position_noise": noise.position,
        "position_noise_given": given,
        "object_size": surface.size,
        "normal_noise_deg": noise.normal_deg,
        "friction_noise": noise.friction,
        "seed": noise.seed,
        "surface": "cloud" if surface.__class__.__name__ == "CloudSurface" else "mesh",
        "normals": surface.normal_model,  # the copies' normals: the run's face or smooth model, or the cloud's
        "mesh_sha256": surface.sha256,
        "undecided_copies": int(columns["p_fc_undecided"].sum()),
        "interval": "95% Wilson",
    }
    _write(path, output, kept, metadata, replace_input)
    return QualitySummary(
        output, len(rows), (math.nan,) * 3, math.nan, 0.0, time.perf_counter() - started, {},
        by=selection["by"], robust=metadata["robust"],
    )


def _rate_every_row(
    path: Path, output: Path, started: float, *, torque_origin, mesh, workers, on_start, on_progress, replace_input,
    volume, allow_changed_mesh=False, source: str,
) -> QualitySummary:
    """``run_quality`` of every row: streamed through the worker pool (``quality_run.rate_every_row``)."""
    import time

    from .quality_run import rate_every_row

    grasps = GraspFile(path)
    metadata = dict(grasps.metadata)
    contacts = grasps.contacts
    origin, length, origin_from, mesh_sha256 = _torque_frame_of(metadata, contacts, mesh, torque_origin, allow_changed_mesh)
    rows = int(metadata.pop("rows", grasps.parquet.metadata.num_rows))
    quality = {
        "source": source,
        "selection": {"top": None, "min_margin": None, "rows": rows, "of": rows},
        "torque_origin": [float(x) for x in origin],
        "torque_origin_from": origin_from,
        "length": length,
        "mesh_sha256": mesh_sha256,
        "volume": volume,
    }
    rated = rate_every_row(
        grasps, output, metadata, quality, origin=origin, length=length, workers=workers, volume=volume,
        on_start=on_start, on_progress=on_progress, replace_input=replace_input,
    )
    return QualitySummary(
        output, rated.rows, tuple(float(x) for x in origin), length, rated.widest, time.perf_counter() - started,
        rated.statuses,
    )
