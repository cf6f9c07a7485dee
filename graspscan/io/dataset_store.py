"""A grasp dataset's files read and written: one store over a small file-system interface.

``DatasetStore`` does everything a dataset run does to the dataset's files
(the layout of ``dataset``): it reads and checks the objects table, rewrites
it, tells whether an object's files are the ones its row describes, commits
an object's staged part and contacts (contacts first, then the part; part
files an earlier run left in the partition are removed), and removes an
object or the staging area. It reaches the files through one of two file
systems with the same methods, as ``pyarrow.fs`` puts a local disk and
remote stores behind one interface:

- ``LocalFiles``: a local (or mounted shared) folder. A file is written to a
  temporary beside it, synced and renamed over it (``files.write_atomically``),
  a staged file is committed by one rename (``files.commit``), so each
  appears whole or not at all;
- ``dataset_url.FsspecFiles``: an fsspec URL (``s3://``, ``gs://``,
  ``memory://``...), each file written by one upload and moved by the
  store's own copy (server-side on an object store).

``open_dataset`` picks the file system for a local path or a URL.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import BinaryIO

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import InvalidInputError, OutputError
from .dataset import OBJECTS_NAME, OBJECTS_SCHEMA, PART_NAME, contacts_key, part_key, part_record_problem
from .files import commit, remove_quietly, sync_folder, write_atomically
from .schema import METADATA_KEY

__all__ = ["DatasetStore", "LocalFiles", "open_dataset", "read_objects", "write_objects"]


class LocalFiles:
    """A dataset's files in a local folder, by key (``object=box/part-00000.parquet``)."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.url = str(self.root)

    def where(self, key: str) -> str:
        """The file's name in messages."""
        return str(self.root / key)

    def is_file(self, key: str) -> bool:
        return (self.root / key).is_file()

    def open_input(self, key: str) -> BinaryIO:
        """Raises OSError where the file cannot be opened."""
        return open(self.root / key, "rb")

    def write(self, key: str, write: Callable[[BinaryIO], None]) -> None:
        """The file written whole by ``write(handle)``, or left as it was (``files.write_atomically``: OutputError)."""
        write_atomically(self.root / key, write)

    def move(self, staged: str | os.PathLike, key: str) -> None:
        """A complete, synced staged file renamed into place (raises OSError)."""
        target = self.root / key
        target.parent.mkdir(parents=True, exist_ok=True)
        commit(Path(staged), target)

    def names(self, folder: str) -> list[str]:
        """The names in a folder ([] where there is none)."""
        try:
            return [entry.name for entry in (self.root / folder).iterdir()]
        except OSError:
            return []

    def delete(self, key: str) -> None:
        """The file removed, if it is there (its removal made durable)."""
        path = self.root / key
        if path.exists():
            remove_quietly(path)
            sync_folder(path.parent)

    def delete_folder(self, folder: str) -> None:
        shutil.rmtree(self.root / folder, ignore_errors=True)


class DatasetStore:
    """What a dataset run does to a dataset's files, on ``files`` (``LocalFiles`` or ``dataset_url.FsspecFiles``)."""

    def __init__(self, files):
        self.files = files
        self.url = files.url

    def read_objects(self) -> list[dict]:
        """The rows of ``_objects.parquet`` (none if the dataset has no table yet).

        Raises
        ------
        InvalidInputError
            The table is not one graspscan wrote (unreadable, or other columns).
        """
        if not self.files.is_file(OBJECTS_NAME):
            return []
        where = self.files.where(OBJECTS_NAME)
        try:
            with self.files.open_input(OBJECTS_NAME) as handle:
                table = pq.read_table(handle)
        except (OSError, pa.ArrowException) as error:
            raise InvalidInputError(f"cannot read {where}: {' '.join(str(error).split())}") from None
        if table.schema.names != OBJECTS_SCHEMA.names:
            raise InvalidInputError(f"{where} is not a graspscan objects table (columns {', '.join(table.schema.names)})")
        return table.to_pylist()

    def write_objects(self, rows: Iterable[dict]) -> None:
        """Rewrite ``_objects.parquet`` with ``rows`` (dicts of ``OBJECTS_SCHEMA``'s columns), whole or not at all."""
        rows = list(rows)
        columns = {field.name: pa.array([row.get(field.name) for row in rows], type=field.type) for field in OBJECTS_SCHEMA}
        table = pa.table(columns, schema=OBJECTS_SCHEMA)  # built by column: 10,000 rows in about 0.1 s
        self.files.write(OBJECTS_NAME, lambda handle: pq.write_table(table, handle))

    def done_files(self, name: str, row: dict) -> bool:
        """The object's contacts are there and its part is the one ``row`` describes (its footer's metadata agrees).

        A kill between a part's commit and the rewrite of the objects table
        leaves a newer run's part under an older row; a resumed run must redo
        that object, not skip it.
        """
        if not self.files.is_file(contacts_key(name)):
            return False
        try:
            with self.files.open_input(part_key(name)) as handle:
                found = json.loads(pq.read_metadata(handle).metadata[METADATA_KEY.encode()])
        except (OSError, KeyError, TypeError, ValueError, pa.ArrowException):
            return False
        return not part_record_problem(found, name, row)

    def commit(self, name: str, staged_part: str | os.PathLike, staged_contacts: str | os.PathLike) -> None:
        """Move an object's staged contacts, then its part, into the dataset; other parts of its partition go.

        One move each: a reader sees the old part or the new one, never a
        part being written. Both staged files must be complete (and, in a
        local folder, synced: ``writer.GraspFileWriter.finish`` does that).

        Raises
        ------
        OutputError
            A file cannot be moved into place.
        """
        part = part_key(name)
        try:
            self.files.move(staged_contacts, contacts_key(name))
            self.files.move(staged_part, part)
        except OSError as error:
            raise OutputError(f"cannot write {self.files.where(part)}: {error.strerror or error}") from None
        folder = part.rpartition("/")[0]
        for leftover in self.files.names(folder):
            if leftover.startswith("part-") and leftover.endswith(".parquet") and leftover != PART_NAME:
                self.files.delete(f"{folder}/{leftover}")

    def remove(self, name: str) -> None:
        """Remove an object's part and contacts (a failed object has neither): its rows leave the dataset."""
        for key in (part_key(name), contacts_key(name)):
            self.files.delete(key)

    def remove_staging(self) -> None:
        self.files.delete_folder("_staging")


def open_dataset(location: str | os.PathLike) -> DatasetStore:
    """The store of the dataset at a local folder or an fsspec URL (fsspec is imported only for a URL)."""
    from .dataset_url import is_url

    if is_url(str(location)):
        from .dataset_url import FsspecFiles

        return DatasetStore(FsspecFiles(str(location)))
    return DatasetStore(LocalFiles(location))


def read_objects(location: str | os.PathLike) -> list[dict]:
    """The rows of a dataset's objects table, at a local folder or a URL (``DatasetStore.read_objects``)."""
    return open_dataset(location).read_objects()


def write_objects(location: str | os.PathLike, rows: Iterable[dict]) -> None:
    """Rewrite a dataset's objects table with ``rows`` (``DatasetStore.write_objects``)."""
    open_dataset(location).write_objects(rows)
