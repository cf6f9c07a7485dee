"""``enumerate --quality``: a run and its Ferrari-Canny columns written as one output, whole or not at all.

``write_rated_run`` runs under the pair's locks that ``driver.run_enumerate``
took once, and writes both phases under staged names beside the output
(``staged_pair``): the run's pair, then its grasps rated in place
(``analysis.quality_files``); only then is the staged pair switched over the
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

from ..analysis.quality_files import run_quality
from ..io.files import hidden_name, remove_quietly
from ..io.paths import CONTACTS_SUFFIX, checkpoint_path_for, contacts_path_for
from ..io.writer import switch_pair, write_failure
from ..record import RunRecord
from .enumeration import worker_count
from .pair_run import RunSummary, write_run

__all__ = ["staged_pair", "write_rated_run"]


def staged_pair(output: str | Path) -> Path:
    """Where ``enumerate --quality`` stages its grasps file: ``.OUT.staged.parquet`` beside ``OUT``.

    Its contacts file is ``contacts_path_for`` of it, ``.OUT.staged.contacts.parquet``;
    both names keep within ``files.NAME_MAX`` bytes (a long ``OUT`` is cut short
    and ends in a digest, ``files.hidden_name``).
    """
    contacts = hidden_name(Path(output), ".staged" + CONTACTS_SUFFIX)
    return contacts.with_name(contacts.name[: -len(CONTACTS_SUFFIX)] + ".parquet")


def write_rated_run(
    record: RunRecord, started: float, hooks: dict, on_enumerated: Callable[[RunSummary], None] | None = None,
    quality_hooks: dict | None = None,
) -> RunSummary:
    """Enumerate, add the quality columns, and put the pair at the output in one switch (the pair locked).

    ``on_enumerated(summary)`` is called between the phases with the run's
    summary (its paths the output's); ``quality_hooks``: ``on_start``,
    ``on_progress`` of ``run_quality``. The summary returned holds the
    rating's (``rated``).
    """
    output = Path(record.output.path)
    staged = staged_pair(output)
    try:
        summary = write_run(record, started, hooks, written_to=staged, keep_checkpoint=True)
        summary = replace(summary, output=output, contacts_output=contacts_path_for(output))
        if on_enumerated:
            on_enumerated(summary)
        rated = run_quality(
            staged, staged, replace_input=True, source=output, workers=worker_count(record.execution),
            **(quality_hooks or {}),
        )
        try:
            switch_pair(contacts_path_for(staged), contacts_path_for(output), staged, output)
        except OSError as error:
            raise write_failure(output, error) from None
    finally:
        remove_quietly(staged)
        remove_quietly(contacts_path_for(staged))
    shutil.rmtree(checkpoint_path_for(output), ignore_errors=True)  # the pair is in place
    return replace(summary, rated=replace(rated, output=output))
