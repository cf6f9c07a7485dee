"""The friction each grasp needs (``exact.critical``): a proved bracket around Clarabel's bisected root."""

from __future__ import annotations

import math

import numpy as np
import pytest

from graspscan.constants import CRITICAL_FRICTION_FLOOR, CRITICAL_FRICTION_WIDTH, tol_exact
from graspscan.exact import decide
from graspscan.exact.clarabel_socp import ClarabelSOCP
from graspscan.exact.critical import bisected_with_clarabel, critical_frictions, lower_end, proved_ends
from graspscan.exact.critical_kernels import float32_at_least
from graspscan.exact.grasp_matrix import contact_frames, grasp_matrices, normalized_positions
from graspscan.codes import Verdict
from tests import grasp_families

#: The run's friction: 20 degrees, twice the default.
MU = math.tan(math.radians(20))

#: Families whose force-closure grasps are bracketed (sample sizes kept small: Clarabel bisects each).
FAMILIES = ["box", "sphere", "cylinder", "convex_hull", "coplanar", "plane_torque_sets", "perturbed_normals"]


def force_closure_grasps(name: str, count: int, rng: int = 3):
    """The force-closure grasps at MU of ``count`` grasps of a family, and the exact stage's answer on them."""
    family = {**grasp_families.ALL, **grasp_families.ILL_CONDITIONED}[name]
    points, normals = family(np.random.default_rng(rng), count)
    normals = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    decided = decide(points, normals, MU)
    closure = decided.verdict == Verdict.FORCE_CLOSURE
    assert closure.any(), name  # the family holds force-closure grasps, so the comparison can fail
    return points[closure], normals[closure], decided[closure]


def clarabel_root(points, normals, low: float, high: float, steps: int = 40) -> float:
    """Bisection on Clarabel's own t*(mu) > mu tol_exact.margin (tight profile, no certificates): the oracle."""
    g = grasp_matrices(normalized_positions(points[None]), normals[None], contact_frames(normals[None]))
    for _ in range(steps):
        middle = 0.5 * (low + high)
        t = ClarabelSOCP(middle, "tight").solve(g)[0][0]
        low, high = (low, middle) if t > middle * tol_exact.margin else (middle, high)
    return 0.5 * (low + high)


@pytest.mark.parametrize("name", FAMILIES)
def test_clarabels_bisected_critical_friction_lies_inside_the_proved_bracket(name):
    points, normals, decided = force_closure_grasps(name, 300)
    found = critical_frictions(points, normals, MU, decided.forces, decided.t_lo)
    rows = np.flatnonzero(found.mu_min > CRITICAL_FRICTION_FLOOR)[:6]
    assert rows.size and found.bracketed[rows].all()
    for row in rows:
        hi = float(found.mu_min[row])
        lo = float(lower_end(found.mu_min[row]))
        root = clarabel_root(points[row], normals[row], 0.5 * lo, 2.0 * hi)
        # Clarabel's t is within ~1e-12 of t*: its root lies in the bracket up to that much
        assert lo * (1 - 1e-9) <= root <= hi * (1 + 1e-9), (name, row, lo, root, hi)


def test_every_bracket_is_proved_again_from_scratch_at_its_stored_float32_values():
    points, normals, decided = force_closure_grasps("box", 120)
    found = critical_frictions(points, normals, MU, decided.forces, decided.t_lo)
    assert found.mu_min.dtype == np.float32 and (found.mu_min <= np.float32(MU) * (1 + 1e-7)).all()
    upper, lower = proved_ends(points[:25], normals[:25], found.mu_min[:25], found.bracketed[:25])
    assert upper.all() and lower.all()


def test_a_lowered_or_raised_mu_min_fails_the_re_proof():
    """What verify relies on: mu_min 1% lower is not force closure, 1% higher still is at its lower end."""
    points, normals, decided = force_closure_grasps("sphere", 60)
    found = critical_frictions(points, normals, MU, decided.forces, decided.t_lo)
    rows = np.flatnonzero(found.bracketed)[:4]
    lowered, _ = proved_ends(points[rows], normals[rows], found.mu_min[rows] * np.float32(0.99), found.bracketed[rows])
    _, raised = proved_ends(points[rows], normals[rows], found.mu_min[rows] * np.float32(1.01), found.bracketed[rows])
    assert not lowered.any() and not raised.any()


