"""Whole runs behind the CLI commands: contacts in, Parquet out, metadata.

The CLI parses options into an ``EnumerateRequest`` and calls
``run_enumerate``; everything a command does beyond parsing and printing
lives here, so planners and scripts get the same behaviour as the shell.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from .checkpoint import DEFAULT_CHECKPOINT_INTERVAL_S, Checkpoint, checkpoint_path_for, contacts_sha256, file_sha256
from ..ranks import FINGERS, grasp_count
from ..contacts import Contacts
from ..io.contacts_file import read_contacts
from .enumeration import GraspEnumeration, RunEstimate
from ..errors import InvalidInputError
from ..surface.mesh import mesh_sha256
from ..surface.objects import is_cloud, load_object, sample_object
from ..io.lock import OutputLock, lock_path_for
from ..io.paths import check_not_a_contacts_file, check_output_path, check_outputs_are_not_inputs, contacts_path_for
from ..io.schema import record_batch
from ..io.writer import GraspFileWriter
from .chunk import Counts, ExactOptions
from ..surface.sampling import SamplingAdvice, facet_sampler_advice
from ..validation import check_mu

#: A run of more grasps than this starts only when confirmed (``yes``, the
#: CLI's ``--yes``): C(1000, 4) ~ 4e10 takes days on two cores, 1e12 months.
LARGE_RUN_GRASPS = 10**12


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

    ``margin`` False writes verdicts only (no margin column);
    ``certificates`` adds each row's proof (a ``forces`` column);
    ``exact_method`` is ``exact.decide``'s method.

    ``ranks`` = (A, B) evaluates only the grasps of lexicographic ranks
    [A, B) (None for an open end: 0 or C(n, 4)). A run of more than
    ``LARGE_RUN_GRASPS`` grasps needs ``yes``.

    ``labelled`` (``--all-grasps`` = 1, ``--sample-rejected F`` = F) writes
    labelled grasps instead of the force-closure ones: every grasp the exact
    test decided and the fraction F of the filter's rejections drawn with
    ``seed`` (``pipeline.sampled``), each with its reason and verdict.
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
    margin: bool = True
    certificates: bool = False
    exact_method: str = "auto"
    ranks: tuple[int | None, int | None] | None = None
    yes: bool = False
    labelled: float | None = None

    neighbors: int | None = None  # a point cloud's PCA neighbourhood K (None: chosen)
    min_planarity: float | None = None  # a point cloud's contact candidates (None: the default)

    @property
    def exact_options(self) -> ExactOptions:
        return ExactOptions(
            margin=self.margin,
            certificates=self.certificates,
            method=self.exact_method,
            labelled=self.labelled,
            label_seed=self.seed,
        )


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


def default_output_path(source: Path, *, contacts_file: bool = False) -> Path:
    """Where a run writes when no output is given, in the current folder.

    A mesh's full stem + ``.parquet`` (``part.v1.stl`` -> ``part.v1.parquet``).
    For a contacts file, its stem + ``.grasps.parquet``: never the file read
    nor, for ``X.contacts.parquet``, the pair whose contacts it is
    (``contacts.parquet`` -> ``contacts.grasps.parquet`` and
    ``contacts.grasps.contacts.parquet``).
    """
    stem = Path(source).stem
    return Path.cwd() / (f"{stem}.grasps.parquet" if contacts_file else f"{stem}.parquet")


def check_request_paths(request: EnumerateRequest) -> None:
    """Refuse, before any work, outputs that are inputs, and a grasps file over a contacts file.

    The outputs are the grasps file, its contacts file, its checkpoint folder
    and its lock file; the inputs are the mesh and the contacts file.

    Raises
    ------
    OutputError
        One line naming the output and the input it would destroy.
    """
    output = check_output_path(request.output)
    outputs = {
        "grasps file": output,
        "contacts output": contacts_path_for(output),
        "checkpoint": checkpoint_path_for(output) if request.checkpoint else None,
        "lock file": lock_path_for(output),
    }
    check_outputs_are_not_inputs(outputs, {"mesh": request.mesh_path, "contacts file": request.contacts_path})
    check_not_a_contacts_file(output)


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
        advice = facet_sampler_advice(obj) if (request.sampler or "facet") == "facet" else None
        if advice:
            warnings.warn(f"{request.mesh_path.name}: {advice}", SamplingAdvice, stacklevel=2)
        return contacts, {"object": "mesh", "sampler": request.sampler or "facet"}
    from ..surface.cloud.sampling import default_min_planarity

    return contacts, {
        "object": "cloud",
        "sampler": request.sampler or "fps",
        "normals": obj.normals_source,
        "neighbors": obj.neighbors,
        "min_planarity": default_min_planarity(obj) if request.min_planarity is None else request.min_planarity,
        "cloud_points": len(obj),
    }


def request_ranks(request: EnumerateRequest, contacts: Contacts) -> range | None:
    """The request's rank range [A, B) with open ends filled in (None: all grasps)."""
    if request.ranks is None:
        return None
    start, stop = request.ranks
    return range(0 if start is None else start, grasp_count(len(contacts)) if stop is None else stop)


