"""Tests 2 to 5 of the compiled filter: torque sets (paper §5) and the torque-space tests (§3.1, §5.1, §5.2).

Three kinds of oracle, none of which uses the fan construction under test:

* brute force on a torque set: sample forces in the friction cone, take r x f;
* a generator-level LP: the sets fail to span robustly iff some v has v . g > 0
  for every fan boundary vector g (v along the normal of a plane set);
* a torque-level SOCP built from the cones alone: the sets about p_k fail to span
  iff some v has v x r_i in the dual cone F_i* for every other contact i.

The functions under test are the filter's own (graspscan/filter/torque_sets.py,
torque.py): one set at a time their Python source, one grasp at a time the
compiled module's ``outcomes_of_grasp``; tests/filter/test_uncompiled.py
holds the compiled module to the source.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import clarabel
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import sparse
from scipy.optimize import linprog, nnls

from graspscan.codes import Reason
from graspscan.constants import tol_exact, tol_filter
from graspscan.exact import force_closure_margin
from graspscan.filter import filter_tolerances, reasons_of_grasps
from graspscan.compiled.loader import compiled_kernels
from graspscan.filter.grasp import outcomes_of_grasp
from graspscan.filter.torque import torque_sets_span
from graspscan.filter.torque_sets import FAN, PLANE, ZERO as ZERO_KIND, is_coplanar, lever_arm_is_zero, pyramid_sequence, torque_set

THETA_10 = math.radians(10.0)
THETAS_DEG = (10.0, 5.0, 20.0, 40.0)
BOX_HALF_EXTENTS = np.array([1.0, 0.7, 0.5])  # the 2 x 1.4 x 1 box
TOLERANCES = filter_tolerances()
SIGN, _, COINCIDENT = TOLERANCES

# Brute force: forces sampled in one cone, and the angles allowed.
N_FORCE_SAMPLES = 10_000
CONTAINMENT_ANGLE = 1e-7  # every sampled torque within this of the computed set
TIGHTNESS_ANGLE = 2e-3  # every fan boundary reached within this by a sample
PLANE_COVERAGE_GAP = 0.05  # a plane set's samples leave no angular gap wider
# Spanning oracles: margins of a strict separating direction.
LP_STRICT = 1e-9  # a reject has a separating v at least this strict
NO_STRICT_MARGIN = 1e-7  # a pass has none stricter than this


# --------------------------------------------------------------------------
# the compiled functions, one set or one grasp at a time


class TorqueSetKind:
    ZERO, PLANE, FAN = ZERO_KIND, PLANE, FAN


@dataclass(frozen=True)
class TorqueSet:
    """A torque set as the oracles read it: kind, unit axis r_hat, (2, 3) or (0, 3) boundary torques."""

    kind: int
    axis: np.ndarray
    boundary: np.ndarray


def _vector(v):
    return tuple(float(c) for c in v)


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]  # as vectors.dot


def _from_kernel(kernel_set):
    kind, r_hat, a, b, _ = kernel_set
    boundary = np.array([a, b]) if kind == FAN else np.zeros((0, 3))
    return TorqueSet(kind, np.array(r_hat), boundary)


def _to_kernel(s):
    nothing = (0.0, 0.0, 0.0)
    if s.kind == FAN:
        a, b = _vector(s.boundary[0]), _vector(s.boundary[1])
        w = np.cross(a, b)
        return (FAN, _vector(w / np.linalg.norm(w)), a, b, float(np.linalg.norm(w)))
    return (int(s.kind), _vector(s.axis) if s.kind == PLANE else nothing, nothing, nothing, 0.0)


def _kernel_sets_about(p, n, theta, k):
    """The three torque sets about contact k as torque_test_passes builds them, and the contacts' arguments."""
    origin = _vector(p[k])
    others = [i for i in range(4) if i != k]
    r = [tuple(a - b for a, b in zip(_vector(p[i]), origin)) for i in others]
    rr = [_dot(v, v) for v in r]
    longest = max(max(rr[0], rr[1]), rr[2])
    four = (origin, *(_vector(p[i]) for i in others))
    sets = [
        torque_set(v, vv, lever_arm_is_zero(vv, longest, four, COINCIDENT), _vector(n[i]), math.cos(theta), math.sin(theta), SIGN)
        for v, vv, i in zip(r, rr, others)
    ]
    contacts = [(_vector(p[i]), _vector(n[i]), i) for i in others]
    return sets, contacts


def torque_set_of(r, n, theta):
    """The compiled torque set of one contact (lever arm r, unit normal n) about the origin."""
    v = _vector(r)
    vv = _dot(v, v)
    zero = lever_arm_is_zero(vv, vv, ((0.0, 0.0, 0.0), v, v, v), COINCIDENT)
    return _from_kernel(torque_set(v, vv, zero, _vector(n), math.cos(theta), math.sin(theta), SIGN))


def sets_about(p, n, theta, k):
    """The torque sets (TorqueSet) of the three contacts other than k, about contact k."""
    return [_from_kernel(s) for s in _kernel_sets_about(p, n, theta, k)[0]]


#: Placeholder contacts for sets built by hand: they fix the case analysis's order to the list's.
_SLOTS = [((float(i), 0.0, 0.0), (0.0, 0.0, 1.0), i) for i in range(3)]


