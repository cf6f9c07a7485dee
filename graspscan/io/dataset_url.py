"""A dataset at an fsspec URL (``s3://bucket/grasps/`` with s3fs, ``gs://``, ``memory://``...): the same layout.

fsspec (and the file system's own package, such as s3fs) is imported only
for such an output. ``FsspecFiles`` is the file system ``dataset_store.DatasetStore``
reads and writes such a dataset through; the keys are those of a local
dataset (``dataset``): ``object=NAME/part-00000.parquet``,
``_contacts/object=NAME/contacts.parquet``, ``_objects.parquet``. A worker
uploads its object's two files under ``_staging/`` (``upload_object``) and
the driver moves them into place (``DatasetStore.commit``: on an object
store a server-side copy, no rows pass through the driver), contacts first;
every file is written by one upload, which an object store makes visible
whole or not at all. The objects table is rewritten by one upload after
each object.

What a URL cannot give: a lock. The driver locks a file named after the URL
in the machine's temporary folder, which refuses a second run on the same
machine only.
"""

from __future__ import annotations

import hashlib
import tempfile
import uuid
from collections.abc import Callable
from pathlib import Path, PurePosixPath
from typing import BinaryIO

import pyarrow as pa

from ..errors import MissingExtraError, OutputError
from .dataset import PART_NAME, staging_key

__all__ = ["FsspecFiles", "is_url", "lock_stand_in", "upload_object"]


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
    staging = PurePosixPath(root) / staging_key(name)
    token = uuid.uuid4().hex[:12]
    keys = (str(staging / f"{token}-{PART_NAME}"), str(staging / f"{token}-contacts.parquet"))
    for local, key in zip((part, contacts), keys):
        fs.put_file(str(local), key)
    return keys


class FsspecFiles:
    """A dataset's files at an fsspec URL, by key, with the methods of ``dataset_store.LocalFiles``."""

    def __init__(self, url: str):
        self.url = url.rstrip("/")
        self.fs, root = _file_system(self.url)
        self.root = PurePosixPath(root)

    def _path(self, key: str) -> str:
        return str(self.root / key)

    def where(self, key: str) -> str:
        return f"{self.url}/{key}"

    def is_file(self, key: str) -> bool:
        return self.fs.exists(self._path(key))

    def open_input(self, key: str) -> BinaryIO:
        return self.fs.open(self._path(key), "rb")

    def write(self, key: str, write: Callable[[BinaryIO], None]) -> None:
        """One upload of what ``write(handle)`` writes (OutputError where it fails)."""
        sink = pa.BufferOutputStream()
        write(sink)
        try:
            self.fs.pipe_file(self._path(key), sink.getvalue().to_pybytes())
        except OSError as error:
            raise OutputError(f"cannot write {self._path(key)}: {error}") from None

    def move(self, staged: str, key: str) -> None:
        """An uploaded staged file (its key, ``upload_object``'s) moved into place (raises OSError)."""
        self.fs.mv(staged, self._path(key))

    def names(self, folder: str) -> list[str]:
        try:
            return [PurePosixPath(entry).name for entry in self.fs.ls(self._path(folder), detail=False)]
        except OSError:
            return []

    def delete(self, key: str) -> None:
        if self.fs.exists(self._path(key)):
            self.fs.rm(self._path(key))

    def delete_folder(self, folder: str) -> None:
        if self.fs.exists(self._path(folder)):
            self.fs.rm(self._path(folder), recursive=True)
