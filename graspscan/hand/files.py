"""``graspscan hand``'s files: a run's grasps read, the chosen rows reached with a hand, written with the hand columns.

The rating commands' machinery (``analysis.quality_files``): the same output
checks, the rows chosen the same way (all, ``--top K`` by the margin or
``--by COLUMN``, ``--min-margin``), the output's lock held while it is
written, the grasps and a copy of the contacts switched in together. A
labelled run's rows that are not force closure have no proof: their
``hand_max_grip`` is NaN. The proof of a row is its ``forces`` column when
the run kept certificates, else the exact stage's (``exact.decide``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..constants import HAND_MAX_ITERATIONS, HAND_SEED, HAND_STARTS
from ..errors import InvalidInputError
from ..io.lock import OutputLock
from ..io.paths import stem_of
from ..io.readers import GraspFile
from .handfile import read_hand_file
from .object import load_run_object
from .run import HAND_COLUMNS, reach_with_hand

__all__ = ["HandSummary", "default_hand_path", "hand_arrow_columns", "run_hand"]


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


def hand_arrow_columns(columns: dict) -> list[tuple[str, pa.Array]]:
    """``HAND_COLUMNS`` as Arrow arrays: fixed-size lists for the vectors, in order."""
    out = []
    for name in HAND_COLUMNS:
        values = columns[name]
        if values.ndim == 2:
            flat = pa.array(np.ascontiguousarray(values).reshape(-1))
            out.append((name, pa.FixedSizeListArray.from_arrays(flat, values.shape[1])))
        else:
            out.append((name, pa.array(values)))
    return out


def _proofs(table: pa.Table, rows: np.ndarray, points: np.ndarray, normals: np.ndarray, mu: float) -> np.ndarray:
    """(k, 12) each chosen row's proof: the file's certificates, else the exact stage's (NaN where none)."""
    if "forces" in table.column_names:
        forces = table.column("forces").take(pa.array(rows)).combine_chunks()
        return np.asarray(forces.flatten().to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, 12)
    if not len(rows):
        return np.zeros((0, 12))
    from ..exact import decide

    return decide(points, normals, mu, want_margin=False).forces


def run_hand(
    path: str | os.PathLike,
    hand: str | os.PathLike,
    output: str | os.PathLike | None = None,
    *,
    top: int | None = None,
    min_margin: float | None = None,
    by: str | None = None,
    mesh: str | os.PathLike | None = None,
    object_unit: str = "m",
    starts: int = HAND_STARTS,
    max_iterations: int = HAND_MAX_ITERATIONS,
    seed: int = HAND_SEED,
    workers: int = 1,
    on_start: Callable[[int], None] | None = None,
    on_progress: Callable[[int], None] | None = None,
) -> HandSummary:
    """A run's grasps reached with a hand, written as a new grasps Parquet (module docstring).

    Parameters
    ----------
    path : path-like
        A grasps Parquet (or a dataset's part) with its contacts beside it.
    hand : path-like
        A hand file.
    output : path-like, optional
        Default ``STEM.hand.parquet`` beside ``path``; never one of the inputs.
    top, min_margin, by
        Which rows (``analysis.quality_files.chosen_rows``).
    mesh : path-like, optional
        The object's mesh instead of the one the run recorded.
    object_unit : str
        The object's length unit.
    starts, max_iterations, seed, workers, on_start, on_progress
        As ``reach_with_hand``; ``on_start(rows)`` once the rows are chosen.

    Raises
    ------
    HandError, OutputError, ContactsError, MeshError, InvalidInputError, MissingExtraError
    """
    from ..analysis.quality_files import check_rated_output, chosen_rows, write_rated

    started = time.perf_counter()
    path = Path(path)
    output = Path(output) if output is not None else default_hand_path(path)
    check_rated_output(path, output)
    if by is not None and top is None:
        raise InvalidInputError("--by picks the --top K grasps: give --top K too")
    hand_file = read_hand_file(hand)
    with OutputLock(output):
        grasps = GraspFile(path)
        table, metadata = grasps.read(), dict(grasps.metadata)
        contacts = grasps.contacts
        ids = grasps.ids(table)
        rows, selection = chosen_rows(table, ids, path, top, min_margin, by)
        chosen = ids[rows]
        points, normals = contacts.points[chosen], contacts.normals[chosen]
        solid, mesh_path = load_run_object(metadata, mesh)
        forces = _proofs(table, rows, points, normals, float(metadata["mu"]))
        if on_start:
            on_start(len(rows))
        reached = reach_with_hand(
            points, normals, hand_file, mesh=solid, object_unit=object_unit, ids=chosen, forces=forces, starts=starts,
            max_iterations=max_iterations, seed=seed, workers=workers, on_progress=on_progress,
        )
        kept = table.drop_columns([c for c in HAND_COLUMNS if c in table.column_names]).take(pa.array(rows))
        for name, column in hand_arrow_columns(reached.columns):
            kept = kept.append_column(name, column)
        metadata.pop("rows", None)
        metadata["hand"] = {
            **reached.metadata, "source": str(path.resolve()), "selection": selection,
            "mesh": None if mesh_path is None else str(mesh_path),
        }
        write_rated(path, output, kept, metadata)
    return HandSummary(
        output, len(rows), reached.statuses, hand_file.path.stem, time.perf_counter() - started, by=selection["by"],
        object_checked=solid is not None,
    )
