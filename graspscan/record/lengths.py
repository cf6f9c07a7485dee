"""The record's lengths: each length field's rule, and every length resolved and checked in one place.

A length field of the record (``SamplingOptions.edge_clearance``,
``finger_radius``, ...) declares its ``LengthRule`` beside how files record
it (``parts.recorded(..., length=LengthRule(...))``): whether it is > 0,
whether a contacts file's run takes it, how large it may be against the
object's largest extent, its least value in fingertip radii, and what the
chunk worker skips by it (``FingertipLimits``). From those declarations:

- ``parse_lengths`` reads every length field (text ``D`` / ``D%``) when a
  part is made;
- ``resolve_lengths`` gives every length in the object's units, a ``D%`` of
  its size resolved, each refused in one line where it is almost always in
  other units than the object's or can keep no grasp: the one check, for a
  sampled object and for a contacts file's contacts alike;
- ``fingertip_limits`` is what the chunk worker gets from them;
- ``counted_options`` says which options a count of skipped grasps needs
  (a file's consistency check, ``io.metadata``).

The object's extents (``bounding_extents``) are what a run states about its
size and what the lengths are checked against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..constants import MAX_LENGTH_SHARE_OF_SIZE
from ..errors import InvalidInputError, OptionConflictError
from ..validation import parse_length
from .fields import flag_of

__all__ = [
    "FingertipLimits", "LengthRule", "bounding_extents", "counted_options", "extents_text", "fingertip_limits",
    "fingertip_skips", "length_fields", "parse_lengths", "resolve_lengths",
]


@dataclass(frozen=True)
class LengthRule:
    """How a length field is read, checked against the object, and used.

    positive : the length is > 0 (else >= 0)
    contacts_file : a run that reads its contacts takes it too (in their units)
    below_extent : refused at this many times the object's largest extent or
        more (a length in other units than the object's)
    least_radii : refused below this many fingertip radii (None: no bound),
        ``least_reason`` saying why in the refusal
    needs : the field it is no option without (its message: ``needs_reason``),
        and ``absent``: its value in the object's units when that field is
        given and it is not
    fingertips : what the chunk worker skips by it (``FingertipLimits``), as
        (limit, times) pairs: "radius" (the fingertip centres p - R n),
        "closest" (two fingertip centres closer than times this length) or
        "widest" (farther apart than times this length); none: the sampling
        alone uses it
    counted : the count of the grasps it skips (``record.Counts``), and
        how a run says so: ``skipped`` in its summary line (``1,405 with
        overlapping fingertips``), ``because`` when it skipped every grasp
        (``{value}`` the length), ``relax`` the way out
    """

    positive: bool = False
    contacts_file: bool = False
    below_extent: float = MAX_LENGTH_SHARE_OF_SIZE
    least_radii: float | None = None
    least_reason: str = ""
    needs: str | None = None
    needs_reason: str = ""
    absent: float | None = None
    fingertips: tuple[tuple[str, float], ...] = ()
    counted: str | None = None
    skipped: str = ""
    because: str = ""
    relax: str = ""


def length_fields(part) -> dict[str, LengthRule]:
    """The length fields of a part (class or instance), by name, in field order, with their rules."""
    return {item.name: item.metadata["length"] for item in fields(part) if "length" in item.metadata}


def parse_lengths(part) -> None:
    """Read every length field of a just-made frozen ``part`` (text ``D`` / ``D%``) and check what ties them.

    Raises
    ------
    InvalidInputError
        Not a finite length >= 0 (> 0 for a positive one).
    OptionConflictError
        A length given without the length it needs.
    """
    rules = length_fields(part)
    for name, rule in rules.items():
        object.__setattr__(part, name, parse_length(getattr(part, name), flag_of(part, name), positive=rule.positive))
    for name, rule in rules.items():
        if rule.needs is not None and getattr(part, name) is not None and getattr(part, rule.needs) is None:
            raise OptionConflictError(f"{flag_of(part, name)} {rule.needs_reason}: give {flag_of(part, rule.needs)} too")


def bounding_extents(points: np.ndarray) -> np.ndarray:
    """(3,) float64: the sides of the axis-aligned bounding box of ``points`` (n, 3), zeros for none.

    What a run says about its object's size in its first line (cheap for any
    number of points, and the plainest sign of the units it is in).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.ptp(points, axis=0) if len(points) else np.zeros(3)


def extents_text(extents) -> str:
    """``2 x 1.4 x 1``."""
    return " x ".join(f"{float(side):.6g}" for side in extents)


def _times_text(times: float) -> str:
    """``half``, ``twice``, ``100 times``."""
    return {0.5: "half", 2.0: "twice"}.get(times, f"{times:g} times")


