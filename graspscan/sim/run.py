"""``simulate_grasps``: a run's grasps tested in MuJoCo, written as a new grasps Parquet with the ``sim_*`` columns.

Runs like the other rating commands (``analysis.quality_files``): the output
is checked before any work and locked while it is written; the rows are the
``top`` best by a column (``--top K --by COLUMN``) or every row (``--rows
all``, streamed a block at a time), kept in the file's order; the output and
a copy of the contacts are staged and switched in together when complete
(``analysis.rated_rows``), so an interrupt or a failure leaves nothing. The
object's model is built once, in the driver, before the workers start: the
run's mesh (``physics.object_model.load_run_mesh``), its collision shape
(cached by sha256), its mass properties; so is each force-closure row's
proof (the ``forces`` column, or the exact stage when the run has none) and
which contacts lie off the collision shape. Each worker compiles one scene
and simulates its rows on it (``trial``), each row from a reset: the same
bytes whatever the number of workers.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from .. import constants as c
from ..analysis.proofs import row_proofs
from ..constants import tol_surface
from ..errors import InvalidInputError, OptionConflictError, SimulationWarning
from ..io.paths import stem_of
from ..io.readers import GraspFile

__all__ = ["SimRun", "SimSummary", "default_sim_path", "prepare_run", "simulate_grasps"]


@dataclass(frozen=True)
class SimSummary:
    """A finished ``simulate_grasps``: rows written, verdicts, statuses, the worst disturbance of the failures."""

    output: Path
    rows: int
    held: int
    failed: int
    statuses: dict
    mean_max_load: float
    worst: str | None
    elapsed_s: float
    by: str | None = None


def default_sim_path(path: Path) -> Path:
    """``box.parquet`` -> ``box.sim.parquet`` beside it."""
    return path.with_name(stem_of(path) + ".sim.parquet")


@dataclass
class SimRun:
    """What a simulation of a run's rows needs, prepared in the driver (``prepare_run``)."""

    grasps: GraspFile
    metadata: dict
    model: object  # ObjectModel
    shape: object  # CollisionShape
    settings: object  # SimSettings, resolved
    mesh_path: Path
    mesh_sha256: str
    off_shape: np.ndarray  # (n,) bool per contact

    def tasks(self, ids: np.ndarray, record: pa.RecordBatch) -> list:
        """The rows' ``trial.RowTask``: contacts, inward normals, proof forces of force-closure rows, off the shape.

        A proof at the run's friction lies inside the simulation's cones when
        its friction is at least the run's; at a lower friction every row
        gets the least-residual forces in the simulation's cones instead.
        """
        contacts = self.grasps.contacts
        points, normals = contacts.points[ids], contacts.normals[ids]
        run_mu = float(self.metadata["mu"])
        proofs = row_proofs(record, points, normals, run_mu) if self.settings.mu >= run_mu else [None] * len(ids)
        off = self.off_shape[ids].any(axis=1)
        return [(points[r], normals[r], proofs[r], bool(off[r])) for r in range(len(ids))]


def _finger_radius(metadata: dict, given: float | None, scale: float) -> float:
    """The fingertips' radius, metres: given, else the run's (warned when smaller than the simulation's), else the default."""
    recorded = metadata.get("finger_radius")
    run_radius = None if recorded is None else float(recorded) * scale
    radius = given if given is not None else (run_radius if run_radius else c.SIM_FINGER_RADIUS_M)
    if run_radius is not None and run_radius < radius * (1 - tol_surface.reach_touch):
        warnings.warn(
            f"the run kept contacts a fingertip of radius {1000 * run_radius:.4g} mm reaches; the simulation's fingertips "
            f"are {1000 * radius:.4g} mm: some contacts may be out of their reach",
            SimulationWarning,
            stacklevel=3,
        )
    return radius


def prepare_run(path: Path, settings, mesh=None, allow_changed_mesh: bool = False) -> SimRun:
    """Open the run, load its mesh, build its collision shape and model, resolve the settings (module docstring)."""
    from ..physics.collision import collision_shape
    from ..physics.distance import shape_contacts
    from ..physics.object_model import load_run_mesh, object_model

    grasps = GraspFile(path)
    metadata = dict(grasps.metadata)
    contacts = grasps.contacts
    run_mesh = load_run_mesh(metadata, mesh, allow_changed_mesh)
    shape = collision_shape(
        run_mesh.mesh, run_mesh.sha256, method=settings.collision, threshold=settings.coacd_threshold,
        seed=settings.coacd_seed, scale=run_mesh.scale,
    )
    model = object_model(run_mesh.mesh, shape, units=settings.units, mass=settings.mass)
    resolved = settings.resolved(mu=float(metadata["mu"]), finger_radius=_finger_radius(metadata, settings.finger_radius, model.scale))
    found = shape_contacts(model.pieces, model.faces, contacts.points * model.scale, contacts.normals, resolved.finger_radius)
    return SimRun(grasps, metadata, model, shape, resolved, run_mesh.path, run_mesh.sha256, found.off)


