"""Writing a run's grasps file and the contacts file beside it, as one switch.

``box.parquet`` holds one row per force-closure grasp (``schema``) and the
run's JSON metadata (``metadata``); ``box.contacts.parquet`` holds the
contacts. Rows are gathered into row groups of about a million rows
(``constants.ROW_GROUP_ROWS``, fewer for wide rows: ``row_group_rows``)
and written while the run goes, into a temporary file (``files``), so the
footer grows with the rows, not with the chunks; the pair appears at its paths only when complete,
so an interrupted or failed run leaves nothing at the output path and an
existing pair there is untouched until the new one is whole. Every command
that writes a pair switches it with ``switch_pair`` (``enumerate`` through
``GraspFileWriter``, ``quality`` through ``write_pair``); no command writes a
file over another run's contacts (``check_not_a_runs_file``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..constants import ROW_GROUP_BYTES, ROW_GROUP_ROWS
from ..contacts import Contacts
from ..errors import OutputError, OutputInUseError
from .contacts_file import stage_contacts_parquet
from .keyvalue import footer_entries, footer_text
from .files import (
    Write, file_sha256, hidden_name, is_regular_file, new_temporary, remove_quietly, stage_file, sync_file, sync_folder, write_failure,
)
from .metadata import CONTACTS_DIGEST_KEY, CONTACTS_METADATA_KEYS
from .paths import PairPaths, check_output_path, check_outputs_are_not_inputs, contacts_path_for, grasps_path_for
from .schema import ID_COLUMNS

__all__ = [
    "GraspFileWriter", "RowGroups", "check_lone_output", "check_not_a_runs_file", "check_pair_replaceable", "row_group_rows",
    "switch_pair", "write_pair",
]

#: A column only ``export``'s wide Parquet has (the first finger's x): such a file belongs to no pair.
_EXPORT_COLUMN = "p0_x"

#: Bytes a row takes in memory per column type, where the type does not say
#: (variable-width columns, which grasp rows do not have): a guess.
_VARIABLE_WIDTH_BYTES = 32


def _column_bytes(kind: pa.DataType) -> int:
    if pa.types.is_fixed_size_list(kind):
        return kind.list_size * _column_bytes(kind.value_type)
    try:
        return max(1, kind.bit_width // 8)
    except ValueError:  # not fixed width
        return _VARIABLE_WIDTH_BYTES


def row_group_rows(schema: pa.Schema) -> int:
    """Rows in a row group of ``schema``'s rows: ``ROW_GROUP_ROWS``, or fewer so a group stays near ``ROW_GROUP_BYTES``.

    Decided by the schema alone, so every run of the same rows cuts them
    into the same row groups.
    """
    row = sum(_column_bytes(field.type) for field in schema) or 1
    return max(1, min(ROW_GROUP_ROWS, ROW_GROUP_BYTES // row))


class RowGroups:
    """Record batches gathered into row groups of ``rows`` rows for a ``pq.ParquetWriter``.

    A group is written once ``rows`` rows are gathered, the last (shorter)
    one on ``flush``: the groups start at rows 0, G, 2G, ... whatever the
    batches, so the same rows always make the same row groups. At most one
    group is held in memory. Write errors (OSError, ArrowException) are the
    caller's to report.

    Parameters
    ----------
    writer : pyarrow.parquet.ParquetWriter
    schema : pyarrow.Schema
        The batches' schema.
    rows : int, optional
        Rows per group; default ``row_group_rows(schema)``.
    """

    def __init__(self, writer: pq.ParquetWriter, schema: pa.Schema, rows: int | None = None):
        self.writer = writer
        self.schema = schema.remove_metadata()
        self.rows = row_group_rows(schema) if rows is None else max(1, int(rows))
        self._pending: list[pa.RecordBatch] = []
        self._pending_rows = 0

    def add(self, batch: pa.RecordBatch) -> None:
        """Gather ``batch``'s rows; write every whole group they complete."""
        if not batch.num_rows:
            return
        self._pending.append(batch)
        self._pending_rows += batch.num_rows
        while self._pending_rows >= self.rows:
            self._write(self.rows)

    def flush(self) -> None:
        """Write the rows gathered so far as one group."""
        if self._pending_rows:
            self._write(self._pending_rows)

    def drop(self) -> None:
        """Forget the gathered rows (the file is abandoned)."""
        self._pending, self._pending_rows = [], 0

    def _write(self, rows: int) -> None:
        gathered = pa.Table.from_batches(self._pending, schema=self.schema)
        group = pa.concat_batches(gathered.slice(0, rows).to_batches())
        self.writer.write_batch(group, row_group_size=rows)
        rest = gathered.slice(rows)
        self._pending = [batch for batch in rest.to_batches() if batch.num_rows]
        self._pending_rows = rest.num_rows


