"""A grasps file's ``graspscan`` metadata, and whether its contacts file is its own.

The run's parameters, counts and times are JSON under ``METADATA_KEY`` in the
grasps Parquet (design.md); ``read_run_metadata`` reads and checks them
against their schema. The metadata records the sha256 of the contacts file's
bytes (``CONTACTS_DIGEST_KEY``), so a grasps file read with another run's
contacts is refused (``check_contacts_pair``, ``check_pair_beside``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import OutputError
from .files import sha256_of_file
from .paths import CONTACTS_SUFFIX, contacts_path_for
from .schema import METADATA_KEY

__all__ = [
    "CONTACTS_DIGEST_KEY",
    "CONTACTS_METADATA_KEYS",
    "COUNT_NAMES",
    "METADATA_KEY",
    "check_contacts_pair",
    "check_pair_beside",
    "read_run_metadata",
    "run_metadata_problem",
]

#: The metadata key under which a grasps file records the sha256 of the
#: bytes of its contacts file: the pair is read only when they match.
CONTACTS_DIGEST_KEY = "contacts_parquet_sha256"

#: The run's parameters, which the contacts file records too (so ``graspscan
#: check`` on it knows the run's friction); counts and times stay in the grasps
#: file, so the contacts file of a resumed or repeated run is the same.
CONTACTS_METADATA_KEYS = (
    "version", "mesh", "mesh_sha256", "contacts_file", "mu", "friction_angle_deg", "n", "seed", "sampler", "normals",
    "filter",
)


def read_run_metadata(path: str | os.PathLike) -> dict:
    """The ``graspscan`` metadata of a grasps file (with ``rows`` added), checked against its schema.

    Raises
    ------
    OutputError
        The file is missing, not Parquet, has no graspscan metadata, or the
        metadata is not valid (``check_run_metadata``): one line.
    """
    try:
        parquet = pq.ParquetFile(path)
    except FileNotFoundError:
        raise OutputError(f"no such file: {path}") from None
    except (OSError, pa.ArrowInvalid) as error:
        raise OutputError(f"cannot read {path} as Parquet: {' '.join(str(error).split())}") from None
    raw = (parquet.metadata.metadata or {}).get(METADATA_KEY.encode())
    if raw is None:
        raise OutputError(f"{path} has no graspscan metadata (not written by graspscan enumerate?)")
    try:
        metadata = json.loads(raw)
    except RecursionError:
        raise OutputError(f"{Path(path).name}: graspscan metadata is not valid: nested too deeply") from None
    except ValueError as error:  # JSONDecodeError, UnicodeDecodeError
        raise OutputError(f"{Path(path).name}: graspscan metadata is not valid: not JSON ({error})") from None
    problem = run_metadata_problem(metadata)
    if problem:
        raise OutputError(f"{Path(path).name}: graspscan metadata is not valid: {problem}")
    metadata["rows"] = parquet.metadata.num_rows
    return metadata


COUNT_NAMES = ("grasps", "rejected_force", "rejected_torque", "exact_checks", "force_closure")

# The schema of the ``graspscan`` metadata: key -> (allowed types, required).
# Keys not listed (added by later versions) are allowed and shown as text.
_TEXT, _NUMBER, _INTEGER, _NONE = (str,), (int, float), (int,), (type(None),)
_METADATA_SCHEMA = {
    "version": (_TEXT, True),
    "mu": (_NUMBER, True),
    "n": (_INTEGER, True),
    "counts": ((dict,), True),
    "mesh": (_TEXT + _NONE, False),
    "mesh_sha256": (_TEXT + _NONE, False),
    "contacts_file": (_TEXT + _NONE, False),
    "friction_angle_deg": (_NUMBER, False),
    "seed": (_INTEGER + _NONE, False),
    "sampler": (_TEXT + _NONE, False),
    "normals": (_TEXT + _NONE, False),
    "filter": ((bool,), False),
    "elapsed_s": (_NUMBER, False),
    "resumed_grasps": (_INTEGER, False),
    "margin": ((bool,), False),
    "certificates": ((bool,), False),
    "exact": (_TEXT, False),
    "ranks": ((list,) + _NONE, False),
    "labelled": (_NUMBER + _NONE, False),
    "label_seed": (_INTEGER + _NONE, False),
    "object": (_TEXT, False),
    CONTACTS_DIGEST_KEY: (_TEXT, False),
}


def _type_name(value) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(value), "a number"
    )


def _is_a(value, types: tuple) -> bool:
    if isinstance(value, bool):  # JSON true is no number
        return bool in types
    return isinstance(value, types)


def run_metadata_problem(metadata) -> str:
    """What is wrong with a decoded ``graspscan`` metadata value ('' if it fits the schema).

    The schema: an object with ``version`` (string), ``mu`` (finite number
    > 0), ``n`` (integer >= 4), ``counts`` (an object of the five counts,
    integers >= 0); the other keys design.md lists, when present, of their
    types. Unknown keys are allowed.
    """
    if not isinstance(metadata, dict):
        return f"expected a JSON object, got {_type_name(metadata)}"
    for key, (types, required) in _METADATA_SCHEMA.items():
        if key not in metadata:
            if required:
                return f"{key!r} is missing"
            continue
        if not _is_a(metadata[key], types):
            expected = " or ".join(dict.fromkeys(_type_name(t()) for t in types))
            return f"{key!r} must be {expected}, got {_type_name(metadata[key])}"
    mu = metadata["mu"]
    if not (math.isfinite(mu) and mu > 0):
        return f"'mu' must be a finite number > 0, got {mu!r}"
    if metadata["n"] < 4:
        return f"'n' must be at least 4, got {metadata['n']!r}"
    counts = metadata["counts"]
    for name in COUNT_NAMES:
        value = counts.get(name)
        if not _is_a(value, _INTEGER) or value < 0:
            shown = "missing" if name not in counts else f"{_type_name(value)}"
            return f"counts.{name} must be an integer >= 0, got {shown}"
    for name in ("undecided", "clarabel"):  # since the certified exact stage
        value = counts.get(name, 0)
        if not _is_a(value, _INTEGER) or value < 0:
            return f"counts.{name} must be an integer >= 0, got {_type_name(value)}"
    return ""


def check_contacts_pair(grasps_path: str | os.PathLike, metadata: Mapping | None = None) -> Path:
    """The contacts file of a grasps file, if it is the one the grasps were written with.

    The grasps file's metadata records the sha256 of its contacts file's
    bytes (``CONTACTS_DIGEST_KEY``); a contacts file with other bytes (a
    later run, a failed switch, a hand edit) belongs to other grasps. Files
    from before the digest was recorded are not checked.

    Parameters
    ----------
    grasps_path : path-like
        A grasps Parquet written by ``graspscan enumerate``.
    metadata : mapping, optional
        Its metadata if already read (``read_run_metadata``).

    Returns
    -------
    path : Path
        The contacts file (``contacts_path_for(grasps_path)``).

    Raises
    ------
    OutputError
        The contacts file does not match (one line), or cannot be read.
    """
    if metadata is None:
        metadata = read_run_metadata(grasps_path)
    contacts_path = contacts_path_for(grasps_path)
    recorded = metadata.get(CONTACTS_DIGEST_KEY)
    if recorded is None or not contacts_path.exists():
        return contacts_path  # an older file, or no contacts: the reader says what it needs
    try:
        actual = sha256_of_file(contacts_path)
    except OSError as error:
        raise OutputError(f"cannot read {contacts_path}: {error.strerror or error}") from None
    if actual != recorded:
        raise OutputError(
            f"{contacts_path.name} does not belong to {Path(grasps_path).name} (sha256 {actual[:12]}…, "
            f"the grasps were written with {recorded[:12]}…): the pair was changed or mixed up"
        )
    return contacts_path


def check_pair_beside(contacts_path: str | os.PathLike) -> None:
    """Refuse a run's contacts file ``X.contacts.parquet`` when its grasps file ``X.parquet`` records other contacts.

    For commands that take a contacts file and grasp ids from its run
    (``graspscan check``): ids of a run whose contacts were replaced name
    other contacts. A contacts file with no graspscan grasps file beside it
    is not checked.

    Raises
    ------
    OutputError
        ``check_contacts_pair`` of the grasps file beside it fails.
    """
    contacts_path = Path(contacts_path)
    if not contacts_path.name.endswith(CONTACTS_SUFFIX):
        return
    grasps_path = contacts_path.with_name(contacts_path.name[: -len(CONTACTS_SUFFIX)] + ".parquet")
    if not grasps_path.is_file():
        return
    try:
        metadata = read_run_metadata(grasps_path)
    except OutputError:  # not a graspscan grasps file (or a broken one): no pair to check
        return
    check_contacts_pair(grasps_path, metadata)
