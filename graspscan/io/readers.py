"""Reading a grasps file back: its metadata, its rows, its contacts and its grasps' contact ids.

Every command that reads a run (``show``, ``check``, ``info``, ``verify``,
``quality``, ``export``) opens it here. ``GraspFile`` checks the file's
metadata (``metadata.read_run_metadata``), its columns' types against the
schema (``grasp_columns_problem``), that the contacts file beside it is the
run's own (``pair.check_contacts_pair``), every row (``rows_problem``:
contact ids in range and increasing, rank order, each grasp once, margins a
proved lower bound in (1e-6, 1]) and that the metadata, the rows and the
contacts agree (``metadata.check_run_consistency``) before anything else
is read; ``grasp_ids`` decodes the ``i, j, k, l`` columns into (K, 4) contact
ids, and ``GraspFile.ids`` refuses rows out of rank order (a grasp twice).
``read_grasp_run`` gives a run's force-closure grasps with their margins
(``GraspRun``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..constants import tol_exact
from ..contacts import Contacts
from ..errors import InvalidInputError, OutputError
from ..ranks import FINGERS
from .contacts_file import read_contacts
from .metadata import check_run_consistency, read_run_metadata
from .pair import check_contacts_pair, contacts_evidence
from .order import best_first, order_column
from .paths import contacts_path_for
from .schema import FORCES_TYPE, ID_COLUMNS, grasp_schema
from ..codes import Verdict

__all__ = [
    "GraspFile", "GraspRun", "grasp_columns_problem", "grasp_ids", "rank_order_problem", "read_grasp_run", "rows_problem",
]

#: A labelled file's ``verdict`` of force closure: the exact stage's code, as the chunk worker writes it.


def grasp_ids(rows: pa.Table | pa.RecordBatch) -> np.ndarray:
    """(K, 4) int64 contact ids of the rows of a grasps table or record batch (columns i, j, k, l).

    Raises
    ------
    OutputError
        An id is missing (null).
    """
    for name in ID_COLUMNS:
        if rows.column(name).null_count:
            raise OutputError(f"column {name} has missing contact ids")
    columns = [rows.column(c).to_numpy(zero_copy_only=False).astype(np.int64) for c in ID_COLUMNS]
    return np.column_stack(columns).reshape(-1, FINGERS)


def _is_forces_type(kind: pa.DataType) -> bool:
    """``FORCES_TYPE`` whatever its item field is named (Parquet calls it ``element``)."""
    return (
        pa.types.is_fixed_size_list(kind) and kind.list_size == FORCES_TYPE.list_size
        and kind.value_type == FORCES_TYPE.value_type
    )


def grasp_columns_problem(schema: pa.Schema, metadata: dict) -> str:
    """What in a grasps file's columns is not ``schema.grasp_schema``'s ('' if they are).

    Each of i, j, k, l is there, of ``schema.grasp_schema``'s id type for the
    run's n (``contacts.contact_id_dtype``); ``margin`` (float32),
    ``forces`` (fixed_size_list<double>[12]), ``reason`` and ``verdict``
    (int8), ``mu_min`` (float32) and ``mu_min_bracketed`` (bool), when
    present, are of theirs; a run that says it has margins, certificates,
    labels or critical frictions has those columns. Other columns (quality,
    exported fingers) are not checked.
    """
    expected = grasp_schema(metadata["n"], margin=True, certificates=True, labelled=True, critical_friction=True)
    names = set(schema.names)
    for name in (*ID_COLUMNS, "margin", "forces", "reason", "verdict", "mu_min", "mu_min_bracketed"):
        if name not in names:
            continue
        kind = schema.field(name).type
        wanted = expected.field(name).type
        if not (_is_forces_type(kind) if name == "forces" else kind == wanted):
            if name == "forces":
                wanted = "fixed_size_list<double>[12] (12 float64 forces a row)"
            elif name in ID_COLUMNS:
                wanted = f"{wanted} (contact ids of n = {metadata['n']:,} contacts)"
            return f"column {name} must be {wanted}, got {kind}"
    labelled = metadata.get("labelled") is not None
    required = list(ID_COLUMNS)
    required += ["margin"] if metadata.get("margin") is True else []
    required += ["forces"] if metadata.get("certificates") is True else []
    required += ["reason", "verdict"] if labelled else []
    required += ["mu_min", "mu_min_bracketed"] if metadata.get("critical_friction") is True else []
    missing = [name for name in required if name not in names]
    if missing:
        return f"it has no column {', '.join(missing)}"
    if "verdict" in names and "labelled" in metadata and not labelled:
        return "it has a verdict column but its metadata says its rows are not labelled"
    return ""


def rank_order_problem(ids: np.ndarray, previous: np.ndarray | None = None, first_row: int = 0) -> str:
    """Whether rows of contact ids break rank order ('' if each follows the one before).

    A grasps file holds each grasp at most once, in rank order (the
    lexicographic order of i, j, k, l), so every row is after the previous
    one; a repeated row is a forged or damaged file.

    Parameters
    ----------
    ids : (K, 4) int
        The rows' contact ids.
    previous : (4,) int, optional
        The ids of the row before the first (the last of the previous batch).
    first_row : int
        The file row of ``ids[0]`` (for the message).
    """
    stacked = ids if previous is None else np.vstack((np.asarray(previous).reshape(1, FINGERS), ids))
    if len(stacked) < 2:
        return ""
    step = np.diff(stacked, axis=0)
    changed = step != 0
    first = np.argmax(changed, axis=1)
    after = changed.any(axis=1) & (step[np.arange(len(step)), first] > 0)
    bad = np.flatnonzero(~after)
    if not bad.size:
        return ""
    row = first_row + int(bad[0]) + (0 if previous is not None else 1)
    this, before = tuple(int(c) for c in stacked[bad[0] + 1]), tuple(int(c) for c in stacked[bad[0]])
    if this == before:
        return f"rows {row - 1:,} and {row:,} are the same grasp {this}: a file holds each grasp once"
    return f"row {row:,} {this} comes before row {row - 1:,} {before}: a file holds its grasps in rank order"


#: Rows read at a time when a file is checked on opening (ids, margin and verdict: 13 bytes a row).
CHECK_BATCH_ROWS = 1 << 20

#: The margins a file may hold: a proved lower bound above ``tol_exact.margin`` and at most 1, as float32 holds them.
_LEAST_MARGIN = np.float32(tol_exact.margin)


def rows_problem(
    ids: np.ndarray, n: int, margins: np.ndarray | None = None, verdicts: np.ndarray | None = None,
    previous: np.ndarray | None = None, first_row: int = 0,
) -> str:
    """What in a batch of a grasps file's rows is not what graspscan writes ('' if nothing).

    Each row's contact ids increase and name contacts 0..n-1; the rows are in
    rank order, each grasp once (``rank_order_problem``); the margin of a
    force-closure row (every row of a grasps file; those of verdict force
    closure in a labelled one) is a proved lower bound: above
    ``tol_exact.margin`` (as float32 rounds it) and at most 1, never NaN; a
    labelled row of another verdict has a margin in [0, 1] or NaN (not
    computed).

    Parameters
    ----------
    ids : (K, 4) int
    n : int
        The run's contacts.
    margins : (K,) float32, optional
    verdicts : (K,) int8, optional
        A labelled file's verdicts.
    previous : (4,) int, optional
        The ids of the row before the first (file row ``first_row - 1``).
    first_row : int
        The file row of ``ids[0]``.
    """
    bad = (ids < 0).any(axis=1) | (ids >= n).any(axis=1) | (np.diff(ids, axis=1) <= 0).any(axis=1)
    if bad.any():
        row = int(np.argmax(bad))
        return (f"row {first_row + row:,} {tuple(int(c) for c in ids[row])} does not name four increasing contact ids "
                f"in 0..{n - 1:,}")
    problem = rank_order_problem(ids, previous, first_row)
    if problem:
        return problem
    if margins is None:
        return ""
    closure = np.ones(len(ids), dtype=bool) if verdicts is None else verdicts == Verdict.FORCE_CLOSURE
    with np.errstate(invalid="ignore"):
        proved = (margins >= _LEAST_MARGIN) & (margins <= 1)
        other = np.isnan(margins) | ((margins >= 0) & (margins <= 1))
    wrong = np.where(closure, ~proved, ~other)
    if not wrong.any():
        return ""
    row = int(np.argmax(wrong))
    allowed = f"a proved lower bound in ({tol_exact.margin:g}, 1]" if closure[row] else "in [0, 1], or NaN (not computed)"
    return (f"row {first_row + row:,} {tuple(int(c) for c in ids[row])} has margin {float(margins[row]):.9g}, "
            f"but a margin is {allowed}")


class GraspFile:
    """A grasps Parquet written by ``graspscan enumerate``, opened for reading.

    Parameters
    ----------
    path : path-like
        The grasps file; its contacts are the ``.contacts.parquet`` beside it.

    Attributes
    ----------
    path : Path
    metadata : dict
        Its ``graspscan`` metadata, checked, with ``rows`` added.
    parquet : pyarrow.parquet.ParquetFile

    Raises
    ------
    OutputError
        The file is missing, not Parquet or not graspscan's (one line).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.metadata = read_run_metadata(self.path)  # also: exists, is Parquet, is graspscan's
        try:
            self.parquet = pq.ParquetFile(self.path)
        except (OSError, pa.ArrowException) as error:
            raise self._unreadable(error) from None
        problem = grasp_columns_problem(self.parquet.schema_arrow, self.metadata)
        if problem:
            raise OutputError(f"{self.path.name} is not a grasps file of graspscan's schema: {problem}")
        self._contacts_path = check_contacts_pair(self.path, self.metadata)
        evidence = contacts_evidence(self._contacts_path)
        force_closure_rows, problem = self._scan_rows()
        if "verdict" in self.names:
            evidence["force_closure_rows"] = force_closure_rows
        check_run_consistency(self.path, self.metadata, **evidence)  # what the file says of itself, said first
        if problem:
            raise OutputError(f"{self.path.name}: {problem} (the file was changed or damaged)")

    def _scan_rows(self) -> tuple[int, str]:
        """Every row checked, a batch at a time: a labelled file's rows of verdict force closure, and the first
        problem (``rows_problem``; '' if none)."""
        columns = [c for c in (*ID_COLUMNS, "margin", "verdict") if c in self.names]
        n, count, previous, first_row, found = int(self.metadata["n"]), 0, None, 0, ""
        for batch in self.batches(CHECK_BATCH_ROWS, columns):
            ids = grasp_ids(batch)
            verdicts = None
            if "verdict" in columns:
                column = batch.column("verdict")
                if column.null_count:
                    raise OutputError(f"{self.path.name}: column verdict has missing values")
                verdicts = column.to_numpy()
                count += int(np.count_nonzero(verdicts == Verdict.FORCE_CLOSURE))
            margins = batch.column("margin").to_numpy(zero_copy_only=False) if "margin" in columns else None
            found = found or rows_problem(ids, n, margins, verdicts, previous, first_row)
            if len(ids):
                previous, first_row = ids[-1], first_row + len(ids)
        return count, found

    def _unreadable(self, error: Exception) -> OutputError:
        return OutputError(f"cannot read the grasps of {self.path}: {' '.join(str(error).split())}")

    @property
    def names(self) -> list[str]:
        """The file's column names."""
        return self.parquet.schema_arrow.names

    @cached_property
    def contacts(self) -> Contacts:
        """The run's contacts, read on first use from the contacts file the grasps were written with.

        Raises
        ------
        OutputError
            The contacts file beside the grasps is another run's.
        ContactsError
            It is missing or malformed.
        """
        return read_contacts(self._contacts_path)

    def read(self, columns: Sequence[str] | None = None) -> pa.Table:
        """The file's rows (all columns, or ``columns``) as one table.

        Raises
        ------
        OutputError
            The rows cannot be read (one line).
        """
        try:
            return pq.read_table(self.path, columns=None if columns is None else list(columns))
        except (OSError, pa.ArrowException) as error:
            raise self._unreadable(error) from None

    def batches(self, batch_rows: int, columns: Sequence[str] | None = None) -> Iterator[pa.RecordBatch]:
        """The file's rows, ``batch_rows`` at a time (memory bounded by one batch)."""
        return self.parquet.iter_batches(batch_size=batch_rows, columns=None if columns is None else list(columns))

    def ids(self, rows: pa.Table | pa.RecordBatch, previous: np.ndarray | None = None, first_row: int = 0) -> np.ndarray:
        """(K, 4) int64 contact ids of ``rows`` (read from this file), checked against the run's contacts.

        ``previous`` (the ids of the row before ``rows``, at file row
        ``first_row - 1``) carries the rank-order check across batches.

        Raises
        ------
        OutputError
            An id names no contact of the contacts file, or the rows are not
            in rank order (``rank_order_problem``: a grasp twice).
        """
        ids = grasp_ids(rows)
        if ids.size and ids.max() >= len(self.contacts):
            raise OutputError(
                f"{self.path} refers to contact {ids.max()}, but {contacts_path_for(self.path)} "
                f"holds {len(self.contacts)} contacts"
            )
        problem = rank_order_problem(ids, previous, first_row)
        if problem:
            raise OutputError(f"{self.path.name}: {problem}")
        return ids


