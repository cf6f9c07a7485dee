"""A dataset at an fsspec URL (``s3://bucket/grasps/`` with s3fs, ``gs://``, ``memory://``...): the same layout.

fsspec (and the file system's own package, such as s3fs) is imported only
for such an output. The keys are those of a local dataset (``dataset``):
``object=NAME/part-00000.parquet``, ``_contacts/object=NAME/contacts.parquet``,
``_objects.parquet``. A worker uploads its object's two files under
``_staging/`` (``upload_object``) and the driver moves them into place
(``UrlDataset.commit``: on an object store a server-side copy, no rows pass
through the driver), contacts first; every file is written by one upload, which an
object store makes visible whole or not at all. The objects table is
rewritten by one upload after each object.

What a URL cannot give: a lock. The driver locks a file named after the URL
in the machine's temporary folder, which refuses a second run on the same
machine only.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
import uuid
from pathlib import Path, PurePosixPath

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import InvalidInputError, MissingExtraError, OutputError
from .dataset import OBJECTS_NAME, OBJECTS_SCHEMA, PART_NAME, PARTITION_KEY, part_record_problem

__all__ = ["UrlDataset", "is_url", "lock_stand_in", "upload_object"]


def is_url(text: str | None) -> bool:
    """Whether an output names an fsspec URL (``scheme://...``) rather than a local path."""
    return text is not None and "://" in str(text) and not str(text).startswith("file://")


def _file_system(url: str):
    try:
        import fsspec
    except ImportError:
        raise MissingExtraError(f"an output URL ({url}) needs fsspec and the file system's package (e.g. pip install s3fs)") from None
    try:
        return fsspec.core.url_to_fs(url)
    except (ImportError, ValueError) as error:
        raise MissingExtraError(f"cannot open {url}: {error}") from None


def lock_stand_in(url: str) -> Path:
    """The local path whose lock stands for the URL's (one writer per URL on this machine)."""
    return Path(tempfile.gettempdir()) / f"graspscan-dataset-{hashlib.sha256(url.encode()).hexdigest()[:16]}"


def upload_object(url: str, name: str, part: Path, contacts: Path) -> tuple[str, str]:
    """On a worker: upload an object's finished part and contacts under the dataset's ``_staging/``; their keys."""
    fs, root = _file_system(url)
    staging = PurePosixPath(root) / "_staging" / f"{PARTITION_KEY}={name}"
    token = uuid.uuid4().hex[:12]
    keys = (str(staging / f"{token}-{PART_NAME}"), str(staging / f"{token}-contacts.parquet"))
    for local, key in zip((part, contacts), keys):
        fs.put_file(str(local), key)
    return keys


class UrlDataset:
    """The dataset operations of ``dataset`` on an fsspec file system."""

    def __init__(self, url: str):
        self.url = url.rstrip("/")
        self.fs, root = _file_system(self.url)
        self.root = PurePosixPath(root)

    def _key(self, *parts: str) -> str:
        return str(self.root.joinpath(*parts))

    def part_key(self, name: str) -> str:
        return self._key(f"{PARTITION_KEY}={name}", PART_NAME)

    def contacts_key(self, name: str) -> str:
        return self._key("_contacts", f"{PARTITION_KEY}={name}", "contacts.parquet")

    def read_objects(self) -> list[dict]:
        key = self._key(OBJECTS_NAME)
        if not self.fs.exists(key):
            return []
        try:
            with self.fs.open(key, "rb") as handle:
                table = pq.read_table(handle)
        except (OSError, pa.ArrowException) as error:
            raise InvalidInputError(f"cannot read {self.url}/{OBJECTS_NAME}: {' '.join(str(error).split())}") from None
        if table.schema.names != OBJECTS_SCHEMA.names:
            raise InvalidInputError(f"{self.url}/{OBJECTS_NAME} is not a graspscan objects table")
        return table.to_pylist()

    def write_objects(self, rows) -> None:
        rows = list(rows)
        columns = {field.name: pa.array([row.get(field.name) for row in rows], type=field.type) for field in OBJECTS_SCHEMA}
        sink = pa.BufferOutputStream()
        pq.write_table(pa.table(columns, schema=OBJECTS_SCHEMA), sink)
        self._upload(self._key(OBJECTS_NAME), sink.getvalue().to_pybytes())

    def _upload(self, key: str, data: bytes) -> None:
        try:
            self.fs.pipe_file(key, data)
        except OSError as error:
            raise OutputError(f"cannot write {key}: {error}") from None

    def done_files(self, name: str, row: dict) -> bool:
        """The object's contacts are there and its part is the one ``row`` describes."""
        if not self.fs.exists(self.contacts_key(name)):
            return False
        try:
            with self.fs.open(self.part_key(name), "rb") as handle:
                metadata = pq.read_metadata(handle).metadata
            found = json.loads(metadata[b"graspscan"])
        except (OSError, KeyError, TypeError, ValueError, pa.ArrowException):
            return False
        return not part_record_problem(found, name, row)

    def commit(self, name: str, staged_part: str, staged_contacts: str) -> None:
        """Move the uploaded contacts, then the part, into place (server-side copies on an object store)."""
        try:
            self.fs.mv(staged_contacts, self.contacts_key(name))
            self.fs.mv(staged_part, self.part_key(name))
        except OSError as error:
            raise OutputError(f"cannot write {self.url}/{PARTITION_KEY}={name}/{PART_NAME}: {error}") from None

    def remove(self, name: str) -> None:
        for key in (self.part_key(name), self.contacts_key(name)):
            if self.fs.exists(key):
                self.fs.rm(key)

    def remove_staging(self) -> None:
        key = self._key("_staging")
        if self.fs.exists(key):
            self.fs.rm(key, recursive=True)
