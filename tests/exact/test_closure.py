"""The exact SOCP test: known answers, invariances, an independent LP bracket."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import graspscan
from graspscan.exact import grasp_matrices, normalized_positions
from graspscan.constants import tol_exact

MU = math.tan(math.radians(10.0))


def random_box_grasps(rng, count, extents=(1.0, 0.7, 0.5)):
    """(count, 4, 3) points uniform on the faces of a box and inward normals."""
    ext = np.asarray(extents)
    face = rng.integers(0, 6, (count, 4))
    axis, sign = face // 2, np.where(face % 2 == 0, 1.0, -1.0)
    points = rng.uniform(-1.0, 1.0, (count, 4, 3)) * ext
    np.put_along_axis(points, axis[..., None], (sign * ext[axis])[..., None], axis=-1)
    normals = np.zeros((count, 4, 3))
    np.put_along_axis(normals, axis[..., None], -sign[..., None], axis=-1)
    return points, normals


def random_sphere_grasps(rng, count):
    points = rng.normal(size=(count, 4, 3))
    points /= np.linalg.norm(points, axis=-1, keepdims=True)
    return points, -points


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def lp_bracket(points, normals, mu, sides=32):
    """Inner and outer polyhedral-cone LP bounds on t*/mu for one grasp."""
    g = grasp_matrices(normalized_positions(points[None]), normals[None])[0]
    angles = 2 * np.pi * np.arange(sides) / sides
    bounds = []
    for shrink in (math.cos(math.pi / sides), 1.0):  # inscribed, circumscribed
        rows = []
        for i in range(4):
            for phi in angles:
                row = np.zeros(13)
                row[3 * i + 1], row[3 * i + 2] = math.cos(phi), math.sin(phi)
                row[3 * i] = -shrink * mu
                row[12] = shrink
                rows.append(row)
        for i in range(4):
            row = np.zeros(13)
            row[3 * i] = 1.0
            rows.append(row)
        a_ub = np.array(rows)
        b_ub = np.r_[np.zeros(4 * sides), np.ones(4)]
        a_eq = np.c_[g, np.zeros(6)]
        c = np.zeros(13)
        c[12] = -1.0
        box = [(None, None)] * 12 + [(None, mu)]
        result = linprog(c, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=np.zeros(6), bounds=box, method="highs")
        assert result.status == 0
        bounds.append(max(result.x[12], 0.0) / mu)
    return bounds


def test_box_pinched_at_four_face_centres_is_force_closure():
    """Paper's canonical grasp: four face centres of a box, with friction."""
    points = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0.7, 0], [0, -0.7, 0]])
    normals = -points / np.linalg.norm(points, axis=1, keepdims=True)
    assert graspscan.is_force_closure(points, normals, MU)
    assert graspscan.force_closure_margin(points, normals, MU) == pytest.approx(1.0, abs=1e-6)


def test_four_contacts_on_one_face_are_not_force_closure():
    points = np.array([[0.1, 0.2, 0.5], [-0.3, 0.1, 0.5], [0.2, -0.4, 0.5], [-0.1, -0.2, 0.5]])
    normals = np.tile([0.0, 0.0, -1.0], (4, 1))
    assert not graspscan.is_force_closure(points, normals, MU)
    assert graspscan.force_closure_margin(points, normals, MU) <= tol_exact.margin


def test_four_contacts_with_parallel_normals_on_different_planes_are_not_force_closure():
    """All normals +z, contacts at different heights: nothing resists a push along +z... or -z."""
    points = np.array([[0.0, 0, 0], [1.0, 0, 0.3], [0, 1.0, -0.2], [1.0, 1.0, 0.1]])
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    assert not graspscan.is_force_closure(points, normals, MU)


def test_four_collinear_contacts_are_not_force_closure():
    """No torque about the common line: rank(G) < 6, margin exactly 0."""
    points = np.array([[0.0, 0, 0.5], [0, 0, -0.5], [0, 0, 0.2], [0, 0, -0.1]])
    normals = np.array([[0, 0, -1.0], [0, 0, 1.0], [1.0, 0, 0], [-1.0, 0, 0]])
    assert graspscan.force_closure_margin(points, normals, 1.0) == 0.0
    assert not graspscan.is_force_closure(points, normals, 1.0)


