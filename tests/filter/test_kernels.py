"""The compiled filter (graspscan/filter/kernels.py) gives today's reason codes.

On every grasp family of tests/grasp_families.py (regular, degenerate,
ill-conditioned), in all 24 orders of the contacts, the kernel's reason code
is identical to the vectorized filter's (``span.reasons_of``) and to the
one-grasp reference's (``span.filter_reasons_reference``); on every grasp of
40 contacts sampled on the bundled box it equals ``reasons_of``. Its
unranking is ``combinations.combinations_from_ranks``, up to the top ranks of
n = 100,000. And the kernels run uncompiled (NUMBA_DISABLE_JIT=1, the
readable form) give the compiled codes, so the two cannot drift apart.

Default run: 300 grasps per family against the vectorized filter and 6 per
family against the (slow) reference, each in 24 orders; ``-m long``: 3,000
and 60.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
import zlib
from math import comb
from pathlib import Path

import numpy as np
import pytest

import graspscan
from graspscan.ranks import MAX_CONTACTS, combinations_from_ranks, grasp_count
from graspscan.constants import tol_filter
from graspscan.filter import kernels
from graspscan.filter import PASSED, filter_reasons_reference, five_test_outcomes, friction_half_angle, reasons_of
from graspscan.validation import check_grasps

from tests import grasp_families

REPO = Path(__file__).resolve().parents[2]
BOX = REPO / "meshes" / "box.stl"
MU = math.tan(math.radians(10.0))
THETA = friction_half_angle(MU)
TOLERANCES = kernels.filter_tolerances()
ORDERS = [list(order) for order in itertools.permutations(range(4))]
FAMILIES = {**grasp_families.ALL, **grasp_families.ILL_CONDITIONED}
#: The filter passes every grasp of this family at these angles (two antipodal
#: pairs: each lever arm to the partner lies inside the partner's cone line, a
#: PLANE torque set, and the sets of the two pairs span): its check compares
#: passes only, which still fails if the kernel rejects one.
ONLY_PASSING = {"antipodal_pairs"}


def family_grasps(name: str, count: int, salt: int = 0):
    rng = np.random.default_rng(zlib.crc32(name.encode()) + salt)
    return FAMILIES[name](rng, count)


def kernel_reasons(points, normals, theta=THETA):
    return kernels.reasons_of_grasps(np.ascontiguousarray(points), np.ascontiguousarray(normals), theta, *TOLERANCES)


def assert_same(name, kernel, other, what):
    differ = np.flatnonzero(kernel != other)
    assert differ.size == 0, (
        f"{name}: kernel and {what} differ on {differ.size} grasps, first {differ[:5].tolist()}: "
        f"kernel {kernel[differ[:5]].tolist()} vs {other[differ[:5]].tolist()}"
    )


def assert_not_vacuous(name, reasons):
    """The family has passing and rejected grasps (or, for ONLY_PASSING, passes only)."""
    passing = np.count_nonzero(reasons == PASSED)
    if name in ONLY_PASSING:
        assert passing == reasons.size, f"{name}: expected the filter to pass every grasp"
        return
    assert 0 < passing < reasons.size, f"{name}: {passing} of {reasons.size} grasps pass; the check would be vacuous"


def check_against_vectorized(name, count, theta, salt=0):
    points, normals = family_grasps(name, count, salt)
    every = []
    for order in ORDERS:
        p, n = np.ascontiguousarray(points[:, order]), np.ascontiguousarray(normals[:, order])
        kernel = kernel_reasons(p, n, theta)
        assert_same(f"{name}, order {order}", kernel, reasons_of(p, n, theta), "reasons_of")
        every.append(kernel)
    assert_not_vacuous(name, np.concatenate(every))


def check_against_reference(name, count, pick, theta, salt=0):
    """``pick`` grasps of ``count``, half passing and half rejected where the family has both."""
    mu = math.tan(theta)
    theta = friction_half_angle(mu)  # the reference takes mu: give the kernel the angle it uses
    points, normals = family_grasps(name, count, salt)
    reasons = kernel_reasons(points, normals, theta)
    passing, rejected = np.flatnonzero(reasons == PASSED), np.flatnonzero(reasons != PASSED)
    chosen = np.concatenate([passing[: pick // 2], rejected[: pick - min(pick // 2, passing.size)]])
    points, normals = points[chosen], normals[chosen]
    every = []
    for order in ORDERS:
        p, n = points[:, order], normals[:, order]
        # filter_reasons_reference normalises through check_grasps, then each
        # test normalises again: give the kernel the check_grasps normals.
        _, unit_once, _ = check_grasps(p, n)
        kernel = kernel_reasons(p, unit_once, theta)
        assert_same(f"{name}, order {order}", kernel, filter_reasons_reference(p, n, mu), "filter_reasons_reference")
        every.append(kernel)
    assert_not_vacuous(name, np.concatenate(every))


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_kernel_equals_vectorized_filter_on_every_family_in_all_24_orders(name):
    check_against_vectorized(name, 300, THETA)


@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_kernel_equals_reference_filter_on_every_family_in_all_24_orders(name):
    check_against_reference(name, 300, 6, THETA)


@pytest.mark.long
@pytest.mark.parametrize("angle", [5.0, 10.0, 30.0])
@pytest.mark.parametrize("name", sorted(FAMILIES))
def test_kernel_equals_both_filters_soak(name, angle):
    theta = math.radians(angle)
    check_against_vectorized(name, 3_000, theta, salt=1)
    check_against_reference(name, 3_000, 60, theta, salt=2)


# --------------------------------------------------------------------------
# ranks in, reasons out, on the bundled box


@pytest.fixture(scope="module")
def box40():
    contacts = graspscan.sample_contacts(graspscan.load_mesh(BOX), 40, rng=7)
    return np.ascontiguousarray(contacts.points), np.ascontiguousarray(contacts.normals)


def vectorized_reasons_of_ranks(points, normals, ranks):
    combos = combinations_from_ranks(ranks, len(points))
    return reasons_of(points[combos], normals[combos], THETA)


def test_reasons_of_ranks_equals_vectorized_on_every_grasp_of_40_box_contacts(box40):
    points, normals = box40
    total = grasp_count(40)
    kernel = kernels.reasons_of_ranks(points, normals, 0, total, THETA, *TOLERANCES)
    expected = vectorized_reasons_of_ranks(points, normals, np.arange(total))
    assert_same("box n = 40", kernel, expected, "reasons_of")
    counts = np.bincount(kernel, minlength=6)
    assert counts[0] > 0 and counts[1] > 0 and counts[2:].sum() > 0, counts


def test_rank_ranges_and_rank_arrays_give_the_same_codes(box40):
    points, normals = box40
    total = grasp_count(40)
    whole = kernels.reasons_of_ranks(points, normals, 0, total, THETA, *TOLERANCES)
    for start, stop in ((0, 0), (0, 1), (12_345, 12_346), (5_000, 17_777), (total - 999, total)):
        part = kernels.reasons_of_ranks(points, normals, start, stop, THETA, *TOLERANCES)
        np.testing.assert_array_equal(part, whole[start:stop])
    ranks = np.sort(np.random.default_rng(3).choice(total, 5_000, replace=False))
    ranks[100:200] = np.arange(ranks[99] + 1, ranks[99] + 101)  # runs of consecutive ranks too
    ranks = np.unique(ranks)
    np.testing.assert_array_equal(kernels.reasons_of_rank_array(points, normals, ranks, THETA, *TOLERANCES), whole[ranks])


def test_survivors_are_the_passing_grasps_and_counts_add_up(box40):
    points, normals = box40
    start, stop = 1_000, 61_000
    reasons = kernels.reasons_of_ranks(points, normals, start, stop, THETA, *TOLERANCES)
    combos, ranks, force, torque = kernels.survivors_of_ranks(points, normals, start, stop, THETA, *TOLERANCES)
    passing = start + np.flatnonzero(reasons == PASSED)
    np.testing.assert_array_equal(ranks, passing)
    np.testing.assert_array_equal(combos, combinations_from_ranks(passing, 40))
    assert combos.dtype == np.int64 and combos.shape == (passing.size, 4)
    assert force == np.count_nonzero(reasons == 1) and torque == np.count_nonzero(reasons >= 2)
    assert passing.size + force + torque == stop - start
    sample = np.arange(start, stop, 7)
    combos_a, ranks_a, force_a, torque_a = kernels.survivors_of_rank_array(points, normals, sample, THETA, *TOLERANCES)
    chosen = reasons[sample - start]
    np.testing.assert_array_equal(ranks_a, sample[chosen == PASSED])
    np.testing.assert_array_equal(combos_a, combinations_from_ranks(ranks_a, 40))
    assert (force_a, torque_a) == (np.count_nonzero(chosen == 1), np.count_nonzero(chosen >= 2))


def test_bad_rank_ranges_and_normals_raise_value_error(box40):
    points, normals = box40
    total = grasp_count(40)
    for start, stop in ((-1, 3), (5, 4), (0, total + 1)):
        with pytest.raises(ValueError, match="rank range"):
            kernels.reasons_of_ranks(points, normals, start, stop, THETA, *TOLERANCES)
    with pytest.raises(ValueError, match="ranks"):
        kernels.reasons_of_rank_array(points, normals, np.array([0, total]), THETA, *TOLERANCES)
    zero = normals.copy()
    zero[3] = 0.0
    with pytest.raises(ValueError, match="non-zero"):
        kernels.reasons_of_ranks(points, zero, 0, 10, THETA, *TOLERANCES)
    with pytest.raises(ValueError, match="shape"):
        kernels.reason_of_grasp(points[:3], normals[:3], THETA, *TOLERANCES)


# --------------------------------------------------------------------------
# unranking


def test_unranking_equals_combinations_from_ranks_for_small_n():
    for n in (4, 5, 9, 23):
        total = grasp_count(n)
        expected = combinations_from_ranks(np.arange(total), n)
        combo = kernels.combination_from_rank(0, n)
        for rank in range(total):
            assert kernels.combination_from_rank(rank, n) == tuple(expected[rank]), (n, rank)
            assert combo == tuple(expected[rank]), (n, rank)  # the successor chain
            combo = kernels.next_combination(*combo, n)


def test_unranking_is_exact_near_the_top_of_n_100000():
    """int64 exactness: C(100000, 4) ~ 4.2e18, near 2**63; ranks at both ends and in between."""
    n = 100_000
    total = grasp_count(n)
    rng = np.random.default_rng(11)
    ranks = np.unique(np.concatenate([
        np.arange(total - 2_000, total), np.arange(0, 500), rng.integers(0, total, 2_000, dtype=np.int64),
        total - 1 - rng.integers(0, 10**12, 500, dtype=np.int64),
    ]))
    expected = combinations_from_ranks(ranks, n)
    got = np.array([kernels.combination_from_rank(int(rank), n) for rank in ranks])
    np.testing.assert_array_equal(got, expected)
    combo = kernels.combination_from_rank(total - 2_000, n)
    for row in expected[ranks >= total - 2_000]:
        assert combo == tuple(row)
        combo = kernels.next_combination(*combo, n)
    assert tuple(expected[-1]) == (n - 4, n - 3, n - 2, n - 1)


def test_binomials_are_exact_up_to_the_largest_n():
    xs = [0, 1, 2, 3, 4, 5, 1_000, 65_537, 100_000, MAX_CONTACTS - 1, MAX_CONTACTS]
    xs += np.random.default_rng(5).integers(0, MAX_CONTACTS + 1, 200).tolist()
    for x in xs:
        for m in (1, 2, 3, 4):
            assert kernels.binomial(x, m) == comb(x, m), (x, m)


# --------------------------------------------------------------------------
# one grasp


def test_reason_of_grasp_and_five_outcomes_agree_with_the_span_module():
    """One grasp at a time: the kernel's code, and all five outcomes as ``span.five_test_outcomes``."""
    for name in ("box", "coplanar", "plane_torque_sets", "repeated_contact", "nearly_collinear"):
        points, normals = family_grasps(name, 30, salt=4)
        p, n, _ = check_grasps(points, normals)
        batch = kernel_reasons(p, n)
        for g in range(len(p)):
            code = kernels.reason_of_grasp(p[g], n[g], THETA, *TOLERANCES)
            outcomes = kernels.five_test_outcomes(p[g], n[g], THETA, *TOLERANCES)
            assert code == batch[g]
            first_failing = next((i + 1 for i, ok in enumerate(outcomes) if not ok), 0)
            assert code == first_failing, (name, g, outcomes)
            assert list(outcomes) == five_test_outcomes(p[g], n[g], THETA), (name, g)


