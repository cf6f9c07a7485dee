"""Fixtures of the filter's tests."""

import numpy as np
import pytest

import graspscan
from tests.common import BOX


@pytest.fixture(scope="module")
def box40():
    """40 facet-sampled contacts on the bundled box: points, normals (40, 3), C-contiguous."""
    contacts = graspscan.sample_contacts(graspscan.load_mesh(BOX), 40, rng=7)
    return np.ascontiguousarray(contacts.points), np.ascontiguousarray(contacts.normals)
