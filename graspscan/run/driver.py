"""The one way through a run of one object: its record in, its pair of files out.

``run_enumerate(record)`` checks the run's paths once (``check_run_paths``:
its inputs, and its outputs named once, ``io.paths.PairPaths``, for every
step after it), makes the compiled kernels ready once (before any pool
starts), takes the pair's locks once and writes the run
(``pair_run.write_run``), or, for ``enumerate --quality``, the run and its
rating switched in together (``rated.write_rated_run``).
The command line builds the record (``record.run_record``), calls this,
prints and maps errors; planners and scripts get the same behaviour.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from ..compiled.loader import compiled_kernels
from ..io.contacts_file import check_contacts_input
from ..io.lock import pair_locks
from ..io.paths import PairPaths, check_run_outputs
from ..io.writer import check_pair_replaceable
from ..record import Counts, RunRecord
from ..surface.mesh import check_object_input
from .enumeration import RunEstimate
from .pair_run import RunSummary, write_run

__all__ = ["RunSummary", "check_run_paths", "run_enumerate"]


def run_enumerate(
    record: RunRecord,
    on_start: Callable[[int], None] | None = None,
    on_chunk: Callable[[Counts], None] | None = None,
    on_resume: Callable[[Counts], None] | None = None,
    on_estimate: Callable[[RunEstimate], None] | None = None,
    on_sampled: Callable[[list[str]], None] | None = None,
    *,
    on_enumerated: Callable[[RunSummary], None] | None = None,
    quality_hooks: dict | None = None,
) -> RunSummary:
    """Enumerate every grasp of the record's contacts and write the Parquet files (and rate them, ``output.quality``).

    ``on_estimate(estimate)`` is called before the first chunk with the
    grasps still to evaluate and the run's time (its start-up so far, and
    the grasps at the rate of a timed sample on the run's own pool,
    ``GraspEnumeration.estimate``, taken only when asked for or to say how
    long a refused large run would take). ``on_start(total)`` is called
    once the grasp count is known, ``on_resume(counts)`` once the chunks of
    a checkpoint are in (only when resuming), ``on_chunk(counts)`` after
    every chunk (for a progress bar), ``on_sampled(lines)`` once with
    ``wording.sampling_lines`` (the sampler auto chose, a cloud's normals,
    candidates rejected) when the run passed its checks and starts. With
    ``record.output.quality``: ``on_enumerated(summary)`` between the phases,
    ``quality_hooks`` (``on_start``, ``on_progress``) for the rating. On any
    exception, KeyboardInterrupt included, the workers are stopped, the
    finished chunks stay in the checkpoint, and nothing appears at the
    output path.

    Raises
    ------
    CheckpointError
        ``record.output.resume`` and the checkpoint is of a run with other
        parameters.
    InvalidInputError
        More than ``pair_run.LARGE_RUN_GRASPS`` grasps without
        ``record.execution.confirm_large`` (refused before any checkpoint or
        output is touched).
    OutputError
        An output is an input (``check_run_paths``), or another run
        holds the output's lock (``OutputLock``).
    KernelsUnavailableError
        The compiled kernels are missing or older than their sources (one
        line, before any work).
    """
    started = time.perf_counter()
    paths = check_run_paths(record)
    compiled_kernels()  # a missing or stale module: one line before any work, and loaded before any pool forks
    hooks = {"on_start": on_start, "on_chunk": on_chunk, "on_resume": on_resume, "on_estimate": on_estimate,
             "on_sampled": on_sampled}
    with pair_locks(paths):  # one writer per file: a second run (or sample) is refused, naming this one's pid
        check_pair_replaceable(paths)
        if record.output.quality:
            from .rated import write_rated_run  # the quality stage: only for enumerate --quality

            return write_rated_run(record, paths, started, hooks, on_enumerated, quality_hooks)
        return write_run(record, paths, started, hooks)


def check_run_paths(record: RunRecord) -> PairPaths:
    """The run's outputs, named once, refused before any work where they would destroy an input or be misread.

    The inputs (the mesh or the contacts file) are checked first; the
    outputs are the grasps file, its contacts file, its checkpoint folder
    and its lock files (``io.paths.check_run_outputs``).

    Raises
    ------
    OutputError
        One line naming the output and the input it would destroy, or an
        output name longer than a file name may be.
    InvalidInputError
        The output's name does not end in .parquet.
    MeshError, ContactsError
        The mesh or the contacts file is missing or no regular file: said
        before anything about the output.
    """
    source = record.source
    if source.contacts is not None:
        check_contacts_input(source.contacts)
    else:
        check_object_input(source.mesh)
    inputs = {"mesh": source.mesh, "contacts file": source.contacts}
    return check_run_outputs(record.output.path, inputs, checkpoint=record.output.checkpoint)
