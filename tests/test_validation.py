"""Validated grasps: the same verdicts, margins and proofs at any scale of positions and normals."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import graspscan
from graspscan.errors import InvalidInputError
from graspscan.validation import check_grasps, unit_scaled
from tests import grasp_families

MU = np.tan(np.radians(10.0))


@pytest.fixture(scope="module")
def box_grasps():
    """Box-family grasps with both force-closure and other verdicts, at scale 1."""
    points, normals = grasp_families.box(np.random.default_rng(5), 120)
    margins = graspscan.force_closure_margin(points, normals, MU)
    assert (margins > 0).sum() >= 10 and (margins == 0).sum() >= 10
    return points, normals, margins


def test_unit_scaled_is_exact_and_brings_the_largest_magnitude_into_half_to_one():
    x = np.array([[3.0e-200, -1.0e-201, 0.0], [0.0, 0.0, 0.0], [7.0e250, 1.0, -2.0e250]])
    y = unit_scaled(x, axis=1)
    largest = np.abs(y).max(axis=1)
    assert largest[1] == 0.0 and np.all((largest[[0, 2]] >= 0.5) & (largest[[0, 2]] < 1.0))
    np.testing.assert_array_equal(y[0] / y[0, 0], x[0] / x[0, 0])  # a power of two: ratios exact


@pytest.mark.parametrize("scale", [1e-200, 1e-300, 2.0**-1000, 1e25])
def test_tiny_or_huge_positions_gave_no_force_closure_or_overflow(box_grasps, scale):
    """Positions scaled by 1e-200 gave margins of 0 (squared lever arms underflowed): now the scale-1 answer."""
    points, normals, margins = box_grasps
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no under/overflow warning either
        scaled = graspscan.force_closure_margin(points * scale, normals, MU)
        reasons = graspscan.filter_reasons(points * scale, normals, MU)
        proved = graspscan.verify_certificates(points * scale, normals, MU, graspscan.decide(points, normals, MU).forces)
    np.testing.assert_allclose(scaled, margins, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(reasons, graspscan.filter_reasons(points, normals, MU))
    np.testing.assert_array_equal(proved, margins > 0)


@pytest.mark.parametrize("scale", [1e300, 1e-300])
def test_normals_of_extreme_length_were_called_zero(box_grasps, scale):
    """Normals times 1e300 overflowed their norm and were refused as zero vectors: any positive length is normalised."""
    points, normals, margins = box_grasps
    _, unit, _ = check_grasps(points, normals * scale)
    np.testing.assert_allclose(unit, normals, rtol=0, atol=1e-15)
    np.testing.assert_allclose(graspscan.force_closure_margin(points, normals * scale, MU), margins, rtol=0, atol=1e-12)


def test_a_power_of_two_scale_changes_no_bit(box_grasps):
    points, normals, margins = box_grasps
    np.testing.assert_array_equal(graspscan.force_closure_margin(points * 2.0**-700, normals, MU), margins)


@pytest.mark.parametrize("text", ["-1", "0", "0%", "-2%"])
def test_a_radius_says_it_must_be_positive_for_zero_and_for_negatives(text):
    """A fingertip radius names its whole admissible range (> 0) whichever side of it the value falls."""
    from graspscan.validation import parse_length

    with pytest.raises(InvalidInputError, match=r"--finger-radius must be a finite length > 0"):
        parse_length(text, "--finger-radius", positive=True)
    if text.startswith("-"):
        with pytest.raises(InvalidInputError, match=r"--edge-clearance must be a finite length >= 0"):
            parse_length(text, "--edge-clearance")
    else:
        assert parse_length(text, "--edge-clearance").value == 0.0


def extreme_grasps(count: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Grasps whose coordinates and normals span every magnitude a float has: subnormal, tiny, huge, mixed, zero."""
    rng = np.random.default_rng(3)
    points = rng.normal(size=(count, 4, 3)) * 10.0 ** rng.integers(-310, 29, size=(count, 1, 1))
    normals = rng.normal(size=(count, 4, 3)) * 10.0 ** rng.integers(-320, 300, size=(count, 4, 1))
    points[::7, 1] *= 1e-200  # one contact far smaller than the grasp: subnormal once scaled
    points[::11, :, 2] = 0.0
    normals[::13, 2, :2] = 0.0
    return points, normals


def test_the_compiled_check_gives_numpys_arrays_bit_for_bit_at_every_magnitude():
    """prepared_grasps (one compiled pass: decide, filter_reasons) and check_grasps (numpy: verify) scale alike."""
    from graspscan.validation import prepared_grasps

    points, normals = extreme_grasps()
    compiled, numpy_ = prepared_grasps(points, normals), check_grasps(points, normals)
    for a, b in zip(compiled[:2], numpy_[:2]):
        assert a.tobytes() == b.tobytes()
    assert compiled[2] == numpy_[2] is False
    assert (np.abs(compiled[0]) < 2.0**-1022).any()  # subnormal coordinates came out the same too
    one = prepared_grasps(points[0], normals[0])
    assert one[2] is True and one[0].tobytes() == check_grasps(points[0], normals[0])[0].tobytes()


@pytest.mark.parametrize("problem", ["nan", "inf normal", "far", "zero normal", "far and zero", "shape"])
def test_the_compiled_check_refuses_what_numpy_refuses_with_the_same_message(problem):
    from graspscan.validation import prepared_grasps

    points, normals = extreme_grasps(20)
    points, normals = np.clip(points, -1e8, 1e8), normals.copy()
    far = 10 * graspscan.constants.MAX_MESH_COORDINATE
    normals[normals == 0.0] = 1.0
    if problem == "nan":
        points[5, 1, 0] = np.nan
        normals[2, 0, 0] = 0.0  # a later kind of problem earlier in the batch: not the one named
    elif problem == "inf normal":
        normals[9, 3, 2] = np.inf
    elif problem in ("far", "far and zero"):
        points[12, 2, 1] = far
        points[15, 0, 0] = -2 * far
    if problem in ("zero normal", "far and zero"):
        normals[3, 1] = 0.0
    if problem == "shape":
        points, normals = points[:, :3], normals[:, :3]
    with pytest.raises(InvalidInputError) as numpy_error:
        check_grasps(points, normals)
    with pytest.raises(InvalidInputError) as compiled_error:
        prepared_grasps(points, normals)
    assert str(compiled_error.value) == str(numpy_error.value)
