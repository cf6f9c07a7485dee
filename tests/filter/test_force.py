"""The force-space test (paper §4): primitives against brute force, the whole
test against independent oracles, and the vectorized form against the reference.

Oracles, each independent of graspscan/force_span.py:

- primal sampling: generators on the boundary circles of the cones; the hull
  Psi(Fa u Fb) of two cones is the union of the short arcs between a point of
  each boundary circle, so the distance from a direction to the sampled arcs
  bounds its distance to the hull from above (within the sampling step);
- a dense sphere grid for the dual: a cone K = Psi(...) misses a direction x
  (x not in int K) iff some v of the dual cone has v.x <= 0; the grid gives
  certificates with a margin of twice its covering radius;
- scipy.optimize.linprog on polyhedral cones inscribed in (and circumscribed
  about) the friction cones: positive span of R^3 by the true cones.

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

import graspscan.filter.force as force_span
from graspscan.constants import tol_filter
from graspscan.errors import InvalidInputError
from graspscan.filter.force import force_test, force_test_reference, paper_force_test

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


def angle(a, b):
    return math.acos(max(-1.0, min(1.0, float(np.dot(a, b)))))


def rotate(v, axis, angle_):
    """Rodrigues: v turned by angle_ about the unit axis."""
    return v * math.cos(angle_) + np.cross(axis, v) * math.sin(angle_) + axis * (axis @ v) * (1 - math.cos(angle_))


class SampledPairHull:
    """Psi(Fa u Fb) for two cones of one half angle, as sampled short arcs.

    Every point of a pointed hull lies on a short arc from a boundary point of
    Fa to a boundary point of Fb (slide the arc's ends outwards along its great
    circle). The sampled arcs lie in the hull, so the distance from a direction
    to them is never below its distance to the hull, and exceeds it by at most
    ``slack``: a point l p + m q of a true arc is (l + m) * step / 2 from the
    sampled one, and |l p + m q| >= (l + m) cos(spread / 2), where spread is
    the widest angle between the two circles.
    """

    def __init__(self, na, nb, half_angle, count=120):
        p = cone_circle(na, half_angle, count)
        q = cone_circle(nb, half_angle, count)
        step = 2 * math.pi * math.sin(half_angle) / count  # chord between neighbours
        spread = min(math.pi, angle(na, nb) + 2 * half_angle)
        self.slack = 0.5 * step / max(math.cos(0.5 * spread), 1e-3)
        self.points = np.concatenate([p, q])
        start = np.repeat(p, count, axis=0)
        end = np.tile(q, (count, 1))
        plane = np.cross(start, end)
        proper = np.linalg.norm(plane, axis=1) > 1e-12  # drop p = q (a parallel pair)
        start, end = start[proper], end[proper]
        self.plane = unit(plane[proper])  # great circle of each arc
        # x projects into the arc iff x.(plane x start) >= 0 and x.(end x plane) >= 0
        self.after_start = np.cross(self.plane, start)
        self.before_end = np.cross(end, self.plane)

    def distance(self, x):
        """Angular distance from the unit x to the sampled arcs (radians)."""
        to_points = np.arccos(np.clip(self.points @ x, -1.0, 1.0)).min()
        within = (self.after_start @ x >= 0.0) & (self.before_end @ x >= 0.0)
        to_arcs = np.arcsin(np.abs(self.plane[within] @ x)).min() if within.any() else np.inf
        return min(to_points, to_arcs)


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


def hull_membership_certificate(x, axes, half_angle, margin=GRID_COVER):
    """DualGrid(axes, half_angle, margin).certificate(x), for one query."""
    return DualGrid(axes, half_angle, margin).certificate(x)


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


def cones(theta):
    return force_span._EnlargedCones.about(theta)


def in_pair_hull(x, na, nb, theta):
    """-n3-style query of §4.2: x in int Psi(F'a u F'b) by the module's primitive."""
    return force_span._in_enlarged_pair_hull(x, na, nb, cones(theta))


def in_triple_hull(x, n1, n2, n3, theta):
    return force_span._in_enlarged_triple_hull(x, n1, n2, n3, cones(theta))


