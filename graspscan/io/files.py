"""Writing a file atomically, and a file's digest: what every graspscan writer uses.

A file is written under a temporary name ``.NAME.HEX.tmp`` in the folder it
goes to (or another folder on the same file system; a long NAME is cut short
with a digest, ``hidden_name``), synced, renamed over
its path (``os.replace``) and the folder synced, so the path holds either the
old file or the whole new one, after a crash too. On any failure, or an
interrupt, the temporary file is removed and the path is untouched.
"""

from __future__ import annotations

import hashlib
import os
import stat
import sys
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from ..errors import ContactsError, OutputError

__all__ = [
    "NAME_MAX",
    "check_name_fits",
    "input_file_problem",
    "is_regular_file",
    "kind_of_file",
    "commit",
    "contacts_sha256",
    "file_sha256",
    "hidden_name",
    "new_temporary",
    "remove_quietly",
    "replace_file",
    "stage_file",
    "sync_file",
    "sync_folder",
    "write_atomically",
    "write_failure",
]

#: ``write(handle)``: writes a file's bytes to a binary handle.
Write = Callable[[BinaryIO], object]

#: The longest file name, in bytes, that Linux, macOS and their file systems accept.
NAME_MAX = 255

#: Hex digits of a long name's sha256 kept in the hidden names made from it.
_NAME_DIGEST_DIGITS = 16


def hidden_name(path: str | os.PathLike, suffix: str, folder: str | os.PathLike | None = None) -> Path:
    """``folder/.NAME{suffix}`` for ``path`` named NAME (default folder: ``path``'s), within ``NAME_MAX`` bytes.

    The lock, checkpoint and temporary files a writer makes beside its
    output are named after it; when ``.NAME{suffix}`` would pass
    ``NAME_MAX`` bytes, NAME is cut short and ends in ``~`` and 16 hex digits
    of its sha256, so the name still stands for one output only.
    """
    path = Path(path)
    folder = path.parent if folder is None else Path(folder)
    name = os.fsencode(path.name)
    room = NAME_MAX - len(os.fsencode(suffix)) - 1
    if len(name) > room:
        digest = hashlib.sha256(name).hexdigest()[:_NAME_DIGEST_DIGITS]
        name = name[: room - 1 - len(digest)] + b"~" + digest.encode()
    return folder / os.fsdecode(b"." + name + os.fsencode(suffix))


def check_name_fits(path: str | os.PathLike, what: str = "", hint: str = "give a shorter output name with -o") -> None:
    """Refuse a file name longer than ``NAME_MAX`` bytes, in one line, before the system says less.

    Raises
    ------
    OutputError
        ``path``'s name passes ``NAME_MAX`` bytes (``what``, if given, names
        the file in the message; ``hint`` ends it).
    """
    path = Path(path)
    length = len(os.fsencode(path.name))
    if length > NAME_MAX:
        named = f"the {what} " if what else ""
        raise OutputError(
            f"cannot write {named}{path}: its name is {length} bytes, and a file name is at most {NAME_MAX} bytes; {hint}"
        )


def kind_of_file(mode: int) -> str:
    """What a file of ``mode`` is, for a message: "a symbolic link", "a fifo", "a folder"..."""
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a fifo"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def _long_part(path: Path) -> str:
    """'' when every part of ``path`` fits in ``NAME_MAX`` bytes, else what is too long."""
    for index, part in enumerate(path.parts):
        length = len(os.fsencode(part))
        if length > NAME_MAX:
            which = "its name" if index == len(path.parts) - 1 else "a folder name on its path"
            return f"{which} is {length:,} bytes, and a file name is at most {NAME_MAX} bytes"
    return ""


def input_file_problem(path: str | os.PathLike, what: str = "file", *, empty_ok: bool = False) -> str:
    """Why ``path`` cannot be read as ``what``, in one phrase ('' when it is a regular file).

    Decided from the name and ``os.stat`` alone: the file is never opened,
    so a fifo or a device is refused instead of blocking the reader or
    feeding it for ever. A name past ``NAME_MAX`` bytes, no such file, a
    folder, not a regular file, unreadable, or empty (unless ``empty_ok``).
    """
    path = Path(path)
    too_long = _long_part(path)
    if too_long:
        return f"cannot read {what} {path}: {too_long}"
    try:
        found = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return f"no such {what}: {path}"
    except OSError as error:
        return f"cannot read {what} {path}: {error.strerror or error}"
    if stat.S_ISDIR(found.st_mode):
        return f"{path} is a folder, not a {what}"
    if not stat.S_ISREG(found.st_mode):
        return f"{path} is not a regular file: it is {kind_of_file(found.st_mode)}, not a {what}"
    if not os.access(path, os.R_OK):
        return f"cannot read {what} {path}: Permission denied"
    if found.st_size == 0 and not empty_ok:
        return f"{what} {path} is empty"
    return ""