def sets_span(sets):
    """Do three torque sets positively span R^3 (paper §5.1; ties pass)? The compiled torque_sets_span."""
    s0, s1, s2 = (_to_kernel(s) for s in sets)
    return torque_sets_span(s0, s1, s2, *_SLOTS[0], *_SLOTS[1], *_SLOTS[2], SIGN)


def torque_verdicts(points, normals, theta):
    """(K, 4) bool: the torque test about each contact passes (compiled, one grasp at a time)."""
    points, normals = np.asarray(points, dtype=np.float64), np.asarray(normals, dtype=np.float64)
    outcomes = compiled_kernels().outcomes_of_grasp
    grasps = zip(np.ascontiguousarray(points), np.ascontiguousarray(normals))
    return np.array([outcomes(p, n, theta, *TOLERANCES)[1:] for p, n in grasps], dtype=bool).reshape(-1, 4)


def torque_codes(points, normals, theta):
    """(K,) Reason.PASSED, or Reason.TORQUE_ABOUT_1 + the first origin whose torque test fails."""
    verdicts = torque_verdicts(points, normals, theta)
    return np.where(verdicts.all(axis=1), Reason.PASSED, Reason.TORQUE_ABOUT_1 + np.argmin(verdicts, axis=1))


def grasp_sets_span(p, n, theta, k):
    """(spans, sets): the compiled verdict on the torque sets about contact k, with the grasp's own contacts."""
    kernel_sets, contacts = _kernel_sets_about(p, n, theta, k)
    spans = torque_sets_span(*kernel_sets, *contacts[0], *contacts[1], *contacts[2], SIGN)
    return spans, [_from_kernel(s) for s in kernel_sets]


def sequence_of(p1, p2, q1, q2):
    """§5.2: the boundary vectors of Psi(P u Q) in order (compiled pyramid_sequence)."""
    v0, v1, v2, v3, four = pyramid_sequence(_vector(p1), _vector(p2), _vector(q1), _vector(q2), SIGN)
    return [np.array(v) for v in ((v0, v1, v2, v3) if four else (v0, v1, v2))]


def coplanar(vectors):
    return is_coplanar(*(_vector(v) for v in vectors), SIGN)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --------------------------------------------------------------------------
# grasp families: (count, 4, 3) points and unit inward normals


def _box_contacts(rng, count, grid=None):
    """Uniform on the faces of the box (face chosen by area); inward normals."""
    h = BOX_HALF_EXTENTS
    areas = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]])
    axis = rng.choice(3, size=(count, 4), p=areas / areas.sum())
    sign = rng.choice([-1.0, 1.0], size=(count, 4))
    points = rng.uniform(-1.0, 1.0, (count, 4, 3)) * h
    if grid:
        points = np.round(points / h * grid) / grid * h
    np.put_along_axis(points, axis[..., None], (sign * h[axis])[..., None], axis=-1)
    normals = np.zeros((count, 4, 3))
    np.put_along_axis(normals, axis[..., None], -sign[..., None], axis=-1)
    return points, normals


def _sphere(rng, count):
    points = _unit(rng.normal(size=(count, 4, 3)))
    return points, -points


def _random(rng, count):
    return rng.normal(size=(count, 4, 3)), _unit(rng.normal(size=(count, 4, 3)))


def _coplanar(rng, count):
    points, normals = _random(rng, count)
    points[..., 2] = 0.0
    return points, normals


def _coplanar_in_plane_normals(rng, count):
    points, normals = _coplanar(rng, count)
    normals[..., 2] = 0.0
    return points, _unit(normals)


def _collinear(rng, count, n_on_line=4):
    direction = _unit(rng.normal(size=(count, 1, 3)))
    points = rng.normal(size=(count, 1, 3)) + rng.normal(size=(count, 4, 1)) * direction
    points[:, n_on_line:] = rng.normal(size=(count, 4 - n_on_line, 3))
    return points, _unit(rng.normal(size=(count, 4, 3)))


def _collinear_on_axis(rng, count):
    points = np.zeros((count, 4, 3))
    points[..., 0] = rng.integers(-3, 4, size=(count, 4))
    return points, _unit(rng.normal(size=(count, 4, 3)))


def _parallel_normals(rng, count, flip=False):
    normal = _unit(rng.normal(size=(count, 1, 3)))
    normals = np.repeat(normal, 4, axis=1)
    if flip:
        normals = normals * rng.choice([-1.0, 1.0], size=(count, 4, 1))
    return rng.normal(size=(count, 4, 3)), normals


def _antipodal(rng, count, pairs=1):
    points, normals = _random(rng, count)
    for first in range(0, 2 * pairs, 2):
        length = rng.uniform(0.5, 2.0, size=(count, 1))
        points[:, first + 1] = points[:, first] + length * normals[:, first]
        normals[:, first + 1] = -normals[:, first]
    return points, normals


def _repeated(rng, count, same_normal=False, copies=((2, 0),)):
    points, normals = _random(rng, count)
    for target, source in copies:
        points[:, target] = points[:, source]
        if same_normal:
            normals[:, target] = normals[:, source]
    return points, normals


def _nearly_repeated(rng, count, distance):
    """Contact 2 at ``distance`` (relative to the grasp) from contact 0: a tiny lever arm, still a fan or plane."""
    points, normals = _random(rng, count)
    size = np.linalg.norm(points[:, 1] - points[:, 0], axis=1, keepdims=True)
    points[:, 2] = points[:, 0] + distance * size * _unit(rng.normal(size=(count, 3)))
    return points, normals