def random_units(rng, shape):
    return unit(rng.normal(size=shape + (3,)))


def both(normals, theta=THETA_10):
    """Verdicts of (reference, vectorized) on one grasp."""
    normals = np.asarray(normals, dtype=np.float64)
    return force_test_reference(normals, theta), bool(force_test(normals[None], theta)[0])


def test_grid_covering_radius():
    """Every direction is within GRID_COVER / 2 of the oracle grid (else its certificates are unsound)."""
    probes = random_units(np.random.default_rng(0), (20_000,))
    chord, _ = cKDTree(GRID).query(probes)
    nearest = 2 * np.arcsin(chord / 2)
    assert nearest.max() < 0.5 * GRID_COVER


# --------------------------------------------------------------------------
# primitives against brute force
# --------------------------------------------------------------------------


@pytest.mark.parametrize("theta_deg", [5.0, 10.0, 20.0, 40.0])
def test_two_cones_span_iff_one_meets_the_negative_of_the_other(theta_deg):
    """§4.1: F1, F2 span R^3 iff angle(n1, -n2) < 2 theta; brute force: sampled -f, f in F1, lands in F2."""
    theta = math.radians(theta_deg)
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(300):
        n1 = random_units(rng, ())
        # put -n2 near the boundary of the answer, half the time either side
        n2 = -unit(rotate(n1, unit(np.cross(n1, random_units(rng, ()))), 2 * theta * rng.uniform(0.5, 1.5)))
        separation = angle(n1, -n2)
        if abs(separation - 2 * theta) < math.radians(0.5):
            continue
        forces = np.concatenate([cone_circle(n1, theta, 720), cone_samples(rng, n1, theta, 2_000)])
        some_negative_in_f2 = bool(((-forces) @ n2 > math.cos(theta)).any())
        assert force_span._cones_span(n1, n2, cones(theta).cos_enlarged) == some_negative_in_f2
        checked += 1
    assert checked > 200


def pointed_pair_cases(rng, theta, count):
    """Random pairs of axes whose enlarged cones do not span R^3, parallel pairs included."""
    pairs = []
    while len(pairs) < count:
        na, nb = random_units(rng, (2,))
        if len(pairs) % 10 == 0:
            nb = na.copy()
        if angle(na, -nb) > 4 * theta + 0.05:
            pairs.append((na, nb))
    return pairs


@pytest.mark.parametrize("theta_deg", [5.0, 10.0, 20.0])
def test_pair_hull_contains_sampled_positive_combinations(theta_deg):
    """§4.2: every positive combination of sampled forces of F'a and F'b is classified inside."""
    theta = math.radians(theta_deg)
    rng = np.random.default_rng(2)
    for na, nb in pointed_pair_cases(rng, theta, 25):
        fa = np.concatenate([cone_samples(rng, na, 2 * theta, 300), cone_circle(na, 2 * theta, 100)])
        fb = np.concatenate([cone_samples(rng, nb, 2 * theta, 300), cone_circle(nb, 2 * theta, 100)])
        weight = rng.uniform(0, 1, (fa.shape[0], 1))
        combinations = unit(weight * fa + (1 - weight) * fb[rng.permutation(fb.shape[0])])
        for y in combinations:
            assert in_pair_hull(y, na, nb, theta), (na, nb, y)


@pytest.mark.parametrize("theta_deg", [10.0, *LONG_ANGLES(5.0, 20.0)])
def test_pair_hull_classification_is_tight(theta_deg):
    """§4.2: inside => near a sampled arc of the hull; outside => the dual grid cannot certify inside."""
    theta = math.radians(theta_deg)
    rng = np.random.default_rng(3)
    inside_seen = outside_seen = 0
    for na, nb in pointed_pair_cases(rng, theta, 12):
        hull = SampledPairHull(na, nb, 2 * theta)
        dual = DualGrid([na, nb], 2 * theta)
        # probe directions around the pair, where the answer is not obvious
        middle = unit(na + nb)
        probes = unit(middle + rng.normal(scale=0.8, size=(60, 3)))
        for x in probes:
            if in_pair_hull(x, na, nb, theta):
                inside_seen += 1
                assert hull.distance(x) <= hull.slack + 1e-12, (na, nb, x)
                assert dual.certificate(x) != OUTSIDE
            else:
                outside_seen += 1
                assert hull.distance(x) > 0.0
                assert dual.certificate(x) != INSIDE, (na, nb, x)
    assert inside_seen > 100 and outside_seen > 100