class GraspFileWriter:
    """Writes grasp record batches to ``path`` atomically.

    Use as a context manager: on an exception (including KeyboardInterrupt)
    the temporary file is removed and nothing appears at ``path``.

    Batches are gathered into row groups of ``group_rows`` rows
    (``RowGroups``; the last, shorter group on ``finish``), so the same rows
    always make the same file, whatever batches they came in.

    Parameters
    ----------
    path : path-like
        The grasps file to write.
    schema : pyarrow.Schema
        The rows' schema (``schema.grasp_schema``).
    temporary_folder : path-like, optional
        Where the file grows until it is complete; default ``path``'s folder.
        Must be on the same file system (a resumable run uses its checkpoint
        folder, so a killed run leaves nothing beside the output).
    group_rows : int, optional
        Rows per row group; default ``row_group_rows(schema)``.
    contacts_path : path-like, optional
        The contacts file ``finish`` writes beside it; default
        ``paths.contacts_path_for(path)`` (a run passes its ``PairPaths``').
    """

    def __init__(
        self,
        path: str | os.PathLike,
        schema: pa.Schema,
        temporary_folder: str | os.PathLike | None = None,
        group_rows: int | None = None,
        contacts_path: str | os.PathLike | None = None,
    ):
        self.path = check_output_path(path)
        self.contacts_path = contacts_path_for(self.path) if contacts_path is None else Path(contacts_path)
        self.schema = schema
        try:
            self.temporary = new_temporary(self.path, temporary_folder)
        except OSError as error:
            raise OutputError(f"cannot write {self.path}: {error.strerror}") from None
        try:
            self.writer = pq.ParquetWriter(self.temporary, schema)
        except (OSError, pa.ArrowException) as error:
            self.temporary.unlink(missing_ok=True)
            raise write_failure(self.path, error) from None
        self.groups = RowGroups(self.writer, schema, group_rows)

    @property
    def group_rows(self) -> int:
        return self.groups.rows

    def write(self, batch: pa.RecordBatch) -> None:
        """Append ``batch``'s rows (none: nothing); a row group is written each time ``group_rows`` are gathered.

        Raises
        ------
        OutputError
            The rows cannot be written (a full disk, a file-size limit): one line.
        """
        try:
            self.groups.add(batch)
        except (OSError, pa.ArrowException) as error:
            raise write_failure(self.path, error) from None

    def flush(self) -> None:
        """Write the rows gathered so far as one (short) row group; ``finish`` does it."""
        try:
            self.groups.flush()
        except (OSError, pa.ArrowException) as error:
            raise write_failure(self.path, error) from None

    def finish(self, metadata: dict, contacts: Contacts) -> None:
        """Write the contacts file, record its sha256 in the metadata, then switch the pair into place.

        The contacts are written completely under a temporary name first, so
        the grasps file's metadata can name their digest; then the two files
        replace the old pair (``switch_pair``): a failure leaves the old pair.
        """
        self.flush()
        contacts_path = self.contacts_path
        parameters = {key: metadata[key] for key in CONTACTS_METADATA_KEYS if key in metadata}
        staged = stage_contacts_parquet(contacts, contacts_path, metadata=parameters)
        try:
            metadata = {**metadata, CONTACTS_DIGEST_KEY: file_sha256(staged, OSError)}
            self.writer.add_key_value_metadata(footer_entries(self.schema, json.dumps(metadata, sort_keys=True)))
            self.writer.close()
            self.writer = None
            sync_file(self.temporary)
            switch_pair(staged, contacts_path, self.temporary, self.path)
        except (OSError, pa.ArrowException) as error:
            raise write_failure(self.path, error) from None
        finally:
            staged.unlink(missing_ok=True)

    def abort(self) -> None:
        self.groups.drop()
        if self.writer is not None:
            try:
                self.writer.close()
            except (OSError, pa.ArrowException):
                pass  # the file goes anyway
            self.writer = None
        remove_quietly(self.temporary)

    def __enter__(self) -> GraspFileWriter:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is not None or self.writer is not None:
            self.abort()


