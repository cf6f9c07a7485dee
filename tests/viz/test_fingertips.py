"""graspscan show draws each fingertip of a run with a finger radius: a sphere of radius R resting on its contact."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from graspscan.io.contacts_file import read_contacts
from graspscan.record import run_record
from graspscan.run.driver import run_enumerate
from tests.common import BOX, invoke

RADIUS = 0.05
FLOAT32 = 1e-6  # GLB positions are float32


@pytest.fixture(scope="module")
def fingertip_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fingertips") / "box.parquet"
    run_enumerate(run_record(output=out, mu=0.3, mesh=BOX, n=16, seed=1, workers=1, finger_radius=RADIUS))
    return out


def test_the_scene_holds_a_fingertip_sphere_outside_each_contact(fingertip_run, tmp_path):
    scene_path = tmp_path / "scene.glb"
    result = invoke("show", fingertip_run, "--best", 0, "-o", scene_path)
    assert result.exit_code == 0, result.output
    scene = trimesh.load_scene(str(scene_path), process=False)
    ids = [int(c) for c in re.search(r"grasp \(([\d, ]+)\)", result.output).group(1).split(", ")]
    contacts = read_contacts(fingertip_run.with_name("box.contacts.parquet"))
    for finger, contact in enumerate(ids):
        point, normal = contacts.points[contact], contacts.normals[contact]
        sphere = np.asarray(scene.geometry[f"fingertip_{finger}"].vertices)
        centre = point - RADIUS * normal  # outside the object: the normal points in
        assert np.allclose(np.linalg.norm(sphere - centre, axis=1), RADIUS, rtol=FLOAT32, atol=FLOAT32)
        assert np.linalg.norm(sphere - point, axis=1).min() == pytest.approx(0.0, abs=RADIUS * 0.05)
    assert scene.metadata["graspscan"]["finger_radius"] == RADIUS


def test_a_run_without_a_radius_draws_no_fingertips(tmp_path):
    out = tmp_path / "box.parquet"
    assert invoke("enumerate", BOX, "-n", 12, "--seed", 1, "-o", out, "--workers", 1, "--quiet").exit_code == 0
    assert invoke("show", out, "-o", tmp_path / "scene.glb").exit_code == 0
    scene = trimesh.load_scene(str(tmp_path / "scene.glb"), process=False)
    assert not [name for name in scene.geometry if name.startswith("fingertip")]


def test_the_picture_draws_them(fingertip_run, tmp_path):
    pytest.importorskip("matplotlib")
    result = invoke("show", fingertip_run, "--png", tmp_path / "grasp.png")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "grasp.png").read_bytes().startswith(b"\x89PNG")


def test_a_no_margin_run_shown_by_mu_min_says_its_margin_is_not_recorded(tmp_path):
    out = tmp_path / "nm.parquet"
    result = invoke("enumerate", BOX, "-n", 8, "--friction-angle", 30, "--critical-friction", "--no-margin", "-o", out, "-q")
    assert result.exit_code == 0, result.output
    shown = invoke("show", out, "--by", "mu_min", "-o", tmp_path / "nm.glb")
    assert shown.exit_code == 0, shown.output
    assert "margin not recorded, mu_min" in shown.output and "margin nan" not in shown.output