@pytest.mark.parametrize("theta_deg", [5.0, 10.0, 20.0, 30.0])
def test_tangent_planes_touch_both_enlarged_cones(theta_deg):
    """§4.2 derived: upper/lower planes tangent to F'a and F'b, touching along t1a, t2b / t1b, t2a."""
    theta = math.radians(theta_deg)
    s, c = math.sin(2 * theta), math.cos(2 * theta)
    rng = np.random.default_rng(4)
    for na, nb in pointed_pair_cases(rng, theta, 40):
        cross = np.cross(na, nb)
        if np.linalg.norm(cross) <= tol_filter.parallel:
            continue
        upper, lower, t1a, t1b, t2a, t2b = force_span._pair_tangent_generators(na, nb, unit(cross), s)
        for plane in (upper, lower):
            assert plane @ na == pytest.approx(s, abs=1e-12) and plane @ nb == pytest.approx(s, abs=1e-12)
            # a supporting plane: both whole cones on its positive side
            boundary = np.concatenate([cone_circle(na, 2 * theta, 360), cone_circle(nb, 2 * theta, 360)])
            assert (boundary @ plane).min() >= -1e-12
        for t, axis, plane in ((t1a, na, upper), (t2b, nb, upper), (t1b, na, lower), (t2a, nb, lower)):
            assert np.linalg.norm(t) == pytest.approx(1.0, abs=1e-12)
            assert t @ axis == pytest.approx(c, abs=1e-12)  # on the boundary of F'
            assert t @ plane == pytest.approx(0.0, abs=1e-12)  # on the tangent plane


def test_paper_rotation_about_r1_does_not_give_the_touching_generators():
    """Reading notes: rotating n1 about r1 by +-2 theta (Figure 6) misses the tangent planes."""
    theta = THETA_10
    s = math.sin(2 * theta)
    na, nb = X, Y
    upper, lower, t1a, t1b, _, _ = force_span._pair_tangent_generators(na, nb, Z, s)
    r1 = unit(nb - (na @ nb) * na)
    rotated = [rotate(na, r1, sign * 2 * theta) for sign in (-1, 1)]
    # the rotated vectors lie in the plane normal to r1; the true ones lean away from nb
    assert all(abs(v @ r1) < 1e-12 for v in rotated)
    assert t1a @ r1 < -0.1 and t1b @ r1 < -0.1
    # they are off the true tangent plane, and the plane through the paper's
    # t1a and t2b is not tangent to F'a: it cuts into the cone
    assert min(abs(v @ upper) for v in rotated) > 0.01
    t1a_paper = rotate(na, r1, -2 * theta)
    t2b_paper = rotate(nb, unit(na - (na @ nb) * nb), 2 * theta)
    paper_upper = unit(np.cross(t2b_paper, t1a_paper))
    paper_upper = paper_upper if paper_upper @ (na + nb) > 0 else -paper_upper
    assert (cone_circle(na, 2 * theta, 3_600) @ paper_upper).min() < -0.005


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


def test_paper_literal_pair_pyramid_misses_part_of_the_hull():
    """§4.2 as printed classifies a direction between the true tangency points as outside."""
    theta = THETA_10
    na, nb = X, Y
    upper, _, t1a, _, _, t2b = force_span._pair_tangent_generators(na, nb, Z, math.sin(2 * theta))
    just_inside = unit(t1a + t2b + 0.02 * unit(na + nb))  # just below the upper tangent plane
    assert SampledPairHull(na, nb, 2 * theta).distance(just_inside) < 1e-3
    assert hull_membership_certificate(just_inside, [na, nb], 2 * theta, margin=1e-3) == INSIDE
    assert in_pair_hull(just_inside, na, nb, theta)
    assert not paper_literal_pair_region(just_inside, na, nb, theta)


