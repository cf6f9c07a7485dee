"""The exact stage at a friction coefficient of each grasp's own: the verdicts of a run at that mu, and Clarabel's."""

from __future__ import annotations

import numpy as np
import pytest

from graspscan.codes import Verdict
from graspscan.exact import decide
from graspscan.exact.each_mu import verdicts_each_mu
from graspscan.validation import check_grasps
from tests.grasp_families import ALL


@pytest.mark.parametrize("family", sorted(ALL))
def test_each_mu_verdicts_are_those_of_the_stage_at_that_mu(family):
    rng = np.random.default_rng(11)
    points, normals = ALL[family](rng, 24)
    p, n, _ = check_grasps(points, normals)
    mus = np.exp(rng.uniform(np.log(0.05), np.log(1.5), len(p)))
    verdicts = verdicts_each_mu(p, n, mus)
    for k in range(len(p)):
        auto = decide(p[k:k + 1], n[k:k + 1], float(mus[k]), want_margin=False).verdict[0]
        assert verdicts[k] == auto, (family, k, mus[k])
        solver = decide(p[k:k + 1], n[k:k + 1], float(mus[k]), want_margin=False, method="clarabel").verdict[0]
        if Verdict.UNDECIDED not in (verdicts[k], solver):
            assert verdicts[k] == solver, (family, k, mus[k])
