"""Whole runs behind the CLI commands: contacts in, Parquet out, metadata.

The CLI gathers a command's options into an ``EnumerateRequest`` and calls
``run_enumerate`` (``run_sample`` for ``graspscan sample``); every rule a
command follows beyond parsing and printing lives here and in ``options``,
so planners and scripts get the same behaviour as the shell.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from .checkpoint import Checkpoint, checkpoint_path_for, contacts_sha256, file_sha256
from ..ranks import grasp_count
from ..contacts import Contacts
from ..io.contacts_file import read_contacts, write_contacts_parquet, write_contacts_text
from .enumeration import GraspEnumeration, RunEstimate
from ..errors import (
    CheckpointError,
    GraspscanError,
    InvalidInputError,
    OptionConflictError,
    OptionNotApplicableError,
    OutputInUseError,
    SamplingAdvice,
)
from ..surface.mesh import mesh_sha256
from ..surface.extents import bounding_extents, check_length_fits
from ..io.lock import OutputLock, lock_path_for
from ..io.paths import (
    check_not_a_contacts_file, check_output_path, check_outputs_are_not_inputs, check_pair_names_fit, contacts_path_for,
)
from ..io.schema import record_batch
from ..io.writer import GraspFileWriter, check_not_a_runs_file
from .chunk import Counts
from .options import CheckpointOptions, ExactOptions, ExecutionOptions, RowOptions, SamplingOptions
from .sampling_notes import fingertip_exact, report_metadata as _report_metadata, sampling_notes
from ..validation import check_extension, check_mu, check_scale, friction_angle_deg, parse_length

#: A run of more grasps than this starts only when confirmed (``yes``, the
#: CLI's ``--yes``): C(1000, 4) ~ 4e10 takes days on two cores, 1e12 months.
LARGE_RUN_GRASPS = 10**12


@dataclass(frozen=True)
class EnumerateRequest:
    """Everything ``graspscan enumerate`` was asked to do, in the command's terms.

    ``None`` means "not given" (the default applies); the option objects
    ``sampling``, ``exact``, ``rows``, ``execution`` and ``checkpointing``
    are the request with its defaults filled in, and are what the run uses.
    The request checks itself on construction: which options go together
    (``OptionConflictError``) and each option object's values.

    Exactly one of ``mesh_path`` (sample ``n`` contacts) or ``contacts_path``
    (read them) supplies the contacts; with both, the contacts come from the
    file and the mesh is only recorded in the metadata. The sampling options
    (``n``, ``seed``, ``sampler``, ``normals``, ``neighbors``,
    ``min_planarity``, ``edge_clearance``, ``edge_angle``,
    ``approach_length``) are refused beside a contacts file, except ``seed``
    for a labelled run (it also draws the sample of rejected grasps).
    ``output`` None is ``default_output_path``. ``scale`` (``--scale S``)
    multiplies the coordinates of the mesh, cloud or contacts file before
    anything else (None: 1); every length option is then in the scaled units.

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

    ``labelled`` (``--all-grasps`` = 1, ``--sample-rejected F`` = F,
    ``RowOptions.labelled_fraction``) writes labelled grasps instead of the
    force-closure ones: every grasp the exact test decided and the fraction
    F of the filter's rejections drawn with ``seed`` (``chunk.sampled``),
    each with its reason and verdict.
    """

    output: Path | None
    mu: float
    mesh_path: Path | None = None
    contacts_path: Path | None = None
    n: int | None = None
    seed: int | None = None
    sampler: str | None = None  # None: "auto" for a mesh (facet or area by the facets' areas), "fps" for a point cloud
    normals: str | None = None  # None: "face"; a cloud: "face" (given if any, else estimated), "given", "estimate"
    neighbors: int | None = None  # a point cloud's PCA neighbourhood K (None: chosen)
    min_planarity: float | None = None  # a point cloud's contact candidates (None: the default)
    workers: int | None = None
    chunk_size: int | None = None
    use_filter: bool = True
    scheduler: str | None = None
    checkpoint: bool = True
    checkpoint_interval_s: float | None = None
    resume: bool = False
    margin: bool = True
    certificates: bool = False
    exact_method: str = "auto"
    ranks: tuple[int | None, int | None] | None = None
    yes: bool = False
    labelled: float | None = None
    object_name: str | None = None  # a dataset's name for the object, recorded in the metadata as object_name
    scale: float | None = None  # --scale: the object's coordinates times this, before anything else (None: 1)

    # the fingertip radius (None: no fingertips), a length: the object's units, or "D%" of its size
    finger_radius: str | float | None = None
    edge_clearance: str | None = None  # a length
    edge_angle: float | None = None  # degrees (None: constants.DEFAULT_EDGE_ANGLE_DEG)
    approach_length: str | None = None  # a length
    critical_friction: bool = False  # each force-closure row's mu_min (``exact.critical``)

    def __post_init__(self):
        if self.mesh_path is None and self.contacts_path is None:
            raise OptionConflictError("give a MESH or --contacts FILE")
        if self.contacts_path is not None:
            sampling = [
                name
                for name, value in (
                    ("-n", self.n), ("--seed", self.seed if self.labelled is None else None), ("--sampler", self.sampler),
                    ("--normals", self.normals), ("--neighbors", self.neighbors), ("--min-planarity", self.min_planarity),
                    ("--edge-clearance", self.edge_clearance), ("--edge-angle", self.edge_angle),
                    ("--approach-length", self.approach_length),
                )
                if value is not None
            ]
            if sampling:
                raise OptionNotApplicableError(
                    f"{', '.join(sampling)} only apply to sampling on a MESH; --contacts {self.contacts_path} gives the contacts"
                )
        self.execution, self.checkpointing, self.rows, self.exact, self.scale_factor  # noqa: B018 - each checks its values
        if self.contacts_path is None:
            self.sampling.for_grasps()
        check_mu(self.mu)
        if self.output is None:
            source, from_file = (self.mesh_path, False) if self.contacts_path is None else (self.contacts_path, True)
            object.__setattr__(self, "output", default_output_path(source, contacts_file=from_file))

    @property
    def sampling(self) -> SamplingOptions:
        """How the contacts are sampled on ``mesh_path`` (defaults filled in)."""
        return SamplingOptions.given(
            self.n, self.seed, self.sampler, self.normals, self.neighbors, self.min_planarity,
            self.edge_clearance, self.edge_angle, self.finger_radius, self.approach_length,
        )

    @property
    def exact(self) -> ExactOptions:
        """How the exact stage runs and which rows the chunks return."""
        return ExactOptions(
            margin=self.margin, certificates=self.certificates, method=self.exact_method,
            labelled=self.labelled, label_seed=self.sampling.seed, critical_friction=self.critical_friction,
            finger_radius=fixed_radius(self.finger_radius, self.from_file),
        )

    @property
    def rows(self) -> RowOptions:
        """The ranks the run covers and whether it writes labelled rows."""
        return RowOptions(ranks=self.ranks, labelled=self.labelled)

    @property
    def execution(self) -> ExecutionOptions:
        """Local workers or a Dask scheduler, and the chunk size."""
        return ExecutionOptions(workers=self.workers, scheduler=self.scheduler, chunk_size=self.chunk_size)

    @property
    def checkpointing(self) -> CheckpointOptions:
        """Whether the run keeps a checkpoint, how often it writes it, whether it resumes."""
        return CheckpointOptions(enabled=self.checkpoint, resume=self.resume, interval_s=self.checkpoint_interval_s)

    @property
    def scale_factor(self) -> float:
        """``scale`` checked, 1 when not given."""
        return check_scale(self.scale)

    @property
    def from_file(self) -> bool:
        """The contacts are read from ``contacts_path``, not sampled."""
        return self.contacts_path is not None


def fixed_radius(finger_radius, from_file: bool) -> float | None:
    """The fingertip radius in object units when it is known before sampling (not a ``D%``), else None.

    A ``D%`` radius is resolved once the object's size is known
    (``sampling_notes.fingertip_exact``); contacts read from a file have no
    object to take a size from, so theirs must be in their own units.
    """
    radius = parse_length(finger_radius, "--finger-radius", positive=True)
    if radius is None or not radius.percent:
        return None if radius is None else radius.value
    if from_file:
        raise OptionNotApplicableError(
            f"--finger-radius {radius} is a share of the object's size; with --contacts give it in the contacts' units"
        )
    return None


def check_quality_after(request: EnumerateRequest) -> None:
    """Refuse a request whose grasps cannot then be rated (``enumerate --quality``).

    Raises
    ------
    OptionConflictError
        Labelled rows (the rating takes force-closure grasps), or no margins
        (it picks grasps by margin).
    """
    if request.labelled is not None:
        raise OptionConflictError("--quality rates force-closure grasps; run graspscan quality on a labelled file instead")
    if not request.margin:
        raise OptionConflictError("--quality picks grasps by margin; drop --no-margin (or run graspscan quality on the file)")


def resume_hint(request: EnumerateRequest | None, error: BaseException | None = None) -> str:
    """How to continue a run that stopped (``error``, None for an interrupt) with finished chunks in its checkpoint.

    '' if there are none, or if the run stopped because it may not resume
    (``CheckpointError``) or may not start (``OutputInUseError``).
    """
    if isinstance(error, (CheckpointError, OutputInUseError)):
        return ""
    if request is None or not request.checkpoint or not Path(request.output).name:
        return ""
    if not any(checkpoint_path_for(request.output).glob("chunks-*")):
        return ""
    return f"; finished chunks kept in {checkpoint_path_for(request.output)}: the same command with --resume continues"


def out_of_memory_error(request: EnumerateRequest | None) -> GraspscanError:
    """The one line for a run that ran out of memory: the size of the run when it sampled its contacts."""
    n = None if request is None or request.from_file else request.sampling.n
    size = f" (n = {n:,} contacts, C(n, 4) = {math.comb(n, 4):,} grasps)" if n is not None and n >= 4 else ""
    return GraspscanError(f"out of memory{size}; nothing was written")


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
    """Refuse, before any work, outputs that are inputs, a grasps file over a contacts file, a name not .parquet.

    The outputs are the grasps file, its contacts file, its checkpoint folder
    and its lock file; the inputs are the mesh and the contacts file.

    Raises
    ------
    OutputError
        One line naming the output and the input it would destroy, or an
        output name longer than a file name may be.
    InvalidInputError
        The output's name does not end in .parquet.
    """
    output = check_output_path(request.output)
    check_pair_names_fit(output)
    outputs = {
        "grasps file": output,
        "contacts output": contacts_path_for(output),
        "checkpoint": checkpoint_path_for(output) if request.checkpoint else None,
        "lock file": lock_path_for(output),
    }
    check_outputs_are_not_inputs(outputs, {"mesh": request.mesh_path, "contacts file": request.contacts_path})
    check_not_a_contacts_file(output)
    check_extension(output, "-o", "Parquet", (".parquet",))


def request_contacts(request: EnumerateRequest) -> Contacts:
    """The contacts of a request: read from its file or sampled on its mesh or point cloud."""
    return request_object_contacts(request)[0]


def request_object_contacts(request: EnumerateRequest) -> tuple[Contacts, dict]:
    """The contacts of a request, and what the metadata records about its object.

    The dict holds the ``scale`` the coordinates were multiplied by and,
    for a contacts file, ``contacts_extents`` (their bounding box's sides,
    scaled); else ``object`` ("mesh" or "cloud"), its ``object_extents`` and
    the sampler used; for a cloud also where its normals came from ("given"
    or "estimated"), K and the planarity threshold.

    Raises
    ------
    InvalidInputError
        A fingertip radius of at least half the contacts' largest extent (as
        ``surface.objects.check_length_fits`` refuses it on an object).
    """
    scale = request.scale_factor
    if request.contacts_path is None:
        return sample_contacts_on(request.mesh_path, request.sampling, scale)
    read = read_contacts(request.contacts_path)
    contacts = read if scale == 1.0 else Contacts(read.points * scale, read.normals, read.faces, read.point_ids)
    extents = bounding_extents(contacts.points)
    radius = request.exact.finger_radius
    if radius is not None:
        check_length_fits("--finger-radius", request.finger_radius, radius, extents, "contacts")
    return contacts, {"scale": scale, "contacts_extents": [float(side) for side in extents]}


def sample_contacts_on(path: Path, sampling: SamplingOptions, scale: float = 1.0) -> tuple[Contacts, dict]:
    """Contacts sampled on the mesh or cloud at ``path`` (its coordinates times ``scale``), and what the metadata records.

    On a mesh, the facet sampler's advice (``SamplingAdvice``) is issued when
    the facet sampler was asked for by name and the facets' areas differ
    widely (``--sampler auto``, the default, takes the area sampler then).
    The sampler recorded is the one used, never "auto"; ``sampling_notes``
    turns the dict into the lines a run prints.
    """
    from ..surface.objects import SamplingReport, is_cloud  # trimesh and scipy: only for a run that samples
    from ..surface.sampling import facet_sampler_advice

    report = SamplingReport()
    obj, contacts = _sampled(path, sampling, report, scale)
    if not is_cloud(obj):
        advice = facet_sampler_advice(obj) if sampling.sampler == "facet" else None
        if advice:
            warnings.warn(f"{path.name}: {advice}", SamplingAdvice, stacklevel=3)
        return contacts, {"object": "mesh", "scale": scale, "sampler": report.sampler, **_report_metadata(report)}
    return contacts, {
        "object": "cloud",
        "scale": scale,
        "sampler": report.sampler,
        "normals": obj.normals_source,
        "neighbors": obj.neighbors,
        "min_planarity": report.min_planarity,
        "cloud_points": len(obj),
        "cloud_candidates": report.candidates,
        **_report_metadata(report),
    }


def _sampled(path: Path, sampling: SamplingOptions, report: SamplingReport | None = None, scale: float = 1.0):
    """The object at ``path`` (times ``scale``) and its contacts (``report``: what the sampling chose and refused)."""
    from ..surface.objects import is_cloud, load_object, sample_object  # trimesh and scipy: only for a run that samples

    obj = load_object(path, sampling.normals, sampling.neighbors, scale)
    sampler = sampling.sampler if is_cloud(obj) else sampling.mesh_sampler
    contacts = sample_object(
        obj, sampling.n, rng=sampling.seed, sampler=sampler, normals=sampling.normals,
        min_planarity=sampling.min_planarity, edge_clearance=sampling.edge_clearance, edge_angle=sampling.edge_angle,
        finger_radius=sampling.finger_radius, approach_length=sampling.approach_length, report=report,
    )
    return obj, contacts


def run_sample(
    mesh: Path, output: Path, sampling: SamplingOptions, on_sampled: Callable[[list[str]], None] | None = None,
    scale: float | None = None,
) -> Contacts:
    """``graspscan sample``: contacts sampled on a mesh or point cloud (times ``scale``), written to ``output``.

    A ``.txt`` name is written as text lines ``x y z nx ny nz``, any other
    as a contacts Parquet whose metadata records the mesh and the sampling.
    ``on_sampled(lines)`` gets ``sampling_notes``'s lines once the contacts
    are drawn.

    Raises
    ------
    OutputError
        ``output`` is the mesh, a run's grasps file or the contacts file a
        run's grasps file records (``check_not_a_runs_file``), or another
        process is writing it (``OutputLock``).
    InvalidInputError
        ``output`` ends neither in .parquet nor in .txt.
    """
    check_output_path(output)
    check_outputs_are_not_inputs({"contacts output": output}, {"mesh": mesh})
    check_extension(output, "-o", "a contacts Parquet or text file", (".parquet", ".txt"))
    check_not_a_runs_file(output)
    with OutputLock(output):
        contacts, sampled = sample_contacts_on(mesh, sampling, check_scale(scale))
        made = {
            "version": __version__, "mesh": str(mesh.resolve()), "mesh_sha256": mesh_sha256(mesh), "n": sampling.n,
            "seed": sampling.seed, "sampler": sampling.sampler, "normals": sampling.normals,
        }
        made.update(sampled)
        if on_sampled:
            on_sampled(sampling_notes(sampled))
        if output.suffix.lower() == ".txt":
            write_contacts_text(contacts, output)
        else:
            write_contacts_parquet(contacts, output, metadata=made)
    return contacts


def request_ranks(request: EnumerateRequest, contacts: Contacts) -> range | None:
    """The request's rank range [A, B) with open ends filled in (None: all grasps)."""
    return request.rows.rank_range(grasp_count(len(contacts)))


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
    from_file, sampling, exact = request.from_file, request.sampling, request.exact
    return {
        "graspscan_version": __version__,
        "mu": request.mu,
        "n": len(contacts),
        "seed": None if from_file else sampling.seed,
        "sampler": None if from_file else sampling.sampler,
        "normals": None if from_file else sampling.normals,
        "filter": request.use_filter,
        "margin": exact.margin,
        "certificates": exact.certificates,
        "exact": exact.method,  # the methods agree to 1e-7, not to the bit: a resumed file keeps one
        "chunk_size": enumeration.chunk_size,
        "grasps": enumeration.total,
        "ranks": list(enumeration.rank_range) if request.ranks is not None else None,
        "mesh_sha256": None if from_file else mesh_sha256(request.mesh_path),
        "contacts_file_sha256": file_sha256(request.contacts_path) if from_file else None,
        "contacts_sha256": contacts_sha256(contacts),
        "scale": request.scale_factor,
        **_labels(exact),
        "finger_radius": enumeration.exact.finger_radius,  # in the object's units, a D% resolved
        **({} if from_file else sampling.reach_parameters),
        **_critical(exact),
    }


