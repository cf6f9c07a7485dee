"""Ferrari-Canny quality: the bracket against an independent minimisation, its order, invariance and zeros."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

import graspscan
from graspscan.constants import DEFAULT_MU, QUALITY_START_EDGES, QUALITY_WIDTH, tol_quality
from graspscan.errors import InvalidInputError
from graspscan.analysis.quality import FLAT, INTERIOR, grasp_qualities, grasp_quality, torque_frame
from tests.common import BOX


def tetrahedron_grasp() -> tuple[np.ndarray, np.ndarray]:
    """Four contacts at the vertices of a regular tetrahedron in the unit sphere, normals to the centre."""
    points = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float) / math.sqrt(3.0)
    return points, -points


def skew(p: np.ndarray) -> np.ndarray:
    """S with S @ v = p x v."""
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def contact_maps(points: np.ndarray) -> list[np.ndarray]:
    """M_i (3, 6) with u . (f, p_i x f) = f . (M_i u): M_i = [I, -S(p_i)] since u_t . (p x f) = f . (u_t x p)."""
    return [np.hstack([np.eye(3), -skew(p)]) for p in points]


def true_support(direction: np.ndarray, points: np.ndarray, normals: np.ndarray, mu: float) -> float:
    """The true-cone wrench space's support value in a unit wrench direction u = (u_f, u_t).

    A force f at p has wrench (f, p x f); u . (f, p x f) = f . g with g = M u. Over the slice
    {n + t : t . n = 0, |t| <= mu} the maximum is g . n + mu |g - (g . n) n|.
    """
    u = direction / np.linalg.norm(direction)
    best = -np.inf
    for m, n in zip(contact_maps(points), normals):
        g = m @ u
        along = g @ n
        best = max(best, along + mu * np.linalg.norm(g - along * n))
    return best


def dense_support(direction, points, normals, mu, samples=3600) -> float:
    """The same support value by brute force over sampled forces on each cone's boundary circle."""
    u = direction / np.linalg.norm(direction)
    angles = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    best = -np.inf
    for p, n in zip(points, normals):
        a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        forces = n + mu * (np.cos(angles)[:, None] * a + np.sin(angles)[:, None] * b)
        wrenches = np.concatenate([forces, np.cross(p, forces)], axis=1)
        best = max(best, float((wrenches @ u).max()))
    return best


def epsilon_by_minimisation(points, normals, mu, starts=500, refined=4, seed=0) -> float:
    """epsilon = min over unit u of the support value h(u) = max_i h_i(u).

    Dense random directions, then the best ones refined by SLSQP on the smooth epigraph form
    min s  s.t.  s >= h_i(u) (i = 1..4),  |u| = 1.  Every value is some h(u): an upper bound.
    """
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(starts, 6))
    values = np.array([true_support(u, points, normals, mu) for u in directions])
    best = values.min()

    maps = contact_maps(points)

    def contact_support(x, i):
        g = maps[i] @ x[:6]
        along = g @ normals[i]
        return along + mu * np.sqrt(np.sum((g - along * normals[i]) ** 2) + 1e-30)

    constraints = [{"type": "ineq", "fun": (lambda x, i=i: x[6] - contact_support(x, i))} for i in range(4)]
    constraints.append({"type": "eq", "fun": lambda x: x[:6] @ x[:6] - 1.0})
    for u in directions[np.argsort(values)[:refined]]:
        u = u / np.linalg.norm(u)
        start = np.append(u, true_support(u, points, normals, mu))
        result = minimize(lambda x: x[6], start, method="SLSQP", constraints=constraints,
                          options={"ftol": 1e-12, "maxiter": 100})
        if result.success:
            best = min(best, true_support(result.x[:6], points, normals, mu))
    return best


def box_contacts():
    mesh = graspscan.load_mesh(BOX)
    contacts = graspscan.sample_contacts(mesh, 40, rng=3)
    origin, length = torque_frame(contacts.points, mesh)
    return contacts, origin, length


