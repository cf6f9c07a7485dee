"""A grasps file's ``graspscan`` metadata: read, checked against its schema, and checked to agree with itself.

The run's parameters, counts and times are JSON under ``METADATA_KEY`` in the
grasps Parquet (``docs/usage.md``, output files); ``read_run_metadata`` reads and checks them
against their schema. The metadata records the sha256 of the contacts file's
bytes (``CONTACTS_DIGEST_KEY``), so a grasps file read with another run's
contacts is refused (``io.pair``).

A file is evidence, not authority: what it says must agree with itself
before any command uses it (``check_run_consistency``): its mu with its
friction angle and with its contacts file's mu, its n with its contacts,
its counts with each other, with C(n, 4) (or its ranks) and with its rows.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..constants import RECORDED_FRICTION_RTOL
from ..errors import OutputError, printable
from ..ranks import grasp_count
from ..record import RECORDED_TYPES, Counts, SamplingOptions
from ..record.lengths import counted_options
from ..validation import friction_angle_deg
from .files import input_file_problem
from .keyvalue import metadata_disagreement
from .paths import grasps_path_for
from .schema import METADATA_KEY

__all__ = [
    "CONTACTS_DIGEST_KEY",
    "CONTACTS_METADATA_KEYS",
    "COUNT_NAMES",
    "METADATA_KEY",
    "check_run_consistency",
    "counts_problem",
    "parquet_file_problem",
    "read_run_metadata",
    "run_consistency_problem",
    "run_metadata_problem",
]

_PARQUET_MAGIC = b"PAR1"

#: Columns only a contacts file has (a grasps file has i, j, k, l).
_CONTACT_COLUMNS = {"x", "y", "z", "nx", "ny", "nz"}

#: The metadata key under which a grasps file records the sha256 of the
#: bytes of its contacts file: the pair is read only when they match.
CONTACTS_DIGEST_KEY = "contacts_parquet_sha256"

#: The run's parameters, which the contacts file records too (so ``graspscan
#: check`` on it knows the run's friction); counts and times stay in the grasps
#: file, so the contacts file of a resumed or repeated run is the same.
CONTACTS_METADATA_KEYS = (
    "version", "mesh", "mesh_sha256", "contacts_file", "mu", "friction_angle_deg", "n", "seed", "sampler", "normals",
    "filter",
)


#: A dataset folder's objects table (``io.dataset.OBJECTS_NAME``): the mark of a dataset, which readers name.
_OBJECTS_TABLE = "_objects.parquet"


def parquet_file_problem(path: str | os.PathLike) -> str:
    """What keeps ``path`` from being a Parquet file, in the user's words ('' if it may be one).

    No such file, a folder, not a regular file (a device, a FIFO: never
    opened), empty, not Parquet (no ``PAR1`` at its start), or cut short
    (no ``PAR1`` at its end).
    """
    path = Path(path)
    if os.path.isdir(path) and os.path.isfile(path / _OBJECTS_TABLE):
        return (f"{path} is a dataset folder, not a file: give one object's part, "
                f"{path}/object=NAME/part-00000.parquet")
    problem = input_file_problem(path, "file", empty_ok=True)
    if problem:
        return problem
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(_PARQUET_MAGIC))
            size = handle.seek(0, os.SEEK_END)
            handle.seek(max(0, size - len(_PARQUET_MAGIC)))
            tail = handle.read()
    except OSError as error:
        return f"cannot read {path}: {error.strerror or error}"
    if size == 0:
        return f"{path} is empty"
    if head != _PARQUET_MAGIC:
        return f"{path} is not a Parquet file"
    if size < 2 * len(_PARQUET_MAGIC) or tail != _PARQUET_MAGIC:
        return f"{path} is not a whole Parquet file (cut short?)"
    return ""


def read_run_metadata(path: str | os.PathLike) -> dict:
    """The ``graspscan`` metadata of a grasps file (with ``rows`` added), checked against its schema.

    Raises
    ------
    OutputError
        The file is missing, not Parquet (``parquet_file_problem``), a
        contacts file, has no graspscan metadata, or the metadata is not
        valid (``run_metadata_problem``): one line.
    """
    problem = parquet_file_problem(path)
    if problem:
        raise OutputError(problem)
    try:
        parquet = pq.ParquetFile(path)
    except FileNotFoundError:
        raise OutputError(f"no such file: {path}") from None
    except (OSError, pa.ArrowInvalid) as error:
        raise OutputError(f"cannot read {path} as Parquet: {' '.join(str(error).split())}") from None
    names = set(parquet.schema_arrow.names)
    if _CONTACT_COLUMNS <= names and "i" not in names:
        raise OutputError(f"{path} is a contacts file, not a grasps file{_grasps_beside(Path(path))}")
    raw = (parquet.metadata.metadata or {}).get(METADATA_KEY.encode())
    disagreement = metadata_disagreement(parquet)  # the footer is read; the Arrow schema's copy must match it
    if disagreement:
        raise OutputError(f"{Path(path).name} is not trusted: {disagreement}")
    if raw is None and Path(path).name == _OBJECTS_TABLE:
        raise OutputError(f"{path} is a dataset's objects table, not a grasps file: give one object's part, "
                          f"{Path(path).parent}/object=NAME/part-00000.parquet")
    if raw is None:
        raise OutputError(f"{path} has no graspscan metadata (not written by graspscan enumerate?)")
    try:
        metadata = json.loads(raw)
    except RecursionError:
        raise OutputError(f"{Path(path).name}: graspscan metadata is not valid: nested too deeply") from None
    except ValueError as error:  # JSONDecodeError, UnicodeDecodeError
        raise OutputError(f"{Path(path).name}: graspscan metadata is not valid: not JSON ({error})") from None
    problem = run_metadata_problem(metadata)
    if problem:
        raise OutputError(f"{Path(path).name}: graspscan metadata is not valid: {problem}")
    metadata["rows"] = parquet.metadata.num_rows
    return metadata


def _grasps_beside(contacts_path: Path) -> str:
    """``: give its grasps file X.parquet`` when a run's contacts file has one beside it, else ''."""
    grasps_path = grasps_path_for(contacts_path)
    return f" (give its grasps file {grasps_path})" if grasps_path is not None and grasps_path.is_file() else ""


