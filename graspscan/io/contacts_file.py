"""The contacts files: Parquet (design.md) and text.

- Parquet: ``id`` (uint16; uint32 when n > 65535),
  ``x, y, z, nx, ny, nz`` (float64), ``face`` (int64, -1 when unknown); or,
  for contacts picked from a point cloud, ``point`` (int64, the cloud point's
  id) in place of ``face``. How the contacts were made (and, beside a grasps
  file, the run's parameters) is JSON metadata under ``graspscan``.
- Text: one contact a line, ``x y z nx ny nz`` separated by white space;
  ``#`` starts a comment, blank lines are skipped, normals need not be unit.

Both are written atomically (``files``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..constants import tol_surface
from ..contacts import Contacts, contact_id_dtype
from ..errors import ContactsError, InvalidInputError
from ..validation import is_number, unit_scaled
from .files import input_file_problem, stage_file, write_atomically
from .keyvalue import footer_text, metadata_disagreement
from .schema import METADATA_KEY

__all__ = [
    "CONTACT_COLUMNS",
    "contacts_table",
    "read_contacts",
    "read_contacts_metadata",
    "stage_contacts_parquet",
    "write_contacts_parquet",
    "write_contacts_text",
]

#: Column order of a contacts Parquet file.
CONTACT_COLUMNS = ("id", "x", "y", "z", "nx", "ny", "nz", "face")

_PARQUET_MAGIC = b"PAR1"


# --------------------------------------------------------------------------
# writing


def contacts_table(contacts: Contacts) -> pa.Table:
    """The contacts as an Arrow table with the Parquet schema of this module."""
    n = len(contacts)
    columns = {"id": pa.array(np.arange(n, dtype=contact_id_dtype(n)))}
    for axis, name in enumerate("xyz"):
        columns[name] = pa.array(contacts.points[:, axis])
    for axis, name in enumerate(("nx", "ny", "nz")):
        columns[name] = pa.array(contacts.normals[:, axis])
    if contacts.point_ids is not None:  # picked from a point cloud: the point, not a face
        columns["point"] = pa.array(contacts.point_ids)
    else:
        columns["face"] = pa.array(contacts.faces)
    return pa.table(columns)


def write_contacts_parquet(contacts: Contacts, path: str | os.PathLike, metadata: dict | None = None) -> Path:
    """Write ``contacts`` to a Parquet file, atomically.

    The table goes to a temporary file beside ``path`` that replaces ``path``
    only once complete; on any failure nothing is left behind. ``metadata``
    (JSON-serialisable: how the contacts were made, the run's parameters) goes
    into the file's key-value metadata and its Arrow schema under ``graspscan``
    (``read_contacts_metadata``).

    Returns
    -------
    path : Path
        The file written.

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    table = _contacts_table_with(contacts, metadata)
    return write_atomically(path, lambda handle: pq.write_table(table, handle))


def _contacts_table_with(contacts: Contacts, metadata: dict | None) -> pa.Table:
    """The contacts table, with ``metadata`` (if any) under the ``graspscan`` key."""
    _check_is_contacts(contacts)
    table = contacts_table(contacts)
    if metadata is not None:
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
    return table


def stage_contacts_parquet(contacts: Contacts, path: str | os.PathLike, metadata: dict | None = None) -> Path:
    """Write ``contacts`` completely to a temporary file beside ``path`` and return it (``path`` is untouched).

    For writers that switch several files at once (``writer.GraspFileWriter``):
    the caller renames the temporary file over ``path``, or deletes it.

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    table = _contacts_table_with(contacts, metadata)
    return stage_file(path, lambda handle: pq.write_table(table, handle))


def write_contacts_text(contacts: Contacts, path: str | os.PathLike) -> Path:
    """Write ``contacts`` as text lines ``x y z nx ny nz``, atomically.

    Numbers are written with 17 significant digits, so reading the file back
    gives the same float64 values (face ids are not kept).

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    _check_is_contacts(contacts)
    rows = np.hstack((contacts.points, contacts.normals))
    lines = ["# x y z nx ny nz (normals point into the object)\n"]
    lines += [" ".join(f"{value:.17g}" for value in row) + "\n" for row in rows.tolist()]
    text = "".join(lines).encode("utf-8")
    return write_atomically(path, lambda handle: handle.write(text))


def _check_is_contacts(contacts) -> None:
    if not isinstance(contacts, Contacts):
        raise InvalidInputError(f"contacts must be a Contacts, got {type(contacts).__name__}")


# --------------------------------------------------------------------------
# reading


def check_contacts_input(path: str | os.PathLike) -> Path:
    """``path`` as a Path, if it names a regular file a contacts reader may open (never opened here).

    Raises
    ------
    ContactsError
        A name too long, no such file, a folder (a dataset's: named so), a
        fifo or a device, unreadable (``files.input_file_problem``).
    """
    path = Path(path)
    problem = input_file_problem(path, "contacts file", empty_ok=True)  # an empty file: "holds no contacts"
    if problem and os.path.isdir(path) and os.path.isfile(path / "_objects.parquet"):
        raise ContactsError(
            f"{path} is a dataset folder, not a file: give one object's part, {path}/object=NAME/part-00000.parquet"
        )
    if problem:
        raise ContactsError(problem)
    return path


def read_contacts(path: str | os.PathLike) -> Contacts:
    """Read contacts from a Parquet file (this module's schema) or a text file.

    The kind is told by the content (Parquet files start with ``PAR1``), not
    by the name. Normals that are not unit are normalised (unit ones are kept
    bit for bit); ``face`` is -1 where the file has none. A Parquet file's
    rows are taken in ``id`` order, when it has ids.

    Raises
    ------
    ContactsError
        The file is missing, unreadable or malformed (the message names the
        line or row), or holds no contacts.
    """
    path = check_contacts_input(path)
    try:
        with open(path, "rb") as handle:
            magic = handle.read(len(_PARQUET_MAGIC))
    except OSError as exc:
        raise ContactsError(f"cannot read contacts {path}: {exc.strerror or exc}") from exc
    if magic == _PARQUET_MAGIC:
        points, normals, faces, where = _read_parquet(path)
        point_ids = _read_point_ids(path, len(points))
    else:
        points, normals, faces, where = _read_text(path)
        point_ids = None
    if len(points) == 0:
        raise ContactsError(f"contacts file {path} holds no contacts")
    length = np.linalg.norm(unit_scaled(normals, axis=1), axis=1)  # 0 only for a zero normal, whatever its scale
    zero = np.flatnonzero(~(length > 0.0))
    if zero.size:
        raise ContactsError(f"contacts file {path}, {where(zero[0])}: the normal is zero")
    # normalise the normals that are not unit already, so a file graspscan
    # wrote reads back bit for bit
    with np.errstate(over="ignore", under="ignore"):  # a huge or tiny normal is simply not unit
        unit = np.abs(np.linalg.norm(normals, axis=1) - 1.0) <= tol_surface.unit_normal
    scaled = unit_scaled(normals, axis=1)
    normals = np.where(unit[:, None], normals, scaled / np.linalg.norm(scaled, axis=1)[:, None])
    try:
        return Contacts(points, normals, faces, point_ids)
    except InvalidInputError as exc:
        raise ContactsError(f"contacts file {path}: {exc}") from exc


def read_contacts_metadata(path: str | os.PathLike) -> dict:
    """The ``graspscan`` metadata of a contacts file: how its contacts were made.

    ``graspscan sample`` records the mesh, n, seed, sampler and normals;
    ``graspscan enumerate`` the run's parameters too (mu, friction angle,
    filter). Empty for a text file or a Parquet file written by others.
    Read from the footer's key-value metadata; the copy in the Arrow schema
    (``keyvalue``), when there is one, must be the same.

    Raises
    ------
    ContactsError
        The file is missing or unreadable, or its two copies differ.
    """
    path = check_contacts_input(path)
    try:
        with open(path, "rb") as handle:
            if handle.read(len(_PARQUET_MAGIC)) != _PARQUET_MAGIC:
                return {}
    except OSError as exc:
        raise ContactsError(f"cannot read contacts {path}: {exc.strerror or exc}") from exc
    try:
        parquet = pq.ParquetFile(path)
    except (OSError, pa.ArrowException) as exc:
        raise ContactsError(f"cannot read contacts Parquet {path}: {' '.join(str(exc).split())}") from exc
    disagreement = metadata_disagreement(parquet)  # the footer is read; the Arrow schema's copy must match it
    if disagreement:
        raise ContactsError(f"contacts Parquet {path} is not trusted: {disagreement}")
    raw = footer_text(parquet)
    try:
        return json.loads(raw) if raw else {}
    except ValueError:
        return {}


def _read_parquet(path: Path):
    """Columns of a contacts Parquet file, and a function naming row i."""
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        text = " ".join(str(exc).split())
        raise ContactsError(f"cannot read contacts Parquet {path}: {text}") from exc
    missing = [c for c in ("x", "y", "z", "nx", "ny", "nz") if c not in table.column_names]
    if missing:
        raise ContactsError(f"contacts Parquet {path} lacks the column(s) {', '.join(missing)}")

    def column(name: str, dtype) -> np.ndarray:
        values = table.column(name)
        if values.null_count:
            raise ContactsError(f"contacts Parquet {path}: column {name} has missing values")
        try:
            return values.to_numpy().astype(dtype, casting="same_kind")
        except (TypeError, ValueError, pa.ArrowException) as exc:
            kind = "integers" if np.issubdtype(dtype, np.integer) else "numbers"
            raise ContactsError(
                f"contacts Parquet {path}: column {name} must hold {kind}, got {values.type}"
            ) from exc

    points = np.column_stack([column(c, np.float64) for c in ("x", "y", "z")])
    normals = np.column_stack([column(c, np.float64) for c in ("nx", "ny", "nz")])
    faces = column("face", np.int64) if "face" in table.column_names else None
    n = len(points)
    if "id" in table.column_names:
        ids = column("id", np.int64)
        order = np.argsort(ids, kind="stable")
        if not np.array_equal(ids[order], np.arange(n)):
            raise ContactsError(f"contacts Parquet {path}: ids must be 0..{n - 1}, each once")
        points, normals = points[order], normals[order]
        faces = None if faces is None else faces[order]
    bad = np.flatnonzero(~np.isfinite(np.hstack((points, normals))).all(axis=1))
    if bad.size:
        raise ContactsError(f"contacts Parquet {path}, row {bad[0]}: a value is not finite")
    if faces is not None and faces.size and faces.min() < -1:
        raise ContactsError(f"contacts Parquet {path}: face ids must be >= -1")
    return points, normals, faces, lambda i: f"row {i}"


def _read_point_ids(path: Path, n: int) -> np.ndarray | None:
    """The ``point`` column of a contacts Parquet (in ``id`` order), or None when it has none."""
    schema = pq.read_schema(path)
    if "point" not in schema.names:
        return None
    table = pq.read_table(path, columns=[c for c in ("id", "point") if c in schema.names])
    if table.column("point").null_count:
        raise ContactsError(f"contacts Parquet {path}: column point has missing values")
    ids = table.column("point").to_numpy()
    if not np.issubdtype(ids.dtype, np.integer):
        raise ContactsError(f"contacts Parquet {path}: column point must hold integers, got {table.column('point').type}")
    if "id" in schema.names:
        ids = ids[np.argsort(table.column("id").to_numpy(), kind="stable")]
    return ids.astype(np.int64)


def _read_text(path: Path):
    """Rows of a contacts text file, and a function naming row i by its line."""
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise ContactsError(
            f"cannot read contacts {path}: neither a Parquet file nor UTF-8 text"
        ) from None
    except OSError as exc:
        raise ContactsError(f"cannot read contacts {path}: {exc.strerror or exc}") from exc
    rows, line_numbers = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        content = line.split("#", 1)[0].split()
        if not content:
            continue
        if len(content) != 6:
            raise ContactsError(
                f"contacts file {path}, line {number}: expected 6 numbers "
                f"(x y z nx ny nz), got {len(content)}"
            )
        try:
            values = [float(word) for word in content]
        except ValueError:
            word = next(w for w in content if not is_number(w))
            raise ContactsError(
                f"contacts file {path}, line {number}: {word!r} is not a number"
            ) from None
        if not all(np.isfinite(values)):
            raise ContactsError(f"contacts file {path}, line {number}: a value is not finite")
        rows.append(values)
        line_numbers.append(number)
    array = np.array(rows, dtype=np.float64).reshape(-1, 6)
    return array[:, :3], array[:, 3:], None, lambda i: f"line {line_numbers[i]}"
