"""Which candidate contacts a sampler may keep: admissibility tests on (points, normals).

A sampler draws candidates as usual and hands them to each ``Admissibility``
in turn; a candidate one of them refuses is counted against it (the first
that refuses it) and drawn again, so the n contacts returned all pass every
test and follow the sampler's distribution restricted to the admissible
surface. Two tests exist: ``edge_clearance`` (no contact within D of a sharp
edge, ``edges.py``) and ``reachable`` (a fingertip of radius R and its
approach from outside clear the object, ``reach.py``).

``Rejections`` tallies the refused candidates by test, for the run's line
("1,234 candidates rejected: 1,000 near an edge, 234 unreachable") and its
metadata.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Admissibility", "Rejections", "edge_clearance", "reachable"]


@dataclass(frozen=True)
class Admissibility:
    """One test a candidate contact must pass.

    key : str
        The test's name in the metadata's rejected counts (``"edge"``, ``"reach"``).
    label : str
        How a rejected candidate is described ("near an edge", "unreachable").
    test : callable
        ``test(points (m, 3), normals (m, 3) unit inward) -> (m,) bool``,
        True where the candidate is admissible.
    """

    key: str
    label: str
    test: Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Rejections:
    """Candidates refused, by test key (in the order the tests run), and how many draws were made."""

    counts: dict[str, int] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)
    drawn: int = 0

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def add(self, rule: Admissibility, count: int) -> None:
        self.labels.setdefault(rule.key, rule.label)
        self.counts[rule.key] = self.counts.get(rule.key, 0) + int(count)

    def breakdown(self) -> str:
        """'1,000 near an edge, 234 unreachable': the refusals by test."""
        return ", ".join(f"{count:,} {self.labels.get(key, key)}" for key, count in self.counts.items() if count)

    def describe(self) -> str:
        """'1,234 candidates rejected: 1,000 near an edge, 234 unreachable' ('' when none were)."""
        if not self.total:
            return ""
        noun = "candidate" if self.total == 1 else "candidates"
        return f"{self.total:,} {noun} rejected: {self.breakdown()}"


def first_refusal(rules, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(m,) int: the index of the first rule refusing each candidate, -1 where every rule admits it."""
    refusal = np.full(len(points), -1, dtype=np.int64)
    for index, rule in enumerate(rules):
        pending = np.flatnonzero(refusal < 0)
        if pending.size == 0:
            break
        admitted = np.asarray(rule.test(points[pending], normals[pending]), dtype=bool)
        refusal[pending[~admitted]] = index
    return refusal


def count_refusals(rules, refusal: np.ndarray, rejections: Rejections | None) -> None:
    """Add the refusals (``first_refusal``'s codes) to ``rejections``, by rule."""
    if rejections is None:
        return
    counts = np.bincount(refusal[refusal >= 0], minlength=len(rules))
    for rule, count in zip(rules, counts.tolist()):
        rejections.add(rule, count)


def screen(rules, points: np.ndarray, normals: np.ndarray, rejections: Rejections | None) -> np.ndarray:
    """(m,) bool: the candidates every rule admits; each refused one is counted against the first rule refusing it."""
    refusal = first_refusal(rules, points, normals)
    count_refusals(rules, refusal, rejections)
    return refusal < 0


def edge_clearance(edges, clearance: float) -> Admissibility:
    """No contact within ``clearance`` of one of ``edges`` (``edges.SharpEdges``)."""
    return Admissibility("edge", "near an edge", lambda points, normals: ~edges.near(points, clearance))


def reachable(test: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> Admissibility:
    """A fingertip resting on the contact, and its approach from outside, clear the object (``test``)."""
    return Admissibility("reach", "unreachable", test)