def test_theta_constants_are_computed_as_python_computes_them():
    """The kernel takes sin and cos of theta itself: they must round as math.sin/math.cos do."""
    sign, parallel, coincident = TOLERANCES
    for degrees in np.linspace(0.01, 89.99, 997):
        theta = math.radians(float(degrees))
        circle, member, parallel_squared, cos_theta, sin_theta, _, _ = kernels.filter_constants(theta, *TOLERANCES)
        assert (sin_theta, cos_theta) == (math.sin(theta), math.cos(theta)), degrees
        assert (circle, member) == (math.sin(theta) + tol_filter.sign, math.sin(theta) + 0.5 * tol_filter.sign)
        assert parallel_squared == tol_filter.parallel * tol_filter.parallel


# --------------------------------------------------------------------------
# the readable form: the same functions uncompiled


UNCOMPILED_RUN = """
import json, sys
import numpy as np
from numba.core import config
assert config.DISABLE_JIT, "NUMBA_DISABLE_JIT is not in effect"
from graspscan.filter import kernels
data = np.load(sys.argv[1])
theta, tolerances = float(data["theta"]), kernels.filter_tolerances()
out = {
    "grasps": kernels.reasons_of_grasps(data["points"], data["normals"], theta, *tolerances),
    "ranks": kernels.reasons_of_ranks(data["box_points"], data["box_normals"], 20_000, 21_500, theta, *tolerances),
    "rank_array": kernels.reasons_of_rank_array(data["box_points"], data["box_normals"], data["sample"], theta, *tolerances),
}
combos, ranks, force, torque = kernels.survivors_of_ranks(
    data["box_points"], data["box_normals"], 20_000, 21_500, theta, *tolerances)
out.update(survivor_combos=combos, survivor_ranks=ranks, counts=np.array([force, torque]))
np.savez(sys.argv[2], **out)
"""


