"""Helpers shared by the filter's tests: the friction they use, the grasp families, comparisons."""

from __future__ import annotations

import math
import zlib

import numpy as np

from graspscan.filter import filter_tolerances, friction_half_angle
from tests import grasp_families

MU = math.tan(math.radians(10.0))
THETA = friction_half_angle(MU)
TOLERANCES = filter_tolerances()
FAMILIES = {**grasp_families.ALL, **grasp_families.ILL_CONDITIONED}


def family_grasps(name: str, count: int, salt: int = 0):
    """``count`` grasps of family ``name``, seeded by the name (and ``salt``): points, normals (count, 4, 3)."""
    rng = np.random.default_rng(zlib.crc32(name.encode()) + salt)
    return FAMILIES[name](rng, count)


def assert_same(name, kernel, other, what):
    """The kernel's codes equal ``other``'s, or a message naming the first grasps that differ."""
    differ = np.flatnonzero(kernel != other)
    assert differ.size == 0, (
        f"{name}: kernel and {what} differ on {differ.size} grasps, first {differ[:5].tolist()}: "
        f"kernel {kernel[differ[:5]].tolist()} vs {other[differ[:5]].tolist()}"
    )
