"""Fixtures of the hand tests: the test hand's files and its model, made once; skipped without MuJoCo."""

import pytest

pytest.importorskip("mujoco")

from tests.hand.common import write_test_hand  # noqa: E402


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
