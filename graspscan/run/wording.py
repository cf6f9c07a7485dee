"""What a run says in words: the lines about its sampling, how to continue it, what stopped it.

``sampling_lines`` are the lines ``enumerate`` and ``sample`` print before
they start, from the source as applied and the facts about the object
(``object_contacts.ObjectContacts``)::

    object: 0.1 x 0.1 x 0.1 (its bounding box, in the file's units)
    sampler: area (largest facet 3,400x the smallest)
    cloud: 20,000 points, normals estimated with K=16, planarity >= 0.9: 14,210 candidates kept
    1,234 candidates rejected: 1,000 near an edge, 234 unreachable

``resume_hint`` and ``out_of_memory_error`` finish the line of a run that
stopped; ``skipped_words`` says what a run skipped before the filter, and
warns when that was every grasp. The library prints none of them: the command line does.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

from ..errors import CheckpointError, GraspscanError, GraspscanWarning, OutputInUseError
from ..io.paths import checkpoint_path_for
from ..record import Counts, ObjectSource, RunRecord, SamplingOptions
from ..record.lengths import extents_text, skipping_lengths
from ..surface.admissible import Rejections

__all__ = ["out_of_memory_error", "resume_hint", "sampling_lines", "skipped_words"]

#: How each admissibility test's refusals read in the run's line.
_REJECTED_LABELS = {"edge": "near an edge", "reach": "unreachable"}


def sampling_lines(source: ObjectSource, facts: dict) -> list[str]:
    """The lines about a run's sampling: the object's (or contacts') bounding box, the sampler auto chose, a cloud, refusals.

    First the bounding box, in its units, so that a length in other units
    shows at once; then the automatic sampler's choice and why; a cloud's
    points, normals and candidates; the candidates the edge and reach tests
    rejected.
    """
    sampling = source.sampling
    lines = [line for line in [_size_line(source.scale, facts)] if line]
    spread = facts.get("facet_area_spread")
    if spread is not None:
        lines.append(f"sampler: {sampling.sampler} (largest facet {spread:,.0f}x the smallest)")
    if facts.get("object") == "cloud":
        normals = f"normals estimated with K={sampling.neighbors}" if sampling.normals == "estimate" else "normals from the file"
        candidates = facts.get("cloud_candidates")
        kept = "" if candidates is None else f": {candidates:,} candidates kept"
        lines.append(
            f"cloud: {facts.get('cloud_points', 0):,} points, {normals}, planarity >= {sampling.min_planarity:g}{kept}"
        )
    rejected = facts.get("rejected_candidates")
    if rejected is not None:
        tally = Rejections(dict(rejected), {key: _REJECTED_LABELS.get(key, key) for key in rejected})
        tests = [name for name, length in (("edge clearance", sampling.edge_clearance), ("fingertip", sampling.finger_radius))
                 if length is not None]
        lines.append(tally.describe() or "no candidate rejected" + (f" ({', '.join(tests)})" if tests else ""))
    return lines


def _size_line(scale: float, facts: dict) -> str:
    """``object: 2 x 1.4 x 1 (its bounding box, in the file's units)``, or ''."""
    units = "the file's units" if scale == 1.0 else f"the file's units times --scale {scale:g}"
    if facts.get("contacts_extents") is not None:
        return f"contacts: {extents_text(facts['contacts_extents'])} (their bounding box, in {units})"
    if facts.get("object_extents") is None:
        return ""
    size = facts.get("object_size")
    of = "" if size is None else f"; size {size:.6g} (the largest distance between two of its points: what D% lengths are of)"
    return f"object: {extents_text(facts['object_extents'])} (its bounding box, in {units}){of}"


def resume_hint(record: RunRecord | None, error: BaseException | None = None) -> str:
    """How to continue a run that stopped (``error``, None for an interrupt) with finished chunks in its checkpoint.

    '' if there are none, or if the run stopped because it may not resume
    (``CheckpointError``) or may not start (``OutputInUseError``).
    """
    if isinstance(error, (CheckpointError, OutputInUseError)):
        return ""
    if record is None or not record.output.checkpoint or not Path(record.output.path).name:
        return ""
    folder = checkpoint_path_for(record.output.path)
    if not any(folder.glob("chunks-*")):
        return ""
    return f"; finished chunks kept in {folder}: the same command with --resume continues"


def out_of_memory_error(record: RunRecord | None) -> GraspscanError:
    """The one line for a run that ran out of memory: the size of the run when it sampled its contacts."""
    n = None if record is None or not record.source.sampled else record.sampling.n
    size = f" (n = {n:,} contacts, C(n, 4) = {math.comb(n, 4):,} grasps)" if n is not None and n >= 4 else ""
    return GraspscanError(f"out of memory{size}; nothing was written")


def skipped_words(counts: Counts, sampling: SamplingOptions) -> tuple[str, ...]:
    """``1,405 with overlapping fingertips``, ``12 wider than --max-span``: the grasps skipped before the filter, in
    the words of the applied ``sampling``'s lengths that skipped them (``record.lengths.LengthRule``).

    Warns (``GraspscanWarning``) when they were every grasp: the run wrote
    nothing, and not for want of force closure.
    """
    skipping = skipping_lengths(sampling, counts)
    if counts.grasps and counts.skipped == counts.grasps:
        given = [pair for pairs in skipping.values() for pair in pairs]
        why = " or ".join(rule.because.format(value=value) for rule, value in given)
        fix = " or ".join(rule.relax for rule, _ in given)
        warnings.warn(f"every one of the {counts.grasps:,} grasps was skipped because {why}: no grasp can be written; "
                      f"give {fix}", GraspscanWarning, stacklevel=3)
    return tuple(f"{getattr(counts, count):,} {' or '.join(rule.skipped for rule, _ in given)}"
                 for count, given in skipping.items())
