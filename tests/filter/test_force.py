"""Test 1 of the compiled filter: the force-space test (paper §4, Proposition 3.3).

The compiled ``force_test_passes`` (graspscan/filter/force.py), called through
``outcomes_of_grasp`` one grasp at a time and through ``reasons_of_grasps`` in
batches, against oracles independent of it:

- a dense sphere grid for the dual: the four cones fail to span R^3 iff some
  unit w has w . n_i >= sin(theta) for every normal; the grid gives
  certificates with a margin of twice its covering radius;
- scipy.optimize.linprog on polyhedral cones inscribed in (and circumscribed
  about) the friction cones: positive span of R^3 by the true cones;
- the paper's §4 test as printed (``paper_literal_test``), to pin that it
  wrongly rejects spanning grasps this test passes.

Hypothesis strategies stay in this file (tests/strategies.py is shared).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from scipy.spatial import cKDTree

from graspscan.codes import Reason
from graspscan.filter import filter_tolerances, reasons_of_grasps
from graspscan.filter.grasp import outcomes_of_grasp
from graspscan.compiled.loader import compiled_kernels

TOLERANCES = filter_tolerances()
NO_POINTS = np.zeros((4, 3))
THETA_10 = math.atan(math.tan(math.radians(10.0)))  # the paper's friction angle
OTHER_ANGLES_DEG = (5.0, 20.0, 40.0, 50.0)

AXES = np.concatenate([np.eye(3), -np.eye(3)])  # box face normals
X, Y, Z = np.eye(3)
# Side faces of hexagonal and triangular prisms (coplanar, 60 / 120 degrees
# apart) plus the caps: coplanar axes and triple products that round to ~0.
PRISM_DIRECTIONS = np.array(
    [[math.cos(a), math.sin(a), 0.0] for a in np.radians(np.arange(0, 360, 60))] + [[0, 0, 1.0], [0, 0, -1.0]]
)


def LONG_ANGLES(*angles):  # noqa: N802 (reads as a constant list in the parametrize lines)
    """More cone angles for the same check, run with -m long (the default run keeps 10 degrees)."""
    return [pytest.param(angle, marks=pytest.mark.long) for angle in angles]


# --------------------------------------------------------------------------
# geometry helpers for the oracles
# --------------------------------------------------------------------------


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def frame(axis):
    """Two unit vectors completing the unit ``axis`` to an orthonormal frame."""
    helper = X if abs(axis[0]) < 0.9 else Y
    e1 = unit(np.cross(axis, helper))
    return e1, np.cross(axis, e1)


def cone_circle(axis, half_angle, count):
    """(count, 3) unit generators evenly spaced on the boundary of a circular cone."""
    e1, e2 = frame(axis)
    phase = np.arange(count) * (2 * math.pi / count)
    ring = np.cos(phase)[:, None] * e1 + np.sin(phase)[:, None] * e2
    return math.cos(half_angle) * axis + math.sin(half_angle) * ring


def cone_samples(rng, axis, half_angle, count):
    """(count, 3) unit vectors uniform in the circular cone (cap) about ``axis``."""
    e1, e2 = frame(axis)
    cos_polar = rng.uniform(math.cos(half_angle), 1.0, count)
    sin_polar = np.sqrt(1.0 - cos_polar**2)
    phase = rng.uniform(0, 2 * math.pi, count)
    return cos_polar[:, None] * axis + sin_polar[:, None] * (np.cos(phase)[:, None] * e1 + np.sin(phase)[:, None] * e2)


def fibonacci_sphere(count):
    """(count, 3) nearly uniform unit vectors."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phase = i * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phase), r * np.sin(phase), z], axis=-1)


def rotate(v, axis, angle_):
    """Rodrigues: v turned by angle_ about the unit axis."""
    return v * math.cos(angle_) + np.cross(axis, v) * math.sin(angle_) + axis * (axis @ v) * (1 - math.cos(angle_))


GRID = fibonacci_sphere(300_000)
# Every unit vector is within GRID_COVER / 2 (radians) of a grid point (checked
# below on random probes), so a margin of GRID_COVER on each dot product makes
# the grid's certificates sound.
GRID_COVER = 2.0 * math.sqrt(4 * math.pi / GRID.shape[0])

GRID_COMPONENTS = np.ascontiguousarray(GRID.T)

INSIDE, OUTSIDE, UNKNOWN = 1, -1, 0


def grid_dot(v):
    """(N,) dot products of every grid point with v (elementwise: one thread, unlike BLAS)."""
    gx, gy, gz = GRID_COMPONENTS
    return gx * v[0] + gy * v[1] + gz * v[2]