def test_two_antipodal_pairs_in_one_plane_are_force_closure_with_friction():
    """Two antipodal pairs on a square's sides: friction supplies the out-of-plane wrenches."""
    points = np.array([[1.0, 0.2, 0], [-1.0, 0.2, 0], [0.3, 1.0, 0], [0.3, -1.0, 0]])
    normals = -np.sign(points) * (np.abs(points) == 1.0)
    assert graspscan.is_force_closure(points, normals, MU)


def test_margin_lies_inside_independent_polyhedral_lp_bracket():
    """Inscribed/circumscribed 32-sided pyramids bound the exact cone from both sides."""
    rng = np.random.default_rng(7)
    points, normals = random_box_grasps(rng, 60)
    sphere_points, sphere_normals = random_sphere_grasps(rng, 60)
    points, normals = np.r_[points, sphere_points], np.r_[normals, sphere_normals]
    margins = graspscan.force_closure_margin(points, normals, MU)
    ranks = np.linalg.matrix_rank(grasp_matrices(normalized_positions(points), normals))
    for k in range(len(points)):
        inner, outer = lp_bracket(points[k], normals[k], MU)
        if ranks[k] < 6:
            assert margins[k] == 0.0
            continue
        assert inner - 1e-7 <= margins[k] <= outer + 1e-7


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.floats(1e-3, 1e3), shift=st.floats(-100.0, 100.0))
def test_margin_is_invariant_to_rigid_motion_scaling_and_contact_order(seed, scale, shift):
    rng = np.random.default_rng(seed)
    points, normals = random_box_grasps(rng, 20)
    base = graspscan.force_closure_margin(points, normals, MU)
    rotation = random_rotation(rng)
    moved = graspscan.force_closure_margin(scale * points @ rotation.T + shift, normals @ rotation.T, MU)
    order = rng.permutation(4)
    permuted = graspscan.force_closure_margin(points[:, order], normals[:, order], MU)
    np.testing.assert_allclose(moved, base, atol=1e-6)
    np.testing.assert_allclose(permuted, base, atol=1e-6)


def test_batch_equals_loop_over_single_grasps_and_single_is_0d():
    rng = np.random.default_rng(3)
    points, normals = random_sphere_grasps(rng, 10)
    batch = graspscan.force_closure_margin(points, normals, MU)
    singles = [graspscan.force_closure_margin(p, n, MU) for p, n in zip(points, normals)]
    assert all(np.ndim(s) == 0 for s in singles)
    np.testing.assert_allclose(batch, singles, atol=1e-9)
    assert graspscan.is_force_closure(points[0], normals[0], MU).shape == ()


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64])
def test_input_dtypes_are_computed_in_float64(dtype):
    points = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]).astype(dtype)
    normals = (-points).astype(dtype)
    assert graspscan.force_closure_margin(points, normals, MU).dtype == np.float64


@pytest.mark.parametrize(
    "points, normals, mu, message",
    [
        (np.zeros((4, 2)), np.zeros((4, 2)), MU, "shape"),
        (np.zeros((3, 3)), np.ones((3, 3)), MU, "shape"),
        (np.zeros((2, 4, 3)), np.ones((4, 3)), MU, "shape"),
        (np.full((4, 3), np.nan), np.ones((4, 3)), MU, "finite"),
        (np.zeros((4, 3)), np.zeros((4, 3)), MU, "zero normal"),
        (np.zeros((4, 3)), np.ones((4, 3)), 0.0, "mu"),
        (np.zeros((4, 3)), np.ones((4, 3)), -0.2, "mu"),
        (np.zeros((4, 3)), np.ones((4, 3)), float("nan"), "mu"),
    ],
)
def test_bad_input_raises_value_error(points, normals, mu, message):
    with pytest.raises(ValueError, match=message):
        graspscan.force_closure_margin(points, normals, mu)
