"""Every command, every file argument, the same hostile set: one ``error:`` line, exit 1, no traceback.

``COMMANDS`` is the one list: a command (or one way of calling it) joins the
sweep by being listed there once. In each template ``{in:KIND}`` is an input
file (a valid one of that kind from ``valid_files``) and ``{out:NAME}`` an
output. Each file argument in turn is replaced by each hostile path of its
role while the others stay valid:

- inputs: a name over 255 bytes, a fifo, a folder, no such file, an empty file;
- outputs: a name over 255 bytes, a fifo, a folder, a path in a folder that
  does not exist (an empty file at an output path is simply replaced);

and every command also runs, valid, with its standard output a full disk
(``/dev/full``). The cases run in-process; a fifo that a reader opened
anyway is unblocked by a timer, so a regression fails instead of hanging.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests.common import BOX, invoke, needs_sim, needs_viz, one_error_line

#: The commands that need an extra (MuJoCo for sim, matplotlib for pictures): skipped without it, as their own tests are.
NEEDS_EXTRA = {"simulate": needs_sim, "hand": needs_sim, "show --png": needs_viz}

#: Each command of the CLI, with its file arguments. ``skip`` names (argument, hostile kind) pairs that are
#: not hostile for that argument, with the reason.
COMMANDS = {
    "enumerate": ("enumerate {in:mesh} -n 8 -o {out:grasps.parquet} --workers 1",
                  {("mesh", "folder"): "a folder of meshes is a dataset's input",
                   ("grasps.parquet", "folder"): "an existing folder is a dataset's output"}),
    "enumerate --contacts": ("enumerate --contacts {in:contacts} -o {out:grasps.parquet} --workers 1",
                             {("grasps.parquet", "folder"): "an existing folder is a dataset's output"}),
    "sample": ("sample {in:mesh} -n 8 -o {out:contacts.parquet}", {}),
    "check": ("check {in:contacts} 0 1 2 3", {}),
    "check --best": ("check {in:grasps} --best 0", {}),
    "info": ("info {in:grasps}", {}),
    "verify": ("verify {in:grasps}", {}),
    "show": ("show {in:grasps} --mesh {in:mesh} -o {out:scene.glb}", {}),
    "show --png": ("show {in:grasps} --png {out:grasp.png} --summary-png {out:summary.png}", {}),
    "quality": ("quality {in:grasps} --top 2 --mesh {in:mesh} -o {out:rated.parquet}", {}),
    "quality --robust": ("quality {in:grasps} --top 1 --robust 8 --mesh {in:mesh} -o {out:robust.parquet}", {}),
    "export": ("export {in:grasps} -o {out:wide.parquet}", {}),
    "bench": ("bench {in:mesh} -n 6 --grasps 10 --workers 1 --json {out:bench.json} --markdown {out:bench.md}", {}),
    "simulate": ("simulate {in:grasps} --top 1 --mesh {in:mesh} --workers 1 -o {out:sim.parquet}", {}),
    "hand": ("hand {in:grasps} --hand {in:hand} --top 1 --starts 1 --mesh {in:mesh} --workers 1 -o {out:hand.parquet}", {}),
}

INPUT_KINDS = ("long", "fifo", "folder", "missing", "empty")
OUTPUT_KINDS = ("long", "fifo", "folder", "missing")
_SLOT = re.compile(r"\{(in|out):([^}]+)\}")


@dataclass(frozen=True)
class Case:
    command: str
    slot: int  # which file argument of the template is hostile (its place among the slots)
    kind: str
    id: str = field(default="")


def _slots(template: str) -> list[tuple[str, str]]:
    return _SLOT.findall(template)


def _cases() -> list[Case]:
    cases = []
    for command, (template, skip) in COMMANDS.items():
        for slot, (role, name) in enumerate(_slots(template)):
            for kind in INPUT_KINDS if role == "in" else OUTPUT_KINDS:
                if (name, kind) in skip:
                    continue
                cases.append(Case(command, slot, kind, f"{command}-{name}-{kind}"))
    return cases


def _marks(command: str) -> list:
    """The skip mark of the extra ``command`` needs, if any."""
    return [NEEDS_EXTRA[command]] if command in NEEDS_EXTRA else []


@pytest.fixture(scope="module")
def valid_files(tmp_path_factory) -> dict[str, Path]:
    """A mesh, a sampled contacts file, a run's grasps file (with certificates) and a hand file, made once for the module."""
    folder = tmp_path_factory.mktemp("valid")
    mesh = folder / "box.stl"
    shutil.copy(BOX, mesh)
    contacts, grasps = folder / "sampled.parquet", folder / "run.parquet"
    assert invoke("sample", mesh, "-n", 8, "-o", contacts).exit_code == 0
    result = invoke("enumerate", mesh, "-n", 10, "-o", grasps, "--certificates", "--workers", 1, "-q")
    assert result.exit_code == 0, result.output
    from tests.hand.common import write_test_hand

    return {"mesh": mesh, "contacts": contacts, "grasps": grasps, "hand": write_test_hand(folder / "hand")}