#: The counts every grasps file records (``record.Counts``; the later ones are 0 when a file lacks them).
COUNT_NAMES = Counts.required_names()
_LATER_COUNTS = tuple(name for name in Counts.names() if name not in COUNT_NAMES)

# The schema of the ``graspscan`` metadata: key -> (allowed types, required).
# Keys not listed (added by later versions) are allowed and shown as text.
_TEXT, _NUMBER, _INTEGER, _NONE = (str,), (int, float), (int,), (type(None),)
# the run's record (``record.RECORDED_TYPES``: its parameters, as the run applied them), then what the run found:
# its version and times, digests, how the contacts were sampled (the automatic sampler's reason, lengths in the
# object's units, the candidates each admissibility test refused)
_METADATA_SCHEMA = {"version": (_TEXT, True), "mu": (RECORDED_TYPES["mu"], True), "n": (RECORDED_TYPES["n"], True),
                    "counts": ((dict,), True)}
_METADATA_SCHEMA.update({key: (types, False) for key, types in RECORDED_TYPES.items() if key not in _METADATA_SCHEMA})
_METADATA_SCHEMA.update({
    "mesh_sha256": (_TEXT + _NONE, False),
    "elapsed_s": (_NUMBER, False),
    "resumed_grasps": (_INTEGER, False),
    "object": (_TEXT, False),
    CONTACTS_DIGEST_KEY: (_TEXT, False),
    "facet_area_spread": (_NUMBER, False),
    "object_size": (_NUMBER, False),
    "object_extents": ((list,), False),  # the sides of the object's bounding box
    "contacts_extents": ((list,), False),  # a contacts file's
    "rejected_candidates": ((dict,), False),
    "cloud_candidates": (_INTEGER + _NONE, False),
})