def write_pair(grasps_path: str | os.PathLike, write_grasps: Write, write_contacts: Write) -> Path:
    """Write a grasps file and its contacts file beside it as one switch: both change, or neither.

    Each is written completely under a temporary name beside its path
    (``files.stage_file``) before either is renamed (``switch_pair``), so a
    full disk or an interrupt leaves the old pair, whole.

    Returns
    -------
    path : Path
        The grasps file written.

    Raises
    ------
    OutputError
        A file cannot be written (nothing is left behind).
    """
    grasps_path = Path(grasps_path)
    contacts_path = contacts_path_for(grasps_path)
    staged_contacts = stage_file(contacts_path, write_contacts)
    staged_grasps = None
    try:
        staged_grasps = stage_file(grasps_path, write_grasps)
        try:
            switch_pair(staged_contacts, contacts_path, staged_grasps, grasps_path)
        except OSError as error:
            raise write_failure(grasps_path, error) from None
    finally:
        remove_quietly(staged_contacts)
        if staged_grasps is not None:
            remove_quietly(staged_grasps)
    return grasps_path


def switch_pair(new_contacts: Path, contacts_path: Path, new_grasps: Path, grasps_path: Path) -> None:
    """Rename a complete new (contacts, grasps) pair over the old one: both change, or neither.

    The contacts go first; if the grasps rename then fails, the old contacts
    come back from a hard link taken beforehand, so the old pair stays whole.
    (Only a kill between the two renames can leave a mixed pair, and the
    grasps file's contacts digest makes every reader refuse it.) The folder
    is synced once both renames are done.
    """
    backup = None
    if contacts_path.is_file():
        backup = hidden_name(contacts_path, f".{os.getpid()}.old")
        try:
            backup.unlink(missing_ok=True)
            os.link(contacts_path, backup)
        except OSError:  # a file system without hard links: the digest still guards the pair
            backup = None
    try:
        os.replace(new_contacts, contacts_path)
        try:
            os.replace(new_grasps, grasps_path)
        except OSError:
            if backup is not None:
                os.replace(backup, contacts_path)
                backup = None
            else:
                contacts_path.unlink(missing_ok=True)
            raise
    finally:
        if backup is not None:
            backup.unlink(missing_ok=True)
    sync_folder(grasps_path.parent)


