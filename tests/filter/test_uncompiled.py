"""The readable form: the compiled filter run uncompiled gives the compiled codes.

In a subprocess with NUMBA_DISABLE_JIT=1 the filter's functions are plain
Python, run as written; on ~4,000 grasps (160 of every family of
tests/grasp_families.py, and rank ranges and arrays of 40 box contacts) they
must give the compiled run's codes and survivors, so the two cannot drift
apart. ``filter_reasons_reference`` (``vectors.uncompiled``) must agree too.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from graspscan.codes import Reason
from graspscan.filter import (
    filter_reasons,
    filter_reasons_reference,
    reasons_of_grasps,
    reasons_of_rank_array,
    reasons_of_ranks,
    survivors_of_ranks,
)
from graspscan.ranks import grasp_count

from tests.common import ROOT as REPO
from tests.filter.common import FAMILIES, MU, THETA, TOLERANCES, assert_same, family_grasps


def test_filter_reasons_reference_is_the_uncompiled_run():
    """filter_reasons_reference runs the per-grasp code in the interpreter (no dispatcher reached) and agrees."""
    from graspscan.filter import reasons

    points, normals = family_grasps("plane_torque_sets", 200, salt=6)
    np.testing.assert_array_equal(filter_reasons_reference(points, normals, MU), filter_reasons(points, normals, MU))
    copy = reasons._uncompiled_reasons_of_grasps()
    assert type(copy).__name__ == "function"
    assert not any(type(value).__name__ == "CPUDispatcher" for value in copy.__globals__.values())


UNCOMPILED_RUN = """
import json, sys
import numpy as np
from numba.core import config
assert config.DISABLE_JIT, "NUMBA_DISABLE_JIT is not in effect"
import graspscan.filter as kernels
data = np.load(sys.argv[1])
theta, tolerances = float(data["theta"]), kernels.filter_tolerances()
out = {
    "grasps": kernels.reasons_of_grasps(data["points"], data["normals"], theta, *tolerances),
    "ranks": kernels.reasons_of_ranks(data["box_points"], data["box_normals"], 20_000, 21_500, theta, *tolerances),
    "rank_array": kernels.reasons_of_rank_array(data["box_points"], data["box_normals"], data["sample"], theta, *tolerances),
}
combos, ranks, force, torque = kernels.survivors_of_ranks(
    data["box_points"], data["box_normals"], 20_000, 21_500, theta, *tolerances)
out.update(survivor_combos=combos, survivor_ranks=ranks, counts=np.array([force, torque]))
np.savez(sys.argv[2], **out)
"""


@pytest.mark.subprocess
def test_uncompiled_kernels_give_the_compiled_codes(tmp_path, box40):
    """NUMBA_DISABLE_JIT=1: the Python functions, run as written, equal the compiled run on ~4,000 grasps."""
    names = sorted(FAMILIES)
    parts = [family_grasps(name, 160, salt=5) for name in names]
    points = np.ascontiguousarray(np.concatenate([p for p, _ in parts]))
    normals = np.ascontiguousarray(np.concatenate([n for _, n in parts]))
    box_points, box_normals = box40
    sample = np.sort(np.random.default_rng(9).choice(grasp_count(40), 300, replace=False))
    inputs, outputs = tmp_path / "in.npz", tmp_path / "out.npz"
    np.savez(inputs, points=points, normals=normals, box_points=box_points, box_normals=box_normals,
             sample=sample, theta=THETA)
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, "-c", UNCOMPILED_RUN, str(inputs), str(outputs)], check=True, env=env, timeout=600)
    uncompiled = np.load(outputs)
    compiled = reasons_of_grasps(points, normals, THETA, *TOLERANCES)
    assert_same("families, uncompiled", compiled, uncompiled["grasps"], "its uncompiled run")
    assert 0 < np.count_nonzero(compiled == Reason.PASSED) < compiled.size and np.count_nonzero(compiled >= Reason.TORQUE_ABOUT_1) > 0
    np.testing.assert_array_equal(uncompiled["ranks"], reasons_of_ranks(box_points, box_normals, 20_000, 21_500, THETA, *TOLERANCES))
    np.testing.assert_array_equal(uncompiled["rank_array"], reasons_of_rank_array(box_points, box_normals, sample, THETA, *TOLERANCES))
    combos, ranks, force, torque = survivors_of_ranks(box_points, box_normals, 20_000, 21_500, THETA, *TOLERANCES)
    np.testing.assert_array_equal(uncompiled["survivor_combos"], combos)
    np.testing.assert_array_equal(uncompiled["survivor_ranks"], ranks)
    np.testing.assert_array_equal(uncompiled["counts"], [force, torque])
