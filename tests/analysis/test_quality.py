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
    """epsilon = min over unit u of the support value h(u) = max_i h_i(u) (``minimise_support``)."""
    return minimise_support(points, normals, mu, starts, refined, seed)[0]


def minimise_support(points, normals, mu, starts=500, refined=4, seed=0, extra=None) -> tuple[float, np.ndarray]:
    """The smallest support value found and its unit direction.

    Dense random directions (and ``extra`` ones), then the best ones refined by SLSQP on the smooth
    epigraph form min s  s.t.  s >= h_i(u) (i = 1..4),  |u| = 1.  Every value is some h(u): an upper bound.
    """
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(starts, 6))
    if extra is not None:
        directions = np.vstack([extra, directions])
    values = np.array([true_support(u, points, normals, mu) for u in directions])
    best, where = values.min(), directions[np.argmin(values)] / np.linalg.norm(directions[np.argmin(values)])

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
            value = true_support(result.x[:6], points, normals, mu)
            if value < best:
                best, where = value, result.x[:6] / np.linalg.norm(result.x[:6])
    return best, where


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
    import graspscan.analysis.wrench_space as wrench_space
    from scipy.spatial import QhullError

    def failing(points, **options):
        raise QhullError("QH6154 Qhull precision error: initial simplex is flat")

    monkeypatch.setattr(wrench_space, "ConvexHull", failing)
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
    import graspscan.analysis.wrench_space as wrench_space
    grasp = _grasp_where_qhull_fails_in_the_second_round()

    def refusing(self, wrenches):  # the first hull builds; no refined one does, on any jitter
        self.hull = None
        return False

    assert grasp_quality(*grasp, adaptive=False).width > QUALITY_WIDTH  # the first round is not enough
    monkeypatch.setattr(wrench_space.InnerHull, "add", refusing)
    result = grasp_quality(*grasp)
    assert result.status == quality.HULL_FAILED
    assert 0.0 <= result.epsilon_lo < result.epsilon_hi