def test_enlarged_pair_that_spans_contains_everything():
    """Paper silent: angle(na, -nb) < 4 theta, the enlarged pair spans R^3; any direction is inside."""
    theta = THETA_10
    na = X
    nb = -rotate(X, Z, 4 * theta - 0.01)
    generators = np.concatenate([cone_circle(na, 2 * theta, 48), cone_circle(nb, 2 * theta, 48)]).T
    assert lp_positively_spans(generators)
    for x in random_units(np.random.default_rng(5), (50,)):
        assert in_pair_hull(x, na, nb, theta)


def test_parallel_pair_region_is_the_enlarged_cone():
    """Paper silent: n_a = n_b, the region is F'a (up to tol_filter.sign)."""
    theta = THETA_10
    na = unit([1.0, 2.0, 3.0])
    e1, _ = frame(na)
    for offset in (-0.01, 0.01):
        x = rotate(na, e1, 2 * theta + offset)
        assert in_pair_hull(x, na, na.copy(), theta) == (offset < 0)


@pytest.mark.parametrize("theta_deg", [5.0, 10.0, 20.0])
def test_enlarged_pair_hull_contains_the_true_question_but_is_larger(theta_deg):
    """Relaxation: int(-F3) meets int Psi(F1 u F2) => -n3 in int Psi(F'1 u F'2); not conversely.

    The paper calls the two the same. Brute force for the true question: the
    distance from -n3 to the sampled arcs of Psi(F1 u F2) is below theta.
    """
    theta = math.radians(theta_deg)
    rng = np.random.default_rng(6)
    meets = strictly_larger = 0
    for _ in range(150):
        n1, n2, n3 = random_units(rng, (3,))
        if angle(n1, -n2) < 4 * theta + 0.02:
            continue
        true_hull = SampledPairHull(n1, n2, theta, count=90)
        distance = true_hull.distance(-n3)  # >= the true distance, within step of it
        enlarged = in_pair_hull(-n3, n1, n2, theta)
        if distance < theta:
            meets += 1
            assert enlarged, (n1, n2, n3)
        elif distance - true_hull.slack > theta + 1e-3 and enlarged:
            strictly_larger += 1
            # an independent check that the three true cones do not span R^3
            assert friction_cones_span([n1, n2, n3], theta) is not True
    assert meets > 10
    assert strictly_larger > 0, "expected directions inside the enlarged hull but theta away from the true one"


def pointed_triples(rng, theta, count):
    """Random axis triples whose enlarged cones do not span R^3 (a dual v exists, with margin)."""
    triples = []
    while len(triples) < count:
        triple = random_units(rng, (3,))
        centre = unit(triple.sum(axis=0))
        if (triple @ centre).min() > math.sin(2 * theta) + 0.05:
            triples.append(triple)
    return triples


@pytest.mark.parametrize("theta_deg", [5.0, 10.0, 20.0])
def test_triple_hull_contains_sampled_positive_combinations(theta_deg):
    """§4.3: positive combinations of sampled forces of F'1, F'2, F'3 are classified inside."""
    theta = math.radians(theta_deg)
    rng = np.random.default_rng(7)
    for n1, n2, n3 in pointed_triples(rng, theta, 15):
        samples = [cone_samples(rng, n, 2 * theta, 200) for n in (n1, n2, n3)]
        weights = rng.dirichlet([0.5, 0.5, 0.5], size=200)
        combinations = unit(sum(w[:, None] * f for w, f in zip(weights.T, samples)))
        for y in combinations:
            assert in_triple_hull(y, n1, n2, n3, theta)


@pytest.mark.parametrize("theta_deg", [5.0, 10.0, 20.0])
def test_triple_hull_classification_matches_dual_grid(theta_deg):
    """§4.3 decomposition (pair regions + axes pyramid, if pointed) == the hull, by dual certificates."""
    theta = math.radians(theta_deg)
    rng = np.random.default_rng(8)
    decided = 0
    for n1, n2, n3 in pointed_triples(rng, theta, 10):
        dual = DualGrid([n1, n2, n3], 2 * theta)
        for x in random_units(rng, (40,)):
            certificate = dual.certificate(x)
            if certificate != UNKNOWN:
                decided += 1
                assert in_triple_hull(x, n1, n2, n3, theta) == (certificate == INSIDE), (n1, n2, n3, x)
    assert decided > 300


