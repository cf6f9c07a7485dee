"""Whole runs behind the CLI commands: contacts in, Parquet out, metadata.

The CLI parses options into an ``EnumerateRequest`` and calls
``run_enumerate``; everything a command does beyond parsing and printing
lives here, so planners and scripts get the same behaviour as the shell.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from . import __version__
from .checkpoint import DEFAULT_CHECKPOINT_INTERVAL_S, Checkpoint, checkpoint_path_for, contacts_sha256, file_sha256
from .combinations import FINGERS
from .contacts import Contacts, read_contacts
from .errors import InvalidInputError
from .mesh import mesh_sha256
from .objects import is_cloud, load_object, sample_object
from .output import GraspFileWriter, check_output_path, contacts_path_for
from .pipeline import Counts, GraspEnumeration, record_batch
from .validation import check_mu


@dataclass(frozen=True)
class EnumerateRequest:
    """Everything ``graspscan enumerate`` was asked to do.

    Exactly one of ``mesh_path`` (sample ``n`` contacts) or ``contacts_path``
    (read them) supplies the contacts; with both, the contacts come from the
    file and the mesh is only recorded in the metadata.

    ``scheduler`` (a Dask scheduler address) runs the chunks on that cluster
    instead of ``workers`` local processes. ``checkpoint`` records finished
    chunks beside the output (``checkpoint.py``) every
    ``checkpoint_interval_s`` seconds; ``resume`` continues from such a
    record if one exists (same parameters only), else starts fresh.
    """

    output: Path
    mu: float
    mesh_path: Path | None = None
    contacts_path: Path | None = None
    n: int = 100
    seed: int = 0
    sampler: str | None = None  # None: "facet" for a mesh, "fps" for a point cloud
    normals: str = "face"  # a cloud: "face" (the default) or "auto", "given", "estimate"
    workers: int | None = None
    chunk_size: int | None = None
    use_filter: bool = True
    scheduler: str | None = None
    checkpoint: bool = True
    checkpoint_interval_s: float = DEFAULT_CHECKPOINT_INTERVAL_S
    resume: bool = False
    neighbors: int | None = None  # a point cloud's PCA neighbourhood K (None: chosen)
    min_planarity: float | None = None  # a point cloud's contact candidates (None: the default)


@dataclass(frozen=True)
class RunSummary:
    """A finished run; ``resumed`` grasps came from a checkpoint, not from this run's workers."""

    output: Path
    contacts_output: Path
    total: int
    counts: Counts
    elapsed_s: float
    resumed: int = 0

    @property
    def grasps_per_second(self) -> float:
        """Grasps evaluated by this run per second (those resumed from a checkpoint do not count)."""
        evaluated = self.total - self.resumed
        return evaluated / self.elapsed_s if self.elapsed_s > 0 else math.inf


def default_output_path(source: Path) -> Path:
    """The mesh's (or contacts file's) stem + ``.parquet`` in the current folder."""
    stem = source.name.split(".")[0] or source.stem
    return Path.cwd() / f"{stem}.parquet"


def request_contacts(request: EnumerateRequest) -> Contacts:
    """The contacts of a request: read from its file or sampled on its mesh or point cloud."""
    return request_object_contacts(request)[0]


def request_object_contacts(request: EnumerateRequest) -> tuple[Contacts, dict]:
    """The contacts of a request, and what the metadata records about its object.

    The dict (empty for a contacts file) holds ``object`` ("mesh" or
    "cloud") and the sampler used; for a cloud also where its normals came
    from ("given" or "estimated"), K and the planarity threshold.
    """
    if request.contacts_path is not None:
        return read_contacts(request.contacts_path), {}
    if request.mesh_path is None:
        raise InvalidInputError("give a mesh to sample contacts on, or --contacts FILE")
    if request.n < FINGERS:
        raise InvalidInputError(f"n must be at least 4 for four-finger grasps, got {request.n}")
    obj = load_object(request.mesh_path, request.normals, request.neighbors)
    contacts = sample_object(
        obj, request.n, rng=request.seed, sampler=request.sampler, normals=request.normals,
        min_planarity=request.min_planarity,
    )
    if not is_cloud(obj):
        return contacts, {"object": "mesh", "sampler": request.sampler or "facet"}
    from .cloud.sampling import default_min_planarity

    return contacts, {
        "object": "cloud",
        "sampler": request.sampler or "fps",
        "normals": obj.normals_source,
        "neighbors": obj.neighbors,
        "min_planarity": default_min_planarity(obj) if request.min_planarity is None else request.min_planarity,
        "cloud_points": len(obj),
    }