def _type_name(value) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(value), "a number"
    )


def _is_a(value, types: tuple) -> bool:
    if isinstance(value, bool):  # JSON true is no number
        return bool in types
    return isinstance(value, types)


def run_metadata_problem(metadata) -> str:
    """What is wrong with a decoded ``graspscan`` metadata value ('' if it fits the schema).

    The schema: an object with ``version`` (string), ``mu`` (finite number
    > 0), ``n`` (integer >= 4), ``counts`` (an object of the five counts,
    integers >= 0); the other keys ``docs/usage.md`` lists, when present, of their
    types. Unknown keys are allowed.
    """
    if not isinstance(metadata, dict):
        return f"expected a JSON object, got {_type_name(metadata)}"
    for key, (types, required) in _METADATA_SCHEMA.items():
        if key not in metadata:
            if required:
                return f"{key!r} is missing"
            continue
        if not _is_a(metadata[key], types):
            expected = " or ".join(dict.fromkeys(_type_name(t()) for t in types))
            return f"{key!r} must be {expected}, got {_type_name(metadata[key])}"
        if _too_large(metadata[key]):
            return f"{key!r} must be an integer of 64 bits, got {_digits(metadata[key])}"
    mu = metadata["mu"]
    if not (math.isfinite(mu) and mu > 0):
        return f"'mu' must be a finite number > 0, got {mu!r}"
    if metadata["n"] < 4:
        return f"'n' must be at least 4, got {metadata['n']!r}"
    return _count_types_problem(metadata["counts"])


#: The largest integer a file's metadata may hold: counts, n and seeds are 64-bit (C(n, 4) fits below it).
_LARGEST_INTEGER = 2**63 - 1


def _too_large(value) -> bool:
    """An integer beyond 64 bits (a forged count of 400 digits, say)."""
    return _is_a(value, _INTEGER) and abs(value) > _LARGEST_INTEGER


def _digits(value: int) -> str:
    """A huge integer as a message names it: by its length, never in full."""
    return f"a number of {len(str(abs(value))):,} digits"


def _count_types_problem(counts) -> str:
    """What is wrong with the types of a run's counts ('' if each is an integer in 0 .. 2**63 - 1)."""
    if not isinstance(counts, Mapping):
        return f"counts must be an object, got {_type_name(counts)}"
    for name in COUNT_NAMES:
        value = counts.get(name)
        if not _is_a(value, _INTEGER) or value < 0:
            shown = "missing" if name not in counts else f"{_type_name(value)}"
            return f"counts.{name} must be an integer >= 0, got {shown}"
    for name in _LATER_COUNTS:  # counts added in later versions (0 when absent)
        value = counts.get(name, 0)
        if not _is_a(value, _INTEGER) or value < 0:
            return f"counts.{name} must be an integer >= 0, got {_type_name(value)}"
    for name, value in counts.items():
        if _too_large(value):
            return f"counts.{printable(str(name))[:40]} must be an integer of 64 bits, got {_digits(value)}"
    return ""