def resolve_lengths(part, extents, size: float | None = None, whose: str = "object") -> dict[str, float]:
    """Every length ``part`` holds, in the object's units (a ``D%`` of ``size``), each checked against the object.

    ``extents`` (3,) are the sides of the bounding box of the ``whose``
    (``"object"``, or a contacts file's ``"contacts"``); ``size`` the
    object's size (largest distance between two of its points), which a
    ``D%`` is of. A length not given is left out, unless the length it
    needs is given and it has a value then (``LengthRule.absent``).

    Raises
    ------
    InvalidInputError
        A length below its least number of fingertip radii, or at least its
        share of the largest side (``LengthRule.below_extent``), in one line
        naming it.
    """
    largest = float(np.max(extents))
    owner, box = ("contacts'", "their") if whose == "contacts" else ("object's", "its")
    rules = length_fields(part)
    radius_of = next((name for name, rule in rules.items() if ("radius", 1.0) in rule.fingertips), None)
    resolved: dict[str, float] = {}
    for name, rule in rules.items():
        given = getattr(part, name)
        if given is None:
            if rule.absent is not None and getattr(part, rule.needs) is not None:
                resolved[name] = rule.absent
            continue
        value = given.resolve(size)
        shown = f"{given}" if f"{given}" == f"{value:g}" else f"{given} (= {value:.6g})"
        radius = resolved.get(radius_of)
        if rule.least_radii is not None and radius is not None and value < rule.least_radii * radius:
            raise InvalidInputError(
                f"{flag_of(part, name)} {shown} is less than {_times_text(rule.least_radii)} "
                f"{flag_of(part, radius_of)} ({rule.least_radii * radius:.6g}): {rule.least_reason}"
            )
        if not value < rule.below_extent * largest:
            raise InvalidInputError(
                f"{flag_of(part, name)} {shown} is at least {_times_text(rule.below_extent)} the {owner} largest extent, "
                f"{largest:.6g} ({box} bounding box is {extents_text(extents)}): give it in the {owner} units, "
                f"or scale the {whose} with --scale S"
            )
        resolved[name] = value
    return resolved


@dataclass(frozen=True)
class FingertipLimits:
    """What the chunk worker skips a grasp by, in the contacts' units (``fingertip_limits`` of a run's record).

    radius : the fingertip radius R: the centres are p - R n (None: the contacts)
    closest : a grasp two of whose fingertip centres are closer than this is
        skipped (``rejected_fingers``, ``filter.fingers``); None: none is
    widest : a grasp two of whose fingertip centres are farther apart than
        this is skipped (``rejected_span``, ``fingertips``); None: none is
    """

    radius: float | None = None
    closest: float | None = None
    widest: float | None = None

    def __post_init__(self):
        for name in ("radius", "closest", "widest"):
            length = getattr(self, name)
            if length is not None and not (math.isfinite(float(length)) and length > 0):
                raise InvalidInputError(f"the fingertips' {name} must be a finite number > 0, got {length}")



def fingertip_limits(part) -> FingertipLimits:
    """The chunk worker's limits from the length fields of ``part`` (each in the contacts' units: resolved).

    The closest fingertip centres may be is the largest of the lengths that
    bound it (2R for fingertips of radius R), the widest the least of those
    that bound it.
    """
    found: dict[str, list[float]] = {"radius": [], "closest": [], "widest": []}
    for name, rule in length_fields(part).items():
        length = getattr(part, name)
        if not rule.fingertips or length is None:
            continue
        if length.percent:
            raise ValueError(f"{flag_of(part, name)} {length} is resolved in the object's units before the run")
        for limit, times in rule.fingertips:
            found[limit].append(times * float(length.value))
    return FingertipLimits(
        radius=found["radius"][0] if found["radius"] else None,
        closest=max(found["closest"], default=None),
        widest=min(found["widest"], default=None),
    )


def fingertip_skips(part_class, lengths: dict, closest: float, widest: float) -> tuple[tuple[str, str], ...]:
    """(count, why) for each of a run's lengths that skips a grasp whose fingertip centres are these far apart.

    Parameters
    ----------
    part_class : the record part the lengths are fields of (``parts.SamplingOptions``)
    lengths : field name -> value in the contacts' units (the run's; absent or None: not given)
    closest, widest : float
        The least and the largest distance between two of the grasp's fingertip centres (p - R n with the
        run's radius), as the chunk worker measures them (``fingertips.closest_of_centres``, ``span_of_centres``).
    """
    skips = []
    for name, rule in length_fields(part_class).items():
        value = lengths.get(name)
        if value is None or rule.counted is None:
            continue
        if any((limit == "closest" and closest < times * value) or (limit == "widest" and widest > times * value)
               for limit, times in rule.fingertips):  # the chunk worker's rules (filter.fingers, fingertips)
            skips.append((rule.counted, rule.because.format(value=value)))
    return tuple(skips)


def skipping_lengths(part, counts) -> dict[str, list[tuple[LengthRule, float]]]:
    """count name -> (rule, value) of the given lengths of ``part`` (resolved) that skip the grasps it counts,
    for each such count of ``counts`` (``record.Counts``) that is not 0."""
    found: dict[str, list[tuple[LengthRule, float]]] = {}
    for name, rule in length_fields(part).items():
        length = getattr(part, name)
        if rule.counted is not None and length is not None and getattr(counts, rule.counted):
            found.setdefault(rule.counted, []).append((rule, float(length.value)))
    return found


def counted_options(part) -> dict[str, tuple[str, ...]]:
    """count name -> the metadata keys of the options that skip the grasps it counts (``Counts.skipped_names``)."""
    counted: dict[str, tuple[str, ...]] = {}
    for item in fields(part):
        rule = item.metadata.get("length")
        if rule is not None and rule.counted is not None:
            counted[rule.counted] = counted.get(rule.counted, ()) + (item.metadata["recorded"].key,)
    return counted
