"""The batched interior-point method against Clarabel (the solver of record)."""

import math
import time

import numpy as np
import pytest

import graspscan
from graspscan.exact import batched as batched_socp
from graspscan.exact.batched import MARGIN_GAP, solve_batch
from graspscan.exact.clarabel_socp import ClarabelSOCP
from graspscan.exact.grasp_matrix import grasp_matrices, normalized_positions
from graspscan.ranks import combinations_from_ranks, grasp_count
from graspscan.constants import tol_exact
from graspscan.codes import Reason
from graspscan.filter import filter_reasons

from tests import grasp_families
from tests.common import MESHES

MU = math.tan(math.radians(10.0))


def full_rank(g):
    """(K,) bool: sigma_min(G) clears the exact stage's rank threshold (plain SVD: a test filter, not a proof)."""
    return np.linalg.svd(g, compute_uv=False)[:, -1] > tol_exact.rank


class MarginSolver:
    """Clarabel's margins t*/mu in [0, 1] (the solver of record, default tolerances)."""

    def __init__(self, mu):
        self.mu, self.socp = mu, ClarabelSOCP(mu, "fast")

    def solve(self, g):
        return np.clip(self.socp.solve(g)[0] / self.mu, 0.0, 1.0)


def family_grasp_matrices(name, count, seed):
    """Full-rank normalised grasp matrices (K, 6, 12) of one test family."""
    points, normals = grasp_families.ALL[name](np.random.default_rng(seed), count)
    g = grasp_matrices(normalized_positions(points), normals)
    return g[full_rank(g)]


def assert_agrees_with_clarabel(g, mu, reference=None):
    """Every settled margin within 1e-7 of Clarabel's; every settled verdict Clarabel's.

    Returns the margin-mode result, the verdict-mode result and Clarabel's margins.
    """
    reference = MarginSolver(mu).solve(g) if reference is None else reference
    result = solve_batch(g, mu)
    verdicts = solve_batch(g, mu, want_margin=False)
    settled = result.settled
    np.testing.assert_array_less(np.abs(result.margin - reference)[settled], 1e-7 + 1e-12)
    for run in (result, verdicts):
        proved_closure = run.settled & (run.t_lo > 0.0)
        proved_not = run.settled & (run.separation < 0.0)
        assert not (proved_closure & proved_not).any()
        assert (run.settled == (proved_closure | proved_not)).all()
        # Clarabel sees at least the proved margin, and nothing where none is possible.
        np.testing.assert_array_less(run.t_lo[proved_closure] / mu - 1e-7, reference[proved_closure])
        np.testing.assert_array_less(reference[proved_not], 1e-7)
        # Clear-cut Clarabel verdicts are never contradicted.
        assert not (proved_not & (reference > tol_exact.margin)).any()
    return result, verdicts, reference


@pytest.mark.parametrize("name", sorted(grasp_families.ALL))
def test_settled_margins_and_verdicts_match_clarabel_on_every_family(name):
    g = family_grasp_matrices(name, 250, seed=sorted(grasp_families.ALL).index(name))
    result, verdicts, reference = assert_agrees_with_clarabel(g, MU)
    assert (reference > tol_exact.margin).any()  # force-closure grasps occur, so a contradicted one would show
    # Bounds hold whether or not the grasp settled (Clarabel's own accuracy is ~1e-9).
    np.testing.assert_array_less(result.t_lo / MU, reference + 1e-7)
    np.testing.assert_array_less(reference, np.maximum(result.t_hi, 0.0) / MU + 1e-7)
    # Degenerate families hold grasps at t* = 0 exactly without a strict proof either way.
    assert result.settled.mean() >= (0.95 if name in grasp_families.REGULAR else 0.9)
    assert verdicts.settled.mean() >= result.settled.mean() - 0.01


@pytest.mark.parametrize("degrees", [5.0, 30.0, 60.0])
def test_agrees_with_clarabel_at_other_friction_angles(degrees):
    mu = math.tan(math.radians(degrees))
    g = np.concatenate([family_grasp_matrices(name, 150, seed=11) for name in ("box", "sphere", "convex_hull")])
    result, _, _ = assert_agrees_with_clarabel(g, mu)
    assert result.settled.mean() >= 0.95


