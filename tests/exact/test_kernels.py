"""The compiled exact stage (``exact/kernels.py``, ``exact/certificate_kernels.py``) against Clarabel, numpy and its source."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

import graspscan
from tests import grasp_families
from graspscan.ranks import combinations_from_ranks, grasp_count
from graspscan.constants import tol_exact
from graspscan.compiled.loader import compiled_kernels
from graspscan.exact import certificate, certificate_kernels, decide, kernels, stage
from graspscan.exact.clarabel_socp import ClarabelSOCP
from graspscan.exact.grasp_matrix import contact_frames, grasp_matrices, normalized_positions
from graspscan.codes import Reason
from graspscan.filter import filter_reasons
from graspscan.validation import check_grasps
from graspscan.codes import Verdict

MU = math.tan(math.radians(10.0))
ROOT = Path(graspscan.__file__).resolve().parent.parent
MESHES = ROOT / "meshes"


def run_kernel(points, normals, mu=MU, want_margin=True, source=False):
    """decide_grasps (the compiled module's, or with ``source`` its Python source) with the stage's tolerances; a dict of its outputs."""
    p, n, _ = check_grasps(points, normals)
    p, n = np.ascontiguousarray(p), np.ascontiguousarray(n)
    count = len(p)
    out = {
        "verdict": np.empty(count, np.int8),
        "t_lo": np.empty(count),
        "t_hi": np.empty(count),
        "forces": np.empty((count, 12)),
        "iterations": np.empty(count, np.int64),
    }
    mus = np.full(count, mu)
    function = kernels.decide_grasps if source else compiled_kernels().decide_grasps
    with np.errstate(all="ignore"):  # numpy scalars warn where the compiled code silently gives inf or NaN
        function(
            p, n, mus, mus * tol_exact.margin, tol_exact.rank, tol_exact.margin_gap, tol_exact.proposer_condition,
            stage.KERNEL_ITERATIONS, stage.KERNEL_STEP_FRACTION, want_margin,
            out["verdict"], out["t_lo"], out["t_hi"], out["forces"], out["iterations"],
        )
    return out


def assert_compiled_is_its_source(points, normals, mu=MU, modes=(True, False), where=""):
    """The compiled decide_grasps and its Python source: the same verdicts, iterations, t_lo, t_hi and forces, bit for bit."""
    for want_margin in modes:
        compiled = run_kernel(points, normals, mu, want_margin)
        python = run_kernel(points, normals, mu, want_margin, source=True)
        for name, value in compiled.items():
            np.testing.assert_array_equal(value, python[name], err_msg=f"{where} {name} want_margin={want_margin}")
            assert value.tobytes() == python[name].tobytes(), f"{where} {name}: the same values, other bits (signed zeros, NaNs)"
    return compiled


def assert_same_as_clarabel(points, normals, mu=MU, where=""):
    """auto (margins and verdicts only) gives Clarabel's verdicts, margins within 1e-7, forces that verify.

    Returns Clarabel's result and the auto margin-mode result.
    """
    reference = decide(points, normals, mu, method="clarabel")
    for want_margin in (True, False):
        auto = decide(points, normals, mu, want_margin=want_margin, method="auto")
        np.testing.assert_array_equal(auto.verdict, reference.verdict, err_msg=f"{where} want_margin={want_margin}")
        closure = auto.verdict == Verdict.FORCE_CLOSURE
        assert graspscan.verify_certificates(points[closure], normals[closure], mu, auto.forces[closure]).all(), where
        assert np.isnan(auto.forces[~closure]).all()
        if want_margin:
            np.testing.assert_array_less(np.abs(auto.margin - reference.margin), 1e-7 + 1e-15, err_msg=where)
            margin_result = auto
        else:  # verdicts only: t_lo is a proved lower bound, not a margin to 1e-7
            assert (auto.margin <= reference.margin + 1e-7).all(), where
    return reference, margin_result


@pytest.mark.parametrize("name", sorted(grasp_families.ALL))
def test_compiled_stage_gives_clarabels_verdicts_and_margins_on_every_family(name):
    """Every test family: identical verdicts, margins within 1e-7, certificates verified; the kernel settles most of it."""
    points, normals = grasp_families.ALL[name](np.random.default_rng(sorted(grasp_families.ALL).index(name)), 150)
    reference, auto = assert_same_as_clarabel(points, normals, where=name)
    assert (reference.verdict != Verdict.UNDECIDED).all(), name
    if name in grasp_families.REGULAR:
        assert (reference.verdict == Verdict.FORCE_CLOSURE).sum() >= 5, name  # the check can fail
        assert auto.by_clarabel.mean() <= 0.02, name
    # rank-deficient grasps are the numpy path's (they never reach Clarabel either way)
    assert auto.by_clarabel.mean() <= 0.2, name


@pytest.mark.parametrize("name", sorted(grasp_families.ILL_CONDITIONED))
def test_ill_conditioned_families_are_left_to_the_numpy_stage_or_agree(name):
    """Nearly degenerate grasps (sigma_min near the rank threshold): the same verdicts as Clarabel wherever Clarabel proves one."""
    points, normals = grasp_families.ILL_CONDITIONED[name](np.random.default_rng(7), 120)
    reference = decide(points, normals, MU, method="clarabel")
    for want_margin in (True, False):
        auto = decide(points, normals, MU, want_margin=want_margin)
        decided = reference.verdict != Verdict.UNDECIDED
        np.testing.assert_array_equal(auto.verdict[decided], reference.verdict[decided], err_msg=name)
        closure = auto.verdict == Verdict.FORCE_CLOSURE
        assert graspscan.verify_certificates(points[closure], normals[closure], MU, auto.forces[closure]).all(), name


def mesh_survivors(mesh, contacts=30, mu=MU, seed=0):
    """All C(contacts, 4) grasps of contacts sampled on a bundled mesh that pass the filter."""
    sample = graspscan.sample_contacts(graspscan.load_mesh(mesh), contacts, rng=np.random.default_rng(seed))
    combos = combinations_from_ranks(np.arange(grasp_count(contacts)), contacts)
    points, normals = sample.points[combos], sample.normals[combos]
    passed = filter_reasons(points, normals, mu) == Reason.PASSED
    return points[passed], normals[passed]


@pytest.mark.parametrize("mesh", ["box", "star_prism"])
def test_compiled_stage_agrees_with_clarabel_on_bundled_mesh_survivors(mesh):
    """Every filter survivor of 30 contacts (box: ~2,000 grasps): Clarabel's verdicts, margins within 1e-7."""
    points, normals = mesh_survivors(MESHES / f"{mesh}.stl")
    assert len(points) > 500
    reference, auto = assert_same_as_clarabel(points, normals, where=mesh)
    assert (reference.verdict == Verdict.FORCE_CLOSURE).sum() > 100
    assert auto.by_clarabel.mean() <= 0.01, mesh


@pytest.mark.long
@pytest.mark.parametrize("mesh", sorted(path.stem for path in MESHES.glob("*.stl")))
@pytest.mark.parametrize("degrees", [5.0, 10.0, 30.0])
def test_long_every_bundled_mesh_at_n_50(mesh, degrees):
    """All bundled meshes, 50 contacts (all 230,300 grasps through the filter), three friction angles."""
    mu = math.tan(math.radians(degrees))
    points, normals = mesh_survivors(MESHES / f"{mesh}.stl", contacts=50, mu=mu)
    assert_same_as_clarabel(points, normals, mu, where=f"{mesh} {degrees}")


@pytest.mark.parametrize("degrees", [5.0, 30.0, 60.0])
def test_agrees_with_clarabel_at_other_friction_angles(degrees):
    mu = math.tan(math.radians(degrees))
    parts = [grasp_families.ALL[name](np.random.default_rng(11), 100) for name in ("box", "sphere", "convex_hull")]
    points, normals = np.concatenate([p for p, _ in parts]), np.concatenate([n for _, n in parts])
    _, auto = assert_same_as_clarabel(points, normals, mu, where=str(degrees))
    assert auto.by_clarabel.mean() <= 0.05


def family_orders(names, per_family, salt=0):
    """``per_family`` grasps of each family in ``names``, each in all 24 orders of its contacts: points, normals (F * per_family * 24, 4, 3)."""
    parts = []
    for name in names:
        points, normals = grasp_families.ALL[name](np.random.default_rng(sorted(grasp_families.ALL).index(name) + salt), per_family)
        for order in itertools.permutations(range(4)):
            parts.append((points[:, list(order)], normals[:, list(order)]))
    return np.concatenate([p for p, _ in parts]), np.concatenate([n for _, n in parts])


def test_compiled_module_gives_its_sources_proofs_on_every_family_in_all_24_orders():
    """One grasp of each family in all 24 contact orders, margins and verdicts: bit for bit what the Python source proves.

    The Python run does one IEEE double operation per written operation, which
    is what certificate.py's analysis counts; equal bits show that the
    compiled code rounds the same way (no contraction, no reordering).
    """
    points, normals = family_orders(sorted(grasp_families.ALL), 1)
    compiled = assert_compiled_is_its_source(points, normals, modes=(True,), where="families")
    assert (compiled["verdict"] == kernels.FORCE_CLOSURE).sum() >= 24 and (compiled["verdict"] == kernels.NOT_FORCE_CLOSURE).any()
    points, normals = family_orders(sorted(grasp_families.REGULAR), 1, salt=5)
    assert_compiled_is_its_source(points[::3], normals[::3], modes=(False,), where="families, verdicts only")


@pytest.mark.parametrize("mesh", sorted(path.stem for path in MESHES.glob("*.stl")))
def test_compiled_module_gives_its_sources_proofs_on_every_bundled_meshs_survivors(mesh):
    """Six filter survivors of 20 contacts on each bundled mesh, both modes: the source's proofs, bit for bit."""
    points, normals = mesh_survivors(MESHES / f"{mesh}.stl", contacts=20)
    pick = np.random.default_rng(0).choice(len(points), 6, replace=False)
    assert_compiled_is_its_source(points[pick], normals[pick], where=mesh)


@pytest.mark.long
def test_long_compiled_module_gives_its_sources_proofs_on_more_grasps():
    """Soak: 4 grasps per family in 24 orders (both modes), and 60 survivors of every bundled mesh."""
    points, normals = family_orders(sorted(grasp_families.ALL), 4, salt=11)
    assert_compiled_is_its_source(points, normals, where="families")
    for path in sorted(MESHES.glob("*.stl")):
        points, normals = mesh_survivors(path, contacts=30)
        pick = np.random.default_rng(1).choice(len(points), 60, replace=False)
        assert_compiled_is_its_source(points[pick], normals[pick], where=path.stem)


def test_compiled_checks_compute_the_numpy_certificates_bounds():
    """Same formulas: the compiled G~, model error, sigma bound, t_lo and t_hi equal certificate.py's to rounding."""
    points, normals = grasp_families.sphere(np.random.default_rng(1), 60)
    p, n, _ = check_grasps(points, normals)
    positions, frames = normalized_positions(p), contact_frames(n)
    g = grasp_matrices(positions, n, frames)
    errors = certificate.model_error(positions, frames)
    sigma_lo, gram = certificate.sigma_lower_bounds(g)
    _, forces, wrenches, _ = ClarabelSOCP(MU).solve(g)
    forces = np.ascontiguousarray(certificate.polished_forces(g, gram, forces))
    wrenches, g = np.ascontiguousarray(wrenches), np.ascontiguousarray(g)
    t_lo = certificate.primal_lower_bounds(g, errors, sigma_lo, forces, MU)
    t_hi = certificate.dual_upper_bounds(g, errors, wrenches, MU)
    q, fr, gk, ek, norms, a, factor = np.empty((4, 3)), np.empty((4, 3, 3)), np.empty((6, 12)), np.empty(4), np.empty(4), np.empty((6, 6)), np.empty((6, 6))
    for k in range(len(p)):
        certificate_kernels.grasp_matrix_of(p[k], n[k], q, fr, gk)
        np.testing.assert_array_equal(fr, frames[k])
        np.testing.assert_allclose(gk, g[k], rtol=0, atol=1e-15)
        eps_g = certificate_kernels.model_errors(q, fr, ek)
        # the bound holds a ~1e-16 orthogonality defect, whose rounding depends on the summation order
        np.testing.assert_allclose(ek, errors[k], rtol=0, atol=8e-15)
        frobenius = certificate_kernels.grasp_norms(gk, norms)
        certificate_kernels.gram_of(g[k], a)
        smallest = np.linalg.eigvalsh(gram[k])[0]  # certificate.py's shift, on the same G~
        shift = smallest - 1e-3 * abs(smallest) - 64 * certificate.U * np.trace(gram[k])
        sigma = certificate_kernels.sigma_lower_bound(g[k], a, shift, factor)
        np.testing.assert_allclose(sigma, sigma_lo[k], rtol=1e-13)
        assert sigma <= np.linalg.svd(g[k], compute_uv=False)[-1]
        low = certificate_kernels.primal_lower_bound(g[k], eps_g, frobenius, sigma_lo[k], forces[k], MU)
        np.testing.assert_allclose(low, t_lo[k], rtol=1e-12, atol=1e-15)
        high = certificate_kernels.dual_upper_bound(g[k], errors[k], norms, wrenches[k], MU)
        np.testing.assert_allclose(high, t_hi[k], rtol=1e-12, atol=1e-15)
    assert (t_lo > MU * tol_exact.margin).sum() > 10


def test_a_force_changed_by_more_than_the_bound_is_not_a_proof():
    """The compiled check rejects forces moved outside a cone, like verify_certificates."""
    points, normals = grasp_families.box(np.random.default_rng(2), 200)
    out = run_kernel(points, normals)
    closure = np.flatnonzero(out["verdict"] == Verdict.FORCE_CLOSURE)[:20]
    assert closure.size == 20
    q, fr, g, errors, norms = np.empty((4, 3)), np.empty((4, 3, 3)), np.empty((6, 12)), np.empty(4), np.empty(4)
    a, factor = np.empty((6, 6)), np.empty((6, 6))
    for k in closure:
        certificate_kernels.grasp_matrix_of(points[k], normals[k], q, fr, g)
        eps_g = certificate_kernels.model_errors(q, fr, errors)
        frobenius = certificate_kernels.grasp_norms(g, norms)
        trace = certificate_kernels.gram_of(g, a)
        sigma = certificate_kernels.sigma_lower_bound(g, a, 0.5 * np.linalg.eigvalsh(a)[0] - 64 * certificate.U * trace, factor)
        forces = out["forces"][k].copy()
        assert certificate_kernels.primal_lower_bound(g, eps_g, frobenius, sigma, forces, MU) > MU * tol_exact.margin
        forces[1] += 2 * MU * forces[0]
        assert certificate_kernels.primal_lower_bound(g, eps_g, frobenius, sigma, forces, MU) < 0.0
    assert graspscan.verify_certificates(points[closure], normals[closure], MU, out["forces"][closure]).all()


def test_sigma_bound_from_the_kernels_shift_is_rigorous_and_within_sqrt_6():
    """The shift from 1 / ||R^-1||_F: sigma_lo <= sigma_min(G~), and no more than sqrt(6) below it."""
    points, normals = grasp_families.convex_hull(np.random.default_rng(4), 200)
    p, n, _ = check_grasps(points, normals)
    q, fr, g, a, factor = np.empty((4, 3)), np.empty((4, 3, 3)), np.empty((6, 12)), np.empty((6, 6)), np.empty((6, 6))
    columns, basis, vectors, betas = np.empty((6, 12)), np.empty((6, 12)), np.empty((6, 12)), np.empty(12)
    null, r = np.empty((12, 6)), np.empty((6, 6))
    for k in range(len(p)):
        certificate_kernels.grasp_matrix_of(p[k], n[k], q, fr, g)
        estimate = kernels.null_space(g, columns, basis, vectors, betas, null, r)
        np.testing.assert_allclose(null.T @ null, np.eye(6), atol=1e-14)
        assert np.abs(g @ null).max() < 1e-14
        np.testing.assert_allclose(r.T @ r, g @ g.T, atol=1e-13)
        trace = certificate_kernels.gram_of(g, a)
        sigma = certificate_kernels.sigma_lower_bound(g, a, estimate**2 * (1 - 1e-3) - 64 * certificate.U * trace, factor)
        exact = np.linalg.svd(g, compute_uv=False)[-1]
        assert exact / math.sqrt(6) * 0.999 <= sigma <= exact


def test_nesterov_todd_scaling_newton_matrix_and_step_length():
    """lambda = W z = W^-1 s, the Newton matrix is A' W^-2 A, the step stops on the cone boundary."""
    rng = np.random.default_rng(1)

    def interior():
        u = np.abs(rng.normal(size=16)) + 0.1
        u[4:8] = np.hypot(u[8:12], u[12:16]) * rng.uniform(1.05, 3.0, 4)
        return u

    points, normals = grasp_families.sphere(rng, 1)
    g = grasp_matrices(normalized_positions(points), normals)[0]
    null = np.linalg.svd(g)[2][6:].T.copy()
    for _ in range(5):
        s, z = interior(), interior()
        scaling, lam, back = np.empty((7, 4)), np.empty(16), np.empty(16)
        kernels.nesterov_todd(s, z, scaling)
        kernels.scale(scaling, z, lam)
        kernels.unscale(scaling, s, back)
        np.testing.assert_allclose(lam, back, rtol=1e-12, atol=1e-12)
        a = np.empty((7, 16))  # rows: A e_j
        work = np.empty(12)
        for j in range(7):
            kernels.constraint_map(null, np.ascontiguousarray(np.eye(7)[j]), MU, work, a[j])
        w_inv_a = np.empty_like(a)
        for j in range(7):
            kernels.unscale(scaling, a[j], w_inv_a[j])
        h = np.zeros((7, 7))
        kernels.newton_matrix(null, scaling, MU, h)
        dense = w_inv_a @ w_inv_a.T
        np.testing.assert_allclose(np.tril(h), np.tril(dense), rtol=1e-10, atol=1e-12)
        low, inverse, x, y = np.zeros((7, 7)), np.empty(7), np.empty(7), np.empty(7)
        kernels.cholesky(h, low, inverse)
        b = rng.normal(size=7)
        kernels.cholesky_solve(low, inverse, b, y, x)
        np.testing.assert_allclose(dense @ x, b, rtol=1e-9, atol=1e-9)
        direction = rng.normal(size=16)
        geometry = np.empty((6, 4))
        kernels.step_geometry(s, geometry)
        alpha = kernels.max_step(geometry, direction, np.zeros(16))
        edge = s + alpha * direction
        cone = np.r_[edge[:4], edge[4:8] - np.hypot(edge[8:12], edge[12:16])]
        assert abs(cone.min()) < 1e-9 * np.abs(edge).max()


def test_verdicts_only_stops_at_the_first_proof():
    """--no-margin: never more iterations than the margin run, most force closure proved by the projected axes or one step."""
    points, normals = mesh_survivors(MESHES / "box.stl", contacts=25)
    margins, verdicts = run_kernel(points, normals), run_kernel(points, normals, want_margin=False)
    assert (verdicts["iterations"] <= margins["iterations"]).all()
    np.testing.assert_array_equal(verdicts["verdict"], margins["verdict"])
    closure = verdicts["verdict"] == Verdict.FORCE_CLOSURE
    assert np.median(verdicts["iterations"][closure]) <= 2 < np.median(margins["iterations"][closure])


def test_rank_deficient_and_ill_conditioned_grasps_are_left_unsettled():
    """A grasp once wrongly called force closure (sigma ratio 1.2e-9), a filter violation and collinear contacts go to the numpy path."""
    false_closure = np.array(
        [
            [-0.19046537309058184, 0.07267815373515307, 0.8387220829147094, -0.0, -0.0, -1.0],
            [0.4104882967418481, -0.4946937310665353, 1.2853695063532447, 0.0, 1.0, 0.0],
            [0.41048829537695164, -0.49469373085694274, 1.285369506126515, -0.0, -1.0, -0.0],
            [-0.19046537289462842, 0.07267815419590205, 0.8387220842214574, 0.0, 0.0, 1.0],
        ]
    )
    collinear = np.array([[0.0, 0, 0.5, 0, 0, -1], [0, 0, -0.5, 0, 0, 1], [0, 0, 0.2, 1, 0, 0], [0, 0, -0.1, -1, 0, 0]])
    violated = np.array(
        [
            [0.8435700391807293, -0.7043600603153579, 1.3471643512015712, -1.0, 0.0, 0.0],
            [0.8435700391807293, -1.4087201204073692, 1.3471643507003086, -1.0, 0.0, 0.0],
            [0.8435700391807293, -1.4087201199606758, 1.34716435095094, -9.313225754828403e-10, 1.0, 0.0],
            [0.8435700380617954, -0.7043600600920112, 1.3471643507003086, 9.313225754828403e-10, 0.0, -1.0],
        ]
    )
    grasps = np.stack([false_closure, collinear, violated])
    for mu in (MU, math.tan(math.radians(60.0))):
        for want_margin in (True, False):
            out = run_kernel(grasps[..., :3], grasps[..., 3:], mu, want_margin)
            assert (out["verdict"] == kernels.UNSETTLED).all()
            assert np.isnan(out["forces"]).all()
        result = decide(grasps[..., :3], grasps[..., 3:], mu)
        assert (result.verdict == Verdict.NOT_FORCE_CLOSURE).all()


def test_block_size_and_order_change_nothing(monkeypatch):
    """The kernel is per grasp: a grasp's verdict, bounds and forces do not depend on its block or its neighbours."""
    points, normals = grasp_families.convex_hull(np.random.default_rng(2), 300)
    whole = decide(points, normals, MU)
    order = np.random.default_rng(0).permutation(len(points))
    monkeypatch.setattr(stage, "EXACT_BLOCK", 64)
    shuffled = decide(points[order], normals[order], MU)
    np.testing.assert_array_equal(shuffled.verdict, whole.verdict[order])
    compiled = ~whole.by_clarabel[order]  # the kernel's rows are bit for bit the same
    assert compiled.mean() > 0.9
    for field in ("margin", "t_lo", "t_hi", "forces"):
        np.testing.assert_array_equal(getattr(shuffled, field)[compiled], getattr(whole, field)[order][compiled])
        np.testing.assert_allclose(getattr(shuffled, field), getattr(whole, field)[order], rtol=0, atol=1e-12)
    empty = decide(points[:0], normals[:0], MU)
    assert empty.verdict.shape == (0,) and empty.forces.shape == (0, 12)


@pytest.mark.long
def test_long_agreement_with_clarabel_on_a_million_family_grasps():
    """>= 1,000,000 grasps of the test families, in chunks: Clarabel's verdicts, margins within 1e-7, proofs that verify."""
    names = sorted(grasp_families.ALL)
    chunk, rounds = 7_000, 12  # 12 families x 12 rounds x 7,000 = 1,008,000 grasps
    total = 0
    for round_ in range(rounds):
        for index, name in enumerate(names):
            points, normals = grasp_families.ALL[name](np.random.default_rng(1000 * round_ + index), chunk)
            assert_same_as_clarabel(points, normals, where=f"{name} round {round_}")
            total += len(points)
    assert total >= 1_000_000
