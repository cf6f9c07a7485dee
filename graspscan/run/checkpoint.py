"""Resumable runs: the chunks a run has finished, kept beside its output.

While ``graspscan enumerate -o box.parquet`` runs, the hidden folder
``.box.parquet.checkpoint/`` beside the output holds

- ``manifest.json``: the run's identity (``run_id``, a random token drawn
  when the checkpoint is made; a resumed run keeps it) and the parameters
  that decide the rows and the counts (mu, n, seed, sampler, normals,
  filter, margin, certificates, exact method, chunk size, grasp count and
  ranks, labelled rows, the finger radius and the edge and fingertip options,
  critical friction, the sha256 of the mesh or contacts file, a sha256 of the
  contacts themselves, the graspscan version: ``pair_run.run_identity``).
  A run resumes only under the same parameters;
- segments ``chunks-RUNID-FIRST-STOP.parquet``: the rows of chunks
  FIRST..STOP-1, one row group per non-empty chunk, their
  counts and the run id in the file's key-value metadata. Only segments of
  the manifest's run id are resumed from: a segment another run renamed into
  the folder is deleted, never trusted. A segment is written under a temporary name and
  renamed once complete and synced, so every segment that exists is whole.
  Chunks reach the driver in rank order, so the segments cover consecutive
  chunks from chunk 0;
- the grasps file in progress (under its temporary name), so a killed run
  leaves nothing but this folder beside the output.

A segment closes every ``interval_s`` seconds (or, once the run is older than
``interval_s / SEGMENT_SHARE_OF_RUN``, after that share of its age: a run of a
year writes about 9,000 segments, not 3 million), and when the run stops on an
exception (Ctrl-C, SIGTERM), so a SIGKILL loses at most about that much
finished work plus the chunks in flight. A resumed run copies the segments'
rows into its output, then evaluates the remaining chunks: the same rows
in the same row groups (the writer cuts them at multiples of its group
size, wherever the chunks end), and the same counts, as a run that was
never interrupted. The folder is removed once the output is in place.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
import uuid
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import CheckpointError, CheckpointWarning, InvalidInputError, OutputError
from ..io.files import commit, new_temporary, replace_file, sync_file, write_failure
from ..io.metadata import counts_problem
from ..record import Counts

#: Seconds of finished chunks gathered into one segment file: at most about
#: this much finished work is lost when a run is killed outright (SIGKILL,
#: power loss). Small enough to lose little, large enough that a run of
#: days writes thousands of segment files, not millions of chunk files.
DEFAULT_CHECKPOINT_INTERVAL_S = 10.0

#: A segment also spans at least this share of the run's age (when the
#: interval is not 0): the segments, and the list of them a run keeps, grow
#: with the logarithm of its length, and a kill loses at most this share of
#: the work done (9 minutes of a 6-day run).
SEGMENT_SHARE_OF_RUN = 0.001

#: Bumped whenever the folder's layout, or the rows a chunk gives for the
#: same parameters (which rejected grasps a labelled run samples), changes;
#: a checkpoint of another format is refused, like one of other parameters.
CHECKPOINT_FORMAT = 3

MANIFEST_NAME = "manifest.json"
SEGMENT_METADATA_KEY = "graspscan_checkpoint"
_SEGMENT_NAME = re.compile(r"chunks-([0-9a-f]{32})-(\d+)-(\d+)\.parquet")


@dataclass(frozen=True)
class Segment:
    """A finished segment: chunks ``first`` .. ``stop - 1`` and their counts."""

    first: int
    stop: int
    path: Path
    counts: Counts


class Checkpoint:
    """A run's checkpoint folder: its manifest, finished segments, and the segment being filled.

    Make one with ``Checkpoint.start``. ``next_chunk`` is the first chunk the
    run still has to evaluate; feed each finished chunk to ``record`` in
    order, call ``close`` when the run stops (for any reason) and ``remove``
    once its output is in place.
    """

    def __init__(self, folder: Path, schema: pa.Schema, interval_s: float, segments: list[Segment], run_id: str):
        self.folder = folder
        self.run_id = run_id
        self.schema = schema
        self.interval_s = float(interval_s)
        self.segments = segments
        self.next_chunk = segments[-1].stop if segments else 0
        self._writer: pq.ParquetWriter | None = None
        self._open_path: Path | None = None
        self._open_first = 0
        self._open_counts = Counts()
        self._opened_at = 0.0
        self._created_at = time.monotonic()
        self._recording = False

    @classmethod
    def start(
        cls,
        folder: str | os.PathLike,
        parameters: dict,
        schema: pa.Schema,
        *,
        resume: bool,
        interval_s: float = DEFAULT_CHECKPOINT_INTERVAL_S,
    ) -> Checkpoint:
        """Continue the checkpoint in ``folder`` (``resume``) or start a new one there.

        Parameters
        ----------
        folder : path-like
            The checkpoint folder (``io.paths.checkpoint_path_for(output)``).
        parameters : dict
            JSON-able values that decide the run's rows and counts.
        schema : pyarrow.Schema
            The grasp rows' schema.
        resume : bool
            Continue from the finished segments if ``folder`` holds a
            checkpoint (with no checkpoint, start a new one). Without it an
            existing checkpoint is replaced, with a ``CheckpointWarning`` if
            it had finished chunks.
        interval_s : float
            Seconds of finished chunks per segment (0: one segment per chunk).

        Raises
        ------
        CheckpointError
            ``resume`` and the checkpoint was made with other parameters, or
            its manifest cannot be read.
        InvalidInputError
            ``interval_s`` is negative.
        OutputError
            The folder cannot be created or written.
        """
        folder = Path(folder)
        if not interval_s >= 0:
            raise InvalidInputError(f"the checkpoint interval must be >= 0 seconds, got {interval_s}")
        if resume:
            manifest = _read_manifest(folder)
            if manifest is not None:
                _check_same_parameters(folder, manifest, parameters)
                _remove_temporaries(folder)
                run_id = manifest["run_id"]
                return cls(folder, schema, interval_s, _finished_segments(folder, schema, run_id), run_id)
        if folder.exists():
            _discard(folder, schema)
        run_id = uuid.uuid4().hex
        try:
            folder.mkdir()
            manifest = {"format": CHECKPOINT_FORMAT, "run_id": run_id, "parameters": parameters}
            data = json.dumps(manifest, indent=1, sort_keys=True).encode()
            replace_file(folder / MANIFEST_NAME, lambda handle: handle.write(data))
        except OSError as error:
            raise OutputError(f"cannot write the checkpoint {folder}: {error.strerror or error}") from None
        return cls(folder, schema, interval_s, [], run_id)

    @property
    def finished_counts(self) -> Counts:
        """The counts of the chunks in finished segments (those a resumed run skips)."""
        total = Counts()
        for segment in self.segments:
            total.add(segment.counts)
        return total

    def finished_batches(self) -> Iterator[pa.RecordBatch]:
        """The rows of the finished segments, in rank order, one batch per row group (per chunk) of a segment."""
        for segment in self.segments:
            parquet = pq.ParquetFile(segment.path)
            for group in range(parquet.num_row_groups):
                yield from parquet.read_row_group(group).to_batches()

    def record(self, chunk: int, batch: pa.RecordBatch, counts: Counts) -> None:
        """Add finished chunk ``chunk`` (the next in order) and its rows; close the segment when due."""
        if chunk != self.next_chunk:
            raise ValueError(f"chunk {chunk} recorded out of order (expected {self.next_chunk})")
        if self._writer is None:
            self._open_segment(chunk)
        # A Ctrl-C between writing the rows and counting the chunk would leave
        # rows the metadata does not cover: ``close`` then drops the segment.
        self._recording = True
        if batch.num_rows:
            try:
                self._writer.write_batch(batch)
            except (OSError, pa.ArrowException) as error:  # a full disk: the open segment is dropped on close
                raise write_failure(f"the checkpoint {self.folder}", error) from None
        self._open_counts.add(counts)
        self.next_chunk += 1
        self._recording = False
        span = max(self.interval_s, SEGMENT_SHARE_OF_RUN * (self._opened_at - self._created_at)) if self.interval_s else 0.0
        if time.monotonic() - self._opened_at >= span:
            self.flush()

    def flush(self) -> None:
        """Close the open segment (if any): sync it and rename it into place."""
        if self._writer is None:
            return
        record = {
            "run_id": self.run_id, "first": self._open_first, "stop": self.next_chunk, "counts": self._open_counts.as_dict()
        }
        final = self.folder / f"chunks-{self.run_id}-{self._open_first:09d}-{self.next_chunk:09d}.parquet"
        try:
            self._writer.add_key_value_metadata({SEGMENT_METADATA_KEY: json.dumps(record)})
            self._writer.close()
            self._writer = None
            sync_file(self._open_path)
            commit(self._open_path, final)
        except (OSError, pa.ArrowException) as error:
            raise write_failure(f"the checkpoint {final}", error) from None
        self.segments.append(Segment(self._open_first, self.next_chunk, final, self._open_counts))
        self._open_path = None

    def close(self) -> None:
        """Keep what is finished when a run stops: close the open segment (or drop it if that fails).

        A checkpoint left with no finished chunk (a run that failed or was
        stopped before its first chunk) is removed: there is nothing to resume.
        """
        if self._recording:
            self._abandon_open_segment()
        else:
            try:
                self.flush()
            except Exception:
                self._abandon_open_segment()
        if not self.segments:
            self.remove()

    def remove(self) -> None:
        """Delete the folder (the run's output is in place). A folder that resists is replaced by the next run."""
        self._abandon_open_segment()
        shutil.rmtree(self.folder, ignore_errors=True)

    def _open_segment(self, chunk: int) -> None:
        try:
            self._open_path = new_temporary(self.folder / "chunks")
        except OSError as error:
            raise OutputError(f"cannot write the checkpoint {self.folder}: {error.strerror or error}") from None
        try:
            self._writer = pq.ParquetWriter(self._open_path, self.schema)
        except (OSError, pa.ArrowException) as error:
            self._open_path.unlink(missing_ok=True)
            self._open_path = None
            raise write_failure(f"the checkpoint {self.folder}", error) from None
        self._open_first = chunk
        self._open_counts = Counts()
        self._opened_at = time.monotonic()

    def _abandon_open_segment(self) -> None:
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception:
                pass
            self._writer = None
        if self._open_path is not None:
            self._open_path.unlink(missing_ok=True)
            self._open_path = None
        self._recording = False
        self.next_chunk = self.segments[-1].stop if self.segments else 0


def _read_manifest(folder: Path) -> dict | None:
    """The folder's manifest; None if there is none (no folder, or killed before writing it)."""
    path = folder / MANIFEST_NAME
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as error:
        raise CheckpointError(f"cannot resume: {path} is unreadable ({error}); run without --resume to start over") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("parameters"), dict):
        raise CheckpointError(f"cannot resume: {path} is not a graspscan checkpoint manifest; run without --resume to start over")
    if manifest.get("format") == CHECKPOINT_FORMAT and not _is_run_id(manifest.get("run_id")):
        raise CheckpointError(f"cannot resume: {path} names no run id; run without --resume to start over")
    return manifest


