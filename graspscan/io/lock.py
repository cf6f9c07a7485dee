"""One writer per output: an exclusive lock file beside it.

``out/box.parquet`` is locked through ``out/.box.parquet.lock`` for the whole
run (``OutputLock``), so a second run on the same output is refused with the
first one's pid instead of both writing it.
"""

from __future__ import annotations

import errno
import fcntl
import os
from pathlib import Path

from ..errors import OutputError, OutputInUseError

__all__ = ["OutputLock", "lock_path_for"]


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