def grid_min_dot(axes):
    """(N,) smallest dot product of each grid point with the ``axes``."""
    return np.minimum.reduce([grid_dot(a) for a in axes])


class DualGrid:
    """Membership in int Psi(union of cones about ``axes``, ``half_angle``), by the dual on GRID.

    x misses int Psi iff some unit v with v.n_i >= sin(half_angle) for every
    axis has v.x <= 0. OUTSIDE: a grid v with v.n_i >= sin(half) + margin has
    v.x <= -margin (outside by a margin). INSIDE: no grid v with v.n_i >=
    sin(half) - margin has v.x <= margin; a true witness would have a grid
    point within GRID_COVER / 2 that does. UNKNOWN otherwise.
    """

    def __init__(self, axes, half_angle, margin=GRID_COVER):
        dual_cos = grid_min_dot(axes)
        sin_half = math.sin(half_angle)
        self.strict = dual_cos >= sin_half + margin  # (N,) bool masks of GRID
        self.loose = dual_cos >= sin_half - margin
        self.margin = margin

    @property
    def has_dual_directions(self) -> bool:
        """False: no unit v is near the dual cone, so the hull is R^3."""
        return bool(self.loose.any())

    def certificate(self, x):
        along = grid_dot(x)
        if (self.strict & (along <= -self.margin)).any():
            return OUTSIDE
        if not (self.loose & (along <= self.margin)).any():
            return INSIDE
        return UNKNOWN


def lp_positively_spans(generators):
    """Do the columns of ``generators`` (3, m) positively span R^3? (linprog)

    They do iff they have rank 3 and some strictly positive combination of
    them is zero.
    """
    if np.linalg.matrix_rank(generators) < 3:
        return False
    result = linprog(
        np.zeros(generators.shape[1]), A_eq=generators, b_eq=np.zeros(3), bounds=(1.0, None), method="highs"
    )
    return result.status == 0


def friction_cones_span(normals, theta, count=24):
    """True / False when polyhedral cones inside / outside the friction cones decide it, else None."""
    inscribed = np.concatenate([cone_circle(n, theta, count) for n in normals]).T
    if lp_positively_spans(inscribed):
        return True
    outer_angle = math.atan(math.tan(theta) / math.cos(math.pi / count))  # circumscribed polygon
    circumscribed = np.concatenate([cone_circle(n, outer_angle, count) for n in normals]).T
    if not lp_positively_spans(circumscribed):
        return False
    return None


def random_units(rng, shape):
    return unit(rng.normal(size=shape + (3,)))


def force_passes(normals, theta=THETA_10) -> bool:
    """The compiled force test on one grasp's (4, 3) normals."""
    return bool(compiled_kernels().outcomes_of_grasp(NO_POINTS, np.asarray(normals, dtype=np.float64), theta, *TOLERANCES)[0])


def force_verdicts(normals, theta=THETA_10) -> np.ndarray:
    """(K,) bool: the compiled force test passes, by the batch entry point (the first test decides FORCE)."""
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    return reasons_of_grasps(np.zeros_like(normals), normals, theta, *TOLERANCES) != Reason.FORCE


def both(normals, theta=THETA_10):
    """Verdicts of (compiled, its Python source run by the interpreter) on one grasp."""
    normals = np.asarray(normals, dtype=np.float64)
    slow = outcomes_of_grasp(NO_POINTS, normals, theta, *TOLERANCES)[0]
    return force_passes(normals, theta), bool(slow)


def test_grid_covering_radius():
    """Every direction is within GRID_COVER / 2 of the oracle grid (else its certificates are unsound)."""
    probes = random_units(np.random.default_rng(0), (20_000,))
    chord, _ = cKDTree(GRID).query(probes)
    nearest = 2 * np.arcsin(chord / 2)
    assert nearest.max() < 0.5 * GRID_COVER


# --------------------------------------------------------------------------
# primitives against brute force
# --------------------------------------------------------------------------


def paper_literal_pair_region(x, na, nb, theta):
    """§4.2 as printed: t's by rotating about r1, r2 by -+2 theta, left/right normals r1, r2."""
    c2 = math.cos(2 * theta)
    if x @ na > c2 or x @ nb > c2:
        return True
    r1, r2 = unit(nb - (na @ nb) * na), unit(na - (na @ nb) * nb)
    t1a, t1b = rotate(na, r1, -2 * theta), rotate(na, r1, 2 * theta)
    t2a, t2b = rotate(nb, r2, -2 * theta), rotate(nb, r2, 2 * theta)
    planes = [np.cross(t2b, t1a), np.cross(t1b, t2a)]
    planes = [p if p @ (na + nb) > 0 else -p for p in planes] + [r1, r2]  # orientation: generous
    return all(p @ x > 0 for p in planes)