def test_triple_that_does_not_fit_in_the_cap_spans_everything():
    """Paper silent: axes not in a cap of radius 90 - 2 theta, the enlarged triple spans R^3."""
    theta = THETA_10
    n1, n2, n3 = PRISM_DIRECTIONS[[0, 2, 4]]  # coplanar, 120 degrees apart
    assert not force_span._axes_fit_in_cap(n1, n2, n3, math.sin(2 * theta))
    assert not DualGrid([n1, n2, n3], 2 * theta).has_dual_directions
    for x in np.concatenate([random_units(np.random.default_rng(9), (50,)), [Z, -Z]]):
        assert in_triple_hull(x, n1, n2, n3, theta)


@pytest.mark.parametrize(
    "triple, cos_radius, fits",
    [
        ([X, Y, Z], 1 / math.sqrt(3) - 1e-6, True),  # circumscribed cap, radius 54.7 deg
        ([X, Y, Z], 1 / math.sqrt(3) + 1e-6, False),
        ([X, Y, X], math.sqrt(0.5) - 1e-6, True),  # repeated axis on the pair cap's boundary
        ([X, Y, X], math.sqrt(0.5) + 1e-6, False),
        ([X, X, X], 0.999, True),
        ([X, -X, Y], 0.001, False),  # antipodal: no cap under a hemisphere
        ([X, unit([1, 1, 0]), Y], math.sqrt(0.5) - 1e-6, True),  # obtuse on a great circle: the pair cap
        ([X, unit([1, 1, 0]), Y], math.sqrt(0.5) + 1e-6, False),
    ],
)
def test_axes_fit_in_cap_known_answers(triple, cos_radius, fits):
    """The smallest cap holding three axes, on hand-solvable cases (regression: repeated axis)."""
    assert force_span._axes_fit_in_cap(*map(np.asarray, triple), cos_radius) == fits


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


@pytest.mark.parametrize("theta_deg", [10.0, *LONG_ANGLES(5.0, 20.0, 40.0)])
def test_paper_test_decides_the_dual_predicate(theta_deg):
    """Paper §4: PASS <=> -n4 in int Psi(F'1 u F'2 u F'3) <=> no unit v: v.n_i >= sin 2 theta, v.n4 >= 0."""
    theta = math.radians(theta_deg)
    normals = mixed_grasps(np.random.default_rng(10), 120)
    decided = 0
    for grasp in normals:
        certificate = hull_membership_certificate(-grasp[3], grasp[:3], 2 * theta)
        if certificate != UNKNOWN:
            decided += 1
            assert paper_force_test(grasp, theta) == (certificate == INSIDE), grasp
    assert decided > 70


@pytest.mark.parametrize("theta_deg", [10.0, 40.0])
def test_reference_decides_proposition_3_3(theta_deg):
    """REJECT <=> the caps {w.n_i >= sin theta} of all four normals meet (dual grid, away from ties)."""
    theta = math.radians(theta_deg)
    normals = mixed_grasps(np.random.default_rng(10), 120)
    decided = rejected = 0
    for grasp in normals:
        common = grid_min_dot(grasp)
        if (common >= math.sin(theta) + GRID_COVER).any():
            decided += 1
            rejected += 1
            assert not force_test_reference(grasp, theta), grasp
        elif not (common >= math.sin(theta) - GRID_COVER).any():
            decided += 1
            assert force_test_reference(grasp, theta), grasp
    assert decided > 70 and rejected > 5


