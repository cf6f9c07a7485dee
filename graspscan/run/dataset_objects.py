"""One object of a dataset, run whole by a worker, and the executors that run many side by side.

An object task (``ObjectTask``) names a mesh or cloud file and the options
every object of the run shares; ``run_object`` samples its contacts,
enumerates its grasps in the calling process and writes its part and
contacts under ``_staging`` (``driver.run_enumerate``: the same rows, row
groups and metadata as a single-object run of the same options), and returns only
the counts and the two file names: the rows never pass through the driver.
A task that fails returns its reason instead; it never raises.

Executors: ``ObjectPool`` (local processes, started once for all objects;
each loads and samples its objects itself) and, in ``dataset_dask``, the
same tasks on a Dask cluster.
"""

from __future__ import annotations

import shutil
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import GraspscanError
from ..io.dataset import PART_NAME
from ..io.paths import contacts_path_for
from ..record import Counts, RunRecord
from ..surface.objects import object_kind
from ..workers import worker_pool
from .driver import run_enumerate


@dataclass(frozen=True)
class ObjectTask:
    """One object to run: ``source`` under ``name``, written to ``staging`` (a folder).

    ``common`` holds the options every object of the run shares
    (``record.common_record``). ``whole`` runs the object in the calling
    process with no checkpoint (a small object: redone if interrupted);
    otherwise it uses the run's workers or scheduler and checkpoint. ``carry_files`` returns
    the files' bytes instead of their names (a worker whose disk the driver
    does not see).
    """

    name: str
    source: Path
    staging: Path
    common: RunRecord
    whole: bool = True
    carry_files: bool = False
    upload: str | None = None  # an fsspec URL: the worker uploads its files under the dataset's _staging/

    def record(self, staging: Path | None = None) -> RunRecord:
        """The record of this task's object, writing into ``staging`` (default the task's)."""
        output = (self.staging if staging is None else staging) / PART_NAME
        changes = {"mesh": self.source, "output": output, "object_name": self.name}
        if self.whole:
            changes.update(workers=1, scheduler=None, checkpoint=False, checkpoint_interval_s=None, resume=False)
        return self.common.changed(**changes)


@dataclass
class ObjectOutcome:
    """What one object task did: its counts and staged files, or why it failed (``error``)."""

    name: str
    source: Path
    kind: str | None = None
    counts: Counts | None = None
    total: int = 0
    elapsed_s: float = 0.0
    error: str | None = None
    notes: list[str] = field(default_factory=list)
    part: Path | str | None = None  # a local path, or the key of an upload (``upload``)
    contacts: Path | str | None = None
    files: tuple[bytes, bytes] | None = None  # (part, contacts) bytes, when carried back to the driver

    @property
    def done(self) -> bool:
        return self.error is None


def run_object(task: ObjectTask, on_chunk: Callable[[Counts], None] | None = None) -> ObjectOutcome:
    """Run one object to its staged part and contacts; a failure is returned as ``error``, never raised.

    Warnings (sampling advice, an open mesh) are returned as ``notes`` for
    the driver to show, one line each. ``on_chunk(counts)`` (a large object
    run in the driver) gets the object's counts so far after every chunk,
    those resumed from its checkpoint included.
    """
    started = time.perf_counter()
    outcome = ObjectOutcome(task.name, task.source)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            outcome.kind = object_kind(task.source)
        except OSError:
            pass
        scratch = Path(tempfile.mkdtemp(prefix="graspscan-object-")) if task.carry_files else None
        try:
            staging = task.staging if scratch is None else scratch
            staging.mkdir(parents=True, exist_ok=True)
            hooks = {} if on_chunk is None else {"on_chunk": on_chunk, "on_resume": on_chunk}
            summary = run_enumerate(task.record(staging), **hooks)
            outcome.counts, outcome.total = summary.counts, summary.total
            if task.upload is not None:
                from ..io.dataset_url import upload_object  # fsspec: only for a URL output

                outcome.part, outcome.contacts = upload_object(task.upload, task.name, summary.output, summary.contacts_output)
                summary.output.unlink(missing_ok=True)
                summary.contacts_output.unlink(missing_ok=True)
            elif scratch is None:
                outcome.part, outcome.contacts = summary.output, summary.contacts_output
            else:
                outcome.files = (summary.output.read_bytes(), summary.contacts_output.read_bytes())
        except GraspscanError as error:
            outcome.error = " ".join(str(error).split())
        except Exception as error:  # one bad object never stops the others: its reason goes in its row
            outcome.error = f"{type(error).__name__}: {' '.join(str(error).split())}"
        finally:
            if scratch is not None:
                shutil.rmtree(scratch, ignore_errors=True)
    outcome.notes = [f"{task.name}: {' '.join(str(w.message).split())}" for w in caught]
    outcome.elapsed_s = time.perf_counter() - started
    return outcome


def staged_files(task: ObjectTask) -> tuple[Path, Path]:
    """Where a task's part and contacts are staged (the names ``run_object`` writes)."""
    part = task.staging / PART_NAME
    return part, contacts_path_for(part)


class InProcessObjects:
    """Runs object tasks one after the other in the calling process (one worker, or one object)."""

    def run(self, tasks: Iterable[ObjectTask]) -> Iterator[ObjectOutcome]:
        for task in tasks:
            yield run_object(task)

    def close(self) -> None:
        pass


class ObjectPool:
    """Runs object tasks on one pool of local processes, started once for the whole dataset.

    Outcomes come back as objects finish (not in order: each object is
    written on its own). The workers are forked after the driver loaded the
    compiled kernels, so an object's start-up is loading and sampling its
    file, not compiling or spawning.
    """

    def __init__(self, workers: int):
        self.pool = worker_pool(workers)

    def run(self, tasks: Iterable[ObjectTask]) -> Iterator[ObjectOutcome]:
        yield from self.pool.imap_unordered(run_object, list(tasks), chunksize=1)

    def close(self) -> None:
        self.pool.terminate()
        self.pool.join()