# --------------------------------------------------------------------------
# the whole test against independent oracles
# --------------------------------------------------------------------------


def mixed_grasps(rng, count):
    """Random unit normals, a quarter of them with a repeated or antipodal normal."""
    normals = random_units(rng, (count, 4))
    chosen = rng.random(count) < 0.25
    source, target = rng.integers(0, 4, count), rng.integers(0, 4, count)
    sign = np.where(rng.random(count) < 0.5, 1.0, -1.0)
    rows = np.flatnonzero(chosen & (source != target))
    normals[rows, target[rows]] = sign[rows, None] * normals[rows, source[rows]]
    return normals


@pytest.mark.parametrize("theta_deg", [10.0, 40.0])
def test_force_test_decides_proposition_3_3(theta_deg):
    """REJECT <=> the caps {w.n_i >= sin theta} of all four normals meet (dual grid, away from ties)."""
    theta = math.radians(theta_deg)
    normals = mixed_grasps(np.random.default_rng(10), 120)
    decided = rejected = 0
    for grasp in normals:
        common = grid_min_dot(grasp)
        if (common >= math.sin(theta) + GRID_COVER).any():
            decided += 1
            rejected += 1
            assert not force_passes(grasp, theta), grasp
        elif not (common >= math.sin(theta) - GRID_COVER).any():
            decided += 1
            assert force_passes(grasp, theta), grasp
    assert decided > 70 and rejected > 5


@pytest.mark.parametrize("theta_deg", [10.0, *LONG_ANGLES(5.0, 20.0, 40.0)])
def test_rejected_grasps_truly_do_not_span_and_spanning_ones_pass(theta_deg):
    """Soundness: reject => the four friction cones do not span R^3 (linprog and dual grid)."""
    theta = math.radians(theta_deg)
    normals = mixed_grasps(np.random.default_rng(11), 150)
    verdicts = force_verdicts(normals, theta)
    rejected_non_spanning = spanning = 0
    for grasp, passes in zip(normals, verdicts):
        spans = friction_cones_span(grasp, theta)
        spanning += spans is True
        assert passes == force_passes(grasp, theta)
        if not passes:
            assert spans is not True, grasp
            # dual: a unit v with v.n_i >= sin(theta) for all four exists
            assert (grid_min_dot(grasp) >= math.sin(theta) - GRID_COVER).any(), grasp
            rejected_non_spanning += 1
    if theta_deg <= 20.0:
        assert rejected_non_spanning > 20
    assert spanning > 0  # the sample holds grasps whose cones span, which must pass


def paper_literal_test(normals, theta):
    """§4.1-4.3 exactly as printed: literal §4.2 pyramid, no pointedness cases."""
    n1, n2, n3, n4 = normals
    if -n1 @ n2 > math.cos(2 * theta):
        return True
    if paper_literal_pair_region(-n3, n1, n2, theta):
        return True
    x = -n4
    if any(paper_literal_pair_region(x, a, b, theta) for a, b in ((n1, n2), (n2, n3), (n1, n3))):
        return True
    a, b = (n1, n2) if np.cross(n1, n2) @ n3 > 0 else (n2, n1)
    return all(facet @ x > 0 for facet in (np.cross(a, b), np.cross(b, n3), np.cross(n3, a)))


def test_prism_grasps_pass():
    """Three side faces of a triangular prism and a cap: the cones span R^3 and both tests pass.

    (In the whole §4 test the prism is caught earlier: -n3 lies between n1
    and n2, so §4.2 passes before §4.3's literal pyramid is reached.)
    """
    sides = PRISM_DIRECTIONS[[0, 2, 4]]
    for cap in (Z, -Z):
        grasp = np.concatenate([sides, [cap]])
        assert friction_cones_span(grasp, THETA_10) is True
        assert both(grasp) == (True, True)
        assert paper_literal_test(grasp, THETA_10)


@pytest.mark.long
def test_paper_literal_test_rejects_spanning_grasps_that_we_pass():
    """Regression for both corrections: random grasps the printed test wrongly rejects pass here."""
    rng = np.random.default_rng(13)
    theta = math.radians(20.0)
    wrongly_rejected = 0
    for grasp in random_units(rng, (700, 4)):
        if not paper_literal_test(grasp, theta) and friction_cones_span(grasp, theta) is True:
            wrongly_rejected += 1
            assert force_passes(grasp, theta)
    assert wrongly_rejected > 5