@dataclass(frozen=True, eq=False)
class GraspRun:
    """A finished run read back: its force-closure grasps.

    Parameters
    ----------
    path : Path
        The grasps Parquet.
    metadata : dict
        Its ``graspscan`` metadata (``read_run_metadata``).
    ids : (m, 4) int64
        Contact ids of each force-closure grasp, in file order.
    margins : (m,) float64
        Their margins (NaN for a ``--no-margin`` run: ranks are then row order).
    contacts : Contacts
        The run's n contacts (the ``.contacts.parquet`` beside ``path``).
    mesh_path : Path or None
        The object's mesh: the one given, else the one the run recorded.
    mesh_given : bool
        True when ``mesh_path`` was given rather than recorded.
    order_by : str or None
        The column ``best_order`` sorts by (``io.order``): the margin by
        default, None for a ``--no-margin`` run (row order).
    order_values : (m,) float64 or None
        That column's values (None: the margins).
    """

    path: Path
    metadata: dict
    ids: np.ndarray
    margins: np.ndarray
    contacts: Contacts
    mesh_path: Path | None
    mesh_given: bool = False
    order_by: str | None = "margin"
    order_values: np.ndarray | None = None

    @property
    def mu(self) -> float:
        return float(self.metadata["mu"])

    def row_at_place(self, best: int | None = None) -> int:
        """The row at place ``best`` (default 0) in best-first order (``best_order``): what ``--best K`` names.

        Raises
        ------
        InvalidInputError
            The run has no margins to order by (a ``--no-margin`` run, ``best`` > 0),
            holds no grasps, or the place is out of range.
        """
        total = len(self.margins)
        if best is not None and best > 0 and self.order_by in (None, "margin") and np.isnan(self.margins).all() and total:
            raise InvalidInputError(f"{self.path} has no margins (a --no-margin run): --best K needs them; name the grasp by its ids or --rank")
        best = 0 if best is None else best
        if total == 0:
            raise InvalidInputError(f"{self.path} holds no force-closure grasps: name one with --grasp I J K L")
        if not 0 <= best < total:
            raise InvalidInputError(
                f"--best {best} is out of range: {self.path} holds {total:,} grasps (0..{total - 1:,}, 0 = the best {self.order_by})"
            )
        return int(self.best_order[best])

    def order_value(self, row: int) -> float:
        """Row ``row``'s value in the column ``best_order`` sorts by (its margin by default)."""
        return float((self.margins if self.order_values is None else self.order_values)[row])

    @cached_property
    def best_order(self) -> np.ndarray:
        """(m,) int64: row indices by ``order_by``, best first, ties in row order (``io.order.best_first``)."""
        return best_first(self.margins if self.order_values is None else self.order_values, self.order_by)


