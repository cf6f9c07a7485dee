"""``graspscan hand``'s files: a run's rows reached with a hand, written with the hand columns added.

Runs like the other rating commands (``analysis.quality_files``,
``analysis.rated_rows``): the output is checked before any work and locked
while it is written; the rows are all of them (streamed a block at a time),
the ``--top K`` best by the margin or ``--by COLUMN``, or those of margin
>= ``--min-margin``, kept in the file's order; the output and a copy of the
contacts are staged and switched in together when complete, so an
interrupt or a failure leaves nothing. The hand is built and checked and the
object's collision shape made once, in the driver (``run.prepare_hand``),
and so is each row's proof (``analysis.proofs``: the ``forces`` column, or
the exact stage), a block at a time. A dataset's part is a run like any
other.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..constants import HAND_BATCH, HAND_MAX_ITERATIONS, HAND_ROWS_PER_BLOCK, HAND_SEED, HAND_STARTS
from ..errors import InvalidInputError
from ..io.paths import stem_of
from ..io.readers import GraspFile
from .handfile import read_hand_file
from .object import load_run_object
from .reach import STATUS_NAMES
from .run import HandWorker, columns_of, hand_arrays, hand_metadata, prepare_hand

__all__ = ["HandSummary", "default_hand_path", "run_hand"]


@dataclass(frozen=True)
class HandSummary:
    """A finished ``run_hand``: rows written, their statuses, the hand, how long it took."""

    output: Path
    rows: int
    statuses: dict
    hand: str
    elapsed_s: float
    by: str | None = None
    object_checked: bool = True


def default_hand_path(path: Path) -> Path:
    """``box.parquet`` -> ``box.hand.parquet`` beside it."""
    return path.with_name(stem_of(path) + ".hand.parquet")


def run_hand(
    path: str | os.PathLike,
    hand: str | os.PathLike,
    output: str | os.PathLike | None = None,
    *,
    top: int | None = None,
    min_margin: float | None = None,
    by: str | None = None,
    mesh: str | os.PathLike | None = None,
    allow_changed_mesh: bool = False,
    units: str = "m",
    starts: int = HAND_STARTS,
    max_iterations: int = HAND_MAX_ITERATIONS,
    seed: int = HAND_SEED,
    workers: int = 1,
    on_start: Callable[[int], None] | None = None,
    on_progress: Callable[[int], None] | None = None,
    rows_per_block: int = HAND_ROWS_PER_BLOCK,
) -> HandSummary:
    """A run's grasps reached with a hand, written as a new grasps Parquet (module docstring).

    Parameters
    ----------
    path : path-like
        A grasps Parquet (or a dataset's part) with its contacts beside it.
    hand : path-like
        A hand file (``handfile``).
    output : path-like, optional
        Default ``STEM.hand.parquet`` beside ``path``; never one of the inputs.
    top, min_margin, by
        Which rows (``analysis.quality_files.chosen_blocks``); all without ``top`` or ``min_margin``.
    mesh : path-like, optional
        The object's mesh instead of the one the run recorded.
    allow_changed_mesh : bool
        Go on with a mesh whose sha256 is not the run's (``surface.recorded.check_mesh_matches``).
    units : str
        The mesh's length unit (m, cm, mm).
    starts, max_iterations, seed, workers
        As ``run.reach_with_hand``.
    on_start, on_progress
        ``on_start(rows)`` once the rows are chosen, ``on_progress(done)`` after each batch.

    Raises
    ------
    HandError, OutputError, ContactsError, MeshError, MeshChangedError, InvalidInputError, MissingExtraError
    """
    from ..analysis.batch_pool import BatchPool
    from ..analysis.proofs import row_proofs
    from ..analysis.quality_files import chosen_blocks, chosen_metadata, rated_output
    from ..analysis.rated_rows import write_rated_rows

    started = time.perf_counter()
    path = Path(path)
    output = Path(output) if output is not None else default_hand_path(path)
    if by is not None and top is None:
        raise InvalidInputError("--by picks the --top K grasps: give --top K too")
    if workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {workers}")
    with rated_output(path, output):
        hand_file = read_hand_file(hand)
        grasps = GraspFile(path)
        metadata = dict(grasps.metadata)
        contacts = grasps.contacts
        mu = float(metadata["mu"])
        hand_object = load_run_object(metadata, mesh, allow_changed_mesh)
        setup, reacher = prepare_hand(
            hand_file, hand_object, units, contacts.points, starts=starts, max_iterations=max_iterations, seed=seed
        )
        blocks, selection, total = chosen_blocks(grasps, path, top, min_margin, by, rows_per_block)
        if on_start:
            on_start(total)
        joints = len(reacher.structure.joint_names)
        counts: Counter = Counter()

        def tasks(ids, record):
            points, normals = contacts.points[ids], contacts.normals[ids]
            proofs = row_proofs(record, points, normals, mu)
            rows = [(ids[r], points[r], normals[r], proofs[r]) for r in range(len(ids))]
            for start in range(0, len(rows), HAND_BATCH):
                yield rows[start : start + HAND_BATCH]

        def block_columns(parts):
            answers = [answer for part in parts for answer in part]
            counts.update(STATUS_NAMES[answer.status] for answer in answers)
            return hand_arrays(answers, joints)

        def entry() -> dict:
            kept = chosen_metadata(metadata, selection)
            statuses = {name: counts.get(name, 0) for name in STATUS_NAMES.values()}
            hand_entry = {
                **hand_metadata(setup, reacher, units, hand_object), "source": str(path.resolve()), "selection": selection,
                "mesh": None if hand_object is None or hand_object.path is None else str(hand_object.path),
                "mesh_sha256": None if hand_object is None else hand_object.sha256, "statuses": statuses,
            }
            return {**kept, "hand": hand_entry}

        batches = max(1, -(-total // HAND_BATCH))
        with BatchPool(HandWorker, (setup,), workers=min(workers, batches)) as pool:
            written = write_rated_rows(
                path, output, grasps.parquet.schema_arrow, columns=columns_of(joints), blocks=blocks, tasks=tasks,
                rate=pool.rate, rows_in=len, block_columns=block_columns, metadata=entry, on_progress=on_progress,
            )
    statuses = {name: counts.get(name, 0) for name in STATUS_NAMES.values()}
    return HandSummary(
        output, written, statuses, hand_file.path.stem, time.perf_counter() - started, by=selection.get("by"),
        object_checked=hand_object is not None,
    )
