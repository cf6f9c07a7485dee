"""Fixtures of the hand tests: the test hand's files and its model, made once.

Without the sim extra (MuJoCo) these tests are not collected, except in CI
(``CI=true``), which installs it and must run them (``tests.common.needs_sim``).
"""

import os

import pytest

from tests.common import SIM_INSTALLED
from tests.hand.common import write_test_hand

if not SIM_INSTALLED and os.environ.get("CI") != "true":
    collect_ignore_glob = ["test_*.py"]


@pytest.fixture(scope="session")
def test_hand(tmp_path_factory):
    """The test hand's hand file (its MJCF beside it)."""
    return write_test_hand(tmp_path_factory.mktemp("test_hand"))


@pytest.fixture(scope="session")
def hand_model(test_hand):
    """The test hand's model, without an object."""
    from graspscan.hand.handfile import read_hand_file
    from graspscan.hand.model import build_hand_model

    return build_hand_model(read_hand_file(test_hand))