def _hostile(folder: Path, role: str, name: str, kind: str) -> Path:
    """The hostile path of ``kind`` for a file argument called ``name`` (its extension kept)."""
    suffix = Path(name).suffix or {"mesh": ".stl", "contacts": ".parquet", "grasps": ".parquet", "hand": ".toml"}.get(name, "")
    if kind == "long":
        return folder / ("a" * 300 + suffix)
    if kind == "fifo":
        path = folder / f"fifo{suffix}"
        os.mkfifo(path)
        return path
    if kind == "folder":
        path = folder / f"folder{suffix}"
        path.mkdir()
        return path
    if kind == "missing":
        return folder / "nowhere" / f"x{suffix}" if role == "out" else folder / f"missing{suffix}"
    path = folder / f"empty{suffix}"
    path.write_bytes(b"")
    return path


def _arguments(template: str, files: dict[str, Path], folder: Path, hostile: dict[int, Path] | None = None) -> list[str]:
    """The template's words with every slot filled: the hostile path at its slot, valid files elsewhere."""
    hostile = hostile or {}
    counter = iter(range(len(_slots(template))))
    words = []
    for word in template.split():
        match = _SLOT.fullmatch(word)
        if match is None:
            words.append(word)
            continue
        slot = next(counter)
        role, name = match.groups()
        if slot in hostile:
            words.append(str(hostile[slot]))
        else:
            words.append(str(files[name] if role == "in" else folder / name))
    return words


def _unblock_fifo_later(path: Path) -> threading.Timer:
    """Open the fifo's other end after a while: a reader or a writer blocked on it wakes, and the timer's ``fired``
    says the command waited on the fifo (the test then fails instead of hanging)."""

    def open_other_end():
        timer.fired = True
        for flags in (os.O_WRONLY | os.O_NONBLOCK, os.O_RDONLY | os.O_NONBLOCK):
            try:  # a write end opens only if a reader waits; a read end always (and wakes a waiting writer)
                os.close(os.open(path, flags))
            except OSError:
                pass

    timer = threading.Timer(10.0, open_other_end)
    timer.fired = False
    timer.daemon = True
    timer.start()
    return timer


@pytest.mark.parametrize("case", [pytest.param(case, id=case.id, marks=_marks(case.command)) for case in _cases()])
def test_every_file_argument_of_every_command_refuses_hostile_paths_in_one_line(case, valid_files, tmp_path):
    template, _ = COMMANDS[case.command]
    role, name = _slots(template)[case.slot]
    path = _hostile(tmp_path, role, name, case.kind)
    timer = _unblock_fifo_later(path) if case.kind == "fifo" else None
    try:
        result = invoke(*_arguments(template, valid_files, tmp_path, {case.slot: path}))
    finally:
        if timer is not None:
            timer.cancel()
    assert timer is None or not timer.fired, "the command blocked on the fifo until the other end was opened"
    one_error_line(result)
    assert "Traceback" not in result.output
    if case.kind in ("fifo", "folder", "empty") and role == "in":
        assert path.exists()  # an input is never replaced or removed


@pytest.mark.parametrize("command", [pytest.param(command, marks=_marks(command)) for command in COMMANDS])
def test_every_command_with_a_full_standard_output_says_so_in_one_line(command, valid_files, tmp_path, monkeypatch, capsys):
    """Results written to a full disk (``> /dev/full``): one ``error:`` line (the last), exit 1, no traceback."""
    from graspscan.cli import application, main

    template, _ = COMMANDS[command]
    full = open("/dev/full", "w")
    monkeypatch.setattr(sys, "stdout", full)
    try:
        with pytest.raises(SystemExit) as done:
            main(_arguments(template, valid_files, tmp_path))
    finally:
        monkeypatch.undo()
        full.close()
        application.out._console = None  # a fresh console for the next test: this one's buffer held what failed
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert done.value.code == 1, lines
    assert lines and lines[-1].startswith("error:") and "standard output" in lines[-1], lines
    assert sum(line.startswith("error:") for line in lines) == 1 and not any("Traceback" in line for line in lines), lines