@pytest.mark.parametrize("theta_deg", [10.0, *LONG_ANGLES(5.0, 20.0, 40.0)])
def test_rejected_grasps_truly_do_not_span_and_spanning_ones_pass(theta_deg):
    """Soundness: reject => the four friction cones do not span R^3 (linprog and dual grid)."""
    theta = math.radians(theta_deg)
    normals = mixed_grasps(np.random.default_rng(11), 300)
    verdicts = force_test(normals, theta)
    rejected_non_spanning = spanning = 0
    for grasp, passes in zip(normals, verdicts):
        spans = friction_cones_span(grasp, theta)
        spanning += spans is True
        assert passes == force_test_reference(grasp, theta)
        if not passes:
            assert spans is not True, grasp
            # dual: a unit v with v.n_i >= sin(theta) for all four exists
            assert (grid_min_dot(grasp) >= math.sin(theta) - GRID_COVER).any(), grasp
            rejected_non_spanning += 1
    if theta_deg <= 20.0:
        assert rejected_non_spanning > 20
    assert spanning > 0  # the sample holds grasps whose cones span, which must pass


def test_relaxation_passes_some_grasps_whose_cones_do_not_span():
    """The test is necessary, not exact: some passing grasps' cones do not span R^3."""
    rng = np.random.default_rng(12)
    normals = random_units(rng, (400, 4))
    passing = normals[[paper_force_test(grasp, THETA_10) for grasp in normals]]
    assert any(friction_cones_span(grasp, THETA_10) is False for grasp in passing[:200])
    # ... and the exact test rejects them all (checked again against linprog)
    assert not any(friction_cones_span(grasp, THETA_10) is False and force_test_reference(grasp, THETA_10)
                   for grasp in passing[:200])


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


def paper_literal_triple_region(x, n1, n2, n3, theta):
    """§4.3 as printed: the pair regions or the axes pyramid, with no pointedness case."""
    if any(in_pair_hull(x, a, b, theta) for a, b in ((n1, n2), (n2, n3), (n1, n3))):
        return True
    a, b = (n1, n2) if np.cross(n1, n2) @ n3 > 0 else (n2, n1)
    return all(facet @ x > 0 for facet in (np.cross(a, b), np.cross(b, n3), np.cross(n3, a)))


def test_prism_side_faces_literal_decomposition_misses_a_large_part_of_the_hull():
    """§4.3 literal: coplanar axes 120 deg apart have no valid order; the hull is R^3, >10% is missed.

    The facet normal of (n1, n2) has zero dot with n3 in either order, so the
    printed rule picks one and the "pyramid" is the half space {x.z > 0} or
    {x.z < 0}. The three enlarged (even the true) side cones span R^3.
    """
    n1, n2, n3 = PRISM_DIRECTIONS[[0, 2, 4]]
    assert not DualGrid([n1, n2, n3], THETA_10).has_dual_directions  # the true side cones span R^3
    probes = np.concatenate([random_units(np.random.default_rng(19), (200,)), [Z, -Z]])
    literal = [paper_literal_triple_region(x, n1, n2, n3, THETA_10) for x in probes]
    assert not literal[-1] or not literal[-2]  # one of +-z is rejected
    assert literal.count(False) > 0.1 * len(probes)
    assert all(in_triple_hull(x, n1, n2, n3, THETA_10) for x in probes)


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


def test_paper_literal_test_rejects_spanning_grasps_that_we_pass():
    """Regression for both corrections: random grasps the printed test wrongly rejects pass here."""
    rng = np.random.default_rng(13)
    theta = math.radians(20.0)
    wrongly_rejected = 0
    for grasp in random_units(rng, (1_500, 4)):
        if not paper_literal_test(grasp, theta) and friction_cones_span(grasp, theta) is True:
            wrongly_rejected += 1
            assert force_test_reference(grasp, theta)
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
def test_every_grasp_passes_the_paper_test_when_mu_is_at_least_one(theta_deg):
    """2 theta >= 90 deg: every enlarged cone is at least a half space (the exact test still rejects)."""
    theta = math.radians(theta_deg)
    normals = np.concatenate([[[Z, Z, Z, Z]], random_units(np.random.default_rng(14), (50, 4))])
    assert all(paper_force_test(g, theta) for g in normals)
    assert both([Z, Z, Z, Z], theta) == (False, False)
    assert both([X, Y, Z, unit([1, 1, 1])], theta) == (True, True)  # caps of radius < 45 deg miss


