"""The whole filter on ill-conditioned grasps.

Families from tests/grasp_families.py ``ILL_CONDITIONED``: near-coincident
pairs (1e-12 to 1e-4 apart), nearly collinear and nearly coplanar contacts,
normals perturbed by about 1e-9. On every grasp:

- ``filter_reasons`` and ``filter_reasons_reference`` (the same code run
  uncompiled) give the same reason;
- the pass/reject verdict is the same under all 24 orders of the contacts;
- sound: no rejected grasp is *proved* force closure. "Proved" is the
  exact stage (``force_closure_margin`` > 1e-4) confirmed by a primal
  certificate (tests/certified.py): the stage reports margin ~1 on grasps
  whose sigma_min / sigma_max ~ 1e-9 lets its residual move every slack
  (``FALSEFC`` below), and those are not force closure by its own rule.

Default run: a few hundred grasps per family and angle; ``-m long`` sweeps
tens of thousands.
"""

from __future__ import annotations

import itertools
import math
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import graspscan
from graspscan.codes import Reason
from graspscan.filter import filter_reasons_reference

from tests import grasp_families
from tests.certified import certified_margins

PROVED_MARGIN = 1e-4  # an exact margin comfortably above rounding
ORDERS = [list(order) for order in itertools.permutations(range(4))]


def family_grasps(name: str, count: int, salt: int = 0):
    rng = np.random.default_rng(zlib.crc32(name.encode()) + salt)
    return grasp_families.ILL_CONDITIONED[name](rng, count)


def verdicts_in_every_order(points, normals, mu, reference=False):
    """(24, K) bool: passes, for each order of the contacts."""
    run = filter_reasons_reference if reference else graspscan.filter_reasons
    return np.array([run(points[:, o], normals[:, o], mu) == Reason.PASSED for o in ORDERS])


def rejected_proved_force_closure(points, normals, mu, reasons, margins=None):
    """Indices of rejected grasps that are proved force closure (margin and certificate)."""
    margins = graspscan.force_closure_margin(points, normals, mu) if margins is None else margins
    suspects = np.flatnonzero((margins > PROVED_MARGIN) & (reasons != Reason.PASSED))
    if not suspects.size:
        return suspects
    return suspects[certified_margins(points[suspects], normals[suspects], mu) > 0.0]


