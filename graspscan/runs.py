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
from .combinations import FINGERS
from .contacts import Contacts, read_contacts
from .errors import InvalidInputError
from .mesh import load_mesh, mesh_sha256
from .output import GraspFileWriter, contacts_path_for
from .pipeline import Counts, GraspEnumeration
from .sampling import sample_contacts
from .validation import check_mu


@dataclass(frozen=True)
class EnumerateRequest:
    """Everything ``graspscan enumerate`` was asked to do.

    Exactly one of ``mesh_path`` (sample ``n`` contacts) or ``contacts_path``
    (read them) supplies the contacts; with both, the contacts come from the
    file and the mesh is only recorded in the metadata.
    """

    output: Path
    mu: float
    mesh_path: Path | None = None
    contacts_path: Path | None = None
    n: int = 100
    seed: int = 0
    sampler: str = "facet"
    normals: str = "face"
    workers: int | None = None
    chunk_size: int | None = None
    use_filter: bool = True


@dataclass(frozen=True)
class RunSummary:
    output: Path
    contacts_output: Path
    total: int
    counts: Counts
    elapsed_s: float

    @property
    def grasps_per_second(self) -> float:
        return self.total / self.elapsed_s if self.elapsed_s > 0 else math.inf


def default_output_path(source: Path) -> Path:
    """The mesh's (or contacts file's) stem + ``.parquet`` in the current folder."""
    stem = source.name.split(".")[0] or source.stem
    return Path.cwd() / f"{stem}.parquet"


def request_contacts(request: EnumerateRequest) -> Contacts:
    """The contacts of a request: read from its file or sampled on its mesh."""
    if request.contacts_path is not None:
        return read_contacts(request.contacts_path)
    if request.mesh_path is None:
        raise InvalidInputError("give a mesh to sample contacts on, or --contacts FILE")
    if request.n < FINGERS:
        raise InvalidInputError(f"n must be at least 4 for four-finger grasps, got {request.n}")
    mesh = load_mesh(request.mesh_path)
    return sample_contacts(mesh, request.n, rng=request.seed, sampler=request.sampler, normals=request.normals)


def run_metadata(request: EnumerateRequest, contacts: Contacts, counts: Counts, elapsed_s: float) -> dict:
    """design.md's ``graspscan`` metadata of a finished run."""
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
    }


def run_enumerate(
    request: EnumerateRequest,
    on_start: Callable[[int], None] | None = None,
    on_chunk: Callable[[Counts], None] | None = None,
) -> RunSummary:
    """Enumerate every grasp of the request's contacts and write the Parquet files.

    ``on_start(total)`` is called once the grasp count is known and
    ``on_chunk(counts)`` after every chunk (for a progress bar). On any
    exception, KeyboardInterrupt included, the workers are stopped and
    nothing appears at the output path.
    """
    started = time.perf_counter()
    check_mu(request.mu)
    contacts = request_contacts(request)
    enumeration = GraspEnumeration(
        contacts, request.mu, workers=request.workers, use_filter=request.use_filter, chunk_size=request.chunk_size
    )
    with GraspFileWriter(request.output, enumeration.schema) as writer:
        if on_start:
            on_start(enumeration.total)
        batches = iter(enumeration)
        try:
            for batch in batches:
                writer.write(batch)
                if on_chunk:
                    on_chunk(enumeration.counts)
        finally:
            batches.close()  # stops the pool now, not when garbage-collected
        elapsed = time.perf_counter() - started
        writer.finish(run_metadata(request, contacts, enumeration.counts, elapsed), contacts)
    return RunSummary(request.output, contacts_path_for(request.output), enumeration.total, enumeration.counts, elapsed)