def bundled_mesh_survivors(mesh, contacts=60, grasps=6000, seed=0):
    """Filter survivors (full rank) among random grasps of sampled contacts on a bundled mesh."""
    rng = np.random.default_rng(seed)
    sample = graspscan.sample_contacts(graspscan.load_mesh(mesh), contacts, rng=rng)
    combos = combinations_from_ranks(np.sort(rng.choice(grasp_count(contacts), grasps, replace=False)), contacts)
    points, normals = sample.points[combos], sample.normals[combos]
    passed = filter_reasons(points, normals, MU) == Reason.PASSED
    g = grasp_matrices(normalized_positions(points[passed]), normals[passed])
    return g[full_rank(g)]


def test_bundled_mesh_filter_survivors_settle_and_match_clarabel():
    """At least 98% of the filter survivors of every bundled mesh are settled (measured: 100%)."""
    for mesh in sorted(MESHES.glob("*.stl")):
        g = bundled_mesh_survivors(mesh)
        assert len(g) > 150, mesh.name
        result, verdicts, _ = assert_agrees_with_clarabel(g, MU)
        assert result.settled.mean() >= 0.98, mesh.name
        assert verdicts.settled.mean() >= 0.98, mesh.name
        assert (verdicts.iterations <= result.iterations).all()


def test_forces_and_wrench_are_the_certificates_behind_the_bounds():
    g = np.concatenate([family_grasp_matrices(name, 200, seed=5) for name in ("box", "cylinder", "collinear")])
    result = solve_batch(g, MU)
    f = result.forces.reshape(-1, 4, 3)
    closure = result.settled & (result.t_lo > 0)
    assert closure.any() and (result.separation < 0).any()
    # Equilibria, admissible, with every cone slack at least t_lo.
    assert np.abs((g @ result.forces[:, :, None])[..., 0]).max() < 1e-13
    assert f[..., 0].max() <= 1.0 + 1e-12
    slack = MU * f[..., 0] - np.linalg.norm(f[..., 1:], axis=-1)
    assert (slack.min(1)[closure] >= result.t_lo[closure] - 1e-14).all()
    # The dual bound re-evaluated from the wrench alone.
    w_g = (result.wrench[:, None, :] @ g)[:, 0].reshape(-1, 4, 3)
    tangent = np.linalg.norm(w_g[..., 1:], axis=-1)
    c = np.maximum(np.maximum(tangent, -w_g[..., 0] / MU), 0.0).sum(1)
    margin_rows = result.settled & ~(result.separation < 0)
    pull, scale = w_g[margin_rows, :, 0].sum(1), c[margin_rows]
    t_hi = MU + np.divide(pull, scale, out=np.zeros_like(pull), where=scale > 0)  # mu where c(w) = 0
    np.testing.assert_allclose(t_hi, result.t_hi[margin_rows], atol=1e-13)
    assert ((result.t_hi - result.t_lo)[margin_rows] <= MARGIN_GAP * MU).all()
    # A separating wrench pulls against every cone: no equilibrium inside them.
    separated = result.separation < 0
    assert ((w_g[..., 0] + MU * tangent).max(1)[separated] < 0).all()


def test_rank_deficient_and_ill_conditioned_grasps_are_never_settled():
    """A false force closure (sigma ratio 1.2e-9), a grasp with a 4.5e-10 lever arm (1.3e-9) and collinear contacts go to Clarabel."""
    false_closure = np.array(
        [
            [-0.19046537309058184, 0.07267815373515307, 0.8387220829147094, -0.0, -0.0, -1.0],
            [0.4104882967418481, -0.4946937310665353, 1.2853695063532447, 0.0, 1.0, 0.0],
            [0.41048829537695164, -0.49469373085694274, 1.285369506126515, -0.0, -1.0, -0.0],
            [-0.19046537289462842, 0.07267815419590205, 0.8387220842214574, 0.0, 0.0, 1.0],
        ]
    )
    collinear = np.array([[0.0, 0, 0.5, 0, 0, -1], [0, 0, -0.5, 0, 0, 1], [0, 0, 0.2, 1, 0, 0], [0, 0, -0.1, -1, 0, 0]])
    violated = np.array(  # at 60 degrees Clarabel alone says force closure (sigma ratio 1.3e-9)
        [
            [0.8435700391807293, -0.7043600603153579, 1.3471643512015712, -1.0, 0.0, 0.0],
            [0.8435700391807293, -1.4087201204073692, 1.3471643507003086, -1.0, 0.0, 0.0],
            [0.8435700391807293, -1.4087201199606758, 1.34716435095094, -9.313225754828403e-10, 1.0, 0.0],
            [0.8435700380617954, -0.7043600600920112, 1.3471643507003086, 9.313225754828403e-10, 0.0, -1.0],
        ]
    )
    grasps = np.stack([false_closure, collinear, violated])
    g = grasp_matrices(normalized_positions(grasps[..., :3]), grasps[..., 3:])
    for mu in (MU, math.tan(math.radians(60.0))):
        for want_margin in (True, False):
            assert not solve_batch(g, mu, want_margin=want_margin).settled.any()