def check_run_size(enumeration: GraspEnumeration, yes: bool, estimate: RunEstimate | None) -> None:
    """Refuse, in one line, a run of more than ``LARGE_RUN_GRASPS`` grasps that was not confirmed."""
    if enumeration.total <= LARGE_RUN_GRASPS or yes:
        return
    what = estimate.describe() if estimate else f"{enumeration.total:.1e} grasps"
    limit = f"{LARGE_RUN_GRASPS:.0e}".replace("e+", "e")
    raise InvalidInputError(f"{what}: more than {limit} grasps, so give --yes to start it (or --ranks A:B for a part)")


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
        "margin": request.margin,
        "certificates": request.certificates,
        "exact": request.exact_method,  # the methods agree to 1e-7, not to the bit: a resumed file keeps one
        "chunk_size": enumeration.chunk_size,
        "grasps": enumeration.total,
        "ranks": list(enumeration.rank_range) if request.ranks is not None else None,
        "mesh_sha256": None if from_file else mesh_sha256(request.mesh_path),
        "contacts_file_sha256": file_sha256(request.contacts_path) if from_file else None,
        "contacts_sha256": contacts_sha256(contacts),
        "labelled": request.labelled,
        "label_seed": request.seed if request.labelled is not None else None,
    }


def run_metadata(
    request: EnumerateRequest, contacts: Contacts, counts: Counts, elapsed_s: float, resumed: int = 0
) -> dict:
    """design.md's ``graspscan`` metadata of a finished run (``resumed_grasps``: taken from a checkpoint).

    ``ranks`` is [A, B] for a run of the grasps of ranks [A, B) only, else None.
    """
    mesh = request.mesh_path
    ranks = request_ranks(request, contacts)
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
        "margin": request.margin,
        "certificates": request.certificates,
        "exact": request.exact_method,
        "ranks": [ranks.start, ranks.stop] if ranks else None,
        "counts": counts.as_dict(),
        "elapsed_s": round(elapsed_s, 3),
        "resumed_grasps": resumed,
        "labelled": request.labelled,
        "label_seed": request.seed if request.labelled is not None else None,
    }


def run_enumerate(
    request: EnumerateRequest,
    on_start: Callable[[int], None] | None = None,
    on_chunk: Callable[[Counts], None] | None = None,
    on_resume: Callable[[Counts], None] | None = None,
    on_estimate: Callable[[RunEstimate], None] | None = None,
) -> RunSummary:
    """Enumerate every grasp of the request's contacts and write the Parquet files.

    ``on_estimate(estimate)`` is called before the first chunk with the
    grasps still to evaluate and their time from a short timed sample
    (``GraspEnumeration.estimate``, taken only when asked for or to say how
    long a refused large run would take). ``on_start(total)`` is called
    once the grasp count is known, ``on_resume(counts)`` once the chunks of a checkpoint are in (only when
    resuming), and ``on_chunk(counts)`` after every chunk (for a progress
    bar). On any exception, KeyboardInterrupt included, the workers are
    stopped, the finished chunks stay in the checkpoint, and nothing appears
    at the output path.

    Raises
    ------
    CheckpointError
        ``request.resume`` and the checkpoint is of a run with other
        parameters.
    InvalidInputError
        More than ``LARGE_RUN_GRASPS`` grasps without ``request.yes``
        (refused before any checkpoint or output is touched).
    OutputError
        An output is an input (``check_request_paths``), or another run
        holds the output's lock (``OutputLock``).
    """
    started = time.perf_counter()
    check_mu(request.mu)
    check_request_paths(request)
    with OutputLock(request.output):  # one writer per output: a second run is refused, naming this one's pid
        return _run_locked(request, started, on_start, on_chunk, on_resume, on_estimate)


def _run_locked(request, started, on_start, on_chunk, on_resume, on_estimate) -> RunSummary:
    """``run_enumerate`` once its output is locked."""
    contacts, object_info = request_object_contacts(request)
    enumeration = GraspEnumeration(
        contacts,
        request.mu,
        workers=request.workers,
        use_filter=request.use_filter,
        chunk_size=request.chunk_size,
        ranks=request_ranks(request, contacts),
        scheduler=request.scheduler,
        exact=request.exact_options,
    )
    large = enumeration.total > LARGE_RUN_GRASPS and not request.yes
    estimate = enumeration.estimate() if on_estimate or large else None
    check_run_size(enumeration, request.yes, estimate)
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
        if on_estimate:
            on_estimate(estimate.for_grasps(enumeration.total - resumed))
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
