"""Bad hand files are one line and exit 1, before any work; good ones build the model they describe."""

from __future__ import annotations

import pytest

from graspscan.errors import HandError
from graspscan.hand.handfile import read_hand_file
from graspscan.hand.model import build_hand_model
from tests.common import one_error_line
from tests.hand.common import FINGER_TABLES, write_test_hand


@pytest.fixture(scope="module")
def box_run(tmp_path_factory, box_mesh):
    """A run on the bundled box (2 x 1.4 x 1 units) with a few rows."""
    from tests.common import invoke

    folder = tmp_path_factory.mktemp("box_run")
    result = invoke("enumerate", box_mesh, "-n", 8, "-o", folder / "box.parquet", "-q")
    assert result.exit_code == 0, result.output
    return folder / "box.parquet"


def three_fingers() -> str:
    """The test hand's fingers without the ring finger."""
    start = FINGER_TABLES.index('[[fingers]]\nname = "ring"')
    return FINGER_TABLES[:start] + FINGER_TABLES[FINGER_TABLES.index('[[fingers]]\nname = "thumb"'):]


def no_thumb() -> str:
    return FINGER_TABLES.replace("thumb = true\n", "")


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda folder: write_test_hand(folder, model="missing.xml"), ("missing.xml", "is not there")),
        (lambda folder: write_test_hand(folder, fingers=FINGER_TABLES.replace('"f2_distal"', '"f9_distal"')), ("f9_distal", "not a body")),
        (lambda folder: write_test_hand(folder, fingers=three_fingers()), ("four [[fingers]]", "got 3")),
        (lambda folder: write_test_hand(folder, fingers=no_thumb()), ("thumb", "got 0")),
        (lambda folder: write_test_hand(folder, root="f0_middle"), ("f0_middle", "not a child of the world")),
        (lambda folder: write_test_hand(folder, unit="furlong"), ("furlong", "length unit")),
    ],
    ids=["missing model", "unknown body", "three fingers", "no thumb", "root not top-level", "unknown unit"],
)
def test_a_bad_hand_file_is_one_line(cli, box_run, tmp_path, make, words):
    hand = make(tmp_path / "hand")
    output = tmp_path / "out.parquet"
    result = cli("hand", box_run, "--hand", hand, "--top", 1, "-o", output, "-q")
    one_error_line(result, *words)
    assert not output.exists()


def test_a_model_in_millimetres_called_metres_is_refused(cli, box_run, tmp_path):
    """The test hand written in millimetres but unit = "m": 1000 times too big for a 2 cm box, one line."""
    hand = write_test_hand(tmp_path / "hand", xml_scale=1000.0)
    result = cli("hand", box_run, "--hand", hand, "--top", 1, "--units", "cm", "-o", tmp_path / "out.parquet", "-q")
    one_error_line(result, "times the object's size", "unit = 'm'", "--units cm")
    right = write_test_hand(tmp_path / "right", xml_scale=1000.0, unit="mm")
    result = cli("hand", box_run, "--hand", right, "--top", 1, "--units", "cm", "--starts", 1, "-o", tmp_path / "out.parquet", "-q")
    assert result.exit_code == 0, result.output


def test_a_hand_file_that_is_not_toml_is_one_line(tmp_path):
    path = tmp_path / "hand.toml"
    path.write_text("[model\nfile = 'x'")
    with pytest.raises(HandError, match="is not TOML"):
        read_hand_file(path)


def test_an_unknown_key_is_named(tmp_path):
    hand = write_test_hand(tmp_path, fingers=FINGER_TABLES.replace("radius = 0.009\n", "radious = 0.009\nradius = 0.009\n", 1))
    with pytest.raises(HandError, match="unknown key 'radious'"):
        read_hand_file(hand)


def test_a_rest_pose_outside_the_coupling_is_refused(tmp_path):
    """f1_j2 - f1_j3 must stay within +-0.15: a rest pose of 0.3 and 1.0 breaks the tendon's range."""
    hand = write_test_hand(tmp_path)
    hand.write_text(hand.read_text().replace("f1_j3 = 0.3", "f1_j3 = 1.0"))
    with pytest.raises(HandError, match="coupling tendon"):
        build_hand_model(read_hand_file(hand))


def test_removed_elements_are_gone_and_the_root_is_free(hand_model):
    import mujoco

    model = hand_model.model
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor") == -1
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "target") == -1
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "palm")
    assert model.jnt_type[model.body_jntadr[root]] == mujoco.mjtJoint.mjJNT_FREE
    assert hand_model.structure.coupling_rows.shape == (1, model.nv)  # the one coupling tendon, a row
