"""The fingertips of a grasp (``graspscan.fingertips``) and the chunk kernel's span bound agree to the last bit."""

from __future__ import annotations

import math

import numpy as np

from graspscan.codes import Reason
from graspscan.compiled.loader import compiled_kernels
from graspscan.filter import filter_tolerances
from graspscan.fingertips import fingertip_centres, grasp_fingertips, span_limit, span_of_centres
from graspscan.ranks import combinations_from_ranks, grasp_count

NO_PAIRS = np.empty(0, dtype=np.int64)


def test_span_limit_is_the_largest_square_whose_root_is_within_the_bound():
    for bound in [*np.random.default_rng(1).uniform(1e-6, 1e3, 2000), 2.2, 0.05, 1.0, 1e-150, 1e150]:
        limit = span_limit(float(bound))
        assert math.sqrt(limit) <= bound < math.sqrt(math.nextafter(limit, math.inf))


def test_the_kernel_skips_exactly_the_grasps_wider_than_the_bound_even_at_the_bound():
    """Bounds equal to a grasp's span keep it, one float below skip it, as ``span_of_centres`` says, in every grasp."""
    rng = np.random.default_rng(7)
    points = rng.normal(size=(9, 3))
    normals = rng.normal(size=(9, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    centres = np.ascontiguousarray(fingertip_centres(points, normals, 0.01))
    grasps = combinations_from_ranks(np.arange(grasp_count(9)), 9)
    spans = span_of_centres(centres[grasps])
    for bound in (spans[5], math.nextafter(spans[5], 0.0), spans[40], float(np.median(spans))):
        reasons = compiled_kernels().filter_chunk(
            np.ascontiguousarray(points), np.ascontiguousarray(normals), NO_PAIRS, 0, len(grasps), NO_PAIRS, NO_PAIRS,
            centres, span_limit(bound), math.atan(0.5), *filter_tolerances(), True)[0]
        np.testing.assert_array_equal(reasons == Reason.SPAN, spans > bound)


def test_grasp_fingertips_of_one_grasp_by_hand():
    """A 2 x 1 x 1 box pinched on its four long faces, fingertips of radius 0.5: centres 0.5 out, span between opposite ones."""
    points = np.array([[[0, -0.5, 0], [0, 0.5, 0], [0, 0, -0.5], [0, 0, 0.5]]], dtype=float)
    normals = np.array([[[0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]], dtype=float)
    tips = grasp_fingertips(points, normals, 0.5)
    np.testing.assert_array_equal(tips.centres, 2 * points)
    np.testing.assert_array_equal(tips.directions, normals)
    np.testing.assert_array_equal(tips.span, [2.0])
    np.testing.assert_array_equal(grasp_fingertips(points, normals, None).span, [1.0])
