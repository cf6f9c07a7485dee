"""Which analytic measure predicts holding: deciles, AUC and Spearman correlation, with their intervals.

For a simulated run (``graspscan simulate``'s ``sim_held`` and
``sim_max_load``, rows with a verdict only) and a quality column (margin,
epsilon_lo, p_fc, mu_min), oriented so that larger is better (``mu_min`` is
negated, ``io.order.SMALLEST_FIRST``):

- ``deciles``: the rows in ten groups of (nearly) equal size by the
  measure, each with its held share and 95% Wilson interval
  (``robust.wilson_interval``) and its mean ``sim_max_load``;
- ``auc``: the probability that a held row outscores a failed one (ties
  half; the Mann-Whitney statistic), 0.5 for a measure that says nothing;
- ``spearman``: the rank correlation of the measure with ``sim_max_load``;
- ``bootstrap``: a percentile interval of either, from resampled rows
  (seeded, so the same figures come back).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..io.order import SMALLEST_FIRST

__all__ = ["MEASURES", "Decile", "auc", "bootstrap", "deciles", "oriented", "spearman"]

#: The quality columns whose power to predict holding is measured, in this order.
MEASURES = ("margin", "epsilon_lo", "p_fc", "mu_min")


def oriented(values, column: str) -> np.ndarray:
    """The column's values as float64, larger is better (``mu_min`` negated)."""
    values = np.asarray(values, dtype=np.float64)
    return -values if column in SMALLEST_FIRST else values


@dataclass(frozen=True)
class Decile:
    """One group of rows by the measure: its median value, rows, held rows, share and interval, mean max load."""

    median: float
    rows: int
    held: int
    share: float
    low: float
    high: float
    mean_load: float


def deciles(values, held, loads, groups: int = 10) -> list[Decile]:
    """The rows in ``groups`` groups by ``values`` (ascending; ties in row order), each summarised (module docstring).

    Parameters
    ----------
    values : (K,) float
        The measure (as stored; finite rows only are grouped).
    held : (K,) bool
    loads : (K,) float
        ``sim_max_load``.
    """
    from .robust import wilson_interval

    values, held, loads = np.asarray(values, dtype=np.float64), np.asarray(held, dtype=bool), np.asarray(loads, dtype=np.float64)
    finite = np.isfinite(values)
    values, held, loads = values[finite], held[finite], loads[finite]
    found = []
    for group in np.array_split(np.argsort(values, kind="stable"), min(groups, len(values))):
        k, n = int(held[group].sum()), len(group)
        low, high = wilson_interval(k, n)
        found.append(Decile(float(np.median(values[group])), n, k, k / n, float(low), float(high), float(loads[group].mean())))
    return found


def auc(scores, labels) -> float:
    """P(score of a positive > score of a negative), ties counted half; NaN without both kinds."""
    from scipy.stats import rankdata

    scores, labels = np.asarray(scores, dtype=np.float64), np.asarray(labels, dtype=bool)
    positives, negatives = int(labels.sum()), int((~labels).sum())
    if not positives or not negatives:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[labels].sum() - positives * (positives + 1) / 2) / (positives * negatives))


def spearman(x, y) -> float:
    """Spearman's rank correlation; NaN when either is constant."""
    from scipy.stats import spearmanr

    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if len(x) < 2 or np.all(x == x[0]) or np.all(y == y[0]):
        return float("nan")
    return float(spearmanr(x, y).statistic)


def bootstrap(statistic: Callable, *columns, resamples: int = 1000, seed: int = 0, level: float = 0.95) -> tuple[float, float]:
    """The percentile interval of ``statistic(*columns)`` over ``resamples`` resamplings of the rows (NaN ones left out)."""
    rng = np.random.default_rng(seed)
    columns = [np.asarray(c) for c in columns]
    rows = len(columns[0])
    if rows < 2:
        return float("nan"), float("nan")
    values = []
    for _ in range(resamples):
        pick = rng.integers(0, rows, rows)
        value = statistic(*(c[pick] for c in columns))
        if np.isfinite(value):
            values.append(value)
    if not values:
        return float("nan"), float("nan")
    tail = 100 * (1 - level) / 2
    return float(np.percentile(values, tail)), float(np.percentile(values, 100 - tail))
