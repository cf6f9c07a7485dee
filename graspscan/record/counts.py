"""What a run (or a chunk) did with its grasps: ``Counts``, the one list of a run's counts."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

__all__ = ["Counts"]


def _later(doc: str):
    """A count that later versions added: a file of an earlier version has none, read as 0."""
    return field(default=0, metadata={"later": True, "doc": doc})


@dataclass
class Counts:
    """What a run (or a chunk) did with its grasps.

    grasps = rejected_fingers + rejected_force + rejected_torque +
    exact_checks, and exact_checks >= force_closure + undecided.
    ``rejected_fingers``: grasps with two fingertips that overlap (centres
    p - R n closer than 2R, ``SamplingOptions.finger_radius``), never tested.
    ``undecided``: grasps the exact stage could prove neither force closure
    nor not (``exact.certificate``); they are not written (treated as not
    force closure).
    """

    grasps: int = 0
    rejected_force: int = 0
    rejected_torque: int = 0
    exact_checks: int = 0
    force_closure: int = 0
    undecided: int = _later("grasps the exact stage left undecided")
    clarabel: int = _later("exact checks that went to Clarabel (--exact auto: those the compiled stage left)")
    rejected_fingers: int = _later("grasps skipped because two of their fingertips would overlap (filter.fingers)")

    def add(self, other: Counts) -> None:
        for name, value in asdict(other).items():
            setattr(self, name, getattr(self, name) + value)

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Every count's name."""
        return tuple(item.name for item in fields(cls))

    @classmethod
    def required_names(cls) -> tuple[str, ...]:
        """The counts every file has (the later ones are 0 when a file lacks them)."""
        return tuple(item.name for item in fields(cls) if not item.metadata.get("later"))
