"""A grasp dataset's layout: a Hive-partitioned Parquet folder of many objects.

``graspscan enumerate A.stl B.obj ... -o grasps/`` writes::

    grasps/object=NAME/part-00000.parquet           the object's grasp rows (a single run's schema and metadata)
    grasps/_contacts/object=NAME/contacts.parquet   the object's contacts (a single run's contacts file)
    grasps/_objects.parquet                         one row per object: source, parameters, counts, status

The grasp rows carry no ``object`` column: the partition folder supplies it
(DuckDB ``read_parquet('grasps/*/*.parquet', hive_partitioning = true)``,
polars ``scan_parquet(..., hive_partitioning=True)``, ``pyarrow.dataset``
with ``partitioning='hive'``). Everything that is not grasp rows lives under a
name starting with ``_`` (which ``pyarrow.dataset`` skips) and out of the
``*/*.parquet`` glob: ``_contacts/`` is one level deeper, ``_objects.parquet``
one level higher, the files being written sit in ``_staging/object=NAME/``.

A part is written whole under ``_staging`` and then renamed into its
partition (``commit_object``), so a part appears whole or not at all; the
objects table is rewritten atomically (``files.write_atomically``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import InvalidInputError, OutputError
from .files import commit, remove_quietly, sync_folder, write_atomically
from .metadata import METADATA_KEY

__all__ = [
    "LocalDataset",
    "OBJECTS_NAME",
    "OBJECTS_SCHEMA",
    "PART_NAME",
    "commit_object",
    "contacts_path",
    "object_names",
    "objects_path",
    "partition",
    "part_describes",
    "part_path",
    "read_objects",
    "safe_name",
    "staging_folder",
    "write_objects",
]

#: The per-object table at the dataset's top level.
OBJECTS_NAME = "_objects.parquet"

#: The one part file an object's partition holds.
PART_NAME = "part-00000.parquet"

#: Partition key of the grasp rows (the column readers add from the folder name).
PARTITION_KEY = "object"

#: Characters a partition value keeps; any other becomes ``_`` (Hive, URLs and shells read the rest alike).
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]")

#: Longest object name, in characters (``object=NAME`` and the staging names stay far below NAME_MAX).
MAX_NAME_LENGTH = 100

#: The status of an object whose part and contacts are in place.
DONE = "done"

#: The objects table: one row per object, in the order the run was given them.
OBJECTS_SCHEMA = pa.schema(
    [
        ("name", pa.string()),
        ("source", pa.string()),
        ("source_sha256", pa.string()),
        ("kind", pa.string()),
        ("n", pa.int64()),
        ("mu", pa.float64()),
        ("seed", pa.int64()),
        ("grasps", pa.int64()),
        ("rejected_fingers", pa.int64()),
        ("rejected_force", pa.int64()),
        ("rejected_torque", pa.int64()),
        ("exact_checks", pa.int64()),
        ("force_closure", pa.int64()),
        ("undecided", pa.int64()),
        ("clarabel", pa.int64()),
        ("elapsed_s", pa.float64()),
        ("status", pa.string()),
        ("parameters", pa.string()),  # JSON: everything the object's rows depend on (a resumed run compares it)
    ]
)


def safe_name(stem: str) -> str:
    """A partition value for a file stem: letters, digits and ``. _ + -`` only, no leading ``.`` or ``_``.

    ``my part=2`` -> ``my_part_2``; ``.hidden`` -> ``hidden``; ``_x`` -> ``x``;
    a stem with nothing left is ``object``.
    """
    name = _UNSAFE.sub("_", stem).lstrip("._")[:MAX_NAME_LENGTH]
    return name or "object"


def object_names(sources: Sequence[str | os.PathLike]) -> list[str]:
    """One unique, safe name per source, from its file stem: ``b``, ``b-2``, ``b-3`` for three ``b.*``.

    Names are compared without regard to case (a case-insensitive file
    system would merge ``Box`` and ``box``); a suffix already taken by
    another object's own stem is skipped.
    """
    bases = [safe_name(Path(source).stem) for source in sources]
    taken = {base.lower() for base in bases}
    used: set[str] = set()
    names = []
    for base in bases:
        name, count = base, 1
        while name.lower() in used or (count > 1 and name.lower() in taken):
            count += 1
            name = f"{base}-{count}"
        used.add(name.lower())
        names.append(name)
    return names


def partition(root: str | os.PathLike, name: str) -> Path:
    """``grasps/object=NAME``: the folder of an object's grasp rows."""
    return Path(root) / f"{PARTITION_KEY}={name}"


