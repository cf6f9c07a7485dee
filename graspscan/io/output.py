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

import errno
import fcntl
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..contacts import CONTACT_COLUMNS, Contacts, stage_contacts_parquet
from ..errors import OutputError, OutputInUseError

METADATA_KEY = "graspscan"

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
        """Write the contacts file, record its sha256 in the metadata, then switch the pair into place.

        The contacts are written completely under a temporary name first, so
        the grasps file's metadata can name their digest; then the two files
        replace the old pair (``_switch_pair``): a failure leaves the old pair.
        """
        contacts_path = contacts_path_for(self.path)
        parameters = {key: metadata[key] for key in CONTACTS_METADATA_KEYS if key in metadata}
        staged = stage_contacts_parquet(contacts, contacts_path, metadata=parameters)
        try:
            metadata = {**metadata, CONTACTS_DIGEST_KEY: sha256_of_file(staged)}
            self.writer.add_key_value_metadata({METADATA_KEY: json.dumps(metadata, sort_keys=True)})
            self.writer.close()
            self.writer = None
            _switch_pair(staged, contacts_path, self.temporary, self.path)
        except OSError as error:
            raise OutputError(f"cannot write {self.path}: {error.strerror or error}") from None
        finally:
            staged.unlink(missing_ok=True)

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


def _switch_pair(new_contacts: Path, contacts_path: Path, new_grasps: Path, grasps_path: Path) -> None:
    """Rename a complete new (contacts, grasps) pair over the old one: both change, or neither.

    The contacts go first; if the grasps rename then fails, the old contacts
    come back from a hard link taken beforehand, so the old pair stays whole.
    (Only a kill between the two renames can leave a mixed pair, and the
    grasps file's contacts digest makes every reader refuse it.)
    """
    backup = None
    if contacts_path.is_file():
        backup = contacts_path.with_name(f".{contacts_path.name}.{os.getpid()}.old")
        try:
            backup.unlink(missing_ok=True)
            os.link(contacts_path, backup)
        except OSError:  # a file system without hard links: the digest still guards the pair
            backup = None
    try:
        os.replace(new_contacts, contacts_path)
        try:
            os.replace(new_grasps, grasps_path)
        except OSError:
            if backup is not None:
                os.replace(backup, contacts_path)
                backup = None
            else:
                contacts_path.unlink(missing_ok=True)
            raise
    finally:
        if backup is not None:
            backup.unlink(missing_ok=True)


def sha256_of_file(path: str | os.PathLike) -> str:
    """SHA-256 hex digest of a file's bytes (raises OSError if it cannot be read)."""
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


# --------------------------------------------------------------------------
# inputs are never outputs; one writer per output


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True when ``a`` and ``b`` name one file: equal resolved paths, or the same inode (links count)."""
    a, b = Path(a), Path(b)
    try:
        if a.resolve() == b.resolve():
            return True
    except (OSError, RuntimeError):  # a symlink loop: compare what can be compared
        pass
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):  # one of them does not exist (yet)
        return False


def check_outputs_are_not_inputs(outputs: Mapping[str, object], inputs: Mapping[str, object]) -> None:
    """Refuse, before any work, to write any output over any input (or two outputs to one file).

    Parameters
    ----------
    outputs, inputs : mapping of str to path-like or None
        What each file is called in the message (``"grasps file"``,
        ``"mesh"``) -> its path; None entries are skipped. An output that is
        a folder (a checkpoint) also may not contain an input.

    Raises
    ------
    OutputError
        One line naming the output, the input and the file.
    """
    given_outputs = [(name, Path(path)) for name, path in outputs.items() if path is not None]
    given_inputs = [(name, Path(path)) for name, path in inputs.items() if path is not None]
    for out_name, out_path in given_outputs:
        for in_name, in_path in given_inputs:
            if same_file(out_path, in_path) or _inside(in_path, out_path):
                raise OutputInUseError(
                    f"refusing to write the {out_name} {out_path}: it is the {in_name} being read ({in_path}); "
                    "choose another output path"
                )
    for index, (first_name, first) in enumerate(given_outputs):
        for second_name, second in given_outputs[index + 1:]:
            if same_file(first, second):
                raise OutputInUseError(f"the {first_name} and the {second_name} are the same file {first}: give two paths")


def _inside(path: Path, folder: Path) -> bool:
    """True when ``path`` lies inside the existing folder ``folder``."""
    try:
        return folder.is_dir() and path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):
        return False


def check_not_a_contacts_file(path: str | os.PathLike) -> None:
    """Refuse to write a grasps table over an existing contacts file (the contacts table's columns).

    Raises
    ------
    OutputError
        ``path`` holds a contacts table (written by ``sample`` or beside an
        ``enumerate`` run's grasps).
    """
    path = Path(path)
    if not path.is_file():
        return
    try:
        names = pq.read_schema(path).names
    except (OSError, pa.ArrowException):
        return  # not Parquet: an ordinary file the run replaces when it is done
    if tuple(names) == CONTACT_COLUMNS:
        raise OutputInUseError(
            f"refusing to write grasps over {path}: it is a contacts file (graspscan sample or a run's "
            ".contacts.parquet); choose another output path"
        )


def lock_path_for(output: str | os.PathLike) -> Path:
    """``out/box.parquet`` -> ``out/.box.parquet.lock`` (beside the resolved output)."""
    output = Path(output).resolve()
    return output.with_name(f".{output.name}.lock")


class OutputLock:
    """One writer per output: an exclusive ``flock`` on a lock file beside it.

    The kernel releases the lock when the holding process ends however it
    ends (a SIGKILL too), so a killed run never blocks the next one. The
    file holds the holder's pid, for the message a second run prints; it is
    deleted on release (a waiter that locked the deleted file tries again).

    Raises
    ------
    OutputError
        Another process holds the lock (the message names its pid), or the
        lock file cannot be created.
    """

    def __init__(self, output: str | os.PathLike):
        self.output = Path(output)
        self.path = lock_path_for(output)
        self.descriptor: int | None = None

    def acquire(self) -> OutputLock:
        while True:
            try:
                descriptor = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as error:
                raise OutputError(f"cannot lock {self.output}: {error.strerror or error}") from None
            try:
                fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as error:
                holder = _read_pid(descriptor)
                os.close(descriptor)
                if error.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise OutputError(f"cannot lock {self.output}: {error.strerror or error}") from None
                raise OutputInUseError(
                    f"{self.output} is being written by another graspscan run (pid {holder}); "
                    "wait for it to finish or choose another output path"
                ) from None
            try:
                same = os.fstat(descriptor).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(descriptor)  # the holder released and deleted it meanwhile: lock the new one
        os.ftruncate(descriptor, 0)
        os.write(descriptor, f"{os.getpid()}\n".encode())
        self.descriptor = descriptor
        return self

    def release(self) -> None:
        if self.descriptor is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # still locked: no other run holds this inode
        except OSError:
            pass
        os.close(self.descriptor)
        self.descriptor = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _read_pid(descriptor: int) -> str:
    try:
        text = os.pread(descriptor, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        text = ""
    return text if text.isdigit() else "unknown"


# --------------------------------------------------------------------------
# reading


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
    suffix = ".contacts.parquet"
    if not contacts_path.name.endswith(suffix):
        return
    grasps_path = contacts_path.with_name(contacts_path.name[: -len(suffix)] + ".parquet")
    if not grasps_path.is_file():
        return
    try:
        metadata = read_run_metadata(grasps_path)
    except OutputError:  # not a graspscan grasps file (or a broken one): no pair to check
        return
    check_contacts_pair(grasps_path, metadata)