def _nearly_collinear(rng, count):
    """Contacts 0, 1, 2 on a line but contact 1 off it by 1e-10 .. 1e-7: partial ties."""
    points, normals = _collinear(rng, count, n_on_line=3)
    offset = 10.0 ** rng.uniform(-10, -7, size=(count, 1))
    points[:, 1] += offset * _unit(rng.normal(size=(count, 3)))
    return points, normals


def _lever_arm_in_cone(rng, count):
    """p_i - p_0 inside the cone of n_i or of -n_i (i = 1, 2): plane torque sets."""
    points, normals = _random(rng, count)
    for i in (1, 2):
        length = rng.choice([-1.0, 1.0], size=(count, 1)) * rng.uniform(0.3, 2.0, size=(count, 1))
        tilt = _unit(rng.normal(size=(count, 3))) * 0.05
        points[:, i] = points[:, 0] + length * _unit(normals[:, i] + tilt)
    return points, normals


def _lever_arm_on_cone(rng, count, theta=THETA_10, offset=0.0):
    """p_1 - p_0 at angle theta + offset from n_1 (the line touches the cone)."""
    points, normals = _random(rng, count)
    side = _unit(np.cross(normals[:, 1], rng.normal(size=(count, 3))))
    angle = theta + offset
    direction = math.cos(angle) * normals[:, 1] + math.sin(angle) * side
    points[:, 1] = points[:, 0] + rng.uniform(0.5, 2.0, size=(count, 1)) * direction
    return points, normals


def _integer_axis_normals(rng, count):
    points = rng.integers(-2, 3, size=(count, 4, 3)).astype(float)
    normals = np.zeros((count, 4, 3))
    axis = rng.integers(0, 3, size=(count, 4))
    np.put_along_axis(normals, axis[..., None], rng.choice([-1.0, 1.0], size=(count, 4, 1)), axis=2)
    return points, normals


FAMILIES = {
    "box": _box_contacts,
    "box_grid": lambda rng, count: _box_contacts(rng, count, grid=4),
    "sphere": _sphere,
    "random": _random,
    "coplanar": _coplanar,
    "coplanar_in_plane_normals": _coplanar_in_plane_normals,
    "collinear": _collinear,
    "three_collinear": lambda rng, count: _collinear(rng, count, n_on_line=3),
    "collinear_integer": _collinear_on_axis,
    "parallel_normals": _parallel_normals,
    "antiparallel_normals": lambda rng, count: _parallel_normals(rng, count, flip=True),
    "antipodal_pair": _antipodal,
    "two_antipodal_pairs": lambda rng, count: _antipodal(rng, count, pairs=2),
    "repeated_contact": _repeated,
    "repeated_contact_same_normal": lambda rng, count: _repeated(rng, count, same_normal=True),
    "two_repeated_contacts": lambda rng, count: _repeated(rng, count, copies=((2, 0), (3, 1))),
    "all_contacts_repeated": lambda rng, count: _repeated(rng, count, copies=((1, 0), (2, 0), (3, 0))),
    "nearly_repeated_contact": lambda rng, count: _nearly_repeated(rng, count, 1e-10),
    "nearly_repeated_1e-8": lambda rng, count: _nearly_repeated(rng, count, 1e-8),
    "barely_separate_contacts": lambda rng, count: _nearly_repeated(rng, count, 1e-7),
    "nearly_collinear": _nearly_collinear,
    "lever_arm_in_cone": _lever_arm_in_cone,
    "lever_arm_on_cone": _lever_arm_on_cone,
    "integer_points_axis_normals": _integer_axis_normals,
}


# --------------------------------------------------------------------------
# brute force on one torque set (paper §5)


