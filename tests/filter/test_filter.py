"""The whole filter: sound against the exact test, vectorized == reference.

The default run checks 12 families x 1,800 = 21,600 grasps at mu = tan 10°;
``pytest -m long`` checks 12 x 17,000 = 204,000 grasps at three friction
angles. Every grasp's reason code must be identical in both implementations,
and no grasp with margin > tol_exact.margin may be rejected.
"""

from __future__ import annotations

import itertools
import math
import zlib

import numpy as np
import pytest

import graspscan
from graspscan.constants import tol_exact
from graspscan.filter import filter_reasons_reference

from tests import grasp_families

MU = math.tan(math.radians(10.0))
DEFAULT_PER_FAMILY = 1_800
LONG_PER_FAMILY = 17_000


def family_grasps(name: str, count: int, salt: int = 0):
    rng = np.random.default_rng(zlib.crc32(name.encode()) + salt)
    return grasp_families.ALL[name](rng, count)


def check_sound_and_agreeing(name: str, count: int, mu: float, salt: int = 0) -> dict:
    points, normals = family_grasps(name, count, salt)
    fast = graspscan.filter_reasons(points, normals, mu)
    reference = filter_reasons_reference(points, normals, mu)
    mismatches = np.flatnonzero(fast != reference)
    assert mismatches.size == 0, (
        f"{name}: {mismatches.size} grasps where vectorized and reference reasons differ, "
        f"first {mismatches[:5].tolist()}: fast {fast[mismatches[:5]].tolist()} ref {reference[mismatches[:5]].tolist()}"
    )
    margins = graspscan.force_closure_margin(points, normals, mu)
    closure = margins > tol_exact.margin
    assert closure.any(), f"{name}: no force-closure grasp in the sample, so soundness is not tested"
    rejected_closure = np.flatnonzero(closure & (fast != 0))
    assert rejected_closure.size == 0, (
        f"{name}: filter rejected {rejected_closure.size} force-closure grasps, first {rejected_closure[:5].tolist()} "
        f"margins {margins[rejected_closure[:5]].tolist()} reasons {fast[rejected_closure[:5]].tolist()}"
    )
    non_closure = ~closure
    return {
        "grasps": count,
        "force_closure": int(closure.sum()),
        "rejected": int((fast != 0).sum()),
        "specificity": float(((fast != 0) & non_closure).sum() / max(non_closure.sum(), 1)),
    }


@pytest.mark.parametrize("name", sorted(grasp_families.ALL))
def test_filter_is_sound_and_vectorized_equals_reference(name):
    stats = check_sound_and_agreeing(name, DEFAULT_PER_FAMILY, MU)
    print(f"{name}: {stats}")


@pytest.mark.parametrize("name", sorted(grasp_families.ALL))
def test_verdict_is_the_same_in_all_24_contact_orders(name):
    """Reordering the contacts never changes pass/reject (vectorized, 300 grasps x 24 orders)."""
    points, normals = family_grasps(name, 300, salt=3)
    verdicts = np.array([
        graspscan.filter_reasons(points[:, list(o)], normals[:, list(o)], MU) == 0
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
    assert graspscan.filter_reasons(one_face, down, MU) == 1
    staircase = np.array([[0.0, 0, 0], [1.0, 0, 0.3], [0, 1.0, -0.2], [1.0, 1.0, 0.1]])
    assert graspscan.filter_reasons(staircase, -down, MU) == 1


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError, match="shape"):
        graspscan.filter_reasons(np.zeros((5, 3)), np.ones((5, 3)), MU)
    with pytest.raises(ValueError, match="mu"):
        graspscan.positive_span_filter(np.zeros((4, 3)), np.ones((4, 3)), 0.0)
    with pytest.raises(ValueError, match="finite"):
        graspscan.positive_span_filter(np.full((4, 3), np.inf), np.ones((4, 3)), MU)
