"""The Parquet output of a run: grasp rows, the contacts beside them, metadata.

``box.parquet`` holds one row per force-closure grasp (design.md schema) and
the run's JSON metadata under the key ``graspscan``; ``box.contacts.parquet``
holds the contacts. Rows are written as row groups while the run goes, into a
temporary file beside the target; the file appears at its path only when
complete (``os.replace``), so an interrupted or failed run leaves nothing at
the output path and an existing file there is untouched until the new one is
whole.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from .contacts import Contacts, write_contacts_parquet
from .errors import OutputError

METADATA_KEY = "graspscan"

#: The run's parameters, which the contacts file records too (so ``graspscan
#: check`` on it knows the run's friction); counts and times stay in the grasps
#: file, so the contacts file of a resumed or repeated run is the same.
CONTACTS_METADATA_KEYS = (
    "version", "mesh", "mesh_sha256", "contacts_file", "mu", "friction_angle_deg", "n", "seed", "sampler", "normals",
    "filter",
)


def contacts_path_for(grasps_path: str | os.PathLike) -> Path:
    """``box.parquet`` -> ``box.contacts.parquet`` (same folder)."""
    path = Path(grasps_path)
    stem = path.name[: -len(".parquet")] if path.name.endswith(".parquet") else path.name
    return path.with_name(stem + ".contacts.parquet")


def check_output_path(path: str | os.PathLike) -> Path:
    """``path`` as a Path, if a file can be written there (its folder exists, it is no folder).

    Raises
    ------
    OutputError
        ``path`` is a directory or its folder does not exist.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise OutputError(f"output path {path} is a directory")
    if not folder.is_dir():
        raise OutputError(f"cannot write {path}: folder {folder} does not exist")
    if path.exists() and not path.is_file():
        # os.replace at the end would swap a device or fifo for the grasps file
        raise OutputError(f"cannot write {path}: it exists and is not a regular file")
    return path


def _permissions_from_umask() -> int:
    """The mode a plain ``open()`` would give a new file (mkstemp's is 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


class GraspFileWriter:
    """Writes grasp record batches to ``path`` atomically.

    Use as a context manager: on an exception (including KeyboardInterrupt)
    the temporary file is removed and nothing appears at ``path``.

    Parameters
    ----------
    path : path-like
        The grasps file to write.
    schema : pyarrow.Schema
        The rows' schema (``pipeline.grasp_schema``).
    temporary_folder : path-like, optional
        Where the file grows until it is complete; default ``path``'s folder.
        Must be on the same file system (a resumable run uses its checkpoint
        folder, so a killed run leaves nothing beside the output).
    """

    def __init__(self, path: str | os.PathLike, schema: pa.Schema, temporary_folder: str | os.PathLike | None = None):
        self.path = check_output_path(path)
        folder = Path(temporary_folder) if temporary_folder is not None else self.path.parent
        try:
            handle, temporary = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=folder)
        except OSError as error:
            raise OutputError(f"cannot write {self.path}: {error.strerror}") from None
        os.close(handle)
        os.chmod(temporary, _permissions_from_umask())
        self.temporary = Path(temporary)
        self.writer = pq.ParquetWriter(self.temporary, schema)

    def write(self, batch: pa.RecordBatch) -> None:
        if batch.num_rows:
            self.writer.write_batch(batch)

    def finish(self, metadata: dict, contacts: Contacts) -> None:
        """Attach the metadata, write the contacts file, then move the grasps into place."""
        self.writer.add_key_value_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
        self.writer.close()
        self.writer = None
        try:
            parameters = {key: metadata[key] for key in CONTACTS_METADATA_KEYS if key in metadata}
            write_contacts_parquet(contacts, contacts_path_for(self.path), metadata=parameters)
            os.replace(self.temporary, self.path)
        except OSError as error:
            raise OutputError(f"cannot write {self.path}: {error.strerror}") from None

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


def read_run_metadata(path: str | os.PathLike) -> dict:
    """The ``graspscan`` metadata of a grasps file (with ``rows`` added)."""
    try:
        parquet = pq.ParquetFile(path)
    except FileNotFoundError:
        raise OutputError(f"no such file: {path}") from None
    except (OSError, pa.ArrowInvalid) as error:
        raise OutputError(f"cannot read {path} as Parquet: {error}") from None
    raw = (parquet.metadata.metadata or {}).get(METADATA_KEY.encode())
    if raw is None:
        raise OutputError(f"{path} has no graspscan metadata (not written by graspscan enumerate?)")
    metadata = json.loads(raw)
    metadata["rows"] = parquet.metadata.num_rows
    return metadata