def _forces_in_cone(n, theta, rng, count=N_FORCE_SAMPLES):
    """Unit forces in the cone about n: half on its boundary (evenly), half inside."""
    e1 = _unit(np.cross(n, rng.normal(size=3)))
    e2 = np.cross(n, e1)
    n_edge = count // 2
    phi = np.concatenate([np.linspace(0.0, 2 * np.pi, n_edge, endpoint=False), rng.uniform(0, 2 * np.pi, count - n_edge)])
    tilt = np.concatenate([np.full(n_edge, theta), theta * np.sqrt(rng.uniform(0, 1, count - n_edge))])
    return (
        np.cos(tilt)[:, None] * n
        + np.sin(tilt)[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    )


def _sampled_torques(r, n, theta, rng):
    """Unit torques r x f of sampled forces (those along r give none)."""
    torques = np.cross(r, _forces_in_cone(n, theta, rng))
    length = np.linalg.norm(torques, axis=1)
    keep = length > 1e-12 * np.linalg.norm(r)
    return torques[keep] / length[keep, None]


def _assert_fan_matches_brute_force(r, n, theta, boundary, rng):
    torques = _sampled_torques(r, n, theta, rng)
    a, b = boundary
    axis = _unit(np.cross(a, b))
    centre = _unit(a + b)
    half_angle = math.acos(np.clip(a @ b, -1, 1)) / 2
    assert np.abs(torques @ axis).max() < CONTAINMENT_ANGLE
    angle = np.arccos(np.clip(torques @ centre, -1, 1))
    assert angle.max() < half_angle + CONTAINMENT_ANGLE
    for g in boundary:
        assert math.acos(min(1.0, (torques @ g).max())) < TIGHTNESS_ANGLE


def _forces_around_lever_arm(r, n, theta):
    """Forces in the cone close to the line through r (when that line is inside it).

    Their torques r x f sweep every direction of P; the cone samples alone do so
    only sparsely when r is near the boundary of the cone.
    """
    r_hat = _unit(r)
    along = r_hat if r_hat @ n > 0 else -r_hat
    room = theta - math.acos(min(1.0, along @ n))  # angle from along to the cone's boundary
    u = _unit(np.cross(r_hat, [1.0, 0.0, 0.0] if abs(r_hat[0]) < 0.9 else [0.0, 1.0, 0.0]))
    v = np.cross(r_hat, u)
    phi = np.linspace(0.0, 2 * np.pi, 2000, endpoint=False)
    forces = along + 0.5 * math.tan(room) * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
    inside = forces @ n >= np.linalg.norm(forces, axis=1) * math.cos(theta)
    assert inside.all()
    return forces


def _assert_plane_matches_brute_force(r, n, theta, axis, rng, covered=True):
    torques = _sampled_torques(r, n, theta, rng)
    assert np.abs(torques @ axis).max() < CONTAINMENT_ANGLE
    if covered:
        near = np.cross(r, _forces_around_lever_arm(r, n, theta))
        torques = np.vstack([torques, _unit(near)])
        assert np.abs(torques @ axis).max() < CONTAINMENT_ANGLE
    if covered:
        u = _unit(np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0]))
        v = np.cross(axis, u)
        angles = np.sort(np.arctan2(torques @ v, torques @ u))
        gaps = np.diff(np.concatenate([angles, angles[:1] + 2 * np.pi]))
        assert gaps.max() < PLANE_COVERAGE_GAP


def _lever_arm_at(n, angle, rng, length=1.3):
    """A lever arm at ``angle`` from the normal n."""
    side = _unit(np.cross(n, rng.normal(size=3)))
    return length * (math.cos(angle) * n + math.sin(angle) * side)


TORQUE_SET_CASES = {
    # name: (angle between r and n as a function of theta, expected kind)
    "p.n > 0": (lambda t: math.radians(60), TorqueSetKind.FAN),
    "p.n < 0": (lambda t: math.radians(120), TorqueSetKind.FAN),
    "p.n = 0": (lambda t: math.pi / 2, TorqueSetKind.FAN),
    "nearly along the normal, fan": (lambda t: t + 1e-3, TorqueSetKind.FAN),
    "nearly against the normal, fan": (lambda t: math.pi - t - 1e-3, TorqueSetKind.FAN),
    "r inside the cone": (lambda t: t / 2, TorqueSetKind.PLANE),
    "-r inside the cone": (lambda t: math.pi - t / 2, TorqueSetKind.PLANE),
    "r just inside the cone": (lambda t: t - 1e-4, TorqueSetKind.PLANE),
}


@pytest.mark.parametrize("theta_deg", [10.0, 40.0])
@pytest.mark.parametrize("case", sorted(TORQUE_SET_CASES))
def test_torque_set_contains_sampled_torques_and_is_tight(case, theta_deg):
    """The torque set contains every r x f of 10,000 sampled forces, and fans are tight."""
    rng = np.random.default_rng(sorted(TORQUE_SET_CASES).index(case))
    theta = math.radians(theta_deg)
    angle, kind = TORQUE_SET_CASES[case]
    n = _unit(rng.normal(size=3))
    r = _lever_arm_at(n, angle(theta), rng)
    if case == "p.n = 0":
        n, r = np.array([0.0, 0.0, 1.0]), np.array([1.3, -0.4, 0.0])  # exactly perpendicular
        assert r @ n == 0.0
    computed = torque_set_of(r, n, theta)
    assert computed.kind == kind
    assert np.allclose(computed.axis, _unit(r))
    if kind == TorqueSetKind.FAN:
        _assert_fan_matches_brute_force(r, n, theta, computed.boundary, rng)
    else:
        _assert_plane_matches_brute_force(r, n, theta, computed.axis, rng)


@pytest.mark.parametrize("offset", [-1e-12, 0.0, 1e-12])
def test_lever_arm_touching_the_cone_gives_a_plane_superset(offset):
    """The line through r touching the cone (within tol_filter.sign) is a half plane, taken as the plane."""
    rng = np.random.default_rng(7)
    n = _unit(rng.normal(size=3))
    r = _lever_arm_at(n, THETA_10 + offset, rng)
    computed = torque_set_of(r, n, THETA_10)
    assert computed.kind == TorqueSetKind.PLANE
    _assert_plane_matches_brute_force(r, n, THETA_10, computed.axis, rng, covered=False)


def test_repeated_contact_is_a_zero_set():
    """Only an exactly repeated contact is the torque set {0}; a 1e-12 lever arm is a fan."""
    assert tol_filter.coincident == 0.0
    n = np.array([0.0, 0.0, 1.0])
    for r, kind in [
        (np.zeros(3), TorqueSetKind.ZERO),
        (np.array([1e-12, 0.0, 0.0]), TorqueSetKind.FAN),
        (np.array([0.5e-9, 0.0, 0.0]), TorqueSetKind.FAN),
        (np.array([0.0, 0.0, 1e-12]), TorqueSetKind.PLANE),
    ]:
        assert torque_set_of(r, n, THETA_10).kind == kind


