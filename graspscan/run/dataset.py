"""Many objects in one run, written as one Hive-partitioned dataset (``io.dataset``'s layout).

``run_dataset`` takes the objects (files; a folder stands for its mesh and
cloud files, sorted) and the record of the options they all share
(``record.common_record``: no object of its own; its output the dataset's
folder), and:

- names each object after its file stem, made unique and safe;
- with ``resume``, skips each object the objects table records as done with
  the same parameters (``record.record_identity``) and the same source sha256 (and whose files are in
  place), continues an interrupted large object from its checkpoint, and
  redoes the rest (failed ones included);
- runs the small objects (at most ``SMALL_OBJECT_CHUNKS`` chunks) side by side,
  each whole on one worker of one pool (or as Dask tasks with a scheduler),
  then the large ones one at a time, split into chunks over every worker;
- commits each finished object as it comes: its staged contacts and part
  renamed into place; a failed object gets a ``failed: REASON`` row and the
  others go on. The objects table is rewritten atomically at most every
  ``OBJECTS_TABLE_INTERVAL_S``, before each large object and when the run
  ends (or is interrupted); it
  holds rows only for objects whose files it describes (an object not yet
  run has no row, or its earlier run's). A kill before a rewrite leaves new
  objects without a row (redone on resume) and never a done row over
  another part: replacing a part a done row describes rewrites the table at
  once;
- reports its progress over every object's grasps: ``on_start(grasps,
  objects)`` once the objects are planned, ``on_progress(done,
  objects_done)`` as each object ends (skipped, failed or committed) and
  after each chunk of a large one.

One run writes a dataset folder at a time (the folder's ``OutputLock``).
Objects of the folder that this run does not name keep their rows.
"""

from __future__ import annotations

import shutil
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..compiled.loader import compiled_kernels
from ..constants import OBJECTS_TABLE_INTERVAL_S, SMALL_OBJECT_CHUNKS
from ..errors import GraspscanError, GraspscanWarning, InvalidInputError, MeshError, OptionConflictError
from ..io.dataset import DONE, check_dataset_folder, object_names, parameters_text, staging_folder
from ..io.dataset_store import DatasetStore, LocalFiles
from ..io.dataset_url import is_url
from ..io.files import remove_quietly, sync_file
from ..io.lock import OutputLock
from ..io.paths import check_outputs_are_not_inputs
from ..ranks import grasp_count
from ..surface.mesh import MESH_FORMATS
from ..surface.objects import CLOUD_SUFFIXES
from ..io.files import file_sha256
from ..record import Counts, RunRecord, record_identity
from .dataset_objects import InProcessObjects, ObjectOutcome, ObjectPool, ObjectTask, run_object, staged_files
from .enumeration import worker_count
from .dataset_kind import is_dataset_run  # noqa: F401 - part of this module's interface

#: The file suffixes a folder given as input contributes (meshes and clouds).
OBJECT_SUFFIXES = tuple(sorted({f".{name}" for name in MESH_FORMATS} | {".ply", *CLOUD_SUFFIXES}))


class DatasetNote(GraspscanWarning):
    """Something an object of a dataset run said (advice, a warning), prefixed with its name."""


def dataset_sources(inputs: Iterable[str | Path]) -> list[Path]:
    """The object files of ``inputs``, once each: files as given, a folder's mesh and cloud files (not recursive, sorted).

    Raises
    ------
    InvalidInputError
        A folder holds no mesh or cloud file, or no input at all.
    """
    sources: list[Path] = []
    for item in map(Path, inputs):
        if item.is_dir():
            found = sorted(p for p in item.iterdir() if p.is_file() and p.suffix.lower() in OBJECT_SUFFIXES)
            if not found:
                raise InvalidInputError(f"{item}/ holds no mesh or point cloud file ({', '.join(OBJECT_SUFFIXES)})")
            sources.extend(found)
        else:
            sources.append(item)
    if not sources:
        raise InvalidInputError("give at least one mesh or point cloud")
    unique: dict[Path, Path] = {}  # a file named twice (``a/*.stl a/box.stl``) is one object, not box and box-2
    for source in sources:
        try:
            key = source.resolve()
        except (OSError, RuntimeError):  # a symlink loop: it fails as an object of its own
            key = source
        unique.setdefault(key, source)
    return list(unique.values())


