"""A run's parameters, as small frozen option objects that validate themselves once.

``SamplingOptions``: how contacts are sampled on a mesh or a point cloud.
``ExactOptions``: how the exact stage runs and which rows a chunk returns.
``RowOptions``: which grasps a run covers and writes (ranks, labelled rows).
``ExecutionOptions``: where the chunks run (local workers or a Dask
scheduler) and their size. ``CheckpointOptions``: whether and how often a
run records its finished chunks, and whether it resumes.

Each checks its own values in ``__post_init__`` (the first wrong one raises
``InvalidInputError``, two options that exclude each other
``OptionConflictError``); the layers that receive one (a request, an
enumeration, a chunk worker) do not check it again. Defaults are filled in
here: ``None`` means "not given".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InvalidInputError, OptionConflictError
from ..exact import METHODS
from ..ranks import FINGERS
from ..validation import Length, check_not_both, parse_length

#: Grasps per chunk unless told otherwise: large enough for the vectorized
#: filter to run at full speed, small enough that a chunk's arrays stay tens
#: of megabytes.
DEFAULT_CHUNK_SIZE = 50_000

#: Contacts sampled on a mesh or cloud unless told otherwise.
DEFAULT_CONTACTS = 100

#: Seed of the contact sampling (and of a labelled run's sample) unless told otherwise.
DEFAULT_SEED = 0

#: Normals of a mesh's contacts unless told otherwise (a cloud: its file's when it has them, else estimated).
DEFAULT_NORMALS = "face"

@dataclass(frozen=True)
class SamplingOptions:
    """How contacts are sampled on a mesh or a point cloud.

    n : int
        Contacts to sample (at least 4 to enumerate grasps: ``for_grasps``).
    seed : int
        The sampling's random seed.
    sampler : str or None
        None: "auto" for a mesh (``mesh_sampler``), "fps" for a point cloud.
    normals : str
        A mesh: "face" or "smooth"; a cloud: "face" (its file's normals if
        any, else estimated), "estimate" or "given".
    neighbors : int or None
        A point cloud's PCA neighbourhood K (None: chosen).
    min_planarity : float or None
        A point cloud's threshold for contact candidates (None: the default).
    edge_clearance, finger_radius, approach_length : validation.Length or None
        Lengths in object units or % of its size (text ``D`` / ``D%`` is
        parsed): no contact within ``edge_clearance`` of a sharp edge (faces
        meeting at more than ``edge_angle`` degrees; meshes only); only
        contacts a fingertip of radius ``finger_radius`` reaches moving in
        over ``approach_length`` (``surface.objects.sample_object``).
    edge_angle : float or None
        Degrees (None: ``constants.DEFAULT_EDGE_ANGLE_DEG``).
    """

    n: int = DEFAULT_CONTACTS
    seed: int = DEFAULT_SEED
    sampler: str | None = None
    normals: str = DEFAULT_NORMALS
    neighbors: int | None = None
    min_planarity: float | None = None
    edge_clearance: Length | None = None
    edge_angle: float | None = None
    finger_radius: Length | None = None
    approach_length: Length | None = None

    def __post_init__(self):
        for name, option in (
            ("edge_clearance", "--edge-clearance"), ("finger_radius", "--finger-radius"),
            ("approach_length", "--approach-length"),
        ):
            object.__setattr__(self, name, parse_length(getattr(self, name), option, positive=name == "finger_radius"))
        if self.approach_length is not None and self.finger_radius is None:
            raise OptionConflictError("--approach-length is the fingertip's approach: give --finger-radius too")
        if self.edge_angle is not None and self.edge_clearance is None:
            raise OptionConflictError("--edge-angle says which edges --edge-clearance keeps contacts from: give both")

    def for_grasps(self) -> SamplingOptions:
        """These options, refused unless they sample enough contacts for a four-finger grasp."""
        if self.n < FINGERS:
            raise InvalidInputError(f"n must be at least 4 for four-finger grasps, got {self.n}")
        return self

    @classmethod
    def given(
        cls, n=None, seed=None, sampler=None, normals=None, neighbors=None, min_planarity=None,
        edge_clearance=None, edge_angle=None, finger_radius=None, approach_length=None,
    ) -> SamplingOptions:
        """The options with every ``None`` (not given) replaced by its default."""
        return cls(
            n=DEFAULT_CONTACTS if n is None else n,
            seed=DEFAULT_SEED if seed is None else seed,
            sampler=sampler,
            normals=DEFAULT_NORMALS if normals is None else normals,
            neighbors=neighbors,
            min_planarity=min_planarity,
            edge_clearance=edge_clearance,
            edge_angle=edge_angle,
            finger_radius=finger_radius,
            approach_length=approach_length,
        )

    @property
    def mesh_sampler(self) -> str:
        """The sampler asked for on a mesh: the one given, else "auto" (facet or area by the facets' areas)."""
        return self.sampler or "auto"

    @property
    def reach_parameters(self) -> dict:
        """The edge and fingertip options as given (text), for a checkpoint's parameters."""
        shown = lambda length: None if length is None else str(length)  # noqa: E731
        return {
            "edge_clearance": shown(self.edge_clearance), "edge_angle_deg": self.edge_angle,
            "finger_radius_given": shown(self.finger_radius), "approach_length": shown(self.approach_length),
        }


@dataclass(frozen=True)
class ExactOptions:
    """How the exact stage runs, and which rows a chunk returns.

    margin : bool
        False: verdicts only (no margin column; the stage stops at a proof).
    certificates : bool
        Return each force-closure grasp's forces (its proof) for the output.
    method : {"auto", "clarabel"}
        ``exact.decide``'s solver choice.
    labelled : float or None
        None: the rows are the force-closure grasps. A fraction F in [0, 1]:
        the rows are labelled grasps (``ChunkResult.reasons``/``verdicts``):
        every grasp the exact test decided, and the seeded sample
        (``chunk.sampled``) of F of those the filter rejected; 1 keeps every
        grasp (``--all-grasps``, ``--sample-rejected F``).
    label_seed : int
        The sample's seed.
    finger_radius : float or None
        The fingertip radius R, in the contacts' units: a grasp with two
        fingertips that overlap (centres p - R n closer than 2R) is skipped
        and counted (``rejected_fingers``, ``filter.fingers``). None: no
        fingertips.
    critical_friction : bool
        Also return each force-closure row's mu_min (``exact.critical``);
        not with labelled rows.
    """

    margin: bool = True
    certificates: bool = False
    method: str = "auto"
    labelled: float | None = None
    label_seed: int = 0
    finger_radius: float | None = None
    critical_friction: bool = False

    def __post_init__(self):
        if self.critical_friction and self.labelled is not None:
            raise OptionConflictError("--critical-friction gives force-closure rows their mu_min; not with labelled rows")
        if self.method not in METHODS:
            raise InvalidInputError(f"exact method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.labelled is not None and not 0.0 <= float(self.labelled) <= 1.0:
            raise InvalidInputError(f"the sampled fraction of rejected grasps must be in [0, 1], got {self.labelled}")
        if self.finger_radius is not None and not (math.isfinite(float(self.finger_radius)) and self.finger_radius > 0):
            raise InvalidInputError(f"the finger radius must be a finite number > 0, got {self.finger_radius}")


@dataclass(frozen=True)
class RowOptions:
    """Which grasps a run covers and which of them it writes.

    ranks : (A, B) or None
        Only the grasps of lexicographic ranks [A, B); None for an open end
        (0 or C(n, 4)); None for all grasps.
    labelled : float or None
        ``ExactOptions.labelled``: None writes the force-closure grasps, F
        the labelled grasps with the fraction F of the filter's rejections.
    """

    ranks: tuple[int | None, int | None] | None = None
    labelled: float | None = None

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
        its cluster instead of local workers (needs ``graspscan[dask]``;
        checked when the enumeration starts, ``executors.check_scheduler``).
    chunk_size : int or None
        Grasps per chunk (None: ``DEFAULT_CHUNK_SIZE``).
    """

    workers: int | None = None
    scheduler: str | None = None
    chunk_size: int | None = None

    def __post_init__(self):
        check_not_both("--workers", self.workers, "--scheduler", self.scheduler)
        if self.workers is not None and int(self.workers) < 1:  # 0 is no worker, not every core
            raise InvalidInputError(f"workers must be >= 1, got {self.workers}")
        if self.chunk_size is not None and int(self.chunk_size) < 1:
            raise InvalidInputError(f"chunk size must be >= 1, got {self.chunk_size}")

    @property
    def chunk_grasps(self) -> int:
        """Grasps per chunk."""
        return DEFAULT_CHUNK_SIZE if self.chunk_size is None else int(self.chunk_size)


@dataclass(frozen=True)
class CheckpointOptions:
    """Whether a run records its finished chunks beside its output, how often, and whether it resumes.

    enabled : bool
        False keeps no checkpoint (a killed run cannot resume).
    resume : bool
        Continue from the checkpoint of an interrupted run of the same
        parameters, if there is one.
    interval_s : float or None
        Seconds of finished chunks per checkpoint write (None: the default,
        ``checkpoint.DEFAULT_CHECKPOINT_INTERVAL_S``).
    """

    enabled: bool = True
    resume: bool = False
    interval_s: float | None = None

    def __post_init__(self):
        if not self.enabled and (self.resume or self.interval_s is not None):
            raise OptionConflictError("--no-checkpoint leaves nothing to resume from or to write")
