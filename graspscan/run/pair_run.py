"""One run written to its grasps file and contacts file, once the pair is locked.

``write_run`` draws the contacts (``object_contacts``), plans the
enumeration, refuses a run too large to start unconfirmed
(``check_run_size``), continues from
the checkpoint (``--resume``) or starts one, writes every chunk's rows as
they come and, at the end, the metadata: the record as the run applied it
(``record.record_metadata``) and what the run found. The chunk workers skip
grasps by the applied record's lengths, in the object's units
(``SamplingOptions.fingertip_limits``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import InvalidInputError
from ..io.files import contacts_sha256
from ..io.paths import PairPaths
from ..io.schema import record_batch
from ..io.writer import GraspFileWriter
from ..record import Counts, RunRecord, record_identity, record_metadata, with_facts
from .checkpoint import Checkpoint
from .enumeration import GraspEnumeration
from .object_contacts import ObjectContacts, object_contacts
from .wording import sampling_lines, skipped_words

__all__ = ["LARGE_RUN_GRASPS", "RunSummary", "check_run_size", "write_run"]

#: A run of more grasps than this starts only when confirmed (``ExecutionOptions.confirm_large``, the
#: CLI's ``--yes``): C(1000, 4) ~ 4e10 takes days on two cores, 1e12 months.
LARGE_RUN_GRASPS = 10**12


@dataclass(frozen=True)
class RunSummary:
    """A finished run; ``resumed`` grasps came from a checkpoint, not from this run's workers.

    ``rated`` is the quality phase's summary (``analysis.quality_files.QualitySummary``)
    of ``enumerate --quality``, None otherwise; ``skipped`` the grasps skipped before the filter, in
    words (``wording.skipped_words``).
    """

    output: Path
    contacts_output: Path
    total: int
    counts: Counts
    elapsed_s: float
    resumed: int = 0
    rated: object | None = None
    skipped: tuple[str, ...] = ()

    @property
    def grasps_per_second(self) -> float:
        """Grasps evaluated by this run per second (those resumed from a checkpoint do not count)."""
        evaluated = self.total - self.resumed
        return evaluated / self.elapsed_s if self.elapsed_s > 0 else math.inf


def check_run_size(total: int, confirmed: bool, described: str | None = None) -> None:
    """Refuse, in one line, a run of more than ``LARGE_RUN_GRASPS`` grasps that was not confirmed.

    ``described`` says the run's size and time (``RunEstimate.describe``; default its grasps).
    """
    if total <= LARGE_RUN_GRASPS or confirmed:
        return
    what = described or f"{total:,} grasps"
    limit = f"{LARGE_RUN_GRASPS:.0e}".replace("e+", "e")
    raise InvalidInputError(f"{what}: more than {limit} grasps, so give --yes to start it (or --ranks A:B for a part)")


def write_run(
    record: RunRecord, paths: PairPaths, started: float, hooks: dict, *, written_to: tuple[Path, Path] | None = None,
    keep_checkpoint: bool = False,
) -> RunSummary:
    """The run of ``record`` once its pair (``paths``, as ``driver.check_run_paths`` named them) is locked and checked.

    ``hooks``: ``run_enumerate``'s callbacks. ``written_to``: the grasps file
    and contacts file the pair is written as (default the output's; the
    checkpoint stays the output's). ``keep_checkpoint``: the finished run's checkpoint is left for
    the caller to remove once its output is in place.
    """
    found = object_contacts(record.source)
    enumeration = GraspEnumeration(
        found.contacts, record.mu, work=record.work, rows=record.rows,
        fingertips=found.source.sampling.fingertip_limits(), execution=record.execution,
    )
    try:
        return _write(record, paths, started, hooks, found, enumeration, written_to, keep_checkpoint)
    finally:
        enumeration.close()  # the pool the estimate started, if no chunk ever took it


def run_identity(record: RunRecord, found: ObjectContacts, enumeration: GraspEnumeration) -> dict:
    """What a checkpoint resumes only under: the record's identity, the inputs' digests and the plan.

    The contacts' own digest also catches a change in how a new numpy or
    trimesh samples the same mesh; the fingertip radius is the one the chunk
    workers skip with (a ``D%`` resolved).
    """
    return {
        **record_identity(record),
        "n": len(found.contacts),  # a contacts file's own count (a sampled run's is the record's n)
        "grasps": enumeration.total,
        "ranks": list(enumeration.rank_range) if record.rows.ranks is not None else None,
        "mesh_sha256": found.mesh_sha256 if record.source.sampled else None,  # the contacts file's bytes are its own
        "contacts_file_sha256": found.contacts_file_sha256,
        "contacts_sha256": contacts_sha256(found.contacts),
        "finger_radius": found.finger_radius,
        **record.work.derived(),
    }


def _write(record, paths: PairPaths, started, hooks, found: ObjectContacts, enumeration: GraspEnumeration,
           written_to: tuple[Path, Path] | None, keep_checkpoint: bool) -> RunSummary:
    """``write_run`` once its contacts are drawn and its enumeration planned."""
    grasps_path, contacts_path = (paths.grasps, paths.contacts) if written_to is None else written_to
    confirmed = record.execution.confirm_large
    on_estimate = hooks.get("on_estimate")
    estimate = enumeration.estimate() if on_estimate or (enumeration.total > LARGE_RUN_GRASPS and not confirmed) else None
    check_run_size(enumeration.total, confirmed, estimate.describe() if estimate else None)
    output = record.output
    checkpoint = None
    if output.checkpoint:
        checkpoint = Checkpoint.start(
            paths.checkpoint, run_identity(record, found, enumeration), enumeration.schema,
            resume=output.resume, **({} if output.checkpoint_interval_s is None else {"interval_s": output.checkpoint_interval_s}),
        )
    try:
        writer = GraspFileWriter(grasps_path, enumeration.schema, temporary_folder=checkpoint.folder if checkpoint else None,
                                 contacts_path=contacts_path)
    except BaseException:
        if checkpoint:
            checkpoint.close()  # nothing finished yet: the folder goes
        raise
    with writer:
        if hooks.get("on_sampled"):
            hooks["on_sampled"](sampling_lines(found.source, found.facts))
        if hooks.get("on_start"):
            hooks["on_start"](enumeration.total)
        resumed = 0
        if checkpoint and checkpoint.segments:
            for batch in checkpoint.finished_batches():
                writer.write(batch)
            enumeration.counts.add(checkpoint.finished_counts)
            resumed = enumeration.counts.grasps
            if hooks.get("on_resume"):
                hooks["on_resume"](enumeration.counts)
        if on_estimate:
            on_estimate(estimate.for_grasps(enumeration.total - resumed, time.perf_counter() - started))
        results = enumeration.results(first_chunk=checkpoint.next_chunk if checkpoint else 0)
        try:
            for index, result in results:
                batch = record_batch(result, enumeration.schema)
                writer.write(batch)
                if checkpoint:
                    checkpoint.record(index, batch, result.counts)
                if hooks.get("on_chunk"):
                    hooks["on_chunk"](enumeration.counts)
        finally:
            results.close()  # stops the workers now, not when garbage-collected
            if checkpoint:
                checkpoint.close()  # keeps every finished chunk, whatever stopped the run
        elapsed = time.perf_counter() - started
        writer.finish(run_metadata(record, found, enumeration, elapsed, resumed), found.contacts)
    if checkpoint and not keep_checkpoint:
        checkpoint.remove()
    skipped = skipped_words(enumeration.counts, found.source.sampling)
    return RunSummary(grasps_path, contacts_path, enumeration.total, enumeration.counts, elapsed, resumed, skipped=skipped)


def run_metadata(record: RunRecord, found: ObjectContacts, enumeration: GraspEnumeration, elapsed_s: float,
                 resumed: int) -> dict:
    """A finished run's ``graspscan`` metadata: the record as applied, then what the run found and took.

    Applied: the source as sampled (``found.source``) and both ends of the
    ranks. Found: the mesh's sha256, the counts, the seconds, the grasps
    taken from a checkpoint (``resumed_grasps``) and the object's facts.
    """
    ranks = enumeration.rank_range if record.rows.ranks is not None else None
    applied = replace(record, source=found.source, rows=replace(record.rows, ranks=ranks))
    return with_facts(record_metadata(applied), {
        "mesh_sha256": found.mesh_sha256,
        "counts": enumeration.counts.as_dict(),
        "elapsed_s": round(elapsed_s, 3),
        "resumed_grasps": resumed,
        **found.facts,
    })
