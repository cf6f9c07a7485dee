"""A file's sha256: one helper, the error each caller names, and a fifo refused without being opened."""

from __future__ import annotations

import hashlib
import os
import threading

import pytest

from graspscan.errors import ContactsError, MeshError, OutputError
from graspscan.io.files import file_sha256


def unblocked(call, fifo):
    """``call()``'s outcome, ("raised", error) or ("returned", value), within 10 s; a read blocked on ``fifo`` is
    then released (its writer end opened and closed) and counted a failure."""
    outcome = []

    def run():
        try:
            outcome.append(("returned", call()))
        except Exception as error:  # the outcome under test
            outcome.append(("raised", error))

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(10)
    if thread.is_alive():
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))  # an end of file for the blocked reader
        thread.join(10)
        pytest.fail(f"hashing {fifo} blocked on the fifo")
    return outcome[0]


def test_the_digest_is_the_files_and_each_caller_names_its_error(tmp_path):
    path = tmp_path / "box.stl"
    path.write_bytes(b"solid box\nendsolid box\n")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert file_sha256(path) == file_sha256(str(path), OSError) == file_sha256(path, MeshError, "mesh file") == digest
    (tmp_path / "empty.stl").write_bytes(b"")
    assert file_sha256(tmp_path / "empty.stl", MeshError, "mesh file") == hashlib.sha256(b"").hexdigest()
    missing = tmp_path / "nowhere.stl"
    with pytest.raises(MeshError, match="^no such mesh file: .*nowhere.stl$"):
        file_sha256(missing, MeshError, "mesh file")
    with pytest.raises(ContactsError, match="^no such file: "):
        file_sha256(missing)
    with pytest.raises(OutputError, match="is a folder, not a file"):
        file_sha256(tmp_path, OutputError)
    with pytest.raises(FileNotFoundError):  # the system's own error, for a file graspscan is writing
        file_sha256(missing, OSError)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no fifos")
def test_a_fifo_is_refused_without_being_opened(tmp_path):
    """Opening a fifo for reading waits for a writer: a dataset run given one among its objects hung there."""
    fifo = tmp_path / "pipe.stl"
    os.mkfifo(fifo)
    kind, error = unblocked(lambda: file_sha256(fifo, MeshError, "mesh file"), fifo)
    assert kind == "raised" and isinstance(error, MeshError), error
    assert str(error) == f"{fifo} is not a regular file: it is a fifo, not a mesh file"