@settings(max_examples=max(10, settings.default.max_examples // 3))
@given(seed=st.integers(0, 2**32 - 1), theta_deg=st.sampled_from(THETAS_DEG))
def test_random_torque_sets_match_brute_force(seed, theta_deg):
    """Random lever arms and normals: the set contains the sampled torques, fans tight."""
    rng = np.random.default_rng(seed)
    theta = math.radians(theta_deg)
    r, n = rng.normal(size=3), _unit(rng.normal(size=3))
    s = torque_set_of(r, n, theta)
    if s.kind == TorqueSetKind.FAN:
        _assert_fan_matches_brute_force(r, n, theta, s.boundary, rng)
    else:
        _assert_plane_matches_brute_force(r, n, theta, s.axis, rng)


def test_fan_flips_with_the_sign_of_p_dot_n():
    """p.n < 0 (not covered by the paper): the torques are the negatives of the paper's formula."""
    rng = np.random.default_rng(3)
    n = _unit(rng.normal(size=3))
    r = _lever_arm_at(n, math.radians(120), rng)
    s = torque_set_of(r, n, THETA_10)
    # The paper's formula taken literally (radius tan(theta) p.n, forces = the
    # tangent points) gives the negated fan, which misses every sampled torque.
    torques = _sampled_torques(r, n, THETA_10, rng)
    centre = _unit(s.boundary[0] + s.boundary[1])
    assert (torques @ centre).min() > 0.0
    assert (torques @ -centre).max() < 0.0


# --------------------------------------------------------------------------
# the spanning question against a generator-level LP (independent of §5.1)


def _plane_basis(m):
    e = np.eye(3)[np.argmin(np.abs(m))]
    b1 = _unit(np.cross(m, e))
    return b1, np.cross(m, b1)


def _lp_separation(sets):
    """max t s.t. v . g >= t for fan vectors g, v _|_ every plane set's plane, |v|_inf <= 1.

    Positive iff the sets fail to span robustly (the module's tie policy).
    """
    fans = [s.boundary for s in sets if s.kind == TorqueSetKind.FAN]
    planes = [s.axis for s in sets if s.kind == TorqueSetKind.PLANE]
    gens = np.concatenate(fans) if fans else np.zeros((0, 3))
    a_eq = [np.r_[b, 0.0] for m in planes for b in _plane_basis(m)]
    res = linprog(
        [0.0, 0.0, 0.0, -1.0],
        A_ub=np.hstack([-gens, np.ones((len(gens), 1))]) if len(gens) else None,
        b_ub=np.zeros(len(gens)) if len(gens) else None,
        A_eq=np.array(a_eq) if a_eq else None,
        b_eq=np.zeros(len(a_eq)) if a_eq else None,
        bounds=[(-1, 1)] * 3 + [(None, 1)],
        method="highs",
    )
    assert res.status == 0
    return -res.fun


_LATTICE = [_unit(np.array(v, dtype=float)) for v in itertools.product([-1, 0, 1, 2], repeat=3) if any(v)]


def _lattice_set(rng):
    """A torque set with lattice directions: exact coplanarity, repeats and opposites are common."""
    u = rng.random()
    if u < 0.05:
        return TorqueSet(TorqueSetKind.ZERO, np.zeros(3), np.zeros((0, 3)))
    if u < 0.15:
        return TorqueSet(TorqueSetKind.PLANE, _LATTICE[rng.integers(len(_LATTICE))], np.zeros((0, 3)))
    while True:
        a, b = (_LATTICE[i] for i in rng.integers(len(_LATTICE), size=2))
        if np.linalg.norm(np.cross(a, b)) > 1e-6:
            return TorqueSet(TorqueSetKind.FAN, _unit(np.cross(a, b)), np.array([a, b]))


def _check_against_lp(sets):
    verdict = sets_span(sets)
    if sum(s.kind == TorqueSetKind.PLANE for s in sets) >= 2:
        assert verdict  # two planes pass (parallel normals are a tie)
        return verdict
    margin = _lp_separation(sets)
    if verdict:
        assert margin < NO_STRICT_MARGIN, "passed although a strictly separating direction exists"
    else:
        assert margin > LP_STRICT, "rejected without a strictly separating direction"
    return verdict


@pytest.mark.parametrize("count", [400, pytest.param(3000, marks=pytest.mark.long), pytest.param(100_000, marks=pytest.mark.long)])
def test_spanning_matches_lp_on_lattice_sets(count):
    """Exact degeneracies (coplanar, repeated, opposite boundary vectors): the compiled verdict = LP oracle."""
    rng = np.random.default_rng(2024)
    verdicts = [_check_against_lp([_lattice_set(rng) for _ in range(3)]) for _ in range(count)]
    assert 0.15 < np.mean(verdicts) < 0.9  # both outcomes well represented


@pytest.mark.parametrize("count", [250, pytest.param(1500, marks=pytest.mark.long)])
def test_spanning_is_independent_of_set_order(count):
    """§5.1 picks T1, T2 arbitrarily: every order of the three sets gives the same verdict."""
    rng = np.random.default_rng(5)
    for _ in range(count):
        sets = [_lattice_set(rng) for _ in range(3)]
        flipped = [TorqueSet(s.kind, s.axis, s.boundary[::-1]) for s in sets]
        verdicts = {sets_span(list(p)) for p in itertools.permutations(sets)}
        verdicts |= {sets_span(list(p)) for p in itertools.permutations(flipped)}
        assert len(verdicts) == 1


@pytest.mark.parametrize("count", [50, pytest.param(120, marks=pytest.mark.long)])
@pytest.mark.parametrize("family", ["box", "box_grid", "random", "collinear", "lever_arm_in_cone", "repeated_contact"])
def test_spanning_matches_lp_on_grasps(family, count):
    """Torque sets of real grasps: every reject has a strict separating v, no pass has one."""
    rng = np.random.default_rng(11)
    points, normals = FAMILIES[family](rng, count)
    for p, n in zip(points, normals):
        for k in range(4):
            _check_against_lp(sets_about(p, n, THETA_10, k))


# --------------------------------------------------------------------------
# the whole torque test against a torque-space SOCP built from the cones only


def _torque_space_margin(points, normals, theta, k):
    """max t s.t. |v| <= 1 and (v x r_i) . n_i - sin(theta) |v x r_i| >= t for each fan contact.

    v . (r x f) = f . (v x r) >= 0 for every f in F_i iff v x r_i lies in the
    dual cone F_i* (half angle pi/2 - theta about n_i). For a contact whose
    lever-arm line meets the cone only v along r_i qualifies (an equality);
    a repeated contact imposes nothing. Positive iff the torque sets about p_k
    fail to span robustly. None when two contacts give planes (always a pass).
    """
    r = points - points[k]
    size = max(np.linalg.norm(points[i] - points[j]) for i, j in itertools.combinations(range(4), 2))
    rows, cones, b = [], [], []
    # x = (v, t); Clarabel: b - A x in K.
    rows.append(np.r_[np.zeros(3), 1.0])  # t <= 1
    b.append(1.0)
    cones.append(clarabel.NonnegativeConeT(1))
    planes = 0
    for i in range(4):
        if i == k or np.linalg.norm(r[i]) <= tol_filter.coincident * size:
            continue
        r_hat = r[i] / np.linalg.norm(r[i])
        b1, b2 = _plane_basis(r_hat)
        if abs(r_hat @ normals[i]) >= math.cos(theta):
            planes += 1
            rows += [np.r_[b1, 0.0], np.r_[b2, 0.0]]  # v _|_ P_i
            b += [0.0, 0.0]
            cones.append(clarabel.ZeroConeT(2))
            continue
        axis = np.cross(r_hat, normals[i])  # (v x r) . n = v . (r x n)
        # (axis . v - t, sin(theta) b1 . v, sin(theta) b2 . v) in SOC
        rows += [-np.r_[axis, -1.0], -np.r_[math.sin(theta) * b1, 0.0], -np.r_[math.sin(theta) * b2, 0.0]]
        b += [0.0, 0.0, 0.0]
        cones.append(clarabel.SecondOrderConeT(3))
    if planes >= 2:
        return None
    rows += [np.zeros(4)] + [-np.r_[e, 0.0] for e in np.eye(3)]  # (1, v) in SOC: |v| <= 1
    b += [1.0, 0.0, 0.0, 0.0]
    cones.append(clarabel.SecondOrderConeT(4))
    settings_ = clarabel.DefaultSettings()
    settings_.verbose = False
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix((4, 4)),
        np.array([0.0, 0.0, 0.0, -1.0]),
        sparse.csc_matrix(np.array(rows)),
        np.array(b),
        cones,
        settings_,
    )
    solution = solver.solve()
    assert solution.status == clarabel.SolverStatus.Solved
    return solution.x[3]


@pytest.mark.parametrize(
    "family",
    ["box", "random", "coplanar", "three_collinear"]
    + [pytest.param(family, marks=pytest.mark.long) for family in ("sphere", "lever_arm_in_cone", "antipodal_pair")],
)
def test_torque_test_matches_torque_space_socp(family):
    """Every reject has a direction v separating all torque sets; no pass has one with a strict margin."""
    rng = np.random.default_rng(17)
    points, normals = FAMILIES[family](rng, 80)
    for theta_deg in (10.0, 40.0):
        theta = math.radians(theta_deg)
        every = torque_verdicts(points, normals, theta)
        for k in range(4):
            for g, passed in enumerate(every[:, k]):
                margin = _torque_space_margin(points[g], normals[g], theta, k)
                if margin is None:
                    assert passed
                elif passed:
                    assert margin < NO_STRICT_MARGIN, (g, k, margin)
                else:
                    assert margin > LP_STRICT, (g, k, margin)


@pytest.mark.parametrize("count", [40, pytest.param(150, marks=pytest.mark.long)])
@pytest.mark.parametrize("family", ["nearly_collinear", "nearly_repeated_1e-8", "barely_separate_contacts"])
def test_near_degenerate_rejects_are_separated_up_to_the_tie_tolerance(family, count):
    """Partial ties (products that vanish together, some above tol_filter.sign): no reject spans by more than ~tol_filter.sign."""
    rng = np.random.default_rng(31)
    points, normals = FAMILIES[family](rng, count)
    rejects = 0
    for theta_deg in (5.0, 10.0, 20.0):
        theta = math.radians(theta_deg)
        for p, n in zip(points, normals):
            for k in range(4):
                spans, sets = grasp_sets_span(p, n, theta, k)
                if spans:
                    continue
                rejects += 1
                assert _lp_separation(sets) > -10 * tol_filter.sign
    assert rejects > count  # the property is exercised, at the small size too


# --------------------------------------------------------------------------
# soundness against the exact SOCP (graspscan.exact)


@pytest.mark.parametrize(
    "family,theta_deg", [("sphere", 10.0), ("sphere", 40.0), ("box", 20.0), ("box", 40.0), ("random", 40.0)]
)
@pytest.mark.parametrize("count", [600, pytest.param(20_000, marks=pytest.mark.long)])
def test_rejected_grasps_are_not_force_closure(family, theta_deg, count):
    """Never reject a grasp whose exact margin exceeds tol_exact.margin (the exact stage's SOCP)."""
    rng = np.random.default_rng([23, count])
    points, normals = FAMILIES[family](rng, count)
    theta = math.radians(theta_deg)
    rejected = torque_codes(points, normals, theta) != Reason.PASSED
    assert 0 < rejected.sum() < rejected.size
    margins = force_closure_margin(points, normals, math.tan(theta))
    assert (margins > tol_exact.margin).any()  # the sample holds force-closure grasps
    assert margins[rejected].max() <= tol_exact.margin


def test_force_closure_grasps_pass_every_torque_test():
    """Sphere grasps at 40 degrees: many are force closure, and every one of those passes."""
    points, normals = _sphere(np.random.default_rng(29), 400)
    theta = math.radians(40.0)
    closure = force_closure_margin(points, normals, math.tan(theta)) > tol_exact.margin
    assert closure.sum() > 50
    assert (torque_codes(points[closure], normals[closure], theta) == Reason.PASSED).all()


# --------------------------------------------------------------------------
# the paper's special cases and where it is wrong


def _fan(a, b):
    a, b = _unit(np.asarray(a, float)), _unit(np.asarray(b, float))
    return TorqueSet(TorqueSetKind.FAN, _unit(np.cross(a, b)), np.array([a, b]))


def _plane(m):
    return TorqueSet(TorqueSetKind.PLANE, _unit(np.asarray(m, float)), np.zeros((0, 3)))


ZERO = TorqueSet(TorqueSetKind.ZERO, np.zeros(3), np.zeros((0, 3)))


def _at(deg, z=0.0):
    return [math.cos(math.radians(deg)), math.sin(math.radians(deg)), z]


def test_half_space_case_passes_as_a_tie():
    """§5.1.1: Psi(T1 u T2) a half space (a boundary vector exactly on P2) passes: a tie."""
    t1 = _fan(_at(0), [0, 0, 1])  # a = x on P2 (z = 0), -a strictly inside T2
    t2 = _fan(_at(150), _at(210))
    t3 = _fan([0.2, 0.3, 1], [-0.3, 0.2, 1])  # strictly above z = 0
    assert sets_span([t1, t2, t3])
    assert _lp_separation([t1, t2, t3]) < NO_STRICT_MARGIN


def test_coplanar_fans_spanning_their_plane_pass_though_the_paper_test_says_fan():
    """§5.1.2: T1 = [0, 100] deg, T2 = [170, 300] deg span the plane; the paper's "vice versa" fails."""
    t1, t2 = _fan(_at(0), _at(100)), _fan(_at(170), _at(300))
    t3 = _fan([0.2, 0.3, 1], [-0.3, 0.2, 1])
    # The paper's criterion: both negatives of T1's boundary in T2 (180, 280: yes)
    # and vice versa (-170 = 350 deg in [0, 100]: no) -> "a fan"; wrong.
    assert sets_span([t1, t2, t3])


def test_coplanar_fans_forming_a_wedge_reject_a_third_fan_on_one_side():
    """§5.1.2, fan case: the wedge [0, 150] deg and a fan strictly above z = 0 do not span."""
    t1, t2 = _fan(_at(0), _at(100)), _fan(_at(60), _at(150))
    above = _fan([0.2, 0.3, 1], [-0.3, 0.2, 1])
    crossing = _fan([-1, -0.5, 1], [-1, -0.5, -1])  # through the gap (150, 360) deg
    assert not sets_span([t1, t2, above])
    assert sets_span([t1, t2, crossing])


def test_planes_and_repeated_contacts():
    """§5.1 with planes; ZERO sets (repeated contacts, not in the paper) add nothing."""
    above = _fan([0.2, 0.3, 1], [-0.3, 0.2, 1])
    crossing = _fan([0.2, 0.3, 1], [-0.3, 0.2, -1])
    touching = _fan([1, 0, 0], [0.3, 0.2, 1])  # one boundary vector on z = 0: a tie
    z_plane = _plane([0, 0, 1])
    assert not sets_span([z_plane, above, above])
    assert sets_span([z_plane, above, crossing])
    assert sets_span([z_plane, above, touching])
    assert not sets_span([z_plane, ZERO, above])
    assert not sets_span([z_plane, ZERO, ZERO])
    assert sets_span([z_plane, _plane([1, 0, 0]), ZERO])
    assert sets_span([z_plane, _plane([0, 0, -1]), above])  # parallel planes: a tie
    assert not sets_span([ZERO, ZERO, ZERO])
    assert not sets_span([above, ZERO, ZERO])
    assert not sets_span([above, ZERO, _fan([0.2, 0.3, 1.2], [-0.3, 0.2, 0.9])])
    # 2 a + 2 b + c + d = 0 with a, b, c, d the boundary vectors: two fans span R^3.
    assert sets_span([_fan([1, 0, 0], [0, 1, 0]), ZERO, _fan([-1, -1, 1], [-1, -1, -1])])


def test_repeated_boundary_vectors_do_not_save_a_grasp():
    """A duplicate generator is no tie: three fans sharing a vector, all above a plane, reject."""
    t1 = _fan([1, 0, 0.2], [0, 1, 0.2])
    t2 = _fan([1, 0, 0.2], [-0.5, 0.5, 1])
    t3 = _fan([0, 1, 0.2], [0.3, 0.3, 1])
    assert not sets_span([t1, t2, t3])
    assert _lp_separation([t1, t2, t3]) > LP_STRICT


def _valid_sequence(sequence, vectors):
    for i in range(len(sequence)):
        normal = np.cross(sequence[i], sequence[(i + 1) % len(sequence)])
        if min(normal @ v for v in vectors) < -1e-12:
            return False
    return True


def test_pyramid_sequence_orders_p_by_t_p_not_t_q():
    """§5.2.1: the paper's rule orders p by t^q and q by t^p; that gives outward facets."""
    p1, p2 = _unit(np.array([1.0, 0.0, 1.0])), _unit(np.array([0.0, 1.0, 1.0]))
    q1, q2 = _unit(np.array([0.2, -1.0, 1.0])), _unit(np.array([-1.0, 0.2, 1.0]))
    tp = [np.sign(np.cross(p1, p2) @ q) for q in (q1, q2)]
    tq = [np.sign(np.cross(q1, q2) @ p) for p in (p1, p2)]
    assert tp[0] == tp[1] and tq[0] == tq[1] and tp[0] != tq[0]  # §5.2.1, signs differ
    paper = [*((p1, p2) if tq[0] > 0 else (p2, p1)), *((q1, q2) if tp[0] > 0 else (q2, q1))]
    assert not _valid_sequence(paper, [p1, p2, q1, q2])
    assert _valid_sequence(sequence_of(p1, p2, q1, q2), [p1, p2, q1, q2])


@pytest.mark.parametrize("draws", [600, pytest.param(4000, marks=pytest.mark.long)])
def test_pyramid_sequence_is_a_valid_hull_on_lattice_vectors(draws):
    """§5.2 on two pointed fans (degenerate ones included): every facet has all four vectors inside."""
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(draws):
        vectors = [_LATTICE[i] for i in rng.integers(len(_LATTICE), size=4)]
        if np.linalg.norm(np.cross(*vectors[:2])) < 1e-9 or np.linalg.norm(np.cross(*vectors[2:])) < 1e-9:
            continue
        sets = [TorqueSet(TorqueSetKind.FAN, np.zeros(3), np.array(vectors[:2])), TorqueSet(TorqueSetKind.FAN, np.zeros(3), np.array(vectors[2:])), ZERO]
        if sets_span(sets) or coplanar(vectors):
            continue  # not a pyramid
        checked += 1
        sequence = sequence_of(*vectors)
        assert _valid_sequence(sequence, vectors)
        for v in vectors:  # an extreme vector of the four is in the sequence
            others = [w for w in vectors if np.linalg.norm(w - v) > 1e-12]
            _, residual = nnls(np.array(others).T, v)
            assert residual < 1e-9 or any(np.allclose(v, s) for s in sequence)
    assert checked > draws // 5


# --------------------------------------------------------------------------
# interface


def test_reason_is_the_first_failing_test_of_the_five():
    """reasons_of_grasps gives Reason.PASSED, FORCE, or TORQUE_ABOUT_1 + the first k whose torque test fails."""
    rng = np.random.default_rng(1)
    points, normals = _box_contacts(rng, 4000)
    codes = reasons_of_grasps(points, normals, THETA_10, *TOLERANCES)
    outcomes = np.array([compiled_kernels().outcomes_of_grasp(p, n, THETA_10, *TOLERANCES) for p, n in zip(points, normals)])
    want = np.where(outcomes.all(axis=1), Reason.PASSED, np.argmin(outcomes, axis=1) + Reason.FORCE)
    np.testing.assert_array_equal(codes, want)
    assert codes.dtype == np.int8 and set(np.unique(codes)) == set(Reason) - {Reason.FINGERS}


def test_verdicts_invariant_under_rigid_motion_scaling_and_order():
    """Rotating, translating, scaling the grasp or reordering its contacts changes no verdict."""
    rng = np.random.default_rng(6)
    points, normals = _sphere(rng, 2000)
    rotation = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    moved = (points @ rotation.T) * 3.7 + np.array([5.0, -2.0, 1.0])
    order = [2, 0, 3, 1]
    want = torque_verdicts(points, normals, THETA_10)
    assert want.any() and not want.all()
    np.testing.assert_array_equal(torque_verdicts(moved, normals @ rotation.T, THETA_10), want)
    np.testing.assert_array_equal(torque_verdicts(points[:, order], normals[:, order], THETA_10), want[:, order])

