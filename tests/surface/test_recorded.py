"""``check_mesh_matches``: the one check that the mesh a command uses is the run's."""

from __future__ import annotations

import shutil
import warnings

import pytest

from graspscan.errors import MeshChangedError, MeshError, MeshWarning
from graspscan.io.files import file_sha256
from graspscan.surface.recorded import check_mesh_matches
from tests.common import BOX, MESHES


def test_the_runs_mesh_passes_and_its_digest_is_returned(tmp_path):
    mesh = tmp_path / "box.stl"
    shutil.copy(BOX, mesh)
    digest = file_sha256(mesh)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_mesh_matches({"mesh_sha256": digest}, mesh) == digest
        assert check_mesh_matches({"mesh_sha256": None}, mesh) == digest  # contacts from a file: nothing to compare


def test_another_mesh_is_refused_naming_the_option_unless_allowed(tmp_path):
    torus = MESHES / "torus.stl"
    recorded = {"mesh_sha256": file_sha256(BOX)}
    with pytest.raises(MeshChangedError, match=r"torus.stl is not the mesh the run used .*--allow-changed-mesh"):
        check_mesh_matches(recorded, torus)
    with pytest.warns(MeshWarning, match="going on with it"):
        assert check_mesh_matches(recorded, torus, allow_changed=True) == file_sha256(torus)
    with pytest.raises(MeshError, match="no such mesh file"):
        check_mesh_matches(recorded, tmp_path / "gone.stl", allow_changed=True)