@pytest.mark.parametrize(
    "theta_deg, normals",
    [
        (22.5, [X, Y, X, Z]),  # pair (x, y): angle(n1, -n2) = 90 = 4 theta
        (15.0, list(PRISM_DIRECTIONS[[0, 2, 0, 6]])),  # 120 deg pair: 60 = 4 theta
        # the axes' smallest cap has radius exactly 90 - 2 theta: the dual region
        # is the single point (1, 1, 1) / sqrt(3), where v.n4 = 1
        (0.5 * (90.0 - math.degrees(math.acos(1 / math.sqrt(3)))), [X, Y, Z, unit([1, 1, 1])]),
    ],
)
def test_paper_exact_ties_pass(theta_deg, normals):
    """Tie policy of the paper's test: a grasp exactly on the boundary of its predicate passes."""
    assert paper_force_test(normals, math.radians(theta_deg))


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

    The §4 reference passed its force test and the vectorized dual rejected.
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
# vectorized == reference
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

    Around tol_filter.parallel the two implementations take different lenient
    fallbacks for the pair; they must still agree away from exact ties.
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


def assert_agree(normals, theta):
    fast = force_test(normals, theta)
    reference = np.array([force_test_reference(g, theta) for g in normals])
    mismatches = np.flatnonzero(fast != reference)
    assert mismatches.size == 0, (
        f"{mismatches.size} of {len(normals)} differ at theta = {math.degrees(theta):.3f} deg, "
        f"first {normals[mismatches[0]].tolist()}: fast {fast[mismatches[0]]}"
    )
    return fast


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_vectorized_agrees_with_reference_at_ten_degrees(family):
    """3,000 grasps per family (21,000 in all) at the paper's 10 degrees."""
    normals = FAMILIES[family](np.random.default_rng(sorted(FAMILIES).index(family)), 3_000)
    verdicts = assert_agree(normals, THETA_10)
    assert 0 < verdicts.sum() < len(verdicts)  # both verdicts occur


@pytest.mark.parametrize("theta_deg", OTHER_ANGLES_DEG + (15.0, 22.5))
@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_vectorized_agrees_with_reference_at_other_angles(family, theta_deg):
    """100 grasps per family and angle (4,200 in all), including the tie angles 15 and 22.5."""
    rng = np.random.default_rng(100 + sorted(FAMILIES).index(family))
    assert_agree(FAMILIES[family](rng, 100), math.radians(theta_deg))


@pytest.mark.long
@pytest.mark.skipif("not config.getoption('markexpr')", reason="soak run: select it with -m long")
@pytest.mark.parametrize("theta_deg", (10.0,) + OTHER_ANGLES_DEG)
@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_vectorized_agrees_with_reference_soak(family, theta_deg):
    """Soak: 20,000 grasps per family and angle."""
    rng = np.random.default_rng(1_000 + sorted(FAMILIES).index(family))
    assert_agree(FAMILIES[family](rng, 20_000), math.radians(theta_deg))


def test_blocks_give_the_same_verdicts(monkeypatch):
    """Splitting a chunk into blocks (a speed knob) changes no verdict."""
    normals = mixed_grasps(np.random.default_rng(15), 1_000)
    whole = force_test(normals, THETA_10)
    monkeypatch.setattr(force_span, "_GRASPS_PER_BLOCK", 7)
    np.testing.assert_array_equal(force_test(normals, THETA_10), whole)


# hypothesis: normals drawn from the degenerate directions and from arbitrary floats
special_directions = st.sampled_from(list(AXES) + list(PRISM_DIRECTIONS) + [unit([1, 1, 1]), unit([1, -1, 0])])
float_directions = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)
directions = st.one_of(special_directions, float_directions)
grasps = st.lists(directions, min_size=4, max_size=4).map(np.array)
angles = st.sampled_from([5.0, 10.0, 15.0, 20.0, 22.5, 30.0, 40.0, 50.0]).map(math.radians)


@given(grasps, angles)
@settings(max_examples=300)
def test_hypothesis_vectorized_equals_reference(normals, theta):
    assert force_test(normals[None], theta)[0] == force_test_reference(normals, theta)