def counts_problem(
    counts: Mapping, rows: int, *, labelled: bool = False, fraction: float | None = None, subset: bool = False
) -> str:
    """What in a run's (or a chunk's) counts contradicts itself or the ``rows`` written ('' if nothing).

    The counts' identity: grasps = rejected_fingers + rejected_span +
    rejected_force + rejected_torque + exact_checks (the skipped,
    ``Counts.skipped_names``, 0 when absent), and exact_checks >= force_closure + undecided (and >=
    clarabel). The rows: one per force-closure grasp; a labelled file
    (``--all-grasps``, ``--sample-rejected FRACTION``) holds every grasp of
    the exact test and a sample of the filter's rejections, so exact_checks
    <= rows <= grasps (all of them when ``fraction`` is 1, none of the
    rejections when it is 0). ``subset``: the rows are a selection of those
    (a quality file's ``--top K``), so only the upper bound holds.

    Parameters
    ----------
    counts : mapping
        The five counts of ``COUNT_NAMES`` (and optionally undecided, clarabel).
    rows : int
        The rows the file (or segment) holds.
    """
    problem = _count_types_problem(counts)
    if problem:
        return problem
    grasps, rejected_force, rejected_torque, exact_checks, force_closure = (counts[name] for name in COUNT_NAMES)
    undecided, clarabel = counts.get("undecided", 0), counts.get("clarabel", 0)
    skipped = sum(counts.get(name, 0) for name in Counts.skipped_names())
    parts = skipped + rejected_force + rejected_torque + exact_checks
    if parts != grasps:
        return (
            f"counts.grasps is {grasps:,} but {' + '.join(Counts.skipped_names())} + rejected_force + rejected_torque + "
            f"exact_checks is {parts:,}"
        )
    if force_closure + undecided > exact_checks or clarabel > exact_checks:
        return (
            f"counts.exact_checks is {exact_checks:,}, fewer than force_closure + undecided ({force_closure + undecided:,}) "
            f"or clarabel ({clarabel:,})"
        )
    if not labelled:
        low, high, what = (0 if subset else force_closure), force_closure, f"counts.force_closure is {force_closure:,}"
    else:
        low = exact_checks if fraction is None or fraction < 1 else grasps
        high = exact_checks if fraction is not None and fraction <= 0 else grasps
        low = 0 if subset else low
        what = f"counts give {low:,}" + ("" if low == high else f" to {high:,}") + " labelled rows"
    if not low <= rows <= high:
        return f"{what} but the file holds {rows:,} rows"
    return ""


def _shown_number(value) -> str:
    return repr(float(value)) if isinstance(value, float) else f"{value:,}"


def _friction_problem(metadata: Mapping, contacts_metadata: Mapping | None) -> str:
    """Whether the file's mu, its friction angle and its contacts file's mu and angle disagree ('' if they agree)."""
    mu = float(metadata["mu"])
    angle = metadata.get("friction_angle_deg")
    if angle is not None and not math.isclose(friction_angle_deg(mu), angle, rel_tol=RECORDED_FRICTION_RTOL):
        return (
            f"mu {_shown_number(mu)} and friction_angle_deg {_shown_number(angle)} disagree "
            f"(arctan(mu) is {friction_angle_deg(mu):.6g} degrees)"
        )
    for key in ("mu", "friction_angle_deg") if contacts_metadata else ():
        if key not in contacts_metadata:
            continue  # contacts ``sample`` wrote record no friction
        theirs, ours = contacts_metadata[key], (mu if key == "mu" else friction_angle_deg(mu))
        if not _is_a(theirs, _NUMBER) or not math.isclose(ours, theirs, rel_tol=RECORDED_FRICTION_RTOL):
            return f"{key} is {_shown_number(ours)}, but its contacts file records {key} {_printable_value(theirs)}"
    return ""


def _printable_value(value) -> str:
    """A JSON value a file records, as a message shows it (control characters escaped)."""
    return _shown_number(value) if _is_a(value, _NUMBER) else printable(json.dumps(value)[:80])