def checkpoint_parameters(request: EnumerateRequest, contacts: Contacts, enumeration: GraspEnumeration) -> dict:
    """What decides a run's rows and counts: a checkpoint resumes only under equal values.

    Not among them: the output path, the workers or the scheduler (a run
    killed on one machine may resume on a cluster), the mesh's path (only its
    bytes count). The contacts' own digest also catches a change in how a
    new numpy or trimesh samples the same mesh.
    """
    from_file = request.contacts_path is not None
    return {
        "graspscan_version": __version__,
        "mu": request.mu,
        "n": len(contacts),
        "seed": None if from_file else request.seed,
        "sampler": None if from_file else request.sampler,
        "normals": None if from_file else request.normals,
        "filter": request.use_filter,
        "chunk_size": enumeration.chunk_size,
        "grasps": enumeration.total,
        "mesh_sha256": None if from_file else mesh_sha256(request.mesh_path),
        "contacts_file_sha256": file_sha256(request.contacts_path) if from_file else None,
        "contacts_sha256": contacts_sha256(contacts),
    }


def run_metadata(
    request: EnumerateRequest, contacts: Contacts, counts: Counts, elapsed_s: float, resumed: int = 0
) -> dict:
    """design.md's ``graspscan`` metadata of a finished run (``resumed_grasps``: taken from a checkpoint)."""
    mesh = request.mesh_path
    return {
        "version": __version__,
        "mesh": str(mesh.resolve()) if mesh else None,
        "mesh_sha256": mesh_sha256(mesh) if mesh else None,
        "contacts_file": str(request.contacts_path.resolve()) if request.contacts_path else None,
        "mu": request.mu,
        "friction_angle_deg": math.degrees(math.atan(request.mu)),
        "n": len(contacts),
        "seed": None if request.contacts_path else request.seed,
        "sampler": None if request.contacts_path else request.sampler,
        "normals": None if request.contacts_path else request.normals,
        "filter": request.use_filter,
        "counts": counts.as_dict(),
        "elapsed_s": round(elapsed_s, 3),
        "resumed_grasps": resumed,
    }


def run_enumerate(
    request: EnumerateRequest,
    on_start: Callable[[int], None] | None = None,
    on_chunk: Callable[[Counts], None] | None = None,
    on_resume: Callable[[Counts], None] | None = None,
) -> RunSummary:
    """Enumerate every grasp of the request's contacts and write the Parquet files.

    ``on_start(total)`` is called once the grasp count is known,
    ``on_resume(counts)`` once the chunks of a checkpoint are in (only when
    resuming), and ``on_chunk(counts)`` after every chunk (for a progress
    bar). On any exception, KeyboardInterrupt included, the workers are
    stopped, the finished chunks stay in the checkpoint, and nothing appears
    at the output path.

    Raises
    ------
    CheckpointError
        ``request.resume`` and the checkpoint is of a run with other
        parameters.
    """
    started = time.perf_counter()
    check_mu(request.mu)
    check_output_path(request.output)
    contacts, object_info = request_object_contacts(request)
    enumeration = GraspEnumeration(
        contacts,
        request.mu,
        workers=request.workers,
        use_filter=request.use_filter,
        chunk_size=request.chunk_size,
        scheduler=request.scheduler,
    )
    checkpoint = None
    if request.checkpoint:
        checkpoint = Checkpoint.start(
            checkpoint_path_for(request.output),
            checkpoint_parameters(request, contacts, enumeration),
            enumeration.schema,
            resume=request.resume,
            interval_s=request.checkpoint_interval_s,
        )
    temporary_folder = checkpoint.folder if checkpoint else None
    with GraspFileWriter(request.output, enumeration.schema, temporary_folder=temporary_folder) as writer:
        if on_start:
            on_start(enumeration.total)
        resumed = 0
        if checkpoint and checkpoint.segments:
            for batch in checkpoint.finished_batches():
                writer.write(batch)
            enumeration.counts.add(checkpoint.finished_counts)
            resumed = enumeration.counts.grasps
            if on_resume:
                on_resume(enumeration.counts)
        results = enumeration.results(first_chunk=checkpoint.next_chunk if checkpoint else 0)
        try:
            for index, result in results:
                batch = record_batch(result, enumeration.schema)
                writer.write(batch)
                if checkpoint:
                    checkpoint.record(index, batch, result.counts)
                if on_chunk:
                    on_chunk(enumeration.counts)
        finally:
            results.close()  # stops the workers now, not when garbage-collected
            if checkpoint:
                checkpoint.close()  # keeps every finished chunk, whatever stopped the run
        elapsed = time.perf_counter() - started
        writer.finish({**run_metadata(request, contacts, enumeration.counts, elapsed, resumed), **object_info}, contacts)
    if checkpoint:
        checkpoint.remove()
    return RunSummary(
        request.output, contacts_path_for(request.output), enumeration.total, enumeration.counts, elapsed, resumed
    )