def test_the_compiled_search_and_clarabels_bisection_give_overlapping_brackets():
    points, normals, decided = force_closure_grasps("cylinder", 200)
    found = critical_frictions(points, normals, MU, decided.forces, decided.t_lo)
    for row in np.flatnonzero(found.bracketed)[:4]:
        hi, bracketed = bisected_with_clarabel(points[row], normals[row], MU)
        assert bracketed
        # both brackets hold the root: [lo, hi] and [lo', hi'] intersect
        assert lower_end(hi) <= found.mu_min[row] and lower_end(found.mu_min[row]) <= hi
        assert not found.by_clarabel[row]


def test_method_clarabel_bisects_every_grasp():
    points, normals, decided = force_closure_grasps("box", 40)
    found = critical_frictions(points[:3], normals[:3], MU, decided.forces[:3], decided.t_lo[:3], method="clarabel")
    assert found.by_clarabel.all() and (found.solves == 0).all()


def test_grasps_that_need_no_friction_stop_at_the_floor_and_claim_no_lower_end():
    """Two contacts on each of two opposite faces whose segments cross: force closure at any mu > 0."""
    points = np.array([[[-1.0, 0.5, 0.0], [-1.0, -0.5, 0.0], [1.0, 0.0, 0.5], [1.0, 0.0, -0.5]]])
    normals = np.array([[[1.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]]])
    decided = decide(points, normals, MU)
    assert decided.verdict[0] == Verdict.FORCE_CLOSURE
    found = critical_frictions(points, normals, MU, decided.forces, decided.t_lo)
    assert found.mu_min[0] <= CRITICAL_FRICTION_FLOOR and not found.bracketed[0]
    upper, lower = proved_ends(points, normals, found.mu_min, found.bracketed)
    assert upper.all() and lower.all()
    points, normals, decided = force_closure_grasps("antipodal_pairs", 40)  # the family's pairs need none either
    found = critical_frictions(points, normals, MU, decided.forces, decided.t_lo)
    assert (found.mu_min <= CRITICAL_FRICTION_FLOOR).all() and not found.bracketed.any()


@pytest.mark.parametrize("x", [0.1, 0.7, math.tan(math.radians(10)), math.tan(math.radians(20)), 2.0**-30 * 3])
def test_float32_at_least_never_rounds_below(x):
    """A float32 column must hold a value at or above the proved end: plain rounding to nearest goes below for 0.7."""
    up = float32_at_least(x)
    assert up >= x and float(np.float32(up)) == up
    assert float(np.nextafter(np.float32(up), np.float32(0))) < x  # the smallest such float32


def test_the_lower_end_is_the_stored_value_times_one_minus_the_width_in_float64():
    mu_min = np.float32(0.2)
    assert lower_end(mu_min) == float(mu_min) * (1.0 - CRITICAL_FRICTION_WIDTH)


@pytest.mark.long
@pytest.mark.parametrize("name", sorted({**grasp_families.ALL, **grasp_families.ILL_CONDITIONED}))
def test_many_brackets_of_every_family_hold_clarabels_root(name):
    """200 grasps of each family (fewer where fewer are force closure), each bracket against Clarabel's bisection."""
    points, normals, decided = force_closure_grasps(name, 600, rng=11)
    found = critical_frictions(points, normals, MU, decided.forces, decided.t_lo)
    for row in np.flatnonzero(found.mu_min > CRITICAL_FRICTION_FLOOR)[:200]:
        hi = float(found.mu_min[row])
        lo = float(lower_end(found.mu_min[row])) if found.bracketed[row] else 0.0
        root = clarabel_root(points[row], normals[row], 0.5 * (lo or CRITICAL_FRICTION_FLOOR), 2.0 * hi)
        assert lo * (1 - 1e-9) <= root <= hi * (1 + 1e-9), (name, row, lo, root, hi)
