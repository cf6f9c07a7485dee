"""The bounded step is the QP's minimiser inside its limits, checked against Clarabel, and never leaves them."""

from __future__ import annotations

import clarabel
import numpy as np
import pytest
from scipy import sparse

from graspscan.hand.bounded_step import bounded_least_squares


def clarabel_minimiser(h, g, lower, upper, rows, row_lower, row_upper) -> np.ndarray:
    """The same QP solved by Clarabel (interior point, tight tolerances): an independent answer."""
    n = len(g)
    eye = np.eye(n)
    c = np.vstack([eye, -eye, rows, -rows])
    d = np.concatenate([upper, -lower, row_upper, -row_lower])
    finite = np.isfinite(d)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix(np.triu(h)), -g, sparse.csc_matrix(c[finite]), d[finite], [clarabel.NonnegativeConeT(int(finite.sum()))],
        settings,
    )
    return np.asarray(solver.solve().x)


def random_problem(rng: np.random.Generator, n: int = 12, m: int = 3):
    j = rng.normal(size=(n + 4, n))
    h = j.T @ j + 1e-3 * np.eye(n)
    g = 3.0 * rng.normal(size=n)
    lower, upper = -rng.uniform(0.0, 0.5, size=n), rng.uniform(0.0, 0.5, size=n)
    lower[rng.random(n) < 0.2] = -np.inf
    upper[rng.random(n) < 0.2] = np.inf
    lower[0] = 0.0  # a joint at its limit
    rows = rng.normal(size=(m, n))
    row_lower, row_upper = -rng.uniform(0.0, 0.3, size=m), rng.uniform(0.0, 0.3, size=m)
    return h, g, lower, upper, rows, row_lower, row_upper


@pytest.mark.parametrize("seed", range(20))
def test_the_step_is_the_qps_minimiser_inside_every_bound(seed):
    problem = random_problem(np.random.default_rng(seed))
    h, g, lower, upper, rows, row_lower, row_upper = problem
    x, _ = bounded_least_squares(*problem)
    assert np.all(x >= lower - 1e-12) and np.all(x <= upper + 1e-12)
    assert np.all(rows @ x >= row_lower - 1e-12) and np.all(rows @ x <= row_upper + 1e-12)
    reference = clarabel_minimiser(*problem)
    objective = lambda y: 0.5 * y @ h @ y - g @ y  # noqa: E731
    assert objective(x) <= objective(reference) + 1e-9 * max(1.0, abs(objective(reference)))
    assert np.allclose(x, reference, atol=1e-6)


def test_an_inactive_bound_changes_nothing():
    """With bounds far away the step is the unconstrained minimiser H^-1 g."""
    rng = np.random.default_rng(3)
    h, g, *_ = random_problem(rng)
    n = len(g)
    x, active = bounded_least_squares(h, g, np.full(n, -1e6), np.full(n, 1e6))
    assert np.allclose(x, np.linalg.solve(h, g)) and not active.any()