def test_uncompiled_kernels_give_the_compiled_codes(tmp_path, box40):
    """NUMBA_DISABLE_JIT=1: the Python functions, run as written, equal the compiled run on ~4,000 grasps."""
    names = sorted(FAMILIES)
    parts = [family_grasps(name, 160, salt=5) for name in names]
    points = np.ascontiguousarray(np.concatenate([p for p, _ in parts]))
    normals = np.ascontiguousarray(np.concatenate([n for _, n in parts]))
    box_points, box_normals = box40
    sample = np.sort(np.random.default_rng(9).choice(grasp_count(40), 300, replace=False))
    inputs, outputs = tmp_path / "in.npz", tmp_path / "out.npz"
    np.savez(inputs, points=points, normals=normals, box_points=box_points, box_normals=box_normals,
             sample=sample, theta=THETA)
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, "-c", UNCOMPILED_RUN, str(inputs), str(outputs)], check=True, env=env, timeout=600)
    uncompiled = np.load(outputs)
    compiled = kernels.reasons_of_grasps(points, normals, THETA, *TOLERANCES)
    assert_same("families, uncompiled", compiled, uncompiled["grasps"], "its uncompiled run")
    assert 0 < np.count_nonzero(compiled == PASSED) < compiled.size and np.count_nonzero(compiled >= 2) > 0
    np.testing.assert_array_equal(uncompiled["ranks"], kernels.reasons_of_ranks(box_points, box_normals, 20_000, 21_500, THETA, *TOLERANCES))
    np.testing.assert_array_equal(uncompiled["rank_array"], kernels.reasons_of_rank_array(box_points, box_normals, sample, THETA, *TOLERANCES))
    combos, ranks, force, torque = kernels.survivors_of_ranks(box_points, box_normals, 20_000, 21_500, THETA, *TOLERANCES)
    np.testing.assert_array_equal(uncompiled["survivor_combos"], combos)
    np.testing.assert_array_equal(uncompiled["survivor_ranks"], ranks)
    np.testing.assert_array_equal(uncompiled["counts"], [force, torque])