# --------------------------------------------------------------------------
# known answers
# --------------------------------------------------------------------------


def test_box_pinched_on_four_side_faces_passes():
    """Contacts on faces +x, -x, +y, -y (inward normals -x, x, -y, y) pass."""
    assert both([-X, X, -Y, Y]) == (True, True)


def test_four_identical_normals_are_rejected():
    """All four cones about one axis cannot span R^3."""
    n = unit([0.3, -0.2, 0.9])
    assert both([n, n, n, n]) == (False, False)
    assert both([Z, Z, Z, Z]) == (False, False)


def test_normals_in_one_half_space_are_rejected():
    """Three normals within 30 deg of +z and a fourth on the same side: rejected."""
    tilt = math.radians(30.0)
    three = [rotate(Z, unit([math.cos(a), math.sin(a), 0]), tilt) for a in (0.0, 2.1, 4.2)]
    fourth = rotate(Z, X, math.radians(15.0))
    assert both(three + [fourth]) == (False, False)


def test_repeated_axis_in_positive_octant_is_rejected():
    """Regression: [x, y, x, z] was passed when x sat exactly on the (x, y) pair cap's boundary."""
    assert both([X, Y, X, Z]) == (False, False)


def test_antipodal_pair_passes():
    """n1 = -n2: F1, F2 alone span R^3 (§4.1)."""
    n = unit([1.0, -2.0, 0.5])
    assert both([n, -n, n, n]) == (True, True)


@pytest.mark.parametrize("theta_deg", [45.0, 50.0, 60.0, 80.0])
def test_mu_at_least_one_still_rejects_one_cap(theta_deg):
    """2 theta >= 90 deg: every enlarged cone is at least a half space (the exact test still rejects)."""
    theta = math.radians(theta_deg)
    assert both([Z, Z, Z, Z], theta) == (False, False)
    assert both([X, Y, Z, unit([1, 1, 1])], theta) == (True, True)  # caps of radius < 45 deg miss


@pytest.mark.parametrize(
    "theta_deg, normals",
    [
        (45.0, [X, Y, X, Y]),  # caps of radius 45 deg about x and y touch at (1, 1, 0) / sqrt(2)
        (45.0, [X, Y, Y, unit([1, 1, 0])]),
        # caps of radius 90 - theta about x, y, z meet in (1, 1, 1) / sqrt(3) only
        (math.degrees(math.asin(1 / math.sqrt(3))), [X, Y, Z, unit([1, 1, 1])]),
        (10.0, [X, -X, Y, Z]),  # caps about x and -x are 20 deg apart
    ],
)
def test_exact_ties_pass(theta_deg, normals):
    """Tie policy: a grasp whose caps only touch (or miss) passes, in both implementations."""
    assert both(normals, math.radians(theta_deg)) == (True, True)


def test_nearly_coplanar_normals_where_the_sliver_pyramid_tied_agree_in_every_order():
    """Regression: nearly coplanar normals where the paper's §4.3 sliver pyramid tied.

    A §4-style test passed it in one implementation and rejected it in another.
    Its normals lie within 1e-9 of the plane z = 0 and span it, so the four
    caps meet (around +-z): the exact test rejects it, in every order.
    """
    normals = np.array([
        [-0.2585648633471705, -0.9659938982427679, 1.444405477441211e-09],
        [0.3519036283764602, -0.936036236657258, -5.409787340946421e-10],
        [-0.8357867475187426, 0.54905419830108, -7.197819670608796e-11],
        [0.43108437278098827, -0.9023116221927001, 1.1630207671163122e-10],
    ])
    theta = math.radians(5.0)
    verdicts = {both(normals[list(order)], theta) for order in itertools.permutations(range(4))}
    assert verdicts == {(False, False)}
    assert friction_cones_span(normals, theta) is False


# --------------------------------------------------------------------------
# degenerate normals: both verdicts occur, in every order, compiled == uncompiled
# --------------------------------------------------------------------------


def box_normals(rng, count):
    return AXES[rng.integers(0, 6, (count, 4))]


def prism_normals(rng, count):
    return PRISM_DIRECTIONS[rng.integers(0, PRISM_DIRECTIONS.shape[0], (count, 4))]


