"""Reading point clouds, recognised by their content.

A ``Cloud`` is N surface points of one object, with the file's normals when
it has them (any direction convention: ``normals.prepare_cloud`` checks them
and turns them inward). Formats, told apart by their first bytes, never by a
flag:

- PLY (``ply`` magic) whose faces are absent or zero in number: ASCII or
  binary (either byte order), ``x y z`` and optionally ``nx ny nz``;
- NumPy ``.npy`` (``\\x93NUMPY`` magic) of shape (N, 3) or (N, 6);
- Parquet (``PAR1`` magic) with columns ``x, y, z`` and optionally
  ``nx, ny, nz`` (a graspscan contacts file is such a cloud);
- PCD (a header of ``VERSION``/``FIELDS``/... lines), ``DATA ascii`` or
  ``binary`` with fields ``x y z`` and optionally ``normal_x normal_y
  normal_z`` (``binary_compressed`` is refused: it needs LZF);
- text (``.xyz``, ``.txt``, ``.csv`` or any name) of 3 or 6 numbers a line,
  separated by white space, commas or semicolons, with one header line
  allowed and ``#`` comments.

Bad clouds raise ``CloudError`` with one line: a non-finite coordinate, fewer
than 4 points, coordinates beyond ``MAX_MESH_COORDINATE`` (as meshes), all
points at one place, an extent below ``MIN_CLOUD_EXTENT``, all points on one
plane or one line (here), duplicated points (``normals.prepare_cloud``, which
finds them among the nearest neighbours).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...constants import MAX_MESH_COORDINATE, MIN_CLOUD_EXTENT, tol_cloud
from ...validation import is_number
from ...errors import CloudError
from ...io.files import input_file_problem

__all__ = ["Cloud", "cloud_kind", "read_cloud", "check_cloud_points"]

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")
_NORMAL_NAMES = {"ply": ("nx", "ny", "nz"), "pcd": ("normal_x", "normal_y", "normal_z")}
_SNIFF_BYTES = 4096
_OFF_MAGIC = ("OFF", "COFF", "NOFF", "CNOFF", "STOFF")
_MIN_POINTS = 4
# a file whose content is no cloud is still read as its name says, so that
# the reader names what is wrong with it
_SUFFIX_KINDS = {".xyz": "text", ".txt": "text", ".csv": "text", ".pts": "text", ".npy": "npy", ".pcd": "pcd", ".parquet": "parquet"}


@dataclass(frozen=True, eq=False)
class Cloud:
    """Surface points of one object, as read.

    Parameters
    ----------
    points : (N, 3) float64
    normals : (N, 3) float64 or None
        The file's normals, unit length, in whatever direction the file had;
        None when the file has none.
    source : str
        What to call the cloud in messages (its path).
    """

    points: np.ndarray
    normals: np.ndarray | None = None
    source: str = "(in memory)"
    metadata: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return self.points.shape[0]

    @property
    def scale(self) -> float:
        """The bounding-box diagonal."""
        return float(np.linalg.norm(np.ptp(self.points, axis=0)))

    def __repr__(self) -> str:
        return f"Cloud(n={len(self)}, normals={'yes' if self.normals is not None else 'no'}, source={self.source!r})"


# --------------------------------------------------------------------------
# recognising


def cloud_kind(path: str | os.PathLike) -> str | None:
    """``"ply"``, ``"npy"``, ``"parquet"``, ``"pcd"`` or ``"text"`` if the file holds a cloud, else None.

    Told by content: a PLY with faces, an STL, OBJ, OFF or glTF file, or a
    file that is none of these formats is not a cloud (None). Unreadable files
    are None too; their reader says why.
    """
    try:
        with open(path, "rb") as handle:
            head = handle.read(_SNIFF_BYTES)
    except OSError:
        return None
    if head.startswith(b"ply"):
        try:
            header = _ply_header(Path(path))
        except CloudError:
            return None
        faces = [count for name, count, _ in header["elements"] if name != "vertex"]
        return "ply" if not any(faces) else None
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if head.startswith(b"PAR1"):
        return "parquet"
    # a PCD header is text, its data may be binary
    header_words = [line.split()[0].upper() for line in head.decode("ascii", "replace").splitlines()
                    if line.strip() and not line.startswith("#")][:1]
    if head.startswith(b"# .PCD") or (header_words and header_words[0] in _PCD_KEYS):
        return "pcd"
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        # a multi-byte character cut at the end of the sniffed bytes is fine
        try:
            text = head[:-4].decode("utf-8")
        except UnicodeDecodeError:
            return None
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    if not lines:
        return None
    words = [line.split()[0].upper() for line in lines if not line.startswith("#")]
    if words and words[0] in _OFF_MAGIC:
        return None
    data = [_split_row(line.split("#", 1)[0]) for line in lines[:9]]
    data = [row for row in data if row]
    if len(head) == _SNIFF_BYTES:
        data = data[:-1]  # the last sniffed line may be cut short
    if data and not all(is_number(word) for word in data[0]):
        data = data[1:]  # one header line
    if data and all(len(row) == len(data[0]) in (3, 6) and all(is_number(w) for w in row) for row in data):
        return "text"
    return None


# --------------------------------------------------------------------------
# reading


def read_cloud(path: str | os.PathLike) -> Cloud:
    """Read a point cloud of any supported format (module docstring).

    Returns
    -------
    cloud : Cloud
        Checked by ``check_cloud_points`` (finite, at least 4 points, not
        flat); normals, when present, are unit length.

    Raises
    ------
    CloudError
        The file is missing, not a cloud, malformed, or a bad cloud.
    """
    path = Path(path)
    problem = input_file_problem(path, "cloud file")
    if problem:
        raise CloudError(problem)
    kind = cloud_kind(path) or _SUFFIX_KINDS.get(path.suffix.lower())
    if kind is None:
        raise CloudError(f"{path} is not a point cloud graspscan reads (PLY without faces, .npy, Parquet, PCD or text x y z)")
    reader = {"ply": _read_ply, "npy": _read_npy, "parquet": _read_parquet, "pcd": _read_pcd, "text": _read_text}[kind]
    try:
        points, normals = reader(path)
    except CloudError:
        raise
    except (OSError, ValueError, TypeError) as exc:
        raise CloudError(f"cannot read cloud {path}: {' '.join(str(exc).split())[:200]}") from exc
    return check_cloud_points(points, normals, str(path), kind)


def check_cloud_points(points, normals=None, source: str = "(in memory)", kind: str = "array") -> Cloud:
    """A ``Cloud`` of ``points`` (N, 3) and optional ``normals`` (N, 3), checked.

    Raises
    ------
    CloudError
        Not (N, 3), a non-finite coordinate or normal, a zero normal, fewer
        than 4 points, a coordinate beyond ``MAX_MESH_COORDINATE``, all points
        at one place, an extent below ``MIN_CLOUD_EXTENT``, or all points on
        one plane or one line.
    """
    points = np.array(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise CloudError(f"cloud {source}: points must have shape (N, 3), got {points.shape}")
    bad = np.flatnonzero(~np.isfinite(points).all(axis=1))
    if bad.size:
        raise CloudError(f"cloud {source}: point {bad[0]} has a non-finite coordinate (NaN or inf)")
    if len(points) < _MIN_POINTS:
        raise CloudError(f"cloud {source} holds {len(points)} point(s); at least {_MIN_POINTS} are needed")
    if normals is not None:
        normals = np.array(normals, dtype=np.float64)
        if normals.shape != points.shape:
            raise CloudError(f"cloud {source}: normals must have shape {points.shape}, got {normals.shape}")
        bad = np.flatnonzero(~np.isfinite(normals).all(axis=1))
        if bad.size:
            raise CloudError(f"cloud {source}: the normal of point {bad[0]} is not finite (NaN or inf)")
        largest = np.abs(normals).max(axis=1)
        zero = np.flatnonzero(~(largest > 0.0))
        if zero.size:
            raise CloudError(f"cloud {source}: the normal of point {zero[0]} is zero")
        # brought to about 1 by a power of two (exact) before the squares, which overflow
        # from 1e154 and underflow below 1e-154
        normals = np.ldexp(normals, -np.frexp(largest)[1][:, None])
        normals /= np.linalg.norm(normals, axis=1)[:, None]
    biggest = float(np.abs(points).max())
    if biggest > MAX_MESH_COORDINATE:
        raise CloudError(
            f"cloud {source} has coordinates up to {biggest:.3g}: graspscan takes coordinates up to "
            f"{MAX_MESH_COORDINATE:g} in magnitude (areas and volumes must fit in float64); rescale the cloud"
        )
    extent = float(np.ptp(points, axis=0).max())
    if extent == 0.0:
        raise CloudError(f"cloud {source}: all {len(points)} points coincide (no surface to grasp)")
    if extent < MIN_CLOUD_EXTENT:
        raise CloudError(
            f"cloud {source} is {extent:.3g} across: too small to compute with (graspscan takes clouds at least "
            f"{MIN_CLOUD_EXTENT:g} across); rescale the cloud"
        )
    # the flatness test is scale-free: computed at about size 1 (a power of two, exact)
    centred = np.ldexp(points - points.mean(axis=0), -int(np.frexp(extent)[1]))
    spread = np.sqrt(np.maximum(np.linalg.eigvalsh(centred.T @ centred / len(points)), 0.0))  # ascending
    if spread[1] <= tol_cloud.flat * spread[2]:
        raise CloudError(f"cloud {source}: all points lie on one line (no surface to grasp)")
    if spread[0] <= tol_cloud.flat * spread[2]:
        raise CloudError(f"cloud {source}: all points lie on one plane (no inside to grasp)")
    for array in (points, normals):
        if array is not None:
            array.flags.writeable = False
    return Cloud(points, normals, source, {"format": kind})


def _columns(table: np.ndarray, names, source: str, normal_names) -> tuple[np.ndarray, np.ndarray | None]:
    """x, y, z (and the normals, when all three are there) of a structured array."""
    missing = [name for name in ("x", "y", "z") if name not in names]
    if missing:
        raise CloudError(f"cloud {source} lacks the coordinate(s) {', '.join(missing)}")
    points = np.column_stack([table[name].astype(np.float64) for name in ("x", "y", "z")])
    present = [name in names for name in normal_names]
    if any(present) and not all(present):
        raise CloudError(f"cloud {source} has some of the normal components {', '.join(normal_names)} but not all")
    normals = np.column_stack([table[name].astype(np.float64) for name in normal_names]) if all(present) else None
    return points, normals


def _ply_header(path: Path) -> dict:
    """The PLY header: format, elements [(name, count, [(property, dtype or None for a list)])], data offset."""
    with open(path, "rb") as handle:
        raw = handle.read(1 << 16)
    end = raw.find(b"end_header")
    if end < 0:
        raise CloudError(f"cannot read cloud {path}: PLY header has no end_header")
    newline = raw.find(b"\n", end)
    if newline < 0:
        raise CloudError(f"cannot read cloud {path}: PLY header has no end_header")
    lines = raw[:end].decode("ascii", "replace").splitlines()
    header = {"format": None, "elements": [], "offset": newline + 1}
    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            header["format"] = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            header["elements"].append((words[1], int(words[2]), []))
        elif words[0] == "property" and header["elements"]:
            if len(words) == 3 and words[1] in _PLY_TYPES:
                header["elements"][-1][2].append((words[2], _PLY_TYPES[words[1]]))
            elif len(words) == 5 and words[1] == "list":
                header["elements"][-1][2].append((words[4], None))
            else:
                raise CloudError(f"cannot read cloud {path}: PLY property line {line!r}")
        else:
            raise CloudError(f"cannot read cloud {path}: PLY header line {line!r}")
    if header["format"] not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise CloudError(f"cannot read cloud {path}: unknown PLY format {header['format']!r}")
    return header


def _read_ply(path: Path):
    header = _ply_header(path)
    elements = header["elements"]
    if not elements or elements[0][0] != "vertex":
        raise CloudError(f"cannot read cloud {path}: a PLY cloud's first element must be its vertices")
    _, count, properties = elements[0]
    if any(dtype is None for _, dtype in properties):
        raise CloudError(f"cannot read cloud {path}: PLY vertices with a list property")
    names = [name for name, _ in properties]
    if header["format"] == "ascii":
        with open(path, "rb") as handle:
            handle.seek(header["offset"])
            table = np.loadtxt(handle, dtype=np.float64, max_rows=count, ndmin=2, comments=None)
        if table.shape != (count, len(names)):
            raise CloudError(f"cannot read cloud {path}: expected {count} vertex lines of {len(names)} numbers")
        table = {name: table[:, column] for column, name in enumerate(names)}
    else:
        order = "<" if header["format"] == "binary_little_endian" else ">"
        dtype = np.dtype([(name, order + code) for name, code in properties])
        data = path.read_bytes()[header["offset"]:]
        if len(data) < count * dtype.itemsize:
            raise CloudError(f"cannot read cloud {path}: PLY data is shorter than its {count} vertices")
        table = np.frombuffer(data, dtype=dtype, count=count)
    return _columns(table, names, str(path), _NORMAL_NAMES["ply"])


def _read_npy(path: Path):
    array = np.load(path, allow_pickle=False)
    if array.ndim != 2 or array.shape[1] not in (3, 6) or not np.issubdtype(array.dtype, np.number):
        raise CloudError(f"cloud {path}: a .npy cloud must be numbers of shape (N, 3) or (N, 6), got {array.dtype} {array.shape}")
    array = array.astype(np.float64)
    return array[:, :3], (array[:, 3:] if array.shape[1] == 6 else None)


def _read_parquet(path: Path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise CloudError(f"cannot read cloud Parquet {path}: {' '.join(str(exc).split())[:200]}") from None
    names = table.column_names
    if all(name in names for name in "ijkl") and "margin" in names:
        raise CloudError(f"{path} is a grasps file (i, j, k, l, margin), not a point cloud")
    for name in names:
        if name in ("x", "y", "z", "nx", "ny", "nz") and table.column(name).null_count:
            raise CloudError(f"cloud Parquet {path}: column {name} has missing values")
    if "id" in names:  # a graspscan contacts file: rows in id order
        table = table.take(np.argsort(table.column("id").to_numpy(), kind="stable"))
    columns = {name: table.column(name).to_numpy() for name in names if name in ("x", "y", "z", "nx", "ny", "nz")}
    for name, values in columns.items():
        if not np.issubdtype(values.dtype, np.number):
            raise CloudError(f"cloud Parquet {path}: column {name} must hold numbers, got {table.column(name).type}")
    return _columns(columns, names, str(path), _NORMAL_NAMES["ply"])


def _read_pcd(path: Path):
    data = path.read_bytes()
    header, offset = {}, 0
    while "DATA" not in header:
        end = data.find(b"\n", offset)
        if end < 0:
            raise CloudError(f"cannot read cloud {path}: PCD header has no DATA line")
        line = data[offset:end].decode("ascii", "replace").strip()
        offset = end + 1
        if line and not line.startswith("#"):
            key, *values = line.split()
            header[key.upper()] = values
    fields = header.get("FIELDS", [])
    count = _pcd_counts(path, header, "POINTS" if "POINTS" in header else "WIDTH", ["0"])[0]
    sizes = [str(size) for size in _pcd_counts(path, header, "SIZE", ["4"] * len(fields))]
    types = header.get("TYPE", ["F"] * len(fields))
    counts = _pcd_counts(path, header, "COUNT", ["1"] * len(fields))
    if not (len(fields) == len(sizes) == len(types) == len(counts)):
        raise CloudError(f"cannot read cloud {path}: PCD FIELDS, SIZE, TYPE and COUNT disagree")
    mode = header["DATA"][0].lower() if header["DATA"] else ""
    kinds = {"F": "f", "I": "i", "U": "u"}
    dtype = np.dtype([(name, f"<{kinds.get(t, 'f')}{s}", (c,)) if c > 1 else (name, f"<{kinds.get(t, 'f')}{s}")
                      for name, s, t, c in zip(fields, sizes, types, counts)])
    if mode == "ascii":
        table = np.loadtxt(data[offset:].decode("ascii").splitlines(), dtype=np.float64, ndmin=2, max_rows=count)
        width = sum(counts)
        if table.shape != (count, width):
            raise CloudError(f"cannot read cloud {path}: expected {count} PCD lines of {width} numbers")
        starts = np.cumsum([0] + counts[:-1])
        table = {name: table[:, start] for name, start in zip(fields, starts)}
    elif mode == "binary":
        if len(data) - offset < count * dtype.itemsize:
            raise CloudError(f"cannot read cloud {path}: PCD data is shorter than its {count} points")
        table = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
    else:
        raise CloudError(f"cannot read cloud {path}: PCD DATA {mode or '(none)'} is not supported (ascii or binary only)")
    return _columns(table, fields, str(path), _NORMAL_NAMES["pcd"])


def _pcd_counts(path: Path, header: dict, key: str, default: list[str]) -> list[int]:
    """The values of a PCD header line that holds counts (POINTS, WIDTH, SIZE, COUNT): integers >= 0."""
    values = header.get(key, default)
    if not values:
        raise CloudError(f"cannot read cloud {path}: the PCD {key} line has no value")
    if not all(value.isascii() and value.isdigit() for value in values):
        raise CloudError(f"cannot read cloud {path}: the PCD {key} line must hold counts (integers >= 0), got {' '.join(values)[:80]!r}")
    return [int(value) for value in values]


def _split_row(line: str) -> list[str]:
    for separator in (",", ";"):
        if separator in line:
            return [word.strip() for word in line.split(separator)]
    return line.split()


def _read_text(path: Path):
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise CloudError(f"cannot read cloud {path}: not UTF-8 text") from None
    lines = text.splitlines()
    first = next((i for i, line in enumerate(lines) if line.split("#", 1)[0].strip()), None)
    if first is None:
        raise CloudError(f"cloud {path} holds no points")
    row = _split_row(lines[first].split("#", 1)[0])
    header = not all(is_number(word) for word in row)
    skip = first + 1 if header else first
    sample = next((line for line in lines[skip:] if line.split("#", 1)[0].strip()), None)
    if sample is None:
        raise CloudError(f"cloud {path} holds no points (only a header line)")
    delimiter = next((s for s in (",", ";") if s in sample), None)
    try:
        table = np.loadtxt(lines[skip:], dtype=np.float64, delimiter=delimiter, comments="#", ndmin=2)
    except ValueError as exc:
        raise CloudError(f"cannot read cloud {path}: {' '.join(str(exc).split())[:200]}") from None
    if table.shape[1] not in (3, 6):
        raise CloudError(f"cloud {path}: expected 3 (x y z) or 6 (x y z nx ny nz) columns, got {table.shape[1]}")
    return table[:, :3], (table[:, 3:] if table.shape[1] == 6 else None)