def part_path(root: str | os.PathLike, name: str) -> Path:
    """``grasps/object=NAME/part-00000.parquet``."""
    return partition(root, name) / PART_NAME


def contacts_path(root: str | os.PathLike, name: str) -> Path:
    """``grasps/_contacts/object=NAME/contacts.parquet``."""
    return Path(root) / "_contacts" / f"{PARTITION_KEY}={name}" / "contacts.parquet"


def staging_folder(root: str | os.PathLike, name: str) -> Path:
    """``grasps/_staging/object=NAME``: where an object's files are written before they are committed."""
    return Path(root) / "_staging" / f"{PARTITION_KEY}={name}"


def objects_path(root: str | os.PathLike) -> Path:
    """``grasps/_objects.parquet``."""
    return Path(root) / OBJECTS_NAME


def check_dataset_folder(root: str | os.PathLike) -> Path:
    """The dataset folder, created if missing (its parent must exist).

    Raises
    ------
    OutputError
        ``root`` is a file, its parent folder does not exist, it cannot be
        created, or it holds files a dataset run does not write (``-o .`` in
        a working folder): a dataset goes into a new or empty folder, or one
        a dataset run wrote.
    """
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise OutputError(f"cannot write the dataset {root}/: it is a file, not a folder")
    parent = root.parent if str(root.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write the dataset {root}/: folder {parent} does not exist")
    try:
        root.mkdir(exist_ok=True)
        foreign = sorted(entry.name for entry in root.iterdir() if not _is_dataset_entry(entry.name))
    except OSError as error:
        raise OutputError(f"cannot write the dataset {root}/: {error.strerror or error}") from None
    if foreign:
        raise OutputError(
            f"refusing to write a dataset into {root}/: it holds {foreign[0]!r}, which is no part of a graspscan "
            "dataset; give a new or empty folder"
        )
    return root


def _is_dataset_entry(name: str) -> bool:
    """Whether a name in a dataset folder is one a dataset run writes (a folder of other files is refused)."""
    return name in (OBJECTS_NAME, "_contacts", "_staging") or name.startswith(f"{PARTITION_KEY}=") or name.startswith(
        f".{OBJECTS_NAME}."  # the objects table's temporary file, left by a kill
    )


def commit_object(root: str | os.PathLike, name: str, staged_part: Path, staged_contacts: Path) -> Path:
    """Rename an object's finished part and contacts from ``_staging`` into the dataset.

    The contacts go first, then the part (one rename each: a reader sees the
    old part or the new one, never a part being written); other part files
    an earlier run left in the partition are removed. Both staged files must
    be complete and synced (``writer.GraspFileWriter.finish`` does that).

    Returns
    -------
    Path
        The part's path in the dataset.
    """
    final_part, final_contacts = part_path(root, name), contacts_path(root, name)
    try:
        final_contacts.parent.mkdir(parents=True, exist_ok=True)
        final_part.parent.mkdir(parents=True, exist_ok=True)
        commit(staged_contacts, final_contacts)
        commit(staged_part, final_part)
    except OSError as error:
        raise OutputError(f"cannot write {final_part}: {error.strerror or error}") from None
    for leftover in final_part.parent.glob("part-*.parquet"):
        if leftover.name != PART_NAME:
            remove_quietly(leftover)
    return final_part


def remove_object(root: str | os.PathLike, name: str) -> None:
    """Remove an object's part and contacts (a failed object has neither): its rows leave the dataset."""
    for path in (part_path(root, name), contacts_path(root, name)):
        if path.exists():
            remove_quietly(path)
            sync_folder(path.parent)


def write_objects(root: str | os.PathLike, rows: Iterable[dict]) -> Path:
    """Rewrite ``_objects.parquet`` atomically with ``rows`` (dicts of ``OBJECTS_SCHEMA``'s columns)."""
    rows = list(rows)
    columns = {field.name: pa.array([row.get(field.name) for row in rows], type=field.type) for field in OBJECTS_SCHEMA}
    table = pa.table(columns, schema=OBJECTS_SCHEMA)  # built by column: 10,000 rows in about 0.1 s
    return write_atomically(objects_path(root), lambda handle: pq.write_table(table, handle))


def read_objects(root: str | os.PathLike) -> list[dict]:
    """The rows of ``_objects.parquet`` (none if the dataset has no table yet).

    Raises
    ------
    InvalidInputError
        The table is not one graspscan wrote (unreadable, or other columns).
    """
    path = objects_path(root)
    if not path.is_file():
        return []
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as error:
        raise InvalidInputError(f"cannot read {path}: {' '.join(str(error).split())}") from None
    if table.schema.names != OBJECTS_SCHEMA.names:
        raise InvalidInputError(f"{path} is not a graspscan objects table (columns {', '.join(table.schema.names)})")
    return table.to_pylist()


def parameters_text(parameters: dict) -> str:
    """The JSON an objects row records its parameters as (sorted keys: equal parameters, equal text)."""
    return json.dumps(parameters, sort_keys=True)


def part_describes(root: str | os.PathLike, name: str, row: dict) -> bool:
    """Whether the object's part is the one its objects row describes (its footer's metadata agrees).

    A kill between a part's commit and the rewrite of the objects table
    leaves a newer run's part under an older row; a resumed run must redo
    that object, not skip it.
    """
    try:
        found = json.loads(pq.read_metadata(part_path(root, name)).metadata[METADATA_KEY.encode()])
    except (OSError, KeyError, TypeError, ValueError, pa.ArrowException):
        return False
    return not part_record_problem(found, name, row)


#: The run options a part's metadata records as its row's parameters do:
#: a part written under other values of them can have its row's counts.
_ROW_OPTIONS = ("seed", "filter", "margin", "certificates", "exact", "labelled", "label_seed", "critical_friction")


def part_record_problem(found, name: str, row: dict) -> str:
    """What differs between a part's metadata ``found`` and its objects row ('' if nothing).

    Compared: the object's name, the source's sha256, mu, n, the counts, and
    the options that change the rows but not the counts (``_ROW_OPTIONS``, as
    the row's parameters record them).
    """
    if not isinstance(found, dict) or not isinstance(found.get("counts"), dict):
        return "no run metadata"
    for key, expected in (("object_name", name), ("mesh_sha256", row.get("source_sha256")), ("mu", row.get("mu")),
                          ("n", row.get("n"))):
        if found.get(key) != expected:
            return key
    try:
        parameters = json.loads(row.get("parameters") or "{}")
    except (TypeError, ValueError):
        return "parameters"
    if not isinstance(parameters, dict):
        return "parameters"
    for key in _ROW_OPTIONS:
        if found.get(key) != parameters.get(key):
            return key
    if found["counts"] != {key: row.get(key) for key in found["counts"]}:
        return "counts"
    return ""


class LocalDataset:
    """The dataset operations on a local (or mounted shared) folder, as ``dataset_url.UrlDataset`` has them."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.url = str(self.root)

    def read_objects(self) -> list[dict]:
        return read_objects(self.root)

    def write_objects(self, rows) -> None:
        write_objects(self.root, rows)

    def done_files(self, name: str, row: dict) -> bool:
        return contacts_path(self.root, name).is_file() and part_describes(self.root, name, row)

    def commit(self, name: str, staged_part, staged_contacts) -> None:
        commit_object(self.root, name, Path(staged_part), Path(staged_contacts))

    def remove(self, name: str) -> None:
        remove_object(self.root, name)

    def remove_staging(self) -> None:
        shutil.rmtree(self.root / "_staging", ignore_errors=True)