def _critical(exact: ExactOptions) -> dict:
    """The critical-friction part of a run's metadata and checkpoint parameters (the bracket's width when on)."""
    from ..constants import CRITICAL_FRICTION_FLOOR, CRITICAL_FRICTION_WIDTH

    if not exact.critical_friction:
        return {"critical_friction": False}
    return {
        "critical_friction": True, "critical_friction_width": CRITICAL_FRICTION_WIDTH,
        "critical_friction_floor": CRITICAL_FRICTION_FLOOR,
    }


def _labels(exact: ExactOptions) -> dict:
    """The labelled-rows part of a run's metadata and checkpoint parameters."""
    return {"labelled": exact.labelled, "label_seed": exact.label_seed if exact.labelled is not None else None}


def run_metadata(
    request: EnumerateRequest, contacts: Contacts, counts: Counts, elapsed_s: float, resumed: int = 0
) -> dict:
    """design.md's ``graspscan`` metadata of a finished run (``resumed_grasps``: taken from a checkpoint).

    ``ranks`` is [A, B] for a run of the grasps of ranks [A, B) only, else None.
    """
    mesh, sampling, exact = request.mesh_path, request.sampling, request.exact
    ranks = request_ranks(request, contacts)
    return {
        "version": __version__,
        "mesh": str(mesh.resolve()) if mesh else None,
        "mesh_sha256": mesh_sha256(mesh) if mesh else None,
        "contacts_file": str(request.contacts_path.resolve()) if request.contacts_path else None,
        "mu": request.mu,
        "friction_angle_deg": friction_angle_deg(request.mu),
        "n": len(contacts),
        "seed": None if request.from_file else sampling.seed,
        "sampler": None if request.from_file else sampling.sampler,
        "normals": None if request.from_file else sampling.normals,
        "filter": request.use_filter,
        "margin": exact.margin,
        "certificates": exact.certificates,
        "exact": exact.method,
        "ranks": [ranks.start, ranks.stop] if ranks else None,
        "counts": counts.as_dict(),
        "elapsed_s": round(elapsed_s, 3),
        "resumed_grasps": resumed,
        **_labels(exact),
        "finger_radius": exact.finger_radius,
        **_critical(exact),
    }