def test_a_warm_working_set_gives_the_same_step():
    problem = random_problem(np.random.default_rng(5))
    cold, active = bounded_least_squares(*problem)
    h, g, lower, upper, rows, row_lower, row_upper = problem
    warm, _ = bounded_least_squares(h, g, lower, upper, rows, row_lower, row_upper, active)
    assert np.allclose(cold, warm, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_the_compiled_step_is_its_python_source(seed):
    """The compiled active-set kernel and its readable source give the same step and working set, cold and warm."""
    from graspscan.compiled.loader import compiled_kernels
    from graspscan.constants import tol_hand
    from graspscan.hand.bounded_step import _constraints
    from graspscan.hand.step_kernels import active_set_step

    h, g, lower, upper, rows, row_lower, row_upper = random_problem(np.random.default_rng(seed), n=25, m=4)
    c, d = _constraints(lower, upper, rows, row_lower, row_upper)
    guess = np.zeros(len(d), dtype=bool)
    for _ in range(2):  # cold, then warm from the working set found
        answers = []
        for step in (active_set_step, compiled_kernels().active_set_step):
            working, x = guess & (d <= tol_hand.active_set), np.empty(len(g))
            steps = step(h, g, c, d, working, x, tol_hand.active_set, tol_hand.dependent_rows)
            answers.append((steps, working, x))
        (steps, working, x), (compiled_steps, compiled_working, compiled_x) = answers
        assert steps == compiled_steps > 0 and np.array_equal(working, compiled_working)
        assert np.allclose(x, compiled_x, rtol=0, atol=1e-13)
        guess = working


def box_problem(rng: np.random.Generator, n: int, m: int, degenerate: bool):
    """A step's problem in ``box_step``'s layout: bounds on every unknown, then m two-sided rows.

    ``degenerate``: about a third of the bounds at 0 (the pose on a limit) and a row twice another (dependent).
    """
    j = rng.normal(size=(n + 4, n))
    h = j.T @ j + 1e-3 * np.eye(n)
    g = 3.0 * rng.normal(size=n)
    rows = rng.normal(size=(m, n))
    d = np.concatenate([rng.uniform(0.0, 0.5, size=2 * n), rng.uniform(0.0, 0.3, size=2 * m)])
    if degenerate:
        rows[1] = 2.0 * rows[0]
        d[rng.random(len(d)) < 0.3] = 0.0
    eye = np.eye(n)
    return h, g, rows, np.vstack([eye, -eye, rows, -rows]), d


@pytest.mark.parametrize("seed", range(40))
def test_the_box_step_is_the_general_step(seed):
    """``box_step`` takes the general method's iterations to the same working set and the same step, bit for bit,
    cold and then warm from the working set found (with the bounds moved, as the next step's are)."""
    from graspscan.constants import tol_hand
    from graspscan.hand.box_step_kernels import box_step, box_step_space
    from graspscan.hand.step_kernels import active_set_step

    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(3, 12)), int(rng.integers(2, 4))
    h, g, rows, c, d = box_problem(rng, n, m, degenerate=seed % 2 == 1)
    guess, space = np.zeros(len(d), dtype=bool), box_step_space(n, m)
    for _ in range(3):
        general_working, box_working = guess & (d <= tol_hand.active_set), guess & (d <= tol_hand.active_set)
        general_x, box_x = np.empty(n), np.empty(n)
        steps = active_set_step(h, g, c, d, general_working, general_x, tol_hand.active_set, tol_hand.dependent_rows)
        assert box_step(h, g, rows, d, box_working, box_x, tol_hand.active_set, tol_hand.dependent_rows, space) == steps > 0
        assert np.array_equal(box_working, general_working) and np.array_equal(box_x, general_x)
        guess = general_working
        d = np.where(guess, d, d * rng.uniform(0.5, 1.5, size=len(d)))


def test_the_box_step_restarts_a_dependent_working_set_as_the_general_step_does(monkeypatch):
    """A guessed working set holding a row and its double (dependent): both methods refuse its S_ww, start afresh
    and end at one answer."""
    from graspscan.constants import tol_hand
    from graspscan.hand import box_step_kernels, step_kernels
    from graspscan.hand.box_step_kernels import box_step, box_step_space
    from graspscan.hand.step_kernels import active_set_step

    refused, factor = [], step_kernels._cholesky

    def counted(a, n, low):
        factored = factor(a, n, low)
        refused.append(not factored)
        return factored

    monkeypatch.setattr(step_kernels, "_cholesky", counted)
    monkeypatch.setattr(box_step_kernels, "_cholesky", counted)

    h, g, rows, c, d = box_problem(np.random.default_rng(7), 6, 2, degenerate=True)
    n = len(g)
    d[2 * n:2 * n + 2] = 0.0
    guess = np.zeros(len(d), dtype=bool)
    guess[2 * n:2 * n + 2] = True
    general_working, box_working, general_x, box_x = guess.copy(), guess.copy(), np.empty(n), np.empty(n)
    steps = active_set_step(h, g, c, d, general_working, general_x, tol_hand.active_set, tol_hand.dependent_rows)
    assert box_step(h, g, rows, d, box_working, box_x, tol_hand.active_set, tol_hand.dependent_rows, box_step_space(n, 2)) == steps > 0
    assert np.array_equal(box_working, general_working) and np.array_equal(box_x, general_x)
    assert sum(refused) == 2 and np.all(rows @ box_x <= d[2 * n:2 * n + 2] + 1e-12)


def test_a_nearly_dependent_working_set_is_dependent_by_the_tolerance():
    """Regression: the pivot test against ``tol_hand.dependent_rows`` compared with a flag that had overwritten the
    tolerance (0 * the largest diagonal), so only a pivot <= 0 made a working set dependent."""
    from graspscan.constants import tol_hand
    from graspscan.hand.step_kernels import _dependent_rows

    low = np.zeros((2, 2))
    for gap, dependent in ((1e-15, True), (1e-3, False)):
        sub = np.array([[1.0, 1.0], [1.0, 1.0 + gap]])  # positive definite: its factor exists, its last pivot is sqrt(gap)
        assert _dependent_rows(sub, 2, low, 1.0 + gap, tol_hand.dependent_rows) is dependent
    assert _dependent_rows(np.array([[1.0, 1.0], [1.0, 1.0]]), 2, low, 1.0, tol_hand.dependent_rows)
