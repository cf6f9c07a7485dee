"""A run's record made from flat options: a command's, or a library caller's.

``run_record`` takes every option by the name of its field in the record's
parts (``options`` of ``output``; ``friction_angle`` beside ``mu``), ``None``
meaning "not given", and makes the record once: the rules that tie options
of several parts together are applied here, each part checks its own values.
``common_record`` is the same for the options a dataset's objects share.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import OptionConflictError, OptionNotApplicableError
from .lengths import length_fields
from .parts import NOT_SAMPLED, OPTIONS, PARTS, Friction, ObjectSource, RunRecord, SamplingOptions, flag_of

__all__ = ["common_record", "default_output_path", "run_record"]


def _split(options: dict) -> dict[str, dict]:
    """The given options (None dropped) by part; ``TypeError`` for a name no part has."""
    unknown = sorted(set(options) - set(OPTIONS) - {"friction_angle"})
    if unknown:
        raise TypeError(f"unknown run option(s): {', '.join(unknown)}")
    split: dict[str, dict] = {name: {} for name in (*PARTS, "sampling")}
    for name, value in options.items():
        if value is not None and name != "friction_angle":
            part, field_name = OPTIONS[name]
            split[part][field_name] = value
    return split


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


def _contacts_file_sampling(path: Path, sampling: dict, labelled: bool) -> SamplingOptions:
    """The sampling part of a run that reads its contacts: only its fingertips' lengths, in the contacts' units.

    Raises
    ------
    OptionNotApplicableError
        A sampling option was given (``seed`` is a labelled run's sample seed),
        or a fingertip length as a share of the object's size.
    """
    lengths = [name for name, rule in length_fields(SamplingOptions).items() if rule.contacts_file]
    refused = [flag_of(SamplingOptions, name) for name in SamplingOptions.option_names()
               if name in sampling and name not in lengths and not (name == "seed" and labelled)]
    if refused:
        raise OptionNotApplicableError(
            f"{', '.join(refused)} only apply to sampling on a MESH; --contacts {path} gives the contacts"
        )
    chosen = SamplingOptions(**{**NOT_SAMPLED, **{name: sampling.get(name) for name in lengths}})
    for name in lengths:
        length = getattr(chosen, name)
        if length is not None and length.percent:
            raise OptionNotApplicableError(
                f"{flag_of(SamplingOptions, name)} {length} is a share of the object's size; "
                "with --contacts give it in the contacts' units"
            )
    return chosen


def _record(split: dict[str, dict], friction: Friction) -> RunRecord:
    """The record of options split by part; a contacts file's sampling is only its fingertip."""
    source, sampling, rows = split["source"], split["sampling"], split["rows"]
    labelled = rows.get("labelled") is not None
    if labelled and "label_seed" not in rows:
        rows["label_seed"] = sampling.get("seed")  # --seed also draws a labelled run's sample
    if "contacts" in source:
        chosen = _contacts_file_sampling(source["contacts"], sampling, labelled)
    else:
        chosen = SamplingOptions.given(**sampling).for_grasps()
    parts = {name: PARTS[name](**split[name]) for name in PARTS if name not in ("source", "friction")}
    return RunRecord(source=ObjectSource(**source, sampling=chosen), friction=friction, **parts)


def run_record(**options) -> RunRecord:
    """The record of a run of one object: its options by name (``RunRecord``'s fields; None: not given).

    Exactly one of ``mesh`` (sample ``n`` contacts on a mesh or cloud) or
    ``contacts`` (read them) supplies the contacts (with both, the file's are
    used and the mesh is recorded). The sampling options are refused beside
    a contacts file, except ``seed`` for a labelled run (it also draws the
    sample of rejected grasps) and the fingertips' lengths in the contacts'
    units (``lengths.LengthRule.contacts_file``).
    ``output`` None is ``default_output_path``. ``mu`` or ``friction_angle``
    (degrees; neither: the paper's 10 degrees).

    Raises
    ------
    OptionConflictError
        No object, or options that exclude each other.
    InvalidInputError
        An option's value (each part's own checks).
    TypeError
        A name that is no option.
    """
    split = _split(options)
    friction = Friction.given(options.get("mu"), options.get("friction_angle"))
    source = split["source"]
    if "mesh" not in source and "contacts" not in source:
        raise OptionConflictError("give a MESH or --contacts FILE")
    if "path" in split["output"]:
        split["output"]["path"] = Path(split["output"]["path"])
    else:
        from_file = "contacts" in source
        split["output"]["path"] = default_output_path(source["contacts" if from_file else "mesh"], contacts_file=from_file)
    return _record(split, friction)


def common_record(**options) -> RunRecord:
    """The record of the options every object of a dataset shares (as ``run_record``'s, without an object).

    Raises
    ------
    OptionConflictError
        ``contacts`` (one object's contacts), ``ranks`` (one object's grasp
        space) or ``quality`` (the rating of one grasps file).
    """
    if any(options.get(name) not in (None, False) for name in ("contacts", "ranks", "quality")):
        raise OptionConflictError("--contacts, --ranks and --quality are for one object, not a dataset run")
    if options.get("mesh") is not None:
        raise OptionConflictError("a dataset's objects are its sources, not one mesh")
    return _record(_split(options), Friction.given(options.get("mu"), options.get("friction_angle")))
