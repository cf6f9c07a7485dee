"""What a run (or a chunk) did with its grasps: ``Counts``, the one list of a run's counts."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

__all__ = ["Counts"]


def _later(doc: str, *, sparse: bool = False):
    """A count that later versions added: a file of an earlier version has none, read as 0.

    ``sparse``: a file records it only when it is not 0 (a run without the
    option it counts writes the counts it wrote before the option existed).
    """
    return field(default=0, metadata={"later": True, "doc": doc, "sparse": sparse})


@dataclass
class Counts:
    """What a run (or a chunk) did with its grasps.

    grasps = rejected_fingers + rejected_span + rejected_force +
    rejected_torque + exact_checks (``skipped`` is the first two), and
    exact_checks >= force_closure + undecided.
    ``rejected_fingers``: grasps with two fingertips that overlap (centres
    p - R n closer than 2R, ``SamplingOptions.finger_radius``) or are closer
    than the run's least spacing (``SamplingOptions.min_spacing``), never tested.
    ``rejected_span``: grasps whose fingertips fit but span more than the
    run's largest span (``SamplingOptions.max_span``), never tested.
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
    rejected_fingers: int = _later(
        "grasps skipped because two of their fingertips would overlap, or are closer than --min-spacing (filter.fingers)")
    rejected_span: int = _later("grasps skipped because their fingertips span more than --max-span (fingertips)", sparse=True)

    def add(self, other: Counts) -> None:
        for name, value in asdict(other).items():
            setattr(self, name, getattr(self, name) + value)

    def as_dict(self, every: bool = False) -> dict[str, int]:
        """The counts as a file records them: a sparse count only when it is not 0 (``every``: all of them)."""
        sparse = set() if every else {item.name for item in fields(self) if item.metadata.get("sparse")}
        return {name: value for name, value in asdict(self).items() if value or name not in sparse}

    @property
    def skipped(self) -> int:
        """The grasps skipped before the filter: their fingertips overlap, or span too wide."""
        return self.rejected_fingers + self.rejected_span

    @classmethod
    def skipped_names(cls) -> tuple[str, ...]:
        """The counts of grasps skipped before the filter (later counts: 0 when a file lacks them)."""
        return ("rejected_fingers", "rejected_span")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Every count's name."""
        return tuple(item.name for item in fields(cls))

    @classmethod
    def required_names(cls) -> tuple[str, ...]:
        """The counts every file has (the later ones are 0 when a file lacks them)."""
        return tuple(item.name for item in fields(cls) if not item.metadata.get("later"))
