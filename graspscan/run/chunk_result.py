"""A chunk's result: its rows, counts and times (``ChunkResult``), and consecutive parts of a chunk joined."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..record import Counts

__all__ = ["ChunkResult", "Timing", "joined_results"]


@dataclass
class Timing:
    """Seconds a worker spent in each stage of a chunk (gathering counts as filter)."""

    filter_s: float = 0.0
    exact_s: float = 0.0

    def add(self, other: Timing) -> None:
        self.filter_s += other.filter_s
        self.exact_s += other.exact_s


@dataclass
class ChunkResult:
    """The force-closure grasps of ranks [start, stop).

    combinations : (m, 4) int64, rows i < j < k < l in rank order (the Dask
        executor's come back in the output's uint16/uint32, to travel light)
    margins : (m,) float32
    forces : (m, 12) float64 or None
        The force-closure certificates (``WorkOptions.certificates``).
    """

    start: int
    stop: int
    combinations: np.ndarray
    margins: np.ndarray
    counts: Counts = field(default_factory=Counts)
    timing: Timing = field(default_factory=Timing)
    forces: np.ndarray | None = None
    #: Labelled runs only (``RowOptions.labelled``): the rows are every kept
    #: grasp, not just the force-closure ones; reasons (m,) int8 are the filter's codes
    #: (``codes.Reason``), verdicts (m,) int8 ``codes.Verdict``, margins NaN where not computed.
    reasons: np.ndarray | None = None
    verdicts: np.ndarray | None = None
    #: ``WorkOptions.critical_friction`` only: (m,) float32 mu_min and (m,) bool
    #: whether its lower end is proved too (``exact.critical``).
    mu_min: np.ndarray | None = None
    mu_min_bracketed: np.ndarray | None = None


def joined_results(parts: list[ChunkResult]) -> ChunkResult:
    """One result for consecutive parts of a chunk (in rank order): rows concatenated, counts and times added."""
    counts, timing = Counts(), Timing()
    for part in parts:
        counts.add(part.counts)
        timing.add(part.timing)

    def joined(name: str) -> np.ndarray | None:  # an optional column (forces, labels): present in every part or none
        values = [getattr(part, name) for part in parts]
        return None if values[0] is None else np.concatenate(values)

    return ChunkResult(
        parts[0].start,
        parts[-1].stop,
        joined("combinations"),
        joined("margins"),
        counts,
        timing,
        forces=joined("forces"),
        reasons=joined("reasons"),
        verdicts=joined("verdicts"),
        mu_min=joined("mu_min"),
        mu_min_bracketed=joined("mu_min_bracketed"),
    )