def _shown(value) -> str:
    if isinstance(value, str) and len(value) == 64:  # a sha256: its head is enough to tell
        return value[:12] + "…"
    if isinstance(value, float):
        return f"{value:.6g}"
    return "none" if value is None else f"{value}"


def _difference(key: str, then, now) -> str:
    """``mu 0.176327 then, 0.3 now``, with full precision where six digits would hide the change."""
    shown_then, shown_now = _shown(then), _shown(now)
    if shown_then == shown_now:
        shown_then, shown_now = repr(then), repr(now)
    return f"{key} {shown_then} then, {shown_now} now"


def _check_same_parameters(folder: Path, manifest: dict, parameters: dict) -> None:
    """Refuse, in one line, to resume a checkpoint made with other parameters."""
    if manifest.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"cannot resume: {folder} has checkpoint format {manifest.get('format')}, this graspscan writes "
            f"{CHECKPOINT_FORMAT}; run without --resume to start over"
        )
    then = manifest["parameters"]
    differences = [
        _difference(key, then.get(key), parameters.get(key))
        for key in sorted(set(then) | set(parameters))
        if then.get(key) != parameters.get(key)
    ]
    if differences:
        raise CheckpointError(
            f"cannot resume: {folder.name} is the checkpoint of a run with other parameters ({'; '.join(differences)}); "
            "run without --resume to start over"
        )