@given(grasps, angles, st.permutations(range(4)))
@settings(max_examples=200)
def test_hypothesis_verdict_ignores_the_order_of_the_contacts(normals, theta, order):
    """Proposition 3.3 is symmetric in the four normals; both implementations are, exactly."""
    permuted = normals[list(order)]
    assert force_test_reference(permuted, theta) == force_test_reference(normals, theta)
    assert force_test(permuted[None], theta)[0] == force_test(normals[None], theta)[0]


@given(grasps, angles, st.permutations(range(3)), st.lists(st.sampled_from([-1.0, 1.0]), min_size=3, max_size=3))
@settings(max_examples=200)
def test_hypothesis_verdict_is_invariant_under_signed_permutations(normals, theta, axes_order, signs):
    """Rotating/reflecting the grasp by a signed permutation (exact in floating point) keeps the verdict."""
    transform = np.eye(3)[list(axes_order)] * np.array(signs)[:, None]
    moved = normals @ transform.T
    assert force_test_reference(moved, theta) == force_test_reference(normals, theta)
    assert force_test(moved[None], theta)[0] == force_test(normals[None], theta)[0]


# --------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------


def test_normals_of_any_length_are_normalised():
    """Scaling a normal by a power of two changes nothing (the unit vectors are identical)."""
    normals = mixed_grasps(np.random.default_rng(16), 500)
    scaled = normals * (2.0 ** np.random.default_rng(17).integers(-3, 4, (500, 4, 1)))
    np.testing.assert_array_equal(force_test(scaled, THETA_10), force_test(normals, THETA_10))
    assert all(force_test_reference(s, THETA_10) == force_test_reference(n, THETA_10) for s, n in zip(scaled[:50], normals[:50]))


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64])
def test_input_dtypes(dtype):
    """Integer and float32 normals are computed in float64."""
    normals = box_normals(np.random.default_rng(18), 300)
    expected = force_test(normals, THETA_10)
    np.testing.assert_array_equal(force_test(normals.astype(dtype), THETA_10), expected)
    assert force_test_reference(normals[0].astype(dtype), THETA_10) == expected[0]


def test_empty_chunk():
    """K = 0 grasps give an empty (0,) bool array."""
    result = force_test(np.zeros((0, 4, 3)), THETA_10)
    assert result.shape == (0,) and result.dtype == bool


@pytest.mark.parametrize("shape", [(4, 3), (2, 3, 3), (2, 4, 2), (2, 4, 3, 1)])
def test_vectorized_rejects_bad_shapes(shape):
    with pytest.raises(InvalidInputError, match="normals must have shape"):
        force_test(np.ones(shape), THETA_10)


@pytest.mark.parametrize("shape", [(1, 4, 3), (3, 3), (4,)])
def test_reference_rejects_bad_shapes(shape):
    with pytest.raises(InvalidInputError, match="normals must have shape"):
        force_test_reference(np.ones(shape), THETA_10)


@pytest.mark.parametrize("theta_deg", [10.0, 50.0])
@pytest.mark.parametrize("bad, message", [(np.nan, "finite"), (np.inf, "finite"), (0.0, "non-zero")])
def test_bad_normals_raise(bad, message, theta_deg):
    """NaN, inf and zero normals raise, whatever the friction angle."""
    normals = np.tile([X, -X, Y, -Y], (3, 1, 1))
    normals[1, 2] = bad
    with pytest.raises(InvalidInputError, match=message):
        force_test(normals, math.radians(theta_deg))
    with pytest.raises(InvalidInputError, match=message):
        force_test_reference(normals[1], math.radians(theta_deg))


@pytest.mark.parametrize("theta", [0.0, -0.1, math.pi / 2, 2.0, float("nan"), float("inf"), "ten"])
def test_bad_friction_angle_raises(theta):
    grasp = np.array([X, -X, Y, -Y])
    with pytest.raises(InvalidInputError, match="theta"):
        force_test(grasp[None], theta)
    with pytest.raises(InvalidInputError, match="theta"):
        force_test_reference(grasp, theta)
