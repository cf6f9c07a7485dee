"""The contacts of one object, and their Parquet and text files.

A ``Contacts`` holds n candidate finger positions on an object's surface with
the unit normal pointing INTO the object at each (the direction a finger
pushes) and the mesh face each lies on. Contact ``i`` of a grasp row is row
``i`` here.

Files:

- Parquet (design.md): ``id`` (uint16; uint32 when n > 65535),
  ``x, y, z, nx, ny, nz`` (float64), ``face`` (int64, -1 when unknown); or,
  for contacts picked from a point cloud, ``point`` (int64, the cloud point's
  id) in place of ``face``.
- Text: one contact a line, ``x y z nx ny nz`` separated by white space;
  ``#`` starts a comment, blank lines are skipped, normals need not be unit.
"""

from __future__ import annotations

import json
import os
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .constants import tol
from .errors import ContactsError, InvalidInputError, OutputError

__all__ = [
    "CONTACT_COLUMNS",
    "Contacts",
    "contact_id_dtype",
    "contacts_table",
    "read_contacts",
    "stage_contacts_parquet",
    "read_contacts_metadata",
    "write_contacts_parquet",
    "write_contacts_text",
]

#: The key of the JSON metadata in a contacts Parquet file (as in a grasps file).
METADATA_KEY = "graspscan"

#: Column order of a contacts Parquet file.
CONTACT_COLUMNS = ("id", "x", "y", "z", "nx", "ny", "nz", "face")

_PARQUET_MAGIC = b"PAR1"
_UINT16_IDS = 65535  # the most contacts whose ids are written as uint16


def contact_id_dtype(n: int) -> np.dtype:
    """The dtype of contact ids for ``n`` contacts: uint16, or uint32 when n > 65535."""
    return np.dtype(np.uint16) if n <= _UINT16_IDS else np.dtype(np.uint32)


@dataclass(frozen=True, eq=False)
class Contacts:
    """n contacts on an object's surface.

    Parameters
    ----------
    points : (n, 3) float
        Contact positions.
    normals : (n, 3) float
        Unit normals pointing into the object (within ``tol.unit_normal``).
    faces : (n,) int or None
        The mesh face each contact lies on, -1 where unknown (e.g. contacts
        read from a point cloud); None means all unknown.
    point_ids : (n,) int or None
        For contacts picked from a point cloud: the id of the cloud point
        each one is (>= 0); None otherwise.

    The arrays are stored as read-only float64 / int64 copies.

    Raises
    ------
    InvalidInputError
        A shape is wrong, a value is not finite, a normal is not unit length
        or a face id is below -1.
    """

    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray | None = field(default=None)
    point_ids: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        points = _as_float_rows("points", self.points)
        n = len(points)
        normals = _as_float_rows("normals", self.normals)
        if normals.shape != points.shape:
            raise InvalidInputError(
                f"normals must have the shape of points {points.shape}, got {normals.shape}"
            )
        length = np.linalg.norm(normals, axis=1)
        bad = np.flatnonzero(np.abs(length - 1.0) > tol.unit_normal)
        if bad.size:
            raise InvalidInputError(
                f"normals must be unit vectors: normal {bad[0]} has length {length[bad[0]]:.17g}"
            )
        if self.faces is None:
            faces = np.full(n, -1, dtype=np.int64)
        else:
            raw = np.asarray(self.faces)
            if raw.shape != (n,):
                raise InvalidInputError(f"faces must have shape ({n},), got {raw.shape}")
            if raw.size and not np.issubdtype(raw.dtype, np.integer):
                raise InvalidInputError(f"faces must be integers, got dtype {raw.dtype}")
            faces = np.array(raw, dtype=np.int64)
            if faces.size and faces.min() < -1:
                raise InvalidInputError("faces must be face indices >= 0, or -1 when unknown")
        if self.point_ids is not None:
            ids = np.asarray(self.point_ids)
            if ids.shape != (n,) or (ids.size and not np.issubdtype(ids.dtype, np.integer)):
                raise InvalidInputError(f"point_ids must be ({n},) integers, got {ids.dtype} {ids.shape}")
            ids = np.array(ids, dtype=np.int64)
            if ids.size and ids.min() < 0:
                raise InvalidInputError("point_ids must be cloud point ids >= 0")
            ids.flags.writeable = False
            object.__setattr__(self, "point_ids", ids)
        for name, value in (("points", points), ("normals", normals), ("faces", faces)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return self.points.shape[0]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Contacts):
            return NotImplemented
        return (
            np.array_equal(self.points, other.points)
            and np.array_equal(self.normals, other.normals)
            and np.array_equal(self.faces, other.faces)
            and (self.point_ids is None) == (other.point_ids is None)
            and (self.point_ids is None or np.array_equal(self.point_ids, other.point_ids))
        )

    __hash__ = None  # equality compares the arrays; like arrays, not hashable

    def __repr__(self) -> str:
        return f"Contacts(n={len(self)})"