def check_pair_replaceable(pair: PairPaths) -> None:
    """Refuse to write a pair (``paths.PairPaths``) over a contacts file that is not the one paired with the grasps
    file it replaces.

    ``X.parquet``'s contacts go to ``X.contacts.parquet``; a file already
    there is replaced only when ``X.parquet`` beside it is a grasps file
    that records it (its contacts digest is that file's, or it records
    none): the run's own old pair. Contacts ``sample`` wrote there, or
    another run's, stay.

    Call it holding the pair's locks (``lock.pair_locks``), so no other
    command changes either file meanwhile.

    Raises
    ------
    OutputInUseError
        One line naming the contacts file and why it is not the pair's.
    """
    grasps_path, contacts_path = pair.grasps, pair.contacts
    if not os.path.lexists(contacts_path):
        return
    if not is_regular_file(contacts_path):
        raise OutputError(f"cannot write {contacts_path}: it exists and is not a regular file")
    is_grasps, recorded = _grasps_digest(grasps_path) if is_regular_file(grasps_path) else (False, None)
    if is_grasps:
        if recorded is None or recorded == file_sha256(contacts_path, OutputError):
            return
        why = f"{grasps_path.name} records other contacts"
    else:
        why = f"no grasps file {grasps_path.name} beside it records it (contacts graspscan sample wrote, or another run's)"
    raise OutputInUseError(
        f"refusing to replace {contacts_path}: it is not the contacts file of the pair being written: {why}; "
        "move it or choose another output path"
    )


def check_lone_output(path: str | os.PathLike, inputs: Mapping[str, object], what: str = "output") -> Path:
    """Refuse, before any work, a file a command writes on its own (not a run's pair) where it may not go.

    For ``sample``'s contacts, ``export``'s file, ``show``'s scene and
    pictures, ``bench``'s JSON and Markdown: a folder that exists, a name
    that fits, no folder or fifo there (``paths.check_output_path``), none
    of the command's ``inputs`` (``paths.check_outputs_are_not_inputs``:
    what each is called -> its path), and no file of a run's pair
    (``check_not_a_runs_file``).

    Raises
    ------
    OutputError
        One line naming the file.
    """
    path = check_output_path(path)
    check_outputs_are_not_inputs({what: path}, inputs)
    check_not_a_runs_file(path, what)
    return path


def check_not_a_runs_file(path: str | os.PathLike, what: str = "contacts") -> None:
    """Refuse to write a file (``what`` it is, for the message) over a file of a run's pair.

    A run's grasps file ``X.parquet`` (a Parquet with the grasp id columns;
    an ``export`` file, with the fingers' columns too, is no run's), or its
    contacts file ``X.contacts.parquet`` while ``X.parquet`` beside it
    records it (its contacts digest is this file's, or it records none):
    writing either breaks the pair. A contacts file no grasps file records
    is the caller's to replace.

    Raises
    ------
    OutputInUseError
        One line naming the run.
    """
    path = Path(path)
    if not is_regular_file(path):
        return
    if _grasps_digest(path)[0]:
        raise OutputInUseError(
            f"refusing to write {what} over {path}: it is a run's grasps file (its contacts are "
            f"{contacts_path_for(path).name}); choose another output path"
        )
    grasps_path = grasps_path_for(path)
    if grasps_path is None:
        return
    is_grasps, recorded = _grasps_digest(grasps_path) if is_regular_file(grasps_path) else (False, None)
    if not is_grasps:
        return
    try:
        records_it = recorded is None or recorded == file_sha256(path, OutputError)
    except OutputError:
        records_it = True
    if records_it:
        raise OutputInUseError(
            f"refusing to write {path}: it is the contacts file of the run {grasps_path.name} beside it "
            "(which records its sha256); choose another output path"
        )


def _grasps_digest(path: Path) -> tuple[bool, str | None]:
    """Whether ``path`` is a grasps Parquet (it has the id columns), and the contacts digest its metadata records."""
    try:
        parquet = pq.ParquetFile(path)
    except (OSError, pa.ArrowException):
        return False, None
    names = set(parquet.schema_arrow.names)
    if not set(ID_COLUMNS) <= names or _EXPORT_COLUMN in names:
        return False, None
    try:
        recorded = json.loads(footer_text(parquet) or b"{}").get(CONTACTS_DIGEST_KEY)
    except (ValueError, AttributeError, RecursionError):
        recorded = None
    return True, recorded if isinstance(recorded, str) else None