def check_family(name, count, reference_count, mu, salt=0):
    points, normals = family_grasps(name, count, salt)
    fast = graspscan.filter_reasons(points, normals, mu)
    # compiled == uncompiled, reason by reason
    reference = filter_reasons_reference(points[:reference_count], normals[:reference_count], mu)
    differ = np.flatnonzero(reference != fast[:reference_count])
    assert differ.size == 0, f"{name}: reasons differ on {differ.tolist()[:5]}: {fast[differ[:5]]} vs {reference[differ[:5]]}"
    # the verdict in every order (compiled on all, uncompiled on a few)
    every = verdicts_in_every_order(points, normals, mu)
    dependent = np.flatnonzero((every != every[0]).any(axis=0))
    assert dependent.size == 0, f"{name}: verdict depends on the contact order for grasps {dependent.tolist()[:5]}"
    few = slice(0, max(reference_count // 10, 1))
    every_reference = verdicts_in_every_order(points[few], normals[few], mu, reference=True)
    assert (every_reference == every[0][few]).all(), f"{name}: reference verdict depends on the order"
    # soundness against proved force closure, on a sample that holds some
    margins = graspscan.force_closure_margin(points, normals, mu)
    closure = np.flatnonzero(margins > PROVED_MARGIN)[:20]
    assert closure.size and (certified_margins(points[closure], normals[closure], mu) > 0.0).any(), f"{name}: no proved force closure"
    unsound = rejected_proved_force_closure(points, normals, mu, fast, margins)
    assert unsound.size == 0, f"{name}: rejected proved force-closure grasps {unsound.tolist()[:5]}"
    return fast


@pytest.mark.parametrize("angle", [5.0, 10.0, 30.0])
@pytest.mark.parametrize("name", sorted(grasp_families.ILL_CONDITIONED))
def test_ill_conditioned_family_agrees_in_every_order_and_is_sound(name, angle):
    """600 grasps per family and angle (24 orders), the uncompiled run on 60 (6 in 24 orders)."""
    fast = check_family(name, 600, 60, math.tan(math.radians(angle)), salt=int(angle))
    assert (fast == Reason.PASSED).any() and (fast != Reason.PASSED).any()  # both verdicts occur


@pytest.mark.long
@pytest.mark.parametrize("angle", [5.0, 10.0, 20.0, 45.0])
@pytest.mark.parametrize("name", sorted(grasp_families.ILL_CONDITIONED))
def test_ill_conditioned_family_soak(name, angle):
    """Soak: 30,000 grasps per family and angle, the uncompiled run on 3,000."""
    check_family(name, 30_000, 3_000, math.tan(math.radians(angle)), salt=1_000 + int(angle))


@given(
    st.sampled_from(sorted(grasp_families.ILL_CONDITIONED)),
    st.integers(0, 2**32 - 1),
    st.sampled_from([5.0, 10.0, 20.0, 40.0]),
)
@settings(max_examples=25)
def test_hypothesis_ill_conditioned_grasp(name, seed, angle):
    """One grasp: compiled == uncompiled in each of the 24 orders, one verdict, and sound."""
    mu = math.tan(math.radians(angle))
    points, normals = grasp_families.ILL_CONDITIONED[name](np.random.default_rng(seed), 1)
    permuted_p = np.concatenate([points[:, o] for o in ORDERS])
    permuted_n = np.concatenate([normals[:, o] for o in ORDERS])
    fast = graspscan.filter_reasons(permuted_p, permuted_n, mu)
    reference = filter_reasons_reference(permuted_p, permuted_n, mu)
    np.testing.assert_array_equal(fast, reference)
    assert len(set((fast == Reason.PASSED).tolist())) == 1
    assert rejected_proved_force_closure(points, normals, mu, fast[:1]).size == 0


# --------------------------------------------------------------------------
# three ill-conditioned grasps where a filter can go wrong


def _grasp(text):
    rows = np.array([[float(x) for x in line.split()] for line in text.strip().splitlines()])
    return rows[:, :3], rows[:, 3:]


FIVE_DEGREES = _grasp("""
-0.42055834699391587 -0.08245124830609296 -4.5258337598799113e-10 -0.2585648633471705 -0.9659938982427679 1.444405477441211e-09
8.801503009149309e-05 0.06664401296469544 6.139412188664021e-10 0.3519036283764602 -0.936036236657258 -5.409787340946421e-10
-0.0529023207835853 -0.7838316204554173 -2.538679811283243e-10 -0.8357867475187426 0.54905419830108 -7.197819670608796e-11
-0.5623744710246878 0.21563320743715036 -2.235676966727243e-10 0.43108437278098827 -0.9023116221927001 1.1630207671163122e-10
""")
VIOL = _grasp("""
0.8435700391807293 -0.7043600603153579 1.3471643512015712 -1.0 0.0 0.0
0.8435700391807293 -1.4087201204073692 1.3471643507003086 -1.0 0.0 0.0
0.8435700391807293 -1.4087201199606758 1.34716435095094 -9.313225754828403e-10 1.0 0.0
0.8435700380617954 -0.7043600600920112 1.3471643507003086 9.313225754828403e-10 0.0 -1.0
""")
FALSEFC = _grasp("""
-0.19046537309058184 0.07267815373515307 0.8387220829147094 -0.0 -0.0 -1.0
0.4104882967418481 -0.4946937310665353 1.2853695063532447 0.0 1.0 0.0
0.41048829537695164 -0.49469373085694274 1.285369506126515 -0.0 -1.0 -0.0
-0.19046537289462842 0.07267815419590205 0.8387220842214574 0.0 0.0 1.0
""")


def reasons_in_every_order(grasp, mu):
    points, normals = grasp
    permuted_p, permuted_n = np.stack([points[o] for o in ORDERS]), np.stack([normals[o] for o in ORDERS])
    return graspscan.filter_reasons(permuted_p, permuted_n, mu), filter_reasons_reference(permuted_p, permuted_n, mu)


def test_five_degree_grasp_the_reference_passed_is_rejected_by_both_in_every_order():
    """Regression: a §4-style force test passed this grasp in one implementation and rejected it in another.

    Its normals span the plane z = 0 to within 1e-9: the four friction cones
    do not span R^3 (+-z sees them all at about 90 degrees), so the exact
    force test rejects it, whatever the order.
    """
    fast, reference = reasons_in_every_order(FIVE_DEGREES, math.tan(math.radians(5.0)))
    assert (fast == Reason.FORCE).all() and (reference == Reason.FORCE).all()


def test_grasp_with_a_dropped_1e_10_lever_arm_passes_in_every_order():
    """Regression: at 60 degrees the filter rejected this grasp, which Clarabel alone calls force closure.

    Contacts 1 and 2 are 4.5e-10 apart; their lever arm was taken as zero
    (tol_filter.coincident was 1e-9), which dropped a torque set. The exact stage
    proves it NOT force closure by its own definition (sigma_min(G) <=
    tol_exact.rank), so a rejection would be no soundness bug; the filter passes
    it in every order, compiled and uncompiled, and leaves it to the exact stage.
    """
    mu = math.tan(math.radians(60.0))
    assert certified_margins(*VIOL, mu) <= 0.0  # not proved force closure: sigma_min below tol_exact.rank
    fast, reference = reasons_in_every_order(VIOL, mu)
    assert (fast == Reason.PASSED).all() and (reference == Reason.PASSED).all()


def test_false_force_closure_of_two_1e_9_pinches_is_left_to_the_exact_stage():
    """Two pinches 1e-9 wide: not force closure (no certificate); the filter may only pass it, consistently."""
    mu = math.tan(math.radians(10.0))
    assert certified_margins(*FALSEFC, mu) <= 0.0
    fast, reference = reasons_in_every_order(FALSEFC, mu)
    np.testing.assert_array_equal(fast, reference)
    assert len(set((fast == Reason.PASSED).tolist())) == 1
