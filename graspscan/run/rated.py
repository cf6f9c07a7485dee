"""``enumerate --quality``: a run and its Ferrari-Canny columns written as one output, whole or not at all.

``write_rated_run`` runs under the pair's locks that ``driver.run_enumerate``
took once, and writes both phases under staged names beside the output
(``staged_pair``): the run's pair, then its grasps rated in place
(``analysis.quality_files.rate_in_place``: the output was checked and locked
once, by the driver); only then is the staged pair switched over the
output's (``io.writer.switch_pair``). An interrupt or a failure in either
phase leaves nothing new at the output path (the staged files go), and the
finished chunks stay in the output's checkpoint until the switch, so the
same command with ``--resume`` does not enumerate again.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from ..analysis.quality_files import rate_in_place
from ..io.files import hidden_name, remove_quietly
from ..io.paths import CONTACTS_SUFFIX, PairPaths
from ..io.writer import switch_pair, write_failure
from ..record import RunRecord
from .enumeration import worker_count
from .pair_run import RunSummary, write_run

__all__ = ["staged_pair", "write_rated_run"]


def staged_pair(output: str | Path) -> tuple[Path, Path]:
    """Where ``enumerate --quality`` stages its pair: ``.OUT.staged.parquet`` beside ``OUT``, and its contacts file.

    The contacts file is ``contacts_path_for`` of the grasps file,
    ``.OUT.staged.contacts.parquet``; both names keep within
    ``files.NAME_MAX`` bytes (a long ``OUT`` is cut short and ends in a
    digest, ``files.hidden_name``).
    """
    contacts = hidden_name(Path(output), ".staged" + CONTACTS_SUFFIX)
    return contacts.with_name(contacts.name[: -len(CONTACTS_SUFFIX)] + ".parquet"), contacts


def write_rated_run(
    record: RunRecord, paths: PairPaths, started: float, hooks: dict,
    on_enumerated: Callable[[RunSummary], None] | None = None, quality_hooks: dict | None = None,
) -> RunSummary:
    """Enumerate, add the quality columns, and put the pair at the output (``paths``) in one switch (the pair locked).

    ``on_enumerated(summary)`` is called between the phases with the run's
    summary (its paths the output's); ``quality_hooks``: ``on_start``,
    ``on_progress`` of ``rate_in_place``. The summary returned holds the
    rating's (``rated``).
    """
    output = paths.grasps
    staged, staged_contacts = staged_pair(output)
    try:
        summary = write_run(record, paths, started, hooks, written_to=(staged, staged_contacts), keep_checkpoint=True)
        summary = replace(summary, output=output, contacts_output=paths.contacts)
        if on_enumerated:
            on_enumerated(summary)
        rating = quality_hooks or {}  # --robust's on_estimate has no part in a rating of every row
        rated = rate_in_place(staged, output, worker_count(record.execution), rating.get("on_start"), rating.get("on_progress"))
        try:
            switch_pair(staged_contacts, paths.contacts, staged, output)
        except OSError as error:
            raise write_failure(output, error) from None
    finally:
        remove_quietly(staged)
        remove_quietly(staged_contacts)
    shutil.rmtree(paths.checkpoint, ignore_errors=True)  # the pair is in place
    return replace(summary, rated=replace(rated, output=output))