def test_tetrahedron_bracket_holds_the_independently_minimised_epsilon():
    """Regular tetrahedron: epsilon_lo <= min_u h(u) <= epsilon_hi, width within the target, volumes ordered."""
    points, normals = tetrahedron_grasp()
    mu = DEFAULT_MU
    u = np.random.default_rng(1).normal(size=6)
    assert true_support(u, points, normals, mu) == pytest.approx(dense_support(u, points, normals, mu), rel=1e-5)
    reference = epsilon_by_minimisation(points, normals, mu)
    quality = grasp_quality(points, normals, mu, np.zeros(3), 1.0, volume=True)
    assert quality.status == INTERIOR and reference > 0
    assert quality.epsilon_lo <= reference * (1 + 1e-9)
    assert reference <= quality.epsilon_hi * (1 + 1e-6)
    assert quality.width <= QUALITY_WIDTH
    assert quality.volume_lo <= quality.volume_hi


def test_bracket_shrinks_as_the_uniform_pyramids_get_more_edges():
    """Nested uniform pyramids (8, 16, 32 edges): epsilon_lo never falls, epsilon_hi never rises, nor the volumes."""
    points, normals = tetrahedron_grasp()
    brackets = [
        grasp_quality(points, normals, DEFAULT_MU, np.zeros(3), 1.0, edges=m, adaptive=False, volume=True) for m in (8, 16, 32)
    ]
    lows = [q.epsilon_lo for q in brackets]
    highs = [q.epsilon_hi for q in brackets]
    widths = [q.width for q in brackets]
    assert lows == sorted(lows) and highs == sorted(highs, reverse=True)
    assert widths[0] > widths[1] > widths[2] > 0
    volumes = [(q.volume_lo, q.volume_hi) for q in brackets]
    assert all(a[0] <= b[0] <= b[1] <= a[1] for a, b in zip(volumes, volumes[1:]))


def test_lo_le_hi_and_zero_for_every_grasp_that_is_not_force_closure():
    """Random box grasps: lo <= hi; not force closure -> lo = 0; not even closure on the wider cones -> hi = 0."""
    contacts, origin, length = box_contacts()
    rng = np.random.default_rng(7)
    ids = np.stack([rng.choice(len(contacts), 4, replace=False) for _ in range(24)])
    points, normals = contacts.points[ids], contacts.normals[ids]
    columns = grasp_qualities(points, normals, DEFAULT_MU, origin, length)
    lo, hi = columns["epsilon_lo"], columns["epsilon_hi"]
    assert (lo <= hi).all()
    closure = graspscan.is_force_closure(points, normals, DEFAULT_MU)
    assert 0 < closure.sum() < len(ids)
    assert (lo[~closure] == 0).all()
    assert (hi[closure] > 0).all()
    # the first circumscribed pyramids lie inside cones of coefficient mu / cos(pi / m) (the widest gap)
    wider = graspscan.force_closure_margin(points, normals, 1.001 * DEFAULT_MU / math.cos(math.pi / QUALITY_START_EDGES))
    assert (wider == 0).sum() > 0
    assert (hi[wider == 0] <= 10 * tol_quality.hull).all()


def test_rigid_motion_of_object_and_torque_origin_keeps_the_bracket():
    """Rotated and moved together with the torque origin, a grasp's brackets overlap and agree within 2%."""
    contacts, origin, length = box_contacts()
    closure = graspscan.enumerate_grasps(contacts, DEFAULT_MU, workers=1, ranks=np.arange(0, 91390, 997)).table()
    ids = np.stack([closure.column(c).to_numpy().astype(int) for c in "ijkl"], axis=1)[:2]
    rotation = Rotation.from_rotvec([0.3, -1.1, 0.7]).as_matrix()
    shift = np.array([5.0, -2.0, 11.0])
    for grasp in ids:
        p, n = contacts.points[grasp], contacts.normals[grasp]
        before = grasp_quality(p, n, DEFAULT_MU, origin, length)
        after = grasp_quality(p @ rotation.T + shift, n @ rotation.T, DEFAULT_MU, rotation @ origin + shift, length)
        assert before.status == after.status == INTERIOR
        assert max(before.epsilon_lo, after.epsilon_lo) <= min(before.epsilon_hi, after.epsilon_hi)
        assert after.epsilon_hi == pytest.approx(before.epsilon_hi, rel=QUALITY_WIDTH)
    moved = grasp_quality(p, n, DEFAULT_MU, origin + np.array([0.3, 0.0, 0.0]), length)  # the origin matters
    assert moved.epsilon_hi < before.epsilon_lo or moved.epsilon_lo > before.epsilon_hi