def run_enumerate(
    request: EnumerateRequest,
    on_start: Callable[[int], None] | None = None,
    on_chunk: Callable[[Counts], None] | None = None,
    on_resume: Callable[[Counts], None] | None = None,
    on_estimate: Callable[[RunEstimate], None] | None = None,
    on_sampled: Callable[[list[str]], None] | None = None,
) -> RunSummary:
    """Enumerate every grasp of the request's contacts and write the Parquet files.

    ``on_estimate(estimate)`` is called before the first chunk with the
    grasps still to evaluate and the run's time (its start-up so far, and
    the grasps at the rate of a timed sample on the run's own pool,
    ``GraspEnumeration.estimate``, taken only when asked for or to say how
    long a refused large run would take). ``on_start(total)`` is called
    once the grasp count is known, ``on_resume(counts)`` once the chunks of a checkpoint are in (only when
    resuming), and ``on_chunk(counts)`` after every chunk (for a progress
    bar), ``on_sampled(lines)`` once with ``sampling_notes``'s lines about the
    sampling (the sampler auto chose, a cloud's normals, candidates rejected)
    when the run passed its checks and starts. On any exception, KeyboardInterrupt included, the workers are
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
    check_request_paths(request)
    with OutputLock(request.output):  # one writer per output: a second run is refused, naming this one's pid
        return _run_locked(request, started, on_start, on_chunk, on_resume, on_estimate, on_sampled)


def _run_locked(request, started, on_start, on_chunk, on_resume, on_estimate, on_sampled=None) -> RunSummary:
    """``run_enumerate`` once its output is locked."""
    contacts, object_info = request_object_contacts(request)
    enumeration = GraspEnumeration(
        contacts, request.mu, use_filter=request.use_filter, ranks=request_ranks(request, contacts),
        exact=fingertip_exact(request.exact, object_info), execution=request.execution,
    )
    try:
        return _enumerate_locked(request, started, contacts, object_info, enumeration, on_start, on_chunk, on_resume,
                                 on_estimate, on_sampled)
    finally:
        enumeration.close()  # the pool the estimate started, if no chunk ever took it


def _enumerate_locked(request, started, contacts, object_info, enumeration, on_start, on_chunk, on_resume, on_estimate,
                      on_sampled) -> RunSummary:
    """``_run_locked`` once its contacts are drawn and its enumeration planned."""
    large = enumeration.total > LARGE_RUN_GRASPS and not request.yes
    estimate = enumeration.estimate() if on_estimate or large else None
    check_run_size(enumeration, request.yes, estimate)
    checkpoint = None
    checkpointing = request.checkpointing
    if checkpointing.enabled:
        checkpoint = Checkpoint.start(
            checkpoint_path_for(request.output),
            checkpoint_parameters(request, contacts, enumeration),
            enumeration.schema,
            resume=checkpointing.resume,
            **({} if checkpointing.interval_s is None else {"interval_s": checkpointing.interval_s}),
        )
    try:
        temporary_folder = checkpoint.folder if checkpoint else None
        writer = GraspFileWriter(request.output, enumeration.schema, temporary_folder=temporary_folder)
    except BaseException:
        if checkpoint:
            checkpoint.close()  # nothing finished yet: the folder goes
        raise
    with writer:
        if on_sampled and object_info:
            on_sampled(sampling_notes(object_info))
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
            on_estimate(estimate.for_grasps(enumeration.total - resumed, time.perf_counter() - started))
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
        named = {} if request.object_name is None else {"object_name": request.object_name}
        writer.finish({**run_metadata(request, contacts, enumeration.counts, elapsed, resumed), **object_info, **named}, contacts)
    if checkpoint:
        checkpoint.remove()
    return RunSummary(
        request.output, contacts_path_for(request.output), enumeration.total, enumeration.counts, elapsed, resumed
    )