def dataset_output(output: str | Path | None) -> Path | str:
    """The dataset folder ``-o`` names; refused when missing or when it names a grasps file.

    Raises
    ------
    OptionConflictError
        No ``-o`` (several objects need a folder), or ``-o X.parquet``.
    """
    if output is None:
        raise OptionConflictError("several objects (or a folder) make a dataset: give its folder with -o FOLDER/")
    if is_url(str(output)):
        return str(output)  # an fsspec URL stays text: a Path would fold its //
    path = Path(output)
    if path.name.endswith(".parquet") and not path.is_dir():
        raise OptionConflictError(f"-o {output} names one grasps file; a dataset of several objects is a folder: -o FOLDER/")
    return path


@dataclass
class ObjectRecord:
    """One object of a dataset run as the run reports it: its outcome, or ``skipped`` (done earlier)."""

    name: str
    source: Path
    status: str
    total: int = 0
    force_closure: int = 0
    elapsed_s: float = 0.0
    skipped: bool = False

    @property
    def done(self) -> bool:
        return self.status == DONE


@dataclass
class DatasetSummary:
    """A finished dataset run: its folder and every object it was given, in order."""

    output: Path
    objects: list[ObjectRecord] = field(default_factory=list)
    elapsed_s: float = 0.0

    @property
    def failed(self) -> list[ObjectRecord]:
        return [record for record in self.objects if not record.done]

    @property
    def skipped(self) -> list[ObjectRecord]:
        return [record for record in self.objects if record.skipped]