def run_consistency_problem(
    metadata: Mapping,
    *,
    rows: int,
    contacts_rows: int | None = None,
    contacts_metadata: Mapping | None = None,
    force_closure_rows: int | None = None,
) -> str:
    """What a grasps file says that contradicts the rest of what it says ('' if nothing).

    Parameters
    ----------
    metadata : mapping
        Its ``graspscan`` metadata, valid (``run_metadata_problem``).
    rows : int
        The rows it holds.
    contacts_rows : int, optional
        The contacts its contacts file holds (must be n).
    contacts_metadata : mapping, optional
        The contacts file's ``graspscan`` metadata (its mu must be the file's).
    force_closure_rows : int, optional
        A labelled file's rows of verdict force closure (must be
        counts.force_closure).

    Checked: mu against friction_angle_deg and the contacts file's mu; n
    against the contacts; counts.grasps against C(n, 4), or B - A for a run
    of ranks [A, B); the counts' identity and the rows (``counts_problem``);
    a quality file's rows against its ``quality.selection``; grasps skipped
    for overlapping fingertips only under a recorded finger radius, and for
    their span only under a recorded largest span.
    """
    problem = _friction_problem(metadata, contacts_metadata)
    if problem:
        return problem
    n, counts = metadata["n"], metadata["counts"]
    if contacts_rows is not None and contacts_rows != n:
        return f"n is {n:,} but its contacts file holds {contacts_rows:,} contacts"
    total, ranks = grasp_count(n), metadata.get("ranks")
    if ranks is None:
        expected, of = total, f"n = {n:,} contacts make C(n, 4) = {total:,}"
    elif len(ranks) == 2 and all(_is_a(r, _INTEGER) for r in ranks) and 0 <= ranks[0] <= ranks[1] <= total:
        expected, of = ranks[1] - ranks[0], f"ranks [{ranks[0]:,}, {ranks[1]:,}) hold {ranks[1] - ranks[0]:,}"
    else:
        return f"ranks must be [A, B] with 0 <= A <= B <= C(n, 4) = {total:,}, got {_printable_value(ranks)}"
    if _is_a(counts.get("grasps"), _INTEGER) and counts["grasps"] != expected:
        return f"counts.grasps is {counts['grasps']:,} but {of} grasps"
    labelled, fraction = metadata.get("labelled") is not None, metadata.get("labelled")
    quality = metadata.get("quality")
    selection = quality.get("selection") if isinstance(quality, Mapping) else None
    subset = isinstance(selection, Mapping)
    if subset:  # a quality file: the selected rows of its source's
        chosen, of_rows = selection.get("rows"), selection.get("of")
        if not (_is_a(chosen, _INTEGER) and _is_a(of_rows, _INTEGER) and chosen == rows and 0 <= rows <= of_rows):
            return (
                f"quality.selection says {_printable_value(chosen)} rows of {_printable_value(of_rows)}, "
                f"but the file holds {rows:,} rows"
            )
        rows = of_rows
    problem = counts_problem(counts, rows, labelled=labelled, fraction=fraction, subset=subset)
    if problem:
        return problem
    for name, options in counted_options(SamplingOptions).items():  # the options that skip the grasps it counts
        if counts.get(name, 0) and all(metadata.get(option) is None for option in options):
            return f"counts.{name} is {counts[name]:,} but the run records no {' or '.join(options)}"
    if force_closure_rows is not None:
        force_closure = counts["force_closure"]
        if force_closure_rows > force_closure or (not subset and force_closure_rows != force_closure):
            return f"counts.force_closure is {force_closure:,} but {force_closure_rows:,} rows have verdict force closure"
    return ""


def check_run_consistency(path: str | os.PathLike, metadata: Mapping, **evidence) -> None:
    """Refuse, in one line, a grasps file whose metadata, counts, rows and contacts contradict each other.

    Every reader of a grasps file calls this (``readers.GraspFile`` for
    ``check``, ``show``, ``info``, ``verify``, ``quality``, ``export``).

    Parameters
    ----------
    path : path-like
        The file (for the message).
    metadata : mapping
        Its metadata (``read_run_metadata``: ``rows`` is the rows it holds).
    **evidence
        ``contacts_rows``, ``contacts_metadata``, ``force_closure_rows``
        as ``run_consistency_problem`` takes them.

    Raises
    ------
    OutputError
        ``run_consistency_problem`` finds a contradiction.
    """
    problem = run_consistency_problem(metadata, rows=metadata["rows"], **evidence)
    if problem:
        raise OutputError(f"{Path(path).name} contradicts itself: {problem} (the file was changed or damaged)")
