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

This module holds the layout (names, keys, the objects table's schema, what
a part's metadata must agree with); ``dataset_store`` reads and writes it,
in a local folder or at an fsspec URL alike.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path

import pyarrow as pa

from ..errors import OutputError

__all__ = [
    "OBJECTS_NAME",
    "OBJECTS_SCHEMA",
    "PART_NAME",
    "contacts_key",
    "contacts_path",
    "object_names",
    "objects_path",
    "part_key",
    "part_path",
    "partition",
    "safe_name",
    "staging_folder",
    "staging_key",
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


def part_key(name: str) -> str:
    """``object=NAME/part-00000.parquet``: an object's grasp rows, below the dataset's root."""
    return f"{PARTITION_KEY}={name}/{PART_NAME}"


def contacts_key(name: str) -> str:
    """``_contacts/object=NAME/contacts.parquet``: an object's contacts, below the dataset's root."""
    return f"_contacts/{PARTITION_KEY}={name}/contacts.parquet"


def staging_key(name: str) -> str:
    """``_staging/object=NAME``: where an object's files wait, below the dataset's root, until they are committed."""
    return f"_staging/{PARTITION_KEY}={name}"


def partition(root: str | os.PathLike, name: str) -> Path:
    """``grasps/object=NAME``: the folder of an object's grasp rows."""
    return part_path(root, name).parent


def part_path(root: str | os.PathLike, name: str) -> Path:
    """``grasps/object=NAME/part-00000.parquet``."""
    return Path(root) / part_key(name)


def contacts_path(root: str | os.PathLike, name: str) -> Path:
    """``grasps/_contacts/object=NAME/contacts.parquet``."""
    return Path(root) / contacts_key(name)


def staging_folder(root: str | os.PathLike, name: str) -> Path:
    """``grasps/_staging/object=NAME``: where an object's files are written before they are committed."""
    return Path(root) / staging_key(name)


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


def parameters_text(parameters: dict) -> str:
    """The JSON an objects row records its parameters as (sorted keys: equal parameters, equal text)."""
    return json.dumps(parameters, sort_keys=True)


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