def _as_float_rows(name: str, value) -> np.ndarray:
    """``value`` as a fresh (n, 3) float64 array of finite numbers."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be an (n, 3) array of numbers") from None
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidInputError(f"{name} must have shape (n, 3), got {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidInputError(f"{name} must be finite (found NaN or inf)")
    return array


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
    into the file's key-value metadata under ``graspscan``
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
    return _write_atomically(Path(path), lambda handle: pq.write_table(table, handle))


def _contacts_table_with(contacts: Contacts, metadata: dict | None) -> pa.Table:
    """The contacts table, with ``metadata`` (if any) under the ``graspscan`` key."""
    _check_is_contacts(contacts)
    table = contacts_table(contacts)
    if metadata is not None:
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
    return table


def stage_contacts_parquet(contacts: Contacts, path: str | os.PathLike, metadata: dict | None = None) -> Path:
    """Write ``contacts`` completely to a temporary file beside ``path`` and return it (``path`` is untouched).

    For writers that switch several files at once (``output.GraspFileWriter``):
    the caller renames the temporary file over ``path``, or deletes it.

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    table = _contacts_table_with(contacts, metadata)
    return _write_temporary(Path(path), lambda handle: pq.write_table(table, handle))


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
    return _write_atomically(Path(path), lambda handle: handle.write(text))


def _check_is_contacts(contacts) -> None:
    if not isinstance(contacts, Contacts):
        raise InvalidInputError(f"contacts must be a Contacts, got {type(contacts).__name__}")


def _write_atomically(path: Path, write) -> Path:
    """Call ``write(handle)`` on a temporary file beside ``path``, then rename it."""
    temporary = _write_temporary(path, write)
    try:
        os.replace(temporary, path)
    except BaseException as exc:
        _remove_quietly(temporary)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from exc
        raise
    return path


def _remove_quietly(path: Path) -> None:
    """Delete a temporary file if it is there; where that fails too (a read-only folder) leave it."""
    try:
        path.unlink()
    except OSError:
        pass


def _write_temporary(path: Path, write) -> Path:
    """Call ``write(handle)`` on a new temporary file beside ``path``, synced; return its path."""
    if not path.name:
        raise OutputError(f"cannot write {path}: it names a folder, not a file")
    directory = path.parent
    if not directory.is_dir():
        raise OutputError(f"cannot write {path}: directory {directory} does not exist")
    if path.exists() and not path.is_file():
        # os.replace would swap a device, fifo or folder for our file
        raise OutputError(f"cannot write {path}: it exists and is not a regular file")
    temporary = directory / f".{path.name}.{uuid.uuid4().hex[:12]}.tmp"
    try:
        # os.open with mode 0o666 lets the umask decide the final permissions
        descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(descriptor, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
    except BaseException as exc:
        _remove_quietly(temporary)
        if isinstance(exc, (OSError, pa.ArrowException)):
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise OutputError(f"cannot write {path}: {reason}") from exc
        raise
    return temporary


# --------------------------------------------------------------------------
# reading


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
    path = Path(path)
    if not path.exists():
        raise ContactsError(f"contacts file not found: {path}")
    if path.is_dir():
        raise ContactsError(f"contacts path is a directory, not a file: {path}")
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
    length = np.linalg.norm(normals, axis=1)
    zero = np.flatnonzero(~(length > 0.0))
    if zero.size:
        raise ContactsError(f"contacts file {path}, {where(zero[0])}: the normal is zero")
    # normalise the normals that are not unit already, so a file graspscan
    # wrote reads back bit for bit
    scale = np.where(np.abs(length - 1.0) > tol.unit_normal, length, 1.0)
    try:
        return Contacts(points, normals / scale[:, None], faces, point_ids)
    except InvalidInputError as exc:
        raise ContactsError(f"contacts file {path}: {exc}") from exc


def read_contacts_metadata(path: str | os.PathLike) -> dict:
    """The ``graspscan`` metadata of a contacts file: how its contacts were made.

    ``graspscan sample`` records the mesh, n, seed, sampler and normals;
    ``graspscan enumerate`` the run's parameters too (mu, friction angle,
    filter). Empty for a text file or a Parquet file written by others.

    Raises
    ------
    ContactsError
        The file is missing or unreadable.
    """
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            if handle.read(len(_PARQUET_MAGIC)) != _PARQUET_MAGIC:
                return {}
    except OSError as exc:
        raise ContactsError(f"cannot read contacts {path}: {exc.strerror or exc}") from exc
    try:
        raw = (pq.read_schema(path).metadata or {}).get(METADATA_KEY.encode())
    except (OSError, pa.ArrowException) as exc:
        raise ContactsError(f"cannot read contacts Parquet {path}: {' '.join(str(exc).split())}") from exc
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


def is_number(word: str) -> bool:
    """Whether a text field reads as a float (a header word does not)."""
    try:
        float(word)
    except ValueError:
        return False
    return True