def _is_run_id(value) -> bool:
    return isinstance(value, str) and re.fullmatch(r"[0-9a-f]{32}", value) is not None


def _finished_segments(folder: Path, schema: pa.Schema, run_id: str) -> list[Segment]:
    """Run ``run_id``'s readable segments covering chunks 0, 1, ... without a gap; any others are deleted.

    A segment of another run (renamed into this folder by a run that lost
    its own checkpoint) is deleted whatever its chunks. A gap or a damaged
    (cut short, unreadable) segment ends the usable ones: it and every one
    after it are deleted, with a ``CheckpointWarning`` saying how many
    chunks are computed again.
    """
    named = []
    for path in folder.iterdir():
        match = _SEGMENT_NAME.fullmatch(path.name)
        if match and match[1] == run_id:
            named.append((int(match[2]), int(match[3]), path))
        elif match or path.name.startswith("chunks-"):
            path.unlink(missing_ok=True)
    named.sort()
    segments: list[Segment] = []
    for first, stop, path in named:
        follows = first == (segments[-1].stop if segments else 0)
        segment = _read_segment(path, schema, first, stop, run_id) if follows else None
        if segment is None:  # a gap or damage: nothing from here on can be trusted
            dropped = named[len(segments):]
            for _, _, unusable in dropped:
                unusable.unlink(missing_ok=True)
            restart = segments[-1].stop if segments else 0
            what = "is damaged or cut short" if follows else f"does not start at chunk {restart:,}, where the finished ones end"
            warnings.warn(
                f"checkpoint segment {path.name} (chunks {first:,} to {stop - 1:,}) {what}: it and "
                f"{len(dropped) - 1:,} segment(s) after it are dropped; the chunks from {restart:,} on are computed again",
                CheckpointWarning,
                stacklevel=4,
            )
            break
        segments.append(segment)
    return segments