def ray_extent(direction, points, normals, mu) -> float:
    """max t with t u in the true-cone wrench space, by Clarabel (an SOCP, independent of Qhull and the support formula).

    W = {sum_i (f_i, p_i x f_i) : f_i in cone i, sum_i f_i . n_i <= 1}; forces in each contact's frame
    (n, a, b): f = c_n n + c_a a + c_b b with |(c_a, c_b)| <= mu c_n. min_u max{t : t u in W} = epsilon.
    """
    import clarabel
    from scipy import sparse

    u = direction / np.linalg.norm(direction)
    columns = []
    for p, n in zip(points, normals):
        a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        frame = np.stack([n, a, np.cross(n, a)], axis=1)
        columns.append(np.vstack([frame, np.cross(p, frame.T).T]))
    equality = np.hstack(columns + [-u[:, None]])  # sum_i W_i c_i - t u = 0
    budget = np.zeros((1, 13))
    budget[0, [0, 3, 6, 9]] = 1.0  # sum c_n <= 1
    cones = np.zeros((12, 13))
    for i in range(4):
        cones[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = -np.diag([mu, 1.0, 1.0])  # (mu c_n, c_a, c_b) in SOC
    a = sparse.csc_matrix(np.vstack([equality, budget, cones]))
    b = np.concatenate([np.zeros(6), [1.0], np.zeros(12)])
    q = np.zeros(13)
    q[12] = -1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-11
    cone_types = [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(1)] + [clarabel.SecondOrderConeT(3)] * 4
    solution = clarabel.DefaultSolver(sparse.csc_matrix((13, 13)), q, a, b, cone_types, settings).solve()
    assert str(solution.status) in ("Solved", "AlmostSolved")
    return float(solution.x[12])


def dense_inscribed(points, normals, mu, edges=24) -> tuple[float, np.ndarray]:
    """epsilon of the hull of ``edges`` uniform inscribed edges per cone (a lower bound), and its 8 nearest facets' normals.

    Built here from the test's own frames, without the library's refinement, jitter or incremental hull.
    """
    from scipy.spatial import ConvexHull

    angles = np.linspace(0.0, 2.0 * np.pi, edges, endpoint=False)
    rows = [np.zeros(6)]
    for p, n in zip(points, normals):
        a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        forces = n + mu * (np.cos(angles)[:, None] * a + np.sin(angles)[:, None] * np.cross(n, a))
        rows.extend(np.concatenate([forces, np.cross(p, forces)], axis=1))
    hull = ConvexHull(np.array(rows))
    offsets = -hull.equations[:, -1]
    return float(offsets.min()), hull.equations[np.argsort(offsets)[:8], :6]


def barely_closing_friction(points, normals, steps=30) -> float:
    """The smallest mu at which the grasp is force closure, to 2^-30 relative, by bisection on the exact test."""
    low, high = 1e-3, 2.0
    assert graspscan.is_force_closure(points[None], normals[None], high)[0]
    for _ in range(steps):
        middle = math.sqrt(low * high)
        low, high = (low, middle) if graspscan.is_force_closure(points[None], normals[None], middle)[0] else (middle, high)
    return high


def bracket_grasps():
    """(name, points, normals, mu, origin, length): the grasps the bracket is held to an independent epsilon on."""
    points, normals = tetrahedron_grasp()
    flat = points * np.array([1.0, 1.0, 0.05])  # nearly coplanar contacts: a thin wrench space
    flat_normals = -flat / np.linalg.norm(flat, axis=1, keepdims=True)
    contacts, origin, length = box_contacts()
    closure = graspscan.enumerate_grasps(contacts, DEFAULT_MU, workers=1, ranks=np.arange(0, 91390, 331)).table()
    ids = np.stack([closure.column(c).to_numpy().astype(int) for c in "ijkl"], axis=1)
    box = [(f"box {k}", contacts.points[ids[k]], contacts.normals[ids[k]], DEFAULT_MU, origin, length) for k in (0, 7, 19)]
    edge = ids[3]
    critical = barely_closing_friction(contacts.points[edge], contacts.normals[edge])
    return [
        ("tetrahedron", points, normals, DEFAULT_MU, np.zeros(3), 1.0),
        ("tetrahedron, mu 0.02: barely six-dimensional", points, normals, 0.02, np.zeros(3), 1.0),
        ("flattened tetrahedron", flat, flat_normals, DEFAULT_MU, np.zeros(3), 1.0),
        *box,
        ("box grasp at 1.02 times its critical friction", contacts.points[edge], contacts.normals[edge],
         1.02 * critical, origin, length),
    ]


GRASP_NAMES = [
    "tetrahedron", "tetrahedron, mu 0.02: barely six-dimensional", "flattened tetrahedron", "box 0", "box 7", "box 19",
    "box grasp at 1.02 times its critical friction",
]


#: The grasp checked in every test session (the others with the long tests: a few seconds each).
FAST_GRASPS = ("box grasp at 1.02 times its critical friction",)


@pytest.fixture(scope="module")
def grasps_by_name():
    return {grasp[0]: grasp[1:] for grasp in bracket_grasps()}


@pytest.mark.parametrize(
    "name", [name if name in FAST_GRASPS else pytest.param(name, marks=pytest.mark.long) for name in GRASP_NAMES]
)
def test_the_bracket_holds_an_independent_epsilon(grasps_by_name, name):
    """The bracket against independent bounds: lo <= min_u h(u) (SLSQP) and lo <= max{t : t u in W} (Clarabel, an
    SOCP per direction u); hi >= the epsilon of a dense uniform inscribed hull built here.

    The minimiser starts from random directions and that hull's nearest facets.
    Near-degenerate grasps (a flattened tetrahedron, a tiny mu) and a grasp barely force closure included.
    """
    points, normals, mu, origin, length = grasps_by_name[name]
    quality = grasp_quality(points, normals, mu, origin, length)
    arms = (points - origin) / length  # the test's support functions take torques about the origin, scaled
    assert quality.status == INTERIOR
    below, starts = dense_inscribed(arms, normals, mu)  # an independent lower bound of epsilon
    reference, best = minimise_support(arms, normals, mu, starts=200, extra=starts)  # an independent upper bound
    assert 0.0 < below <= reference * (1 + 1e-9)
    assert below <= quality.epsilon_hi
    assert quality.epsilon_lo <= reference * (1 + 1e-9)
    directions = np.vstack([best, starts, np.random.default_rng(2).normal(size=(16, 6))])
    extents = np.array([ray_extent(u, arms, normals, mu) for u in directions])  # each >= epsilon
    assert quality.epsilon_lo <= extents.min() * (1 + 1e-7)
    assert extents.min() <= reference * (1 + 1e-5)  # Clarabel and the support formula agree on epsilon's size
    assert quality.width <= QUALITY_WIDTH


def test_bracket_widths_on_a_sample_of_box_grasps():
    """40 force-closure box grasps: median width <= 0.5%, largest <= 2%, every one within the target."""
    contacts, origin, length = box_contacts()
    closure = graspscan.enumerate_grasps(contacts, DEFAULT_MU, workers=1, ranks=np.arange(0, 91390, 97)).table()
    ids = np.stack([closure.column(c).to_numpy().astype(int) for c in "ijkl"], axis=1)[:40]
    columns = grasp_qualities(contacts.points[ids], contacts.normals[ids], DEFAULT_MU, origin, length)
    assert len(ids) == 40 and (columns["quality_status"] == INTERIOR).all()
    assert np.median(columns["epsilon_width"]) <= 0.005
    assert columns["epsilon_width"].max() <= min(QUALITY_WIDTH, 0.02)


def test_one_and_two_workers_give_the_same_brackets():
    """The bracket of a grasp does not depend on the worker that computes it (its jitter is seeded by itself)."""
    contacts, origin, length = box_contacts()
    rng = np.random.default_rng(11)
    ids = np.stack([rng.choice(len(contacts), 4, replace=False) for _ in range(40)])
    one = grasp_qualities(contacts.points[ids], contacts.normals[ids], DEFAULT_MU, origin, length, workers=1)
    two = grasp_qualities(contacts.points[ids], contacts.normals[ids], DEFAULT_MU, origin, length, workers=2,
                          batch_size=8)
    for name in one:
        assert np.array_equal(one[name], two[name], equal_nan=True), name


def test_volume_bracket_only_on_request_and_ordered():
    """volume=False: NaN volumes, the same epsilon bracket; volume=True: 0 < volume_lo <= volume_hi."""
    points, normals = tetrahedron_grasp()
    plain = grasp_quality(points, normals, DEFAULT_MU, np.zeros(3), 1.0)
    full = grasp_quality(points, normals, DEFAULT_MU, np.zeros(3), 1.0, volume=True)
    assert math.isnan(plain.volume_lo) and math.isnan(plain.volume_hi)
    assert (plain.epsilon_lo, plain.epsilon_hi) == (full.epsilon_lo, full.epsilon_hi)
    assert 0.0 < full.volume_lo <= full.volume_hi
