"""One writer per output: an exclusive lock file beside it.

``out/box.parquet`` is locked through ``out/.box.parquet.lock`` while a
command writes it (``OutputLock``), so a second writer of the same output is
refused with the first one's pid instead of both writing it. Every command
that writes takes the lock of every file it will replace: ``enumerate``
(through its ``--quality`` phase too) and ``quality`` their grasps file and
its contacts file (``pair_locks``), ``export`` and ``sample`` their output.

The lock file is graspscan's own: it is opened without following a symbolic
link and used only when it is a regular file with no other name, so a link,
a fifo or a folder planted there is refused, and never written to.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
from collections.abc import Iterator
from pathlib import Path

from ..errors import OutputError, OutputInUseError
from .files import kind_of_file
from .paths import PairPaths, lock_path_for

__all__ = ["OutputLock", "lock_path_for", "pair_locks"]  # lock_path_for: ``paths``', where every output is named

#: The locks this process holds: lock file -> [descriptor, how many ``OutputLock`` hold it].
_HELD: dict[Path, list[int]] = {}

_OPEN_FLAGS = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC


class OutputLock:
    """One writer per output: an exclusive ``flock`` on a lock file beside it.

    The kernel releases the lock when the holding process ends however it
    ends (a SIGKILL too), so a killed run never blocks the next one. The
    file holds the holder's pid, for the message a second run prints; it is
    deleted on release (a waiter that locked the deleted file tries again).
    A process that holds an output's lock may take it again (``enumerate
    --quality`` holds it across both phases, and its quality phase takes it
    too); it is released when the outermost holder releases it.

    Raises
    ------
    OutputError
        Another process holds the lock (``OutputInUseError``: the message
        names its pid), the lock file cannot be created, or what is at its
        path is not a lock file (a symbolic or hard link, a fifo, a folder).
    """

    def __init__(self, output: str | os.PathLike, lock_path: str | os.PathLike | None = None):
        self.output = Path(output)
        self.path = lock_path_for(output) if lock_path is None else Path(lock_path)  # a run's: its ``PairPaths``'
        self.descriptor: int | None = None

    def acquire(self) -> OutputLock:
        held = _HELD.get(self.path)
        if held is not None:
            held[1] += 1
            self.descriptor = held[0]
            return self
        while True:
            descriptor = self._open()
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
                same = os.fstat(descriptor).st_ino == os.lstat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(descriptor)  # the holder released and deleted it meanwhile: lock the new one
        try:
            os.ftruncate(descriptor, 0)
            os.write(descriptor, f"{os.getpid()}\n".encode())
        except OSError:
            pass  # the pid is only for another run's message; the lock holds without it
        self.descriptor = descriptor
        _HELD[self.path] = [descriptor, 1]
        return self

    def _open(self) -> int:
        """The lock file, opened (created if missing): a regular file with one name, never through a link."""
        try:
            descriptor = os.open(self.path, _OPEN_FLAGS, 0o644)
        except OSError as error:
            raise OutputError(f"cannot lock {self.output}: {self._not_a_lock_file() or error.strerror or error}") from None
        found = os.fstat(descriptor)
        problem = None
        if not stat.S_ISREG(found.st_mode):
            problem = f"{self.path.name} is {kind_of_file(found.st_mode)}, not a lock file"
        elif found.st_nlink > 1:
            problem = f"{self.path.name} is a hard link (one of {found.st_nlink} names of a file), not a lock file"
        if problem is not None:
            os.close(descriptor)
            raise OutputError(f"cannot lock {self.output}: {problem}; remove it or choose another output path")
        return descriptor

    def _not_a_lock_file(self) -> str:
        """Why the lock path could not be opened, when something other than a lock file is there ('' if not)."""
        try:
            found = os.lstat(self.path)
        except OSError:
            return ""
        if stat.S_ISREG(found.st_mode):
            return ""
        return f"{self.path.name} is {kind_of_file(found.st_mode)}, not a lock file; remove it or choose another output path"

    def release(self) -> None:
        if self.descriptor is None:
            return
        held = _HELD.get(self.path)
        self.descriptor = None
        if held is None:
            return
        held[1] -= 1
        if held[1] > 0:
            return
        del _HELD[self.path]
        try:
            self.path.unlink(missing_ok=True)  # still locked: no other run holds this inode
        except OSError:
            pass
        os.close(held[0])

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


@contextlib.contextmanager
def pair_locks(pair: PairPaths) -> Iterator[None]:
    """Both files of a pair (``paths.PairPaths``) locked, the grasps file first, then its contacts file (released in
    reverse).

    A command that writes a pair replaces both files, so it takes both
    locks: ``sample``, which writes a contacts file alone, is then refused
    while a run writes that file as its contacts, and the run while
    ``sample`` writes it.

    Raises
    ------
    OutputError
        As ``OutputLock`` (the first lock is released if the second fails).
    """
    with OutputLock(pair.grasps, pair.grasps_lock), OutputLock(pair.contacts, pair.contacts_lock):
        yield