def read_grasp_run(path: str | os.PathLike, mesh: str | os.PathLike | None = None, by: str | None = None) -> GraspRun:
    """Read a run's force-closure grasps, metadata and contacts.

    A labelled file (``--all-grasps``, ``--sample-rejected``) holds rows of
    every verdict: only its force-closure rows are the run's grasps.

    Parameters
    ----------
    path : path-like
        A grasps Parquet written by ``graspscan enumerate``.
    mesh : path-like or None
        The object's mesh instead of the one the run recorded.
    by : str or None
        The numeric column ``best_order`` sorts by (default the margin).

    Raises
    ------
    OutputError
        The grasps file is missing, not Parquet, not graspscan's, or its ids
        do not fit its contacts.
    ContactsError
        The contacts file beside it is missing or malformed.
    InvalidInputError
        ``by`` is not a numeric column of the file.
    """
    grasps = GraspFile(path)
    names = grasps.names
    order_by = order_column(grasps.parquet.schema_arrow, by, grasps.path.name)
    table = grasps.read([c for c in names if c in (*ID_COLUMNS, "margin", "verdict", order_by)])
    ids = grasps.ids(table)  # every row: rank order holds for them all
    if "verdict" in names:
        closure = table.column("verdict").to_numpy() == Verdict.FORCE_CLOSURE
        table, ids = table.filter(pa.array(closure)), ids[closure]
    if "margin" in names:
        margins = table.column("margin").to_numpy().astype(np.float64)
    else:  # a --no-margin run: verdicts only
        margins = np.full(table.num_rows, np.nan)
    values = None if order_by in (None, "margin") else table.column(order_by).to_numpy(zero_copy_only=False).astype(np.float64)
    recorded = grasps.metadata.get("mesh")
    mesh_path = Path(mesh) if mesh is not None else (Path(recorded) if recorded else None)
    return GraspRun(
        grasps.path, grasps.metadata, ids, margins, grasps.contacts, mesh_path, mesh_given=mesh is not None,
        order_by=order_by, order_values=values,
    )
