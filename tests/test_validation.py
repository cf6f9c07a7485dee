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
