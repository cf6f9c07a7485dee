"""Writing a run's grasps file and the contacts file beside it, as one switch.

``box.parquet`` holds one row per force-closure grasp (``schema``) and the
run's JSON metadata (``metadata``); ``box.contacts.parquet`` holds the
contacts. Rows are written as row groups while the run goes, into a
temporary file (``files``); the pair appears at its paths only when complete,
so an interrupted or failed run leaves nothing at the output path and an
existing pair there is untouched until the new one is whole.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..contacts import Contacts
from ..errors import OutputError
from .contacts_file import stage_contacts_parquet
from .files import new_temporary, sha256_of_file, sync_file, sync_folder
from .metadata import CONTACTS_DIGEST_KEY, CONTACTS_METADATA_KEYS, METADATA_KEY
from .paths import check_output_path, contacts_path_for

__all__ = ["GraspFileWriter"]


class GraspFileWriter:
    """Writes grasp record batches to ``path`` atomically.

    Use as a context manager: on an exception (including KeyboardInterrupt)
    the temporary file is removed and nothing appears at ``path``.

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
    """

    def __init__(self, path: str | os.PathLike, schema: pa.Schema, temporary_folder: str | os.PathLike | None = None):
        self.path = check_output_path(path)
        try:
            self.temporary = new_temporary(self.path, temporary_folder)
        except OSError as error:
            raise OutputError(f"cannot write {self.path}: {error.strerror}") from None
        self.writer = pq.ParquetWriter(self.temporary, schema)

    def write(self, batch: pa.RecordBatch) -> None:
        if batch.num_rows:
            self.writer.write_batch(batch)

    def finish(self, metadata: dict, contacts: Contacts) -> None:
        """Write the contacts file, record its sha256 in the metadata, then switch the pair into place.

        The contacts are written completely under a temporary name first, so
        the grasps file's metadata can name their digest; then the two files
        replace the old pair (``_switch_pair``): a failure leaves the old pair.
        """
        contacts_path = contacts_path_for(self.path)
        parameters = {key: metadata[key] for key in CONTACTS_METADATA_KEYS if key in metadata}
        staged = stage_contacts_parquet(contacts, contacts_path, metadata=parameters)
        try:
            metadata = {**metadata, CONTACTS_DIGEST_KEY: sha256_of_file(staged)}
            self.writer.add_key_value_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
            self.writer.close()
            self.writer = None
            sync_file(self.temporary)
            _switch_pair(staged, contacts_path, self.temporary, self.path)
        except OSError as error:
            raise OutputError(f"cannot write {self.path}: {error.strerror or error}") from None
        finally:
            staged.unlink(missing_ok=True)

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        self.temporary.unlink(missing_ok=True)

    def __enter__(self) -> GraspFileWriter:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is not None or self.writer is not None:
            self.abort()


def _switch_pair(new_contacts: Path, contacts_path: Path, new_grasps: Path, grasps_path: Path) -> None:
    """Rename a complete new (contacts, grasps) pair over the old one: both change, or neither.

    The contacts go first; if the grasps rename then fails, the old contacts
    come back from a hard link taken beforehand, so the old pair stays whole.
    (Only a kill between the two renames can leave a mixed pair, and the
    grasps file's contacts digest makes every reader refuse it.) The folder
    is synced once both renames are done.
    """
    backup = None
    if contacts_path.is_file():
        backup = contacts_path.with_name(f".{contacts_path.name}.{os.getpid()}.old")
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
