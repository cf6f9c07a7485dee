"""A run's record, one frozen part per concern, each checking its own values once where it is made.

``ObjectSource``: the object and its contacts (a mesh or cloud sampled by
``SamplingOptions``, or a contacts file), their scale and a dataset's name
for it. ``Friction``: mu. ``WorkOptions``: what the chunk worker computes
(the filter, margins, proofs, critical friction, the exact stage's method).
``RowOptions``: the rows kept (a part of the ranks; labelled rows and their
sample). ``ExecutionOptions``: where and in what pieces the chunks run.
``OutputOptions``: where the run writes, its checkpoint, and whether the
grasps are then rated. ``RunRecord`` holds one of each and checks the rules
between parts.

Each field says once how a file records it (``recorded``): its key in the
grasps file's metadata and in the run's identity (what a resumed run and a
dataset's objects must agree on), and the JSON types of its value;
``encoding`` derives the metadata, its schema, the identity and the way back
from those declarations, so a new option is one field here.

``None`` means "not given" where a default is chosen late (the sampler, the
workers, a cloud's K); every other default is filled in here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from ..constants import CRITICAL_FRICTION_FLOOR, CRITICAL_FRICTION_WIDTH, DEFAULT_MU
from ..errors import InvalidInputError, OptionConflictError
from ..ranks import FINGERS
from ..constants import MAX_SPAN_TIMES_SIZE
from ..validation import Length, check_mu, check_not_both, check_scale, friction_angle_deg
from .fields import (  # noqa: F401 - this module's interface
    BOOLEAN, INTEGER, LIST, NONE, NUMBER, TEXT, Recorded, flag_of, recorded, unrecorded,
)
from .lengths import FingertipLimits, LengthRule, fingertip_limits, parse_lengths

#: The exact stage's methods (``exact.decide``): the compiled one with Clarabel for what it leaves, or Clarabel alone.
EXACT_METHODS = ("auto", "clarabel")

#: Grasps per chunk unless told otherwise: large enough for the compiled filter to run at full speed,
#: small enough that a chunk's arrays stay tens of megabytes.
DEFAULT_CHUNK_SIZE = 50_000

#: Contacts sampled on a mesh or cloud unless told otherwise.
DEFAULT_CONTACTS = 100

#: Seed of the contact sampling (and of a labelled run's sample) unless told otherwise.
DEFAULT_SEED = 0

#: Normals of a mesh's contacts unless told otherwise (a cloud: its file's when it has them, else estimated).
DEFAULT_NORMALS = "face"

@dataclass(frozen=True)
class SamplingOptions:
    """How contacts are sampled on a mesh or a point cloud (``surface.objects.sample_object``).

    n : int
        Contacts to sample (at least 4 to enumerate grasps: ``for_grasps``).
    seed : int
        The sampling's random seed.
    sampler : str or None
        None: "auto" for a mesh (facet or area by the spread of the facets' areas), "fps" for a point cloud.
    normals : str
        A mesh: "face" or "smooth"; a cloud: "face" (its file's normals if
        any, else estimated), "estimate" or "given".
    neighbors : int or None
        A point cloud's PCA neighbourhood K (None: chosen).
    min_planarity : float or None
        A point cloud's threshold for contact candidates (None: the default).
    edge_clearance, finger_radius, approach_length, max_span, min_spacing : validation.Length or None
        Lengths in object units or % of its size (text ``D`` / ``D%`` is
        parsed; each field's ``lengths.LengthRule`` says how it is checked
        against the object and what the chunk worker skips by it,
        ``fingertip_limits``): no contact within ``edge_clearance`` of a
        sharp edge (faces
        meeting at more than ``edge_angle`` degrees; meshes only); only
        contacts a fingertip of radius ``finger_radius`` reaches moving in
        over ``approach_length``. The chunk worker skips a grasp whose
        fingertips would overlap (``filter.fingers``), one whose fingertip
        centres span more than ``max_span`` (``fingertips``), and one two of
        whose fingertip centres are closer than ``min_spacing`` (a hand
        whose fingers cannot come that close together).
    edge_angle : float or None
        Degrees (None: ``constants.DEFAULT_EDGE_ANGLE_DEG``).

    The contacts of a contacts file are not sampled: their record holds
    None for every field but the lengths that apply to them
    (``LengthRule.contacts_file``, in the contacts' units) and, once read,
    ``n``. The record a run writes holds what the sampling applied
    (``surface.objects.SamplingReport.applied``): the sampler chosen, a
    cloud's normals, K and threshold, every length in the object's units.
    """

    n: int | None = recorded(DEFAULT_CONTACTS, "n", types=INTEGER, flag="-n")
    seed: int | None = recorded(DEFAULT_SEED, "seed", types=INTEGER + NONE)
    sampler: str | None = recorded(None, "sampler", types=TEXT + NONE)
    normals: str | None = recorded(DEFAULT_NORMALS, "normals", types=TEXT + NONE, written={"estimate": "estimated"})
    neighbors: int | None = recorded(None, "neighbors", types=INTEGER + NONE, omit_none=True)
    min_planarity: float | None = recorded(None, "min_planarity", types=NUMBER + NONE, omit_none=True)
    edge_clearance: Length | None = recorded(None, "edge_clearance", types=NUMBER, omit_none=True, length=LengthRule())
    edge_angle: float | None = recorded(None, "edge_angle_deg", types=NUMBER, omit_none=True)
    finger_radius: Length | None = recorded(
        None, "finger_radius", identity="finger_radius_given", types=NUMBER + NONE,
        length=LengthRule(positive=True, contacts_file=True, fingertips=(("radius", 1.0), ("closest", 2.0)),
                          counted="rejected_fingers", skipped="with overlapping fingertips",
                          because="its fingertips (radius {value:.6g}) would overlap", relax="a smaller --finger-radius"),
    )
    approach_length: Length | None = recorded(
        None, "approach_length", types=NUMBER, omit_none=True,
        length=LengthRule(needs="finger_radius", needs_reason="is the fingertip's approach", absent=0.0),
    )
    max_span: Length | None = recorded(
        None, "max_span", types=NUMBER, later=True,
        length=LengthRule(positive=True, contacts_file=True, below_extent=MAX_SPAN_TIMES_SIZE, least_radii=2.0,
                          least_reason="fingertips that do not overlap are at least that far apart, "
                          "so every grasp would be skipped",
                          fingertips=(("widest", 1.0),), counted="rejected_span", skipped="wider than --max-span",
                          because="its fingertips span more than --max-span ({value:.6g})", relax="a larger --max-span"),
    )
    min_spacing: Length | None = recorded(
        None, "min_spacing", types=NUMBER, later=True,
        length=LengthRule(positive=True, contacts_file=True, least_radii=2.0,
                          least_reason="fingertips closer than that overlap, and are skipped without it",
                          fingertips=(("closest", 1.0),), counted="rejected_fingers",
                          skipped="with fingertips closer than --min-spacing",
                          because="two of its fingertips are closer than --min-spacing ({value:.6g})",
                          relax="a smaller --min-spacing"),
    )

    def __post_init__(self):
        parse_lengths(self)
        if self.edge_angle is not None and self.edge_clearance is None:
            raise OptionConflictError("--edge-angle says which edges --edge-clearance keeps contacts from: give both")

    @classmethod
    def given(cls, **options) -> SamplingOptions:
        """The options of ``options`` (this part's field names), every ``None`` (not given) replaced by its default."""
        defaults = {f.name: f.default for f in fields(cls)}
        return cls(**{name: defaults[name] if value is None else value for name, value in options.items()})

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        """The sampling options' names, as a command's parameters and ``given`` spell them."""
        return tuple(f.name for f in fields(cls))

    def fingertip_limits(self) -> FingertipLimits:
        """What the chunk worker skips grasps by, from these (applied: resolved) lengths (``lengths.fingertip_limits``)."""
        return fingertip_limits(self)

    def for_grasps(self) -> SamplingOptions:
        """These options, refused unless they sample enough contacts for a four-finger grasp."""
        if self.n is not None and self.n < FINGERS:
            raise InvalidInputError(f"n must be at least 4 for four-finger grasps, got {self.n}")
        return self


#: A contacts file's sampling: nothing sampled (``n`` is the file's once read).
NOT_SAMPLED = {name: None for name in SamplingOptions.option_names()}


def fingertip_limits_of(**lengths) -> FingertipLimits:
    """The chunk worker's limits of a library caller's lengths (``SamplingOptions`` field names, floats in the contacts' units)."""
    return SamplingOptions(**{**NOT_SAMPLED, **lengths}).fingertip_limits()


@dataclass(frozen=True)
class ObjectSource:
    """Where a run's contacts come from: sampled on ``mesh`` (a mesh or a point cloud) or read from ``contacts``.

    With both, the contacts come from the file and the mesh is only recorded.
    ``scale`` multiplies the coordinates of the mesh, cloud or contacts file
    before anything else (every length option is then in the scaled units).
    ``object_name`` is a dataset's name for the object. A dataset's record of
    the options its objects share has neither path.
    """

    mesh: Path | None = recorded(None, "mesh", identity=None, types=TEXT + NONE)
    contacts: Path | None = recorded(None, "contacts_file", identity=None, types=TEXT + NONE)
    scale: float = recorded(1.0, "scale", types=NUMBER)
    object_name: str | None = recorded(None, "object_name", identity=None, types=TEXT, omit_none=True)
    sampling: SamplingOptions = field(default_factory=SamplingOptions)

    def __post_init__(self):
        object.__setattr__(self, "scale", check_scale(self.scale))
        for name in ("mesh", "contacts"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, Path(getattr(self, name)))

    @property
    def sampled(self) -> bool:
        """The contacts are sampled on the object, not read from a contacts file."""
        return self.contacts is None


@dataclass(frozen=True)
class Friction:
    """The Coulomb friction coefficient mu (finite, > 0, at most ``constants.MAX_MU``)."""

    mu: float = recorded(DEFAULT_MU, "mu", types=NUMBER)

    def __post_init__(self):
        object.__setattr__(self, "mu", check_mu(self.mu))

    @classmethod
    def given(cls, mu: float | None = None, friction_angle: float | None = None) -> Friction:
        """From ``--mu`` or ``--friction-angle`` (degrees, strictly between 0 and 90); the paper's 10 degrees without either."""
        check_not_both("--mu", mu, "--friction-angle", friction_angle)
        if mu is not None or friction_angle is None:
            return cls(DEFAULT_MU if mu is None else mu)
        if not 0.0 < friction_angle < 90.0:
            raise InvalidInputError(f"--friction-angle must be between 0 and 90 degrees, got {friction_angle}")
        return cls(math.tan(math.radians(friction_angle)))

    def derived(self) -> dict:
        """What the metadata records beside mu: the cone's half angle."""
        return {"friction_angle_deg": friction_angle_deg(self.mu)}


@dataclass(frozen=True)
class WorkOptions:
    """What the chunk worker computes for each grasp.

    use_filter : bool
        False sends every grasp to the exact test (the same rows, slower).
    margin : bool
        False: verdicts only (no margin column; the exact stage stops at a proof).
    certificates : bool
        Return each force-closure grasp's forces (its proof) for the output.
    exact_method : {"auto", "clarabel"}
        ``exact.decide``'s method.
    critical_friction : bool
        Also each force-closure row's mu_min (``exact.critical``).
    """

    use_filter: bool = recorded(True, "filter", types=BOOLEAN)
    margin: bool = recorded(True, "margin", types=BOOLEAN)
    certificates: bool = recorded(False, "certificates", types=BOOLEAN)
    exact_method: str = recorded("auto", "exact", types=TEXT)
    critical_friction: bool = recorded(False, "critical_friction", types=BOOLEAN)

    def __post_init__(self):
        if self.exact_method not in EXACT_METHODS:
            raise InvalidInputError(f"exact method must be one of {', '.join(EXACT_METHODS)}, got {self.exact_method!r}")

    def derived(self) -> dict:
        """The critical friction's bracket, when computed: its width and the least mu_min it proves."""
        if not self.critical_friction:
            return {}
        return {"critical_friction_width": CRITICAL_FRICTION_WIDTH, "critical_friction_floor": CRITICAL_FRICTION_FLOOR}


@dataclass(frozen=True)
class RowOptions:
    """Which grasps a run covers and which rows it keeps.

    ranks : (A, B) or None
        Only the grasps of lexicographic ranks [A, B) (None for an open end:
        0 or C(n, 4)); None for all grasps. A written record holds both ends.
    labelled : float or None
        None: the rows are the force-closure grasps. A fraction F in [0, 1]:
        labelled rows (``--all-grasps`` is 1, ``--sample-rejected F``), every
        grasp the exact test decided and the seeded sample
        (``label_sample.in_label_sample``) of F of those the filter rejected.
    label_seed : int or None
        The sample's seed (a run's ``--seed``): ``DEFAULT_SEED`` for a
        labelled run when not given, None otherwise.
    """

    ranks: tuple[int | None, int | None] | None = recorded(None, "ranks", identity=None, types=LIST + NONE)
    labelled: float | None = recorded(None, "labelled", types=NUMBER + NONE)
    label_seed: int | None = recorded(None, "label_seed", types=INTEGER + NONE)

    def __post_init__(self):
        if self.labelled is not None and not 0.0 <= float(self.labelled) <= 1.0:
            raise InvalidInputError(f"the sampled fraction of rejected grasps must be in [0, 1], got {self.labelled}")
        if self.ranks is not None:
            object.__setattr__(self, "ranks", tuple(self.ranks))
        seed = None if self.labelled is None else (DEFAULT_SEED if self.label_seed is None else self.label_seed)
        object.__setattr__(self, "label_seed", seed)

    @staticmethod
    def labelled_fraction(all_grasps: bool = False, sample_rejected: float | None = None) -> float | None:
        """``--all-grasps`` is the fraction 1, ``--sample-rejected F`` the fraction F; None without either."""
        check_not_both("--all-grasps", all_grasps, "--sample-rejected", sample_rejected)
        return 1.0 if all_grasps else sample_rejected

    def rank_range(self, total: int) -> range | None:
        """The ranks [A, B) with open ends filled in for a grasp space of ``total`` grasps (None: all)."""
        if self.ranks is None:
            return None
        start, stop = self.ranks
        return range(0 if start is None else start, total if stop is None else stop)


@dataclass(frozen=True)
class ExecutionOptions:
    """Where a run's chunks are evaluated, and how large they are.

    workers : int or None
        Local worker processes (None: all cores, ``enumeration.worker_count``).
    scheduler : str or None
        A Dask scheduler's address (``tcp://HOST:PORT``): the chunks run on
        its cluster instead of local workers (needs ``graspscan[dask]``).
    chunk_size : int
        Grasps per chunk (None given: ``DEFAULT_CHUNK_SIZE``).
    confirm_large : bool
        Start a run of more than ``run.pair_run.LARGE_RUN_GRASPS`` grasps (``--yes``).
    """

    workers: int | None = unrecorded(None)
    scheduler: str | None = unrecorded(None)
    chunk_size: int = recorded(DEFAULT_CHUNK_SIZE, None, identity="chunk_size", types=INTEGER)
    confirm_large: bool = unrecorded(False)

    def __post_init__(self):
        check_not_both("--workers", self.workers, "--scheduler", self.scheduler)
        if self.workers is not None and int(self.workers) < 1:  # 0 is no worker, not every core
            raise InvalidInputError(f"workers must be >= 1, got {self.workers}")
        chunk_size = DEFAULT_CHUNK_SIZE if self.chunk_size is None else int(self.chunk_size)
        if chunk_size < 1:
            raise InvalidInputError(f"chunk size must be >= 1, got {self.chunk_size}")
        object.__setattr__(self, "chunk_size", chunk_size)


@dataclass(frozen=True)
class OutputOptions:
    """Where a run writes, whether it keeps a checkpoint, and whether its grasps are then rated.

    path : Path or None
        The grasps file (its contacts file beside it), or a dataset's folder
        (a ``str`` for an fsspec URL).
    checkpoint : bool
        False keeps no checkpoint (a killed run cannot resume).
    checkpoint_interval_s : float or None
        Seconds of finished chunks per checkpoint write (None: the default,
        ``checkpoint.DEFAULT_CHECKPOINT_INTERVAL_S``).
    resume : bool
        Continue from the checkpoint of an interrupted run of the same
        parameters, if there is one.
    quality : bool
        Then add the Ferrari-Canny columns of ``graspscan quality`` (``rated``).
    """

    path: Path | str | None = unrecorded(None, option="output")
    checkpoint: bool = unrecorded(True)
    checkpoint_interval_s: float | None = unrecorded(None)
    resume: bool = unrecorded(False)
    quality: bool = unrecorded(False)

    def __post_init__(self):
        if not self.checkpoint and (self.resume or self.checkpoint_interval_s is not None):
            raise OptionConflictError("--no-checkpoint leaves nothing to resume from or to write")


#: The record's parts, by the name ``RunRecord`` holds each under.
PARTS = {"source": ObjectSource, "friction": Friction, "work": WorkOptions, "rows": RowOptions,
         "execution": ExecutionOptions, "output": OutputOptions}


@dataclass(frozen=True)
class RunRecord:
    """Everything a run was asked to do, one part per concern; the rules between parts are checked here.

    Made by ``options.run_record`` (a command's options, a library's
    arguments) or read from a file (``encoding.record_from_metadata``).
    """

    source: ObjectSource = field(default_factory=ObjectSource)
    friction: Friction = field(default_factory=Friction)
    work: WorkOptions = field(default_factory=WorkOptions)
    rows: RowOptions = field(default_factory=RowOptions)
    execution: ExecutionOptions = field(default_factory=ExecutionOptions)
    output: OutputOptions = field(default_factory=OutputOptions)

    def __post_init__(self):
        if self.work.critical_friction and self.rows.labelled is not None:
            raise OptionConflictError("--critical-friction gives force-closure rows their mu_min; not with labelled rows")
        if self.output.quality and self.rows.labelled is not None:
            raise OptionConflictError("--quality rates force-closure grasps; run graspscan quality on a labelled file instead")
        if self.output.quality and not self.work.margin:
            raise OptionConflictError("--quality picks grasps by margin; drop --no-margin (or run graspscan quality on the file)")

    @property
    def mu(self) -> float:
        return self.friction.mu

    @property
    def sampling(self) -> SamplingOptions:
        return self.source.sampling

    def changed(self, **options) -> RunRecord:
        """This record with some options changed, named as ``options.run_record`` names them (each part checked again)."""
        unknown = sorted(set(options) - set(OPTIONS))
        if unknown:
            raise TypeError(f"unknown run option(s): {', '.join(unknown)}")
        changes: dict[str, dict] = {}
        for name, value in options.items():
            part, field_name = OPTIONS[name]
            changes.setdefault(part, {})[field_name] = value
        parts = {name: getattr(self, name) for name in PARTS}
        if "sampling" in changes:
            parts["source"] = replace(self.source, sampling=replace(self.source.sampling, **changes.pop("sampling")))
        for part, values in changes.items():
            parts[part] = replace(parts[part], **values)
        return RunRecord(**parts)


def _option_names() -> dict[str, tuple[str, str]]:
    """option name -> (part, field): every field of every part, the sampling's under ``sampling``."""
    names = {}
    for part, kind in PARTS.items():
        for item in fields(kind):
            if item.name != "sampling":
                names[item.metadata.get("option", item.name)] = (part, item.name)
    for name in SamplingOptions.option_names():
        names[name] = ("sampling", name)
    return names


#: Every option's name (as ``options.run_record`` and ``RunRecord.changed`` take it) -> (part, field).
OPTIONS = _option_names()
