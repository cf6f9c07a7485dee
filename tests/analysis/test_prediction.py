"""Which measure predicts holding: AUC, Spearman, deciles with Wilson intervals, bootstrap intervals."""

from __future__ import annotations

import numpy as np
import pytest

from graspscan.analysis.prediction import auc, bootstrap, deciles, oriented, spearman


def brute_auc(scores, labels) -> float:
    """P(positive > negative) + P(tie) / 2 over every pair."""
    positives, negatives = scores[labels], scores[~labels]
    pairs = positives[:, None] - negatives[None, :]
    return float(((pairs > 0) + 0.5 * (pairs == 0)).mean())


def test_auc_is_the_pairwise_probability_with_ties_half():
    rng = np.random.default_rng(0)
    scores = rng.integers(0, 5, 60).astype(float)  # many ties
    labels = rng.random(60) < 0.4
    assert auc(scores, labels) == pytest.approx(brute_auc(scores, labels))
    assert auc(np.arange(4.0), np.array([False, False, True, True])) == 1.0
    assert np.isnan(auc(np.arange(3.0), np.ones(3, dtype=bool)))


def test_mu_min_is_oriented_so_that_larger_is_better():
    assert list(oriented([0.1, 0.3], "mu_min")) == [-0.1, -0.3]
    assert list(oriented([0.1, 0.3], "margin")) == [0.1, 0.3]


def test_spearman_is_the_rank_correlation():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    assert spearman(x, x**3) == pytest.approx(1.0) and spearman(x, -x) == pytest.approx(-1.0)
    assert np.isnan(spearman(x, np.ones(4)))


def test_deciles_have_equal_groups_and_wilson_intervals():
    values = np.arange(100.0)
    held = values >= 50
    groups = deciles(values, held, held * 4.0)
    assert [g.rows for g in groups] == [10] * 10
    assert [g.share for g in groups] == [0.0] * 5 + [1.0] * 5
    assert all(g.low <= g.share <= g.high for g in groups)
    assert groups[0].high > 0 and groups[-1].low < 1  # an interval, not a point
    assert groups[-1].mean_load == 4.0 and groups[-1].median == pytest.approx(94.5)


def test_bootstrap_is_seeded_and_brackets_the_estimate():
    rng = np.random.default_rng(1)
    scores = rng.normal(size=200)
    labels = scores + rng.normal(size=200) > 0
    low, high = bootstrap(auc, scores, labels)
    assert low < auc(scores, labels) < high
    assert bootstrap(auc, scores, labels) == (low, high)
