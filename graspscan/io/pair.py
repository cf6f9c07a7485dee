"""Whether a contacts file is its grasps file's own: the sha256 the grasps recorded, and what the contacts say.

A grasps file records the sha256 of its contacts file's bytes
(``metadata.CONTACTS_DIGEST_KEY``): a contacts file with other bytes belongs to
other grasps, and every reader refuses the pair (``check_contacts_pair``); a
command given a run's contacts file checks the grasps file beside it
(``check_pair_beside``); ``contacts_evidence`` is what a contacts file says
about its run, for ``metadata.check_run_consistency``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import GraspscanError, OutputError
from .files import file_sha256
from .metadata import CONTACTS_DIGEST_KEY, check_run_consistency, parquet_file_problem, read_run_metadata
from .paths import contacts_path_for, grasps_path_for

__all__ = ["check_contacts_pair", "check_pair_beside", "contacts_evidence"]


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
        actual = file_sha256(contacts_path, OSError)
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
    grasps_path = grasps_path_for(contacts_path)
    if grasps_path is None or not grasps_path.is_file():
        return
    try:
        metadata = read_run_metadata(grasps_path)
    except OutputError:  # not a graspscan grasps file (or a broken one): no pair to check
        return
    check_contacts_pair(grasps_path, metadata)
    check_run_consistency(grasps_path, metadata, **contacts_evidence(contacts_path))


def contacts_evidence(contacts_path: str | os.PathLike) -> dict:
    """What a run's contacts file says about the run, for ``check_run_consistency``: its rows and its metadata.

    Empty when there is no such file, or it is no Parquet file: its reader
    then says what is wrong.
    """
    from .contacts_file import read_contacts_metadata

    if parquet_file_problem(contacts_path):
        return {}
    try:
        rows = pq.ParquetFile(contacts_path).metadata.num_rows
    except (OSError, pa.ArrowException):
        return {}
    try:
        recorded = read_contacts_metadata(contacts_path)
    except GraspscanError:
        recorded = {}
    return {"contacts_rows": rows, "contacts_metadata": recorded if isinstance(recorded, Mapping) else {}}