def is_regular_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a regular file (never raises: a name too long, a loop, a fifo are False)."""
    try:
        return not _long_part(Path(path)) and stat.S_ISREG(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


def file_sha256(path: str | os.PathLike, error: type[Exception] = ContactsError, what: str = "") -> str:
    """SHA-256 hex digest of a file's bytes: the one way graspscan hashes a file.

    Parameters
    ----------
    path : path-like
    error : exception class
        What a file that cannot be read raises. ``OSError`` passes the
        system's own error on, for a file graspscan is writing (its writer
        cleans up and says what failed). Any other class (the default
        ``ContactsError`` for a contacts file, ``MeshError`` for an object
        file, ``OutputError`` for an output) raises one line, and a name that
        is no readable regular file (a fifo, a folder, a device) is refused
        without being opened (``input_file_problem``): a fifo never blocks
        the hash.
    what : str
        The file's kind in that line (``"mesh file"``; empty: none).

    Raises
    ------
    error
        The file cannot be read: ``cannot read WHAT PATH: why``, or
        ``input_file_problem``'s phrase.
    """
    if error is not OSError:
        problem = input_file_problem(path, what or "file", empty_ok=True)
        if problem:
            raise error(problem)
    try:
        with open(path, "rb") as handle:
            return hashlib.file_digest(handle, "sha256").hexdigest()
    except OSError as failure:
        if error is OSError:
            raise
        raise error(f"cannot read {what + ' ' if what else ''}{path}: {failure.strerror or failure}") from None


def contacts_sha256(contacts) -> str:
    """SHA-256 of a ``Contacts``' points and normals (little-endian float64): equal contacts, equal digest."""
    digest = hashlib.sha256()
    for array in (contacts.points, contacts.normals):
        digest.update(array.astype("<f8", copy=False).tobytes())
    return digest.hexdigest()


def new_temporary(path: Path, folder: Path | None = None) -> Path:
    """Create an empty file ``.NAME.HEX.tmp`` for ``path`` in ``folder`` (default ``path``'s) and return it.

    Its mode is what a plain ``open()`` gives a new file (the umask decides).

    Raises
    ------
    OSError
        The file cannot be created.
    """
    temporary = hidden_name(path, f".{uuid.uuid4().hex[:12]}.tmp", folder)
    os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    return temporary


def sync_file(path: Path) -> None:
    """Flush a closed file's bytes to the disk."""
    with open(path, "rb+") as handle:
        os.fsync(handle.fileno())


def sync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where the platform allows opening a folder)."""
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


def remove_quietly(path: Path) -> None:
    """Delete a temporary file if it is there; where that fails too (a read-only folder) leave it."""
    try:
        path.unlink()
    except OSError:
        pass


def commit(temporary: Path, path: Path) -> Path:
    """Rename a complete, synced ``temporary`` over ``path`` and sync ``path``'s folder.

    Raises
    ------
    OSError
        The rename failed (``temporary`` is left to the caller).
    """
    os.replace(temporary, path)
    sync_folder(path.parent)
    return path


def _write_new(path: Path, write: Write) -> Path:
    """Call ``write(handle)`` on a new temporary file for ``path``, synced; return it (removed on any failure)."""
    temporary = new_temporary(path)
    try:
        with open(temporary, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
    except BaseException:
        remove_quietly(temporary)
        raise
    return temporary


def replace_file(path: Path, write: Write) -> Path:
    """Write ``path`` atomically with ``write(handle)``, with no checks and no translation of errors.

    For writers that report failures themselves (a checkpoint's manifest).

    Raises
    ------
    OSError, or whatever ``write`` raises
        Nothing is left behind and ``path`` is untouched.
    """
    temporary = _write_new(path, write)
    try:
        return commit(temporary, path)
    except BaseException:
        remove_quietly(temporary)
        raise


def _check_target(path: Path) -> None:
    """Refuse a path no file can be written to: a folder's name, a name too long, a missing folder, a device or fifo."""
    if not path.name:
        raise OutputError(f"cannot write {path}: it names a folder, not a file")
    check_name_fits(path, hint="give a shorter name")
    directory = path.parent
    if not os.path.isdir(directory):
        raise OutputError(f"cannot write {path}: directory {directory} does not exist")
    if os.path.exists(path) and not os.path.isfile(path):
        # os.replace would swap a device, fifo or folder for our file
        raise OutputError(f"cannot write {path}: it exists and is not a regular file")


@contextmanager
def _reported_as_output_error(path: Path) -> Iterator[None]:
    """Turn an OSError, or a pyarrow error (only a pyarrow already loaded can raise one), into a one-line OutputError."""
    try:
        yield
    except BaseException as error:
        arrow = sys.modules.get("pyarrow")
        if isinstance(error, OSError) or (arrow is not None and isinstance(error, arrow.ArrowException)):
            raise write_failure(path, error) from error
        raise


def write_failure(path: str | os.PathLike, error: BaseException) -> OutputError:
    """The one line for a write that failed: ``cannot write PATH: File too large``.

    An OSError is told by its errno alone (pyarrow's text around it repeats
    itself: "Error writing bytes to file. Detail: [errno 27] File too large").
    """
    if isinstance(error, OSError) and error.errno is not None:
        reason = os.strerror(error.errno)
    else:
        reason = " ".join(str(error).split())
    return OutputError(f"cannot write {path}: {reason}")


def stage_file(path: str | os.PathLike, write: Write) -> Path:
    """Write a file for ``path`` completely under a temporary name beside it and return that name.

    For writers that switch several files at once (``writer.GraspFileWriter``):
    the caller renames the temporary file over ``path`` (``commit``), or deletes it.

    Raises
    ------
    OutputError
        The file cannot be written (nothing is left behind).
    """
    path = Path(path)
    _check_target(path)
    with _reported_as_output_error(path):
        return _write_new(path, write)


def write_atomically(path: str | os.PathLike, write: Write) -> Path:
    """Write ``path`` with ``write(handle)``, atomically (the module docstring).

    Returns
    -------
    path : Path
        The file written.

    Raises
    ------
    OutputError
        The file cannot be written: ``path`` is untouched and nothing is left behind.
    """
    path = Path(path)
    _check_target(path)
    with _reported_as_output_error(path):
        return replace_file(path, write)
