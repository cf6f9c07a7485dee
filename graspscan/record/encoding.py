"""A run's record as JSON, and back: each form derived from the fields' ``parts.recorded`` declarations.

- ``record_metadata(record)`` (``source_metadata`` for a contacts file's own): the record's keys in a grasps file's
  ``graspscan`` metadata, with the version that wrote them. It is the record
  *as the run applied it* (``RunRecord`` after sampling: the sampler chosen,
  lengths in the object's units, the contacts' count, both ends of the ranks);
  a run adds what it found (counts, times, digests: ``with_facts``).
- ``record_from_metadata(metadata)``: the way back, for this version's files
  and every earlier one (a key an earlier version did not write takes its
  default); a file of a later version is refused in one line naming it.
- ``record_identity(record)``: what a run's rows depend on, in the terms the
  options were given (``--finger-radius 3%`` as ``"3%"``): a dataset's
  objects and a resumed run must agree on it (``run.checkpoint``,
  ``run.dataset``), with the version.
- ``RECORDED_TYPES``: every key the record writes and the JSON types of its
  value, for the metadata's schema check (``io.metadata``).
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

from .._version import __version__
from ..errors import OutputError
from ..validation import Length
from .parts import NUMBER, PARTS, ObjectSource, RunRecord, SamplingOptions

__all__ = ["RECORDED_TYPES", "record_from_metadata", "record_identity", "record_metadata", "source_metadata", "with_facts"]

#: Keys a part writes beside its fields (``derived``), and their types.
_DERIVED_TYPES = {"friction_angle_deg": NUMBER, "critical_friction_width": NUMBER, "critical_friction_floor": NUMBER}


def _parts(record: RunRecord):
    """(part, part class) of every part of ``record`` that holds recorded fields, the sampling's after the source's."""
    yield record.source, ObjectSource
    yield record.source.sampling, SamplingOptions
    for name, kind in PARTS.items():
        if name != "source":
            yield getattr(record, name), kind


def _recorded_fields(kind):
    for item in fields(kind):
        if "recorded" in item.metadata:
            yield item, item.metadata["recorded"]


def _metadata_value(value, written):
    """A field's value as the metadata writes it: paths absolute, lengths in the object's units, tuples as lists."""
    if isinstance(value, Length):
        if value.percent:
            raise ValueError(f"a length of {value} of the object's size is resolved before it is recorded")
        return float(value.value)
    if isinstance(value, Path):
        return str(value.resolve())
    if isinstance(value, tuple):
        return list(value)
    return dict(written).get(value, value) if isinstance(value, str) else value


def _identity_value(value):
    """A field's value as the identity holds it: lengths as given (``3%``, ``0.05``), tuples as lists."""
    if isinstance(value, Length):
        return str(value)
    if isinstance(value, tuple):
        return list(value)
    return value


def _written(metadata: dict, part, kind, keep_none: bool) -> None:
    """Add a part's recorded fields to ``metadata`` (a None value too when ``keep_none``, unless the field omits it)."""
    for item, how in _recorded_fields(kind):
        value = getattr(part, item.name)
        if how.key is None or (value is None and (how.omit_none or not keep_none)):
            continue
        metadata[how.key] = _metadata_value(value, how.written)


def record_metadata(record: RunRecord) -> dict:
    """The record's keys in a grasps file's metadata: ``version``, each recorded field, mu's angle and so on.

    ``record`` is the one the run applied (every length in the object's
    units: a length still a share of the object's size is a ``ValueError``).
    """
    metadata = {"version": __version__}
    for part, kind in _parts(record):
        _written(metadata, part, kind, keep_none=True)
        if hasattr(part, "derived"):
            metadata.update(part.derived())
    return metadata


def source_metadata(source: ObjectSource) -> dict:
    """A contacts file's record of how its contacts were drawn (``graspscan sample``): the source's keys, None left out."""
    metadata = {"version": __version__}
    _written(metadata, source, ObjectSource, keep_none=False)
    _written(metadata, source.sampling, SamplingOptions, keep_none=False)
    return metadata


def with_facts(recorded: dict, facts: dict) -> dict:
    """The record's keys and what the run found (``facts``), which never name the same key."""
    shared = sorted(set(recorded) & set(facts))
    if shared:
        raise ValueError(f"facts name record keys: {', '.join(shared)}")
    return {**recorded, **facts}


def record_identity(record: RunRecord) -> dict:
    """What a run's rows depend on, as its options were given, and ``graspscan_version``.

    Neither the object's path (its bytes are: the caller adds their digest)
    nor where the run runs and writes (a run killed on one machine may resume
    on a cluster).
    """
    identity = {"graspscan_version": __version__}
    for part, kind in _parts(record):
        for item, how in _recorded_fields(kind):
            if how.identity is not None:
                identity[how.identity] = _identity_value(getattr(part, item.name))
    return identity


#: Every key a record writes into a file's metadata -> the JSON types its value may have.
RECORDED_TYPES = {
    how.key: how.types
    for kind in (ObjectSource, SamplingOptions, *(k for name, k in PARTS.items() if name != "source"))
    for _, how in _recorded_fields(kind)
    if how.key is not None
} | _DERIVED_TYPES


def _version_tuple(text: str) -> tuple[int, ...] | None:
    try:
        return tuple(int(part) for part in str(text).split("."))
    except ValueError:
        return None


def record_from_metadata(metadata: dict, path: str | Path | None = None) -> RunRecord:
    """The record a grasps file's metadata (``io.metadata.read_run_metadata``) records, as the run applied it.

    ``record_from_metadata(record_metadata(record))`` is ``record`` for
    every part a file records (the object and its sampling, friction, the
    work, the rows); where the run ran is not recorded (execution: the
    defaults) and ``path`` is the output. Files of earlier versions lack
    the keys of later options: those take their defaults.

    Raises
    ------
    OutputError
        The file was written by a later graspscan than this one, or its
        values do not make a record (one line naming the file).
    """
    shown = Path(path).name if path is not None else "the file"
    version = metadata.get("version")
    ours, theirs = _version_tuple(__version__), _version_tuple(version)
    if theirs is None or (ours is not None and theirs > ours):
        raise OutputError(f"{shown} was written by graspscan {version}; this is graspscan {__version__}: install that "
                          "version (or a later one) to read its run")
    values = {}
    for kind in (ObjectSource, SamplingOptions, *(k for name, k in PARTS.items() if name != "source")):
        values[kind] = {}
        for item, how in _recorded_fields(kind):
            if how.key is None or how.key not in metadata:
                continue  # an earlier version's file: the field's default
            values[kind][item.name] = _read_value(item, metadata[how.key], how.written)
    try:
        sampling = SamplingOptions(**values.pop(SamplingOptions))
        source = ObjectSource(**values.pop(ObjectSource), sampling=sampling)
        parts = {name: kind(**values[kind]) for name, kind in PARTS.items() if name not in ("source", "output")}
        return RunRecord(source=source, output=PARTS["output"](path=path), **parts)
    except (TypeError, ValueError) as error:  # InvalidInputError is a ValueError
        raise OutputError(f"{shown}: its run's parameters are not valid: {error}") from None


def _read_value(item, value, written):
    """A metadata value as the record's field ``item`` holds it (the inverse of ``_metadata_value``, by the field's type)."""
    if value is None:
        return None
    if item.type.startswith("Length"):
        return Length(float(value))
    if item.type.startswith("Path"):
        return Path(value)
    if item.type.startswith("tuple"):
        return tuple(value)
    if isinstance(value, str):
        return {shown: own for own, shown in written}.get(value, value)
    return value