def run_dataset(
    sources: Sequence[str | Path],
    common: RunRecord,
    on_object: Callable[[ObjectRecord], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> DatasetSummary:
    """Enumerate every object of ``sources`` with the options of ``common`` into its output, the dataset's folder.

    ``on_object(record)`` is called as each object is committed (or skipped,
    or failed); ``on_start(grasps, objects)`` once with every object's
    grasps and the number of objects, ``on_progress(done, objects_done)``
    with the grasps done so far (an object skipped or failed counts as
    done) as each object ends and after each chunk of a large one. Objects
    fail one by one (their row says why); everything else raises.

    Raises
    ------
    OptionConflictError
        No dataset folder, or one named like a grasps file (``dataset_output``).
    KernelsUnavailableError
        The compiled kernels are missing or stale (one line, before any work).
    OutputError
        The folder cannot be made or written, an input lies inside it, or
        another run is writing it (``OutputInUseError``).
    """
    started = time.perf_counter()
    output = dataset_output(common.output.path)
    sources = dataset_sources(sources)
    compiled_kernels()  # one line before any work if missing or stale; forked workers inherit the loaded module
    if is_url(str(output)):  # an fsspec URL: fsspec is imported only here
        from ..io.dataset_url import FsspecFiles, lock_stand_in

        store = DatasetStore(FsspecFiles(str(output)))
        local = lock_stand_in(store.url)  # its lock stands for the URL's; the objects are staged under it
        local.mkdir(exist_ok=True)
        upload, shown = store.url, store.url
    else:
        local = check_dataset_folder(output)
        check_outputs_are_not_inputs({"dataset folder": local}, {f"object {i + 1}": s for i, s in enumerate(sources)})
        store, upload, shown = DatasetStore(LocalFiles(local)), None, local
    with OutputLock(local):
        run = _DatasetRun(store, local, upload, common, on_object)
        run.plan(sources)
        if on_start:
            on_start(run.grasps_each * len(run.order), len(run.order))
        run.on_progress = on_progress  # from here: the objects the plan skipped are the first done
        run.report_progress()
        run.run_all()
    if upload is not None:
        shutil.rmtree(local, ignore_errors=True)
    return DatasetSummary(shown, run.records_in_order(), time.perf_counter() - started)


class _DatasetRun:
    """The driver's side of one dataset run, once its folder is locked."""

    def __init__(self, store, root: Path, upload: str | None, common: RunRecord, on_object):
        self.store = store  # the dataset's files (a local folder, or an fsspec URL)
        self.root = root  # the local folder the objects are staged in
        self.upload = upload  # the URL workers upload their files to (None: the local folder is the dataset)
        self.common = common  # the options every object shares
        self.on_object = on_object
        self.on_progress = None  # set once the objects are planned
        self.grasps_each = grasp_count(common.sampling.n)  # every object has n contacts
        self.ended = 0  # objects skipped, failed or committed so far
        self.within = 0  # grasps done of the large object running now
        self.parameters = record_identity(common)  # what a done object's row must record to be skipped
        self.rows = {row["name"]: row for row in store.read_objects()}  # objects of earlier runs keep their rows
        self.earlier = list(self.rows)  # the table keeps its rows' order; new objects follow in the order given
        self.rows_before = set(self.earlier)
        self.digests: dict[str, str] = {}  # source sha256 of each object to run, recorded in its row when it is
        self.written_at = time.monotonic()  # when the objects table was last rewritten
        self.unwritten = False  # rows changed since
        self.records: dict[str, ObjectRecord] = {}
        self.order: list[str] = []
        self.small: list[ObjectTask] = []
        self.large: list[ObjectTask] = []
        chunks = -(-self.grasps_each // common.execution.chunk_size)
        self.whole = chunks <= SMALL_OBJECT_CHUNKS

    def plan(self, sources: list[Path]) -> None:
        """Name the objects, skip those done earlier (with ``resume``), and sort the rest into small and large."""
        names = object_names(sources)
        taken = {name.lower() for name in [*names, *self.rows]}
        for name, source in zip(names, sources):
            try:
                digest, problem = file_sha256(source, MeshError, "mesh file"), None
            except GraspscanError as error:
                digest, problem = None, error
            name = self._own_name(name, source, digest, taken)
            self.order.append(name)
            if problem is not None:
                self._record(ObjectOutcome(name, source, error=str(problem)), digest=None)
                continue
            if self.common.output.resume and self._done_before(name, digest):
                row = self.rows[name]
                self._report(ObjectRecord(name, source, DONE, row["grasps"] or 0, row["force_closure"] or 0, skipped=True))
                continue
            task = ObjectTask(name, source, staging_folder(self.root, name), self.common, whole=self.whole, upload=self.upload)
            (self.small if self.whole else self.large).append(task)
            self.digests[name] = digest

    def _own_name(self, name: str, source: Path, digest: str | None, taken: set[str]) -> str:
        """``name``, or ``name-2``, ... when an earlier run's object of that name is another file.

        Another file: another path and other contents (a file moved, or
        edited in place, is the same object). A dataset grown by a run over
        new files never has an earlier object replaced by a new one of the
        same stem.
        """
        row, path = self.rows.get(name), str(source.resolve())
        mine = row is None or row.get("source") in (None, path) or row.get("source_sha256") == digest
        if mine and name not in self.order:  # (a name this run gave already, below, is never given twice)
            return name
        for earlier, other in self.rows.items():  # the name an earlier run gave this file (a/box.stl b/box.stl, then b)
            if other.get("source") == path and earlier not in self.order:
                return earlier
        count = 2
        while f"{name}-{count}".lower() in taken:
            count += 1
        taken.add(f"{name}-{count}".lower())
        return f"{name}-{count}"

    def _done_before(self, name: str, digest: str) -> bool:
        row = self.rows.get(name)
        return (
            row is not None and row.get("status") == DONE and row.get("source_sha256") == digest
            and row.get("parameters") == parameters_text(self.parameters)
            and self.store.done_files(name, row)
        )

    def run_all(self) -> None:
        """The small objects side by side, then the large ones one at a time over every worker."""
        try:
            if self.small:
                executor = self._object_executor(len(self.small))
                try:
                    for outcome in executor.run(self.small):
                        self._record(outcome)
                finally:
                    executor.close()
            for task in self.large:  # each seconds long or more: the rows so far are written before it starts
                self._write_objects(force=True)
                self._record(run_object(task, on_chunk=self._chunk_done))
        finally:
            self._write_objects(force=True)  # Ctrl-C included: the objects committed so far keep their rows
        self.store.remove_staging()

    def report_progress(self) -> None:
        """``on_progress`` with the grasps of the objects ended and of the one running."""
        if self.on_progress:
            self.on_progress(self.ended * self.grasps_each + self.within, self.ended)

    def _chunk_done(self, counts) -> None:
        """A chunk of the large object running in this process is done (or its checkpoint's chunks are in)."""
        self.within = counts.grasps
        self.report_progress()

    def _write_objects(self, force: bool = False) -> None:
        """Rewrite the objects table if rows changed and ``force`` or ``OBJECTS_TABLE_INTERVAL_S`` has passed."""
        if self.unwritten and (force or time.monotonic() - self.written_at >= OBJECTS_TABLE_INTERVAL_S):
            names = [*self.earlier, *(name for name in self.order if name not in self.rows_before)]
            self.store.write_objects(self.rows[name] for name in names if name in self.rows)  # in the order given
            self.written_at, self.unwritten = time.monotonic(), False

    def _object_executor(self, count: int):
        """Where the small objects run: the Dask cluster, one local pool, or this process."""
        if self.common.execution.scheduler is not None:
            from .dataset_dask import DaskObjects  # dask is an optional extra

            return DaskObjects(self.common.execution.scheduler, self.root, shared=True if self.upload else None)
        workers = min(worker_count(self.common.execution), count)
        return InProcessObjects() if workers <= 1 else ObjectPool(workers)

    def _record(self, outcome: ObjectOutcome, digest: str | None = "") -> None:
        """Commit a finished object (or record its failure), then rewrite the objects table."""
        name = outcome.name
        replaces_done = self.rows.get(name, {}).get("status") == DONE  # its part is about to change
        row = self.rows.setdefault(name, {"name": name})
        row["source_sha256"] = self.digests.get(name) if digest == "" else digest
        if outcome.done:
            try:
                part, contacts = self._staged(outcome)
                self.store.commit(name, part, contacts)
            except GraspscanError as error:
                outcome.error = str(error)
        if not outcome.done:
            self.store.remove(name)  # no rows of an earlier run stay under a failed object
        counts = outcome.counts.as_dict() if outcome.done and outcome.counts else {}
        row.update(
            source=str(Path(outcome.source).resolve()), kind=outcome.kind, n=self.parameters["n"], mu=self.parameters["mu"],
            seed=self.parameters["seed"], elapsed_s=round(outcome.elapsed_s, 3),
            status=DONE if outcome.done else f"failed: {outcome.error}", parameters=parameters_text(self.parameters),
            **{key: counts.get(key) for key in Counts.names()},
        )
        self.unwritten = True
        self._write_objects(force=replaces_done)
        self._report(ObjectRecord(
            name, Path(outcome.source), row["status"], outcome.total, counts.get("force_closure", 0), outcome.elapsed_s,
        ))
        for note in outcome.notes:  # after the commit: a warning turned into an error stops only what follows
            warnings.warn(note, DatasetNote, stacklevel=2)

    def _staged(self, outcome: ObjectOutcome) -> tuple[Path, Path]:
        """The outcome's staged part and contacts; bytes a worker carried back are written to the staging folder first."""
        if outcome.files is None:
            return outcome.part, outcome.contacts
        staging = staging_folder(self.root, outcome.name)
        staging.mkdir(parents=True, exist_ok=True)
        part, contacts = staged_files(ObjectTask(outcome.name, outcome.source, staging, self.common))
        for path, data in zip((part, contacts), outcome.files):
            temporary = path.with_name(path.name + ".part")
            try:
                temporary.write_bytes(data)
                sync_file(temporary)
                temporary.replace(path)
            except OSError as error:
                remove_quietly(temporary)
                raise GraspscanError(f"cannot write {path}: {error.strerror or error}") from None
        return part, contacts

    def _report(self, record: ObjectRecord) -> None:
        self.records[record.name] = record
        self.ended, self.within = self.ended + 1, 0
        if self.on_object:
            self.on_object(record)
        self.report_progress()

    def records_in_order(self) -> list[ObjectRecord]:
        return [self.records[name] for name in self.order if name in self.records]
