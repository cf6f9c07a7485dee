"""Where graspscan writes, checked before any work: no output over an input, no grasps over contacts.

``box.parquet``'s contacts go to ``box.contacts.parquet`` beside it
(``contacts_path_for``); a dataset's part ``ROOT/object=NAME/part-00000.parquet``
has its contacts at ``ROOT/_contacts/object=NAME/contacts.parquet``
(``grasps_path_for`` goes back); its checkpoint folder and lock files are
hidden names beside it. ``PairPaths`` names all of a run's outputs once, and
``check_run_outputs`` checks them once, before any work, for the steps after
it to use. Two paths name one file when they resolve alike or share an inode
(``same_file``); an output is refused when it is an input, or a folder (a
checkpoint) holding one.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import OutputError, OutputInUseError
from .contacts_file import CONTACT_COLUMNS
from ..validation import check_extension
from .files import check_name_fits, hidden_name

__all__ = [
    "CONTACTS_SUFFIX",
    "PairPaths",
    "check_not_a_contacts_file",
    "check_not_an_input",
    "check_output_path",
    "check_outputs_are_not_inputs",
    "check_pair_names_fit",
    "check_run_outputs",
    "checkpoint_path_for",
    "contacts_path_for",
    "grasps_path_for",
    "lock_path_for",
    "same_file",
    "stem_of",
]


#: How a run's contacts file is named after its grasps file's stem.
CONTACTS_SUFFIX = ".contacts.parquet"


def stem_of(path: str | os.PathLike) -> str:
    """``box.parquet`` -> ``box`` (a name without ``.parquet`` stays whole)."""
    name = Path(path).name
    return name[: -len(".parquet")] if name.endswith(".parquet") else name


#: A dataset part's name in its partition folder ``object=NAME`` (``io.dataset`` writes ``part-00000.parquet``).
_PART = re.compile(r"part-\d+\.parquet")

#: The dataset folder that holds the parts' contacts, and the one parts are written in before they are committed.
_CONTACTS_FOLDER, _STAGING_FOLDER = "_contacts", "_staging"


def _is_dataset_part(path: Path) -> bool:
    """``ROOT/object=NAME/part-00000.parquet`` (a committed part: staged parts keep the single-file rule)."""
    return (bool(_PART.fullmatch(path.name)) and path.parent.name.startswith("object=")
            and path.parent.parent.name != _STAGING_FOLDER)


def checkpoint_path_for(output: str | os.PathLike) -> Path:
    """``out/box.parquet`` -> ``out/.box.parquet.checkpoint`` (a folder; a long name is cut short, ``files.hidden_name``)."""
    return hidden_name(output, ".checkpoint")


def lock_path_for(output: str | os.PathLike) -> Path:
    """``out/box.parquet`` -> ``out/.box.parquet.lock`` (beside the resolved output; a long name is cut short)."""
    return hidden_name(Path(output).resolve(), ".lock")


def contacts_path_for(grasps_path: str | os.PathLike) -> Path:
    """``box.parquet`` -> ``box.contacts.parquet`` (same folder).

    A dataset's part ``ROOT/object=NAME/part-00000.parquet`` ->
    ``ROOT/_contacts/object=NAME/contacts.parquet``, where the dataset run
    puts it (out of the parts' ``*/*.parquet`` glob).
    """
    path = Path(grasps_path)
    if _is_dataset_part(path):
        return path.parent.parent / _CONTACTS_FOLDER / path.parent.name / "contacts.parquet"
    return path.with_name(stem_of(path) + CONTACTS_SUFFIX)


def grasps_path_for(contacts_path: str | os.PathLike) -> Path | None:
    """The grasps file whose contacts ``contacts_path`` would be (``contacts_path_for`` reversed), or None.

    ``box.contacts.parquet`` -> ``box.parquet``;
    ``ROOT/_contacts/object=NAME/contacts.parquet`` ->
    ``ROOT/object=NAME/part-00000.parquet``; any other name -> None.
    """
    path = Path(contacts_path)
    if path.name.endswith(CONTACTS_SUFFIX):
        return path.with_name(path.name[: -len(CONTACTS_SUFFIX)] + ".parquet")
    if (path.name == "contacts.parquet" and path.parent.name.startswith("object=")
            and path.parent.parent.name == _CONTACTS_FOLDER):
        return path.parent.parent.parent / path.parent.name / "part-00000.parquet"
    return None


def check_output_path(path: str | os.PathLike) -> Path:
    """``path`` as a Path, if a file can be written there (its folder exists, it is no folder).

    Raises
    ------
    OutputError
        ``path`` is a directory, its folder does not exist, or its name is
        longer than a file name may be (``files.NAME_MAX``).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    check_name_fits(path)
    if os.path.isdir(path):
        raise OutputError(f"output path {path} is a directory")
    if not os.path.isdir(folder):  # a folder name too long is no folder either
        raise OutputError(f"cannot write {path}: folder {folder} does not exist")
    if os.path.exists(path) and not os.path.isfile(path):
        # os.replace at the end would swap a device or fifo for the grasps file
        raise OutputError(f"cannot write {path}: it exists and is not a regular file")
    if _in_a_partition(path):
        # the dataset's readers (read_parquet('ROOT/*/*.parquet'), pyarrow.dataset) would take its rows as the object's
        raise OutputError(
            f"refusing to write {path}: it is inside the dataset partition {folder}/, whose readers would take it for "
            "the object's rows; give -o a path outside the dataset"
        )
    return path


def _in_a_partition(path: Path) -> bool:
    """Whether ``path`` lies in a dataset's ``ROOT/object=NAME/`` (a folder whose parent holds ``_objects.parquet``)."""
    folder = path.parent
    return folder.name.startswith("object=") and os.path.isfile(folder.parent / "_objects.parquet")


def check_pair_names_fit(grasps_path: str | os.PathLike) -> None:
    """Refuse a grasps file whose name, or its contacts file's, is longer than a file name may be.

    Raises
    ------
    OutputError
        One line naming the file and the limit (``files.NAME_MAX`` bytes).
    """
    check_name_fits(grasps_path)
    check_name_fits(contacts_path_for(grasps_path), "contacts file")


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


def check_not_an_input(output: Path, inputs: Iterable[Path]) -> None:
    """Refuse to write ``output`` when it is one of the files a command reads.

    Raises
    ------
    OutputError
        ``output`` is (a link to) one of ``inputs``.
    """
    for source in inputs:
        if same_file(output, source):
            raise OutputError(f"refusing to write {output}: it is the input file {source}")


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


@dataclass(frozen=True)
class PairPaths:
    """A run's outputs, each named once: its grasps file, its contacts file, its checkpoint folder, the pair's lock files."""

    grasps: Path
    contacts: Path
    checkpoint: Path
    grasps_lock: Path
    contacts_lock: Path

    @classmethod
    def of(cls, grasps_path: str | os.PathLike) -> PairPaths:
        """The outputs of a run writing ``grasps_path`` (``contacts_path_for``, ``checkpoint_path_for``, ``lock_path_for``)."""
        grasps = Path(grasps_path)
        contacts = contacts_path_for(grasps)
        return cls(grasps, contacts, checkpoint_path_for(grasps), lock_path_for(grasps), lock_path_for(contacts))


def check_run_outputs(output: str | os.PathLike, inputs: Mapping[str, object], *, checkpoint: bool = True) -> PairPaths:
    """The outputs of a run writing ``output``, refused before any work where they would destroy an input or be misread.

    ``inputs``: what each input is called in the messages -> its path (None
    skipped); ``checkpoint``: the run keeps a checkpoint folder.

    Raises
    ------
    OutputError
        ``output`` cannot be written (``check_output_path``), its name or its
        contacts file's is longer than a file name may be, an output is (or,
        a folder, holds) an input, two outputs are one file, or ``output``
        is a contacts file; one line naming them.
    InvalidInputError
        ``output``'s name does not end in .parquet.
    """
    paths = PairPaths.of(check_output_path(output))
    check_name_fits(paths.contacts, "contacts file")
    outputs = {
        "grasps file": paths.grasps,
        "contacts output": paths.contacts,
        "checkpoint": paths.checkpoint if checkpoint else None,
        "lock file": paths.grasps_lock,
        "contacts lock file": paths.contacts_lock,
    }
    check_outputs_are_not_inputs(outputs, inputs)
    check_not_a_contacts_file(paths.grasps)
    check_extension(paths.grasps, "-o", "Parquet", (".parquet",))
    return paths