def test_collinear_contacts_are_flat_with_epsilon_zero():
    """Four contacts on one line: no torque about it, the wrenches span 5 dimensions, epsilon = volume = 0."""
    points = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    normals = np.array([[0.0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    quality = grasp_quality(points, normals, DEFAULT_MU, np.zeros(3), 3.0)
    assert quality.status == FLAT
    assert quality.epsilon_lo == quality.epsilon_hi == quality.volume_hi == 0.0


def test_torque_frame_centre_of_mass_centroid_or_given():
    """Closed mesh: centre of mass; no mesh: contacts' centroid; given: that point; length = largest distance."""
    mesh = graspscan.load_mesh(BOX)
    contacts = graspscan.sample_contacts(mesh, 10, rng=0)
    origin, length = torque_frame(contacts.points, mesh)
    assert np.allclose(origin, mesh.center_mass)
    assert length == pytest.approx(np.linalg.norm(mesh.vertices - origin, axis=1).max())
    origin, length = torque_frame(contacts.points)
    assert np.allclose(origin, contacts.points.mean(axis=0))
    assert length == pytest.approx(np.linalg.norm(contacts.points - origin, axis=1).max())
    origin, _ = torque_frame(contacts.points, mesh, origin=[1.0, 2.0, 3.0])
    assert origin.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(InvalidInputError):
        torque_frame(contacts.points, mesh, origin=[1.0, 2.0])


def test_a_hull_qhull_cannot_build_gives_epsilon_lo_zero_and_a_reason(monkeypatch):
    """Qhull failing on every hull: status HULL_FAILED, epsilon_lo = 0, upper bounds NaN, no exception."""
    import graspscan.analysis.quality as quality
    import graspscan.analysis.quality_hull as quality_hull
    from scipy.spatial import QhullError

    def failing(points, **options):
        raise QhullError("QH6154 Qhull precision error: initial simplex is flat")

    monkeypatch.setattr(quality_hull, "ConvexHull", failing)
    points, normals = tetrahedron_grasp()
    result = grasp_quality(points, normals, DEFAULT_MU, np.zeros(3), 1.0)
    assert result.status == quality.HULL_FAILED
    assert result.epsilon_lo == 0.0 and math.isnan(result.epsilon_hi)


def _grasp_where_qhull_fails_in_the_second_round():
    """A box grasp on which Qhull fails on the first seeded jitter of the 12-edge inscribed hull."""
    points = np.array([
        [0.9328288493890713, -0.699999988079071, -0.22965544642994407],
        [0.648688758794882, -0.6999999880790709, -0.3631789223498866],
        [0.9616706775524602, 0.699999988079071, -0.1855419844806947],
        [0.4429766803881634, 0.699999988079071, -0.025354322475725888],
    ])
    normals = np.array([[0, 1, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0]], dtype=float)
    origin = np.array([0.24179052533278458, -0.023066559255110666, -0.2754546504338126])
    return points, normals, 0.17632698070846498, origin, 1.632849918259322


def test_a_qhull_failure_in_a_later_round_does_not_stop_refinement_short_of_the_width():
    """The bracket reaches the target width (Qhull is retried), or the status says the hull failed."""
    from graspscan.analysis.quality import HULL_FAILED

    result = grasp_quality(*_grasp_where_qhull_fails_in_the_second_round())
    assert result.status in (INTERIOR, HULL_FAILED)
    if result.status == INTERIOR:
        assert result.width <= QUALITY_WIDTH
    assert 0.0 < result.epsilon_lo <= result.epsilon_hi


def test_a_bracket_wider_than_the_target_after_a_qhull_failure_is_reported_as_hull_failed(monkeypatch):
    """Qhull failing on every refined inner hull: status HULL_FAILED with the bounds that held, not INTERIOR."""
    import graspscan.analysis.quality as quality
    import graspscan.analysis.quality_hull as quality_hull
    grasp = _grasp_where_qhull_fails_in_the_second_round()

    def refusing(self, wrenches):  # the first hull builds; no refined one does, on any jitter
        self.hull = None
        return False

    assert grasp_quality(*grasp, adaptive=False).width > QUALITY_WIDTH  # the first round is not enough
    monkeypatch.setattr(quality_hull.InnerHull, "add", refusing)
    result = grasp_quality(*grasp)
    assert result.status == quality.HULL_FAILED
    assert 0.0 <= result.epsilon_lo < result.epsilon_hi