def rotated_box_normals(rng, count):
    """Box normals in a random frame: the exact zeros become rounding noise."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return box_normals(rng, count) @ q.T


def parallel_antipodal_normals(rng, count):
    """Two distinct random directions, each contact +- one of them."""
    base = random_units(rng, (count, 2))
    pick = rng.integers(0, 2, (count, 4))
    sign = np.where(rng.random((count, 4)) < 0.5, 1.0, -1.0)
    return sign[..., None] * np.take_along_axis(base, pick[..., None], axis=1)


def nearly_parallel_normals(rng, count):
    """Random normals, one of them turned 1e-12 to 1e-3 rad from (or from minus) another.

    Around tol_filter.parallel the vertex of the pair is skipped (lenient).
    """
    normals = random_units(rng, (count, 4))
    rows = np.arange(count)
    source = rng.integers(0, 4, count)
    target = (source + rng.integers(1, 4, count)) % 4
    turn = 10.0 ** rng.uniform(-12, -3, (count, 1))
    sign = np.where(rng.random((count, 1)) < 0.3, -1.0, 1.0)
    normals[rows, target] = sign * unit(normals[rows, source] + turn * rng.normal(size=(count, 3)))
    return normals


FAMILIES = {
    "random": lambda rng, count: random_units(rng, (count, 4)),
    "nearly_parallel": nearly_parallel_normals,
    "mixed": mixed_grasps,
    "box": box_normals,
    "rotated_box": rotated_box_normals,
    "prism": prism_normals,
    "parallel_antipodal": parallel_antipodal_normals,
}


@pytest.mark.parametrize("theta_deg", [10.0, 5.0, 15.0, 22.5, 40.0])
@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_degenerate_normals_give_one_verdict_in_every_order(family, theta_deg):
    """300 grasps per family and angle, 24 orders: one verdict per grasp; both verdicts occur at 10 degrees."""
    normals = FAMILIES[family](np.random.default_rng([sorted(FAMILIES).index(family), int(theta_deg * 10)]), 300)
    theta = math.radians(theta_deg)
    every = np.array([force_verdicts(normals[:, list(order)], theta) for order in itertools.permutations(range(4))])
    assert (every == every[0]).all()
    if theta_deg == 10.0:
        assert 0 < every[0].sum() < len(normals)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_uncompiled_force_test_gives_the_compiled_verdicts(family):
    """The same function run by the interpreter: 40 grasps per family at 10 and 22.5 degrees."""
    normals = FAMILIES[family](np.random.default_rng(sorted(FAMILIES).index(family)), 40)
    for theta in (THETA_10, math.radians(22.5)):
        assert [both(g, theta)[1] for g in normals] == force_verdicts(normals, theta).tolist()


# hypothesis: normals drawn from the degenerate directions and from arbitrary floats
special_directions = st.sampled_from(list(AXES) + list(PRISM_DIRECTIONS) + [unit([1, 1, 1]), unit([1, -1, 0])])
float_directions = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)
directions = st.one_of(special_directions, float_directions)
grasps = st.lists(directions, min_size=4, max_size=4).map(np.array)
angles = st.sampled_from([5.0, 10.0, 15.0, 20.0, 22.5, 30.0, 40.0, 50.0]).map(math.radians)


@given(grasps, angles, st.permutations(range(4)))
@settings(max_examples=200)
def test_hypothesis_verdict_ignores_the_order_of_the_contacts(normals, theta, order):
    """Proposition 3.3 is symmetric in the four normals, and so is the test, exactly."""
    permuted = normals[list(order)]
    assert force_passes(permuted, theta) == force_passes(normals, theta)


@given(grasps, angles, st.permutations(range(3)), st.lists(st.sampled_from([-1.0, 1.0]), min_size=3, max_size=3))
@settings(max_examples=200)
def test_hypothesis_verdict_is_invariant_under_signed_permutations(normals, theta, axes_order, signs):
    """Rotating/reflecting the grasp by a signed permutation (exact in floating point) keeps the verdict."""
    transform = np.eye(3)[list(axes_order)] * np.array(signs)[:, None]
    moved = normals @ transform.T
    assert force_passes(moved, theta) == force_passes(normals, theta)


# --------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------


def test_normals_of_any_length_are_normalised():
    """Scaling a normal by a power of two changes nothing (the unit vectors are identical)."""
    normals = mixed_grasps(np.random.default_rng(16), 500)
    scaled = normals * (2.0 ** np.random.default_rng(17).integers(-3, 4, (500, 4, 1)))
    np.testing.assert_array_equal(force_verdicts(scaled), force_verdicts(normals))
    assert all(force_passes(s) == force_passes(n) for s, n in zip(scaled[:50], normals[:50]))

