"""The whole filter: sound against the exact test, one verdict in every contact order.

The default run checks 12 families x 1,800 = 21,600 grasps at mu = tan 10°;
``pytest -m long`` checks 12 x 17,000 = 204,000 grasps at three friction
angles. No grasp with margin > tol_exact.margin may be rejected, and every
family must hold such grasps (else the check would pass vacuously); the
uncompiled run (``filter_reasons_reference``) gives the same reason codes on
the first REFERENCE_PER_FAMILY grasps of each.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import graspscan
from graspscan.constants import tol_exact
from graspscan.codes import Reason
from graspscan.filter import filter_reasons_reference

from tests import grasp_families
from tests.filter.common import MU, family_grasps

DEFAULT_PER_FAMILY = 1_800
LONG_PER_FAMILY = 17_000
REFERENCE_PER_FAMILY = 60  # the uncompiled run: ~4,000 grasps/s


def check_sound_and_agreeing(name: str, count: int, mu: float, salt: int = 0) -> dict:
    points, normals = family_grasps(name, count, salt)
    fast = graspscan.filter_reasons(points, normals, mu)
    reference = filter_reasons_reference(points[:REFERENCE_PER_FAMILY], normals[:REFERENCE_PER_FAMILY], mu)
    mismatches = np.flatnonzero(fast[:REFERENCE_PER_FAMILY] != reference)
    assert mismatches.size == 0, (
        f"{name}: {mismatches.size} grasps where the compiled and uncompiled reasons differ, "
        f"first {mismatches[:5].tolist()}: fast {fast[mismatches[:5]].tolist()} ref {reference[mismatches[:5]].tolist()}"
    )
    margins = graspscan.force_closure_margin(points, normals, mu)
    closure = margins > tol_exact.margin
    assert closure.any(), f"{name}: no force-closure grasp in the sample, so soundness is not tested"
    rejected_closure = np.flatnonzero(closure & (fast != Reason.PASSED))
    assert rejected_closure.size == 0, (
        f"{name}: filter rejected {rejected_closure.size} force-closure grasps, first {rejected_closure[:5].tolist()} "
        f"margins {margins[rejected_closure[:5]].tolist()} reasons {fast[rejected_closure[:5]].tolist()}"
    )
    non_closure = ~closure
    return {
        "grasps": count,
        "force_closure": int(closure.sum()),
        "rejected": int((fast != Reason.PASSED).sum()),
        "specificity": float(((fast != Reason.PASSED) & non_closure).sum() / max(non_closure.sum(), 1)),
    }


@pytest.mark.parametrize("name", sorted(grasp_families.ALL))
def test_filter_is_sound_and_compiled_equals_uncompiled(name):
    stats = check_sound_and_agreeing(name, DEFAULT_PER_FAMILY, MU)
    print(f"{name}: {stats}")


@pytest.mark.parametrize("name", sorted(grasp_families.ALL))
def test_verdict_is_the_same_in_all_24_contact_orders(name):
    """Reordering the contacts never changes pass/reject (300 grasps x 24 orders)."""
    points, normals = family_grasps(name, 300, salt=3)
    verdicts = np.array([
        graspscan.filter_reasons(points[:, list(o)], normals[:, list(o)], MU) == Reason.PASSED
        for o in itertools.permutations(range(4))
    ])
    dependent = np.flatnonzero((verdicts != verdicts[0]).any(axis=0))
    assert dependent.size == 0, f"{name}: verdict depends on the order for grasps {dependent[:5].tolist()}"


@pytest.mark.long
@pytest.mark.parametrize("angle", [5.0, 10.0, 30.0])
@pytest.mark.parametrize("name", sorted(grasp_families.ALL))
def test_filter_is_sound_and_agrees_on_204000_grasps(name, angle):
    check_sound_and_agreeing(name, LONG_PER_FAMILY, math.tan(math.radians(angle)), salt=1)


def test_specificity_on_random_polyhedral_grasps_is_reported(capsys):
    """Share of non-force-closure grasps the filter rejects (paper Table 1: 0.87 to 0.99)."""
    rows = {name: check_sound_and_agreeing(name, DEFAULT_PER_FAMILY, MU, salt=2) for name in ("box", "convex_hull")}
    with capsys.disabled():
        for name, stats in rows.items():
            print(f"\nspecificity at mu = tan 10 deg, {name}: {stats['specificity']:.4f} ({stats})")
    # A floor far below the target, to catch a filter that stopped rejecting.
    assert all(stats["specificity"] > 0.5 for stats in rows.values())


def test_known_answers():
    """Box pinched on four faces passes; four contacts on one face and parallel normals are rejected."""
    pinch_points = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0.7, 0], [0, -0.7, 0]])
    pinch_normals = -pinch_points / np.linalg.norm(pinch_points, axis=1, keepdims=True)
    assert graspscan.positive_span_filter(pinch_points, pinch_normals, MU)
    one_face = np.array([[0.1, 0.2, 0.5], [-0.3, 0.1, 0.5], [0.2, -0.4, 0.5], [-0.1, -0.2, 0.5]])
    down = np.tile([0.0, 0.0, -1.0], (4, 1))
    assert graspscan.filter_reasons(one_face, down, MU) == Reason.FORCE
    staircase = np.array([[0.0, 0, 0], [1.0, 0, 0.3], [0, 1.0, -0.2], [1.0, 1.0, 0.1]])
    assert graspscan.filter_reasons(staircase, -down, MU) == Reason.FORCE


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError, match="shape"):
        graspscan.filter_reasons(np.zeros((5, 3)), np.ones((5, 3)), MU)
    with pytest.raises(ValueError, match="mu"):
        graspscan.positive_span_filter(np.zeros((4, 3)), np.ones((4, 3)), 0.0)
    with pytest.raises(ValueError, match="finite"):
        graspscan.positive_span_filter(np.full((4, 3), np.inf), np.ones((4, 3)), MU)


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64])
def test_inputs_are_computed_in_float64(dtype):
    """Integer and float32 input is converted once; the codes are those of the float64 values."""
    rng = np.random.default_rng(4)
    points = rng.integers(-2, 3, size=(500, 4, 3)).astype(float)
    normals = np.zeros((500, 4, 3))
    np.put_along_axis(normals, rng.integers(0, 3, size=(500, 4, 1)), rng.choice([-3.0, 3.0], size=(500, 4, 1)), axis=2)
    want = graspscan.filter_reasons(points, normals / 3, MU)
    assert len(set(want.tolist())) > 2
    np.testing.assert_array_equal(graspscan.filter_reasons(points.astype(dtype), normals.astype(dtype), MU), want)


def test_one_grasp_gives_a_scalar_and_no_grasps_an_empty_array():
    points, normals = family_grasps("box", 3)
    batch = graspscan.filter_reasons(points, normals, MU)
    assert np.ndim(graspscan.filter_reasons(points[1], normals[1], MU)) == 0
    assert graspscan.filter_reasons(points[1], normals[1], MU) == batch[1]
    assert graspscan.filter_reasons_reference(points[1], normals[1], MU) == batch[1]
    empty = graspscan.filter_reasons(np.zeros((0, 4, 3)), np.zeros((0, 4, 3)), MU)
    assert empty.shape == (0,) and empty.dtype == np.int8


def test_five_test_outcomes_name_the_first_failing_test():
    """five_test_outcomes (graspscan check): all five, no early exit; the reason is the first False."""
    points, normals = family_grasps("plane_torque_sets", 60)
    reasons = graspscan.filter_reasons(points, normals, MU)
    for p, n, reason in zip(points, normals, reasons):
        outcomes = graspscan.filter.five_test_outcomes(p, n, MU)
        assert len(outcomes) == 5 and all(isinstance(o, bool) for o in outcomes)
        assert reason == next((Reason(i + 1) for i, passes in enumerate(outcomes) if not passes), Reason.PASSED)
    assert set(reasons.tolist()) == set(Reason) - {Reason.FINGERS, Reason.SPAN}  # every outcome of the five tests (FINGERS, SPAN: the worker's)
    with pytest.raises(ValueError, match="one grasp"):
        graspscan.filter.five_test_outcomes(points, normals, MU)


@pytest.mark.parametrize("bad, message", [(np.nan, "finite"), (np.inf, "finite"), (0.0, "non-zero")])
def test_bad_normals_raise(bad, message):
    """NaN, inf and zero normals raise InvalidInputError naming the problem."""
    normals = np.tile(np.eye(3)[[0, 0, 1, 1]] * [[1], [-1], [1], [-1]], (3, 1, 1))
    normals[1, 2] = bad
    with pytest.raises(ValueError, match=message):
        graspscan.filter_reasons(np.zeros((3, 4, 3)), normals, MU)
    with pytest.raises(ValueError, match=message):
        graspscan.filter_reasons_reference(np.zeros((3, 4, 3)), normals, MU)


@pytest.mark.parametrize("shape", [(4,), (3, 3), (2, 3, 3), (2, 4, 2), (2, 4, 3, 1)])
def test_bad_shapes_raise(shape):
    with pytest.raises(ValueError, match="shape"):
        graspscan.filter_reasons(np.ones(shape), np.ones(shape), MU)