def test_result_is_independent_of_block_size_and_batch_order():
    g = family_grasp_matrices("convex_hull", 300, seed=2)
    whole = solve_batch(g, MU)
    blocked = solve_batch(g, MU, block=64)
    order = np.random.default_rng(0).permutation(len(g))
    shuffled = solve_batch(g[order], MU, block=100)
    np.testing.assert_array_equal(blocked.settled, whole.settled)
    np.testing.assert_array_equal(shuffled.settled, whole.settled[order])
    for field in ("t_lo", "t_hi", "margin"):  # stacked matmul rounds by memory alignment
        np.testing.assert_allclose(getattr(blocked, field), getattr(whole, field), rtol=0, atol=1e-12)
        np.testing.assert_allclose(getattr(shuffled, field), getattr(whole, field)[order], rtol=0, atol=1e-12)
    empty = solve_batch(g[:0], MU)
    assert empty.forces.shape == (0, 12) and empty.wrench.shape == (0, 6) and empty.settled.shape == (0,)


def test_nesterov_todd_scaling_and_step_length():
    """lambda = W z = W^-1 s, the Newton matrix is A' W^-2 A, and the step stops on the cone boundary."""
    rng = np.random.default_rng(1)
    count = 5

    def interior():
        u = np.abs(rng.normal(size=(16, count))) + 0.1
        u[4:8] = np.sqrt(u[8:12] ** 2 + u[12:16] ** 2) * rng.uniform(1.05, 3.0, (4, count))
        return u

    s, z = interior(), interior()
    scaling = batched_socp._Scaling(s, z)
    np.testing.assert_allclose(scaling.apply(z), scaling.apply_inverse(s), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(scaling.apply_inverse(scaling.apply(s)), s, rtol=1e-12)
    batch = batched_socp._Batch(family_grasp_matrices("sphere", count, seed=3)[:count], MU)
    a = np.stack([batch.constraint_map(np.eye(7)[:, [j] * count]) for j in range(7)], axis=1)  # (16, 7, K)
    w_inv_a = np.stack([scaling.apply_inverse(a[:, j]) for j in range(7)], axis=1)
    dense = np.einsum("rak,rbk->abk", w_inv_a, w_inv_a)
    np.testing.assert_allclose(batch.newton_matrix(scaling), dense, rtol=1e-10, atol=1e-12)
    direction = rng.normal(size=(16, count))
    alpha = batched_socp._max_step(s, direction)
    for k in range(count):
        edge = s[:, k] + alpha[k] * direction[:, k]
        cone = np.r_[edge[:4], edge[4:8] - np.hypot(edge[8:12], edge[12:16])]
        assert abs(cone.min()) < 1e-9 * np.abs(edge).max()


@pytest.mark.long
def test_long_agreement_with_clarabel_on_a_million_family_grasps():
    """>= 1,000,000 grasps of the test families, in chunks: settled margins within 1e-7 of Clarabel's."""
    names = sorted(grasp_families.ALL)
    chunk, rounds = 7_000, 12  # 12 families x 12 rounds x 7,000 = 1,008,000 grasps
    started = time.perf_counter()
    total = settled = full = 0
    for round_ in range(rounds):
        for index, name in enumerate(names):
            points, normals = grasp_families.ALL[name](np.random.default_rng(1000 * round_ + index), chunk)
            g = grasp_matrices(normalized_positions(points), normals)
            total += len(g)
            g = g[full_rank(g)]
            full += len(g)
            result, _, _ = assert_agrees_with_clarabel(g, MU)
            settled += np.count_nonzero(result.settled)
    assert total >= 1_000_000
    assert settled >= 0.95 * full
    print(f"{total:,} grasps, {full:,} full rank, {settled / full:.4%} settled, {time.perf_counter() - started:.0f} s")