def _read_segment(path: Path, schema: pa.Schema, first: int, stop: int, run_id: str) -> Segment | None:
    try:
        parquet = pq.ParquetFile(path)
        record = json.loads((parquet.metadata.metadata or {})[SEGMENT_METADATA_KEY.encode()])
        counts = Counts(**record["counts"])
    except (OSError, pa.ArrowException, KeyError, TypeError, ValueError):
        return None
    if record.get("run_id") != run_id or record.get("first") != first or record.get("stop") != stop:
        return None
    if not parquet.schema_arrow.equals(schema):
        return None
    if counts_problem(record["counts"], parquet.metadata.num_rows, labelled="verdict" in schema.names):
        return None  # counts that contradict themselves or the segment's rows: damage, not evidence
    return Segment(first, stop, path, counts)


def _remove_temporaries(folder: Path) -> None:
    """Files a killed run was still writing (its open segment, its unfinished output)."""
    for path in folder.glob(".*.tmp"):
        path.unlink(missing_ok=True)


def _discard(folder: Path, schema: pa.Schema) -> None:
    """Replace an earlier run's checkpoint, saying how much work goes if it had any."""
    try:
        manifest = _read_manifest(folder)
    except CheckpointError:
        manifest = None
    run_id = manifest.get("run_id") if manifest else None
    done = sum(s.counts.grasps for s in _finished_segments(folder, schema, run_id)) if _is_run_id(run_id) else 0
    if done:
        total = manifest["parameters"].get("grasps")
        of_total = f" of {total:,}" if isinstance(total, int) else ""
        warnings.warn(
            f"replaced the checkpoint of an earlier, unfinished run ({done:,}{of_total} grasps were done); "
            "--resume continues such a run",
            CheckpointWarning,
            stacklevel=3,
        )
    shutil.rmtree(folder, ignore_errors=True)
    if folder.exists():
        raise OutputError(f"cannot replace the old checkpoint {folder}: remove it by hand")
