"""Reading a grasps file back: its metadata, its rows, its contacts and its grasps' contact ids.

Every command that reads a run (``show``, ``check``, ``verify``, ``quality``,
``export``) opens it here. ``GraspFile`` checks the file's metadata
(``metadata.read_run_metadata``) and reads the contacts file beside it only
when it is the run's own (``metadata.check_contacts_pair``); ``grasp_ids``
decodes the ``i, j, k, l`` columns into (K, 4) contact ids. ``read_grasp_run``
gives a run's force-closure grasps with their margins (``GraspRun``).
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

from ..contacts import Contacts
from ..errors import OutputError
from ..ranks import FINGERS
from .contacts_file import read_contacts
from .metadata import check_contacts_pair, read_run_metadata
from .paths import contacts_path_for
from .schema import ID_COLUMNS

__all__ = ["GraspFile", "GraspRun", "grasp_ids", "read_grasp_run"]

#: A labelled file's ``verdict`` of force closure: the exact stage's code, as the chunk worker writes it.
_FORCE_CLOSURE = 1


def grasp_ids(rows: pa.Table | pa.RecordBatch) -> np.ndarray:
    """(K, 4) int64 contact ids of the rows of a grasps table or record batch (columns i, j, k, l)."""
    columns = [rows.column(c).to_numpy(zero_copy_only=False).astype(np.int64) for c in ID_COLUMNS]
    return np.column_stack(columns).reshape(-1, FINGERS)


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
        return read_contacts(check_contacts_pair(self.path, self.metadata))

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

    def ids(self, rows: pa.Table | pa.RecordBatch) -> np.ndarray:
        """(K, 4) int64 contact ids of ``rows`` (read from this file), checked against the run's contacts.

        Raises
        ------
        OutputError
            An id names no contact of the contacts file.
        """
        ids = grasp_ids(rows)
        if ids.size and ids.max() >= len(self.contacts):
            raise OutputError(
                f"{self.path} refers to contact {ids.max()}, but {contacts_path_for(self.path)} "
                f"holds {len(self.contacts)} contacts"
            )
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
    """

    path: Path
    metadata: dict
    ids: np.ndarray
    margins: np.ndarray
    contacts: Contacts
    mesh_path: Path | None
    mesh_given: bool = False

    @property
    def mu(self) -> float:
        return float(self.metadata["mu"])

    @cached_property
    def margin_order(self) -> np.ndarray:
        """(m,) int64: row indices by margin, largest first, ties in row order."""
        return np.argsort(-self.margins, kind="stable")


def read_grasp_run(path: str | os.PathLike, mesh: str | os.PathLike | None = None) -> GraspRun:
    """Read a run's force-closure grasps, metadata and contacts.

    A labelled file (``--all-grasps``, ``--sample-rejected``) holds rows of
    every verdict: only its force-closure rows are the run's grasps.

    Parameters
    ----------
    path : path-like
        A grasps Parquet written by ``graspscan enumerate``.
    mesh : path-like or None
        The object's mesh instead of the one the run recorded.

    Raises
    ------
    OutputError
        The grasps file is missing, not Parquet, not graspscan's, or its ids
        do not fit its contacts.
    ContactsError
        The contacts file beside it is missing or malformed.
    """
    grasps = GraspFile(path)
    names = grasps.names
    table = grasps.read([c for c in (*ID_COLUMNS, "margin", "verdict") if c in names])
    if "verdict" in names:
        table = table.filter(pa.array(table.column("verdict").to_numpy() == _FORCE_CLOSURE))
    if "margin" in names:
        margins = table.column("margin").to_numpy().astype(np.float64)
    else:  # a --no-margin run: verdicts only
        margins = np.full(table.num_rows, np.nan)
    ids = grasps.ids(table)
    recorded = grasps.metadata.get("mesh")
    mesh_path = Path(mesh) if mesh is not None else (Path(recorded) if recorded else None)
    return GraspRun(grasps.path, grasps.metadata, ids, margins, grasps.contacts, mesh_path, mesh_given=mesh is not None)