def simulate_grasps(
    path: str | os.PathLike,
    output: str | os.PathLike | None = None,
    *,
    top: int | None = None,
    by: str | None = None,
    rows: str | None = None,
    mesh: str | os.PathLike | None = None,
    workers: int = 1,
    protocol: str = "graspscan",
    on_start: Callable[[int], None] | None = None,
    on_progress: Callable[[int], None] | None = None,
    rows_per_block: int = c.SIM_ROWS_PER_BLOCK,
    allow_changed_mesh: bool = False,
    **options,
) -> SimSummary:
    """Simulate a run's grasps in MuJoCo and write them with the ``sim_*`` columns (module docstring).

    Parameters
    ----------
    path : path-like
        A grasps Parquet with its contacts beside it (a dataset's part too).
    output : path-like, optional
        Default ``STEM.sim.parquet`` beside ``path``.
    top, by
        The ``top`` grasps of largest ``by`` (default margin; ``io.order``).
    rows : {"all"}, optional
        Every row instead.
    mesh : path-like, optional
        The object's mesh instead of the one the run recorded.
    allow_changed_mesh : bool
        Go on with a mesh whose sha256 is not the run's (``surface.recorded.check_mesh_matches``).
    workers : int
        Worker processes.
    protocol : {"graspscan", "dexgraspbench"}
        The settings' preset (``settings.sim_settings``).
    on_start, on_progress
        ``on_start(rows)`` once the rows are chosen, ``on_progress(done)`` after each batch.
    **options
        ``settings.SimSettings`` fields (``grip``, ``stiffness``, ``units``, ...); None is not given.

    Raises
    ------
    InvalidInputError, OptionConflictError, OutputError, ContactsError, MeshError, MissingExtraError
    """
    from ..analysis.batch_pool import BatchPool
    from ..analysis.quality_files import chosen_blocks, chosen_metadata, rated_output
    from ..analysis.rated_rows import write_rated_rows
    from .columns import SIM_COLUMNS, block_arrays
    from .settings import sim_settings
    from .trial import make_row_worker

    started = time.perf_counter()
    path = Path(path)
    output = Path(output) if output is not None else default_sim_path(path)
    if top is None and rows is None:
        raise OptionConflictError("choose the rows: --top K (--by COLUMN), or --rows all")
    if top is not None and rows is not None:
        raise OptionConflictError("give --top K or --rows all, not both")
    if rows is not None and rows != "all":
        raise InvalidInputError(f"--rows takes all, got {rows!r}")
    if by is not None and top is None:
        raise OptionConflictError("--by picks the --top K grasps: give --top K too")
    if top is not None and top < 1:
        raise InvalidInputError(f"--top must be >= 1, got {top}")
    if workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {workers}")
    settings = sim_settings(protocol, **options)
    with rated_output(path, output):
        run = prepare_run(path, settings, mesh, allow_changed_mesh)
        blocks, selection, total = chosen_blocks(run.grasps, path, top, None, by, rows_per_block)
        if on_start:
            on_start(total)
        counts: Counter = Counter()
        loads: list[float] = []
        worst: Counter = Counter()

        def tasks(ids, record):
            row_tasks = run.tasks(ids, record)
            for start in range(0, len(row_tasks), c.SIM_BATCH):
                yield row_tasks[start : start + c.SIM_BATCH]

        def block_columns(parts):
            results = [r for part in parts for r in part]
            for r in results:
                counts[r.status] += 1
                if r.held is not None:
                    loads.append(r.max_load)
                    if not r.held:
                        worst[r.worst] += 1
            return block_arrays(results)

        def metadata() -> dict:
            entry = {
                "source": str(path.resolve()),
                "selection": selection,
                "settings": run.settings.describe(),
                "object": run.model.describe(),
                "collision": run.shape.describe(),
                "mesh": str(run.mesh_path),
                "mesh_sha256": run.mesh_sha256,
                "statuses": dict(sorted(counts.items())),
                "held": int(sum(1 for x in loads if x > 0)),
                "verdicts": len(loads),
            }
            return {**chosen_metadata(run.metadata, selection), "simulate": entry}

        batches = max(1, math.ceil(total / c.SIM_BATCH))
        with BatchPool(make_row_worker, (run.model, run.settings), workers=min(workers, batches)) as pool:
            written = write_rated_rows(
                path, output, run.grasps.parquet.schema_arrow, columns=SIM_COLUMNS, blocks=blocks, tasks=tasks,
                rate=pool.rate, rows_in=len, block_columns=block_columns, metadata=metadata, on_progress=on_progress,
            )
    held = sum(1 for x in loads if x > 0)
    return SimSummary(
        output, written, held, len(loads) - held, dict(counts), float(np.mean(loads)) if loads else math.nan,
        worst.most_common(1)[0][0] if worst else None, time.perf_counter() - started, by=selection.get("by"),
    )
